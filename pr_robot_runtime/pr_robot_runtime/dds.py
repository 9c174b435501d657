"""
Fast DDS discovery settings of the suite (no ROS import: set before a participant exists).

:data:`DISCOVERY_PROFILE` is a Fast DDS XML profile whose default participant re-announces
itself every 0.25 s (Fast DDS's default: 3 s). Measured with ``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST``: a participant already up learnt of a new one at once, the new one of it only at
its next periodic announcement, so a node's endpoints matched the others' 0-3 s after it
started (``pr-robot launch --case case1``: ``timing.discovery_s`` 2.6-2.8 s before, 0.03-0.06 s
with the profile). :func:`use_discovery_profile` points Fast DDS at it through
``FASTRTPS_DEFAULT_PROFILES_FILE`` unless the user chose a profiles file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import MutableMapping, Optional

#: The environment variables with which Fast DDS (2.x, 3.x) is given an XML profiles file.
PROFILES_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The suite's participant profile (installed with the package).
DISCOVERY_PROFILE = Path(__file__).with_name('fastdds_discovery.xml')


def use_discovery_profile(environ: Optional[MutableMapping[str, str]] = None) -> str:
    """Set ``FASTRTPS_DEFAULT_PROFILES_FILE`` in ``environ`` (default ``os.environ``) to
    :data:`DISCOVERY_PROFILE` unless a profiles file is already named; return the file in
    use. Call before ``rclpy.init`` (Fast DDS reads it when the first participant is made)."""
    env = os.environ if environ is None else environ
    for name in PROFILES_VARS:
        if env.get(name):
            return env[name]
    env[PROFILES_VARS[0]] = str(DISCOVERY_PROFILE)
    return str(DISCOVERY_PROFILE)
