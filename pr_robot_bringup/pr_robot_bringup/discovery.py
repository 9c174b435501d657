"""
The launcher's Fast DDS participant profile (no ROS import: applied before its participant
exists).

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` a participant already up learns of a new one
at once, but the new one learns of it only at its next periodic announcement (Fast DDS: every
3 s). ``pr-robot launch`` makes its participant before its nodes have started theirs (they take
1-2 s to import and start), so they found it at its first re-announcement:
``timing.discovery_s`` 1.3-2.8 s in most launches (session 10, quiet and at load 4; the
awaited service was ``/plan_move``). With :data:`ANNOUNCE_PROFILE` the launcher's participant
re-announces every 0.25 s: 0.02-0.06 s in 5 of 5 launches side by side (bench/README.md,
"Discovery"). Only the launcher's own participant: the nodes keep Fast DDS's defaults (session 9
gave every process the same profile, and test_faults' simulator restart then failed 2 of 4
runs, cause not known).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator, MutableMapping, Optional

#: The environment variables with which Fast DDS (2.x, 3.x) is given an XML profiles file.
PROFILES_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The launcher's participant profile (installed with the package).
ANNOUNCE_PROFILE = Path(__file__).with_name('fastdds_announce.xml')


@contextlib.contextmanager
def announcing_often(environ: Optional[MutableMapping[str, str]] = None
                     ) -> Iterator[Optional[str]]:
    """
    Within the block, Fast DDS is pointed at :data:`ANNOUNCE_PROFILE` (through
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` in ``environ``, default ``os.environ``) unless the user
    names a profiles file; yields the file set, or None when the user's is kept. The variable is
    restored after the block, so processes started later get the user's environment. Make the
    participant inside it (``rclpy.init`` and the first node).
    """
    env = os.environ if environ is None else environ
    if any(env.get(name) for name in PROFILES_VARS):
        yield None
        return
    name = PROFILES_VARS[0]
    before = env.get(name)
    env[name] = str(ANNOUNCE_PROFILE)
    try:
        yield str(ANNOUNCE_PROFILE)
    finally:
        if before is None:
            env.pop(name, None)
        else:
            env[name] = before
