"""
Keep a restarted node off the shared-memory ports of killed processes (a Fast DDS 2.14 defect).

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps 8.4 always adds Fast DDS's
shared-memory (SHM) transport. A process killed with SIGKILL leaves its SHM ports behind
(``/dev/shm/fastrtps_port<N>`` with an unlocked ``..._el`` lock file). A participant started
after it takes the lowest free port, which is the dead one's: Fast DDS 2.14.5 finds it "zombie",
deletes the segment and creates a new one under the same name, while every live process that
wrote to the old port keeps its mapping of the deleted segment and goes on writing into it
(eProsima/Fast-DDS#5053; the fix proposed in eProsima/Fast-DDS#4728 is not in 2.14.5). Seen
here: a simulator restarted after ``kill -9`` whose ``joint_states`` writer never matched the
running controller's reader (the controller's announcements went into the dead segment),
about 1 run in 6 of ``tests/e2e/test_faults.py``'s restart test, for more than 60 s.

:func:`hold_stale_ports`, called before ``rclpy.init``, takes the lock of every such abandoned
port, the way a live owner holds it. Fast DDS then sees those ports in use while it creates the
process's participant (with its first node), leaves their segments alone and opens the next
free port, a name no live process has mapped. :func:`release_held_ports`, called once the nodes
exist, lets them go: held for longer, a live writer that re-opens a dead peer's port would run
Fast DDS's health check of a port in use (up to its 1 s ``healthy_check_timeout_ms``, blocking
that writer's thread) instead of taking the quick path for an abandoned one. Nothing is
written or deleted; only what Fast DDS itself reads is used: ``flock(LOCK_EX)`` on the ``_el``
files, its ``RobustExclusiveLock``.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
from pathlib import Path

#: Where Fast DDS keeps its shared-memory segments and lock files (Linux).
SHM_DIR = Path('/dev/shm')

#: A Fast DDS port's exclusive-lock file (``<domain name>_port<N>_el``, domain name ``fastrtps``).
PORT_LOCK = re.compile(r'^fastrtps_port(\d+)_el$')

#: At most this many abandoned ports are held by one process, the lowest numbers first (Fast
#: DDS takes the lowest free one); each is an open file descriptor for a moment.
MAX_HELD = 512

_held: dict[int, int] = {}   # port -> the open descriptor that holds its lock


def hold_stale_ports(shm_dir: Path = SHM_DIR, limit: int = MAX_HELD) -> list[int]:
    """
    Lock every abandoned Fast DDS SHM port in ``shm_dir`` (at most ``limit``); return them.

    A port is abandoned when its ``_el`` file exists and nobody holds its lock (a live owner
    always does). Best effort: a file that cannot be opened or is locked is skipped, and a
    missing ``shm_dir`` holds nothing. Calling it again holds ports abandoned since.
    """
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return []
    ports = sorted(int(m.group(1)) for m in map(PORT_LOCK.match, names) if m is not None)
    taken = []
    for port in ports:
        if port in _held:
            continue
        if len(_held) >= limit:
            break
        try:
            fd = os.open(shm_dir / f'fastrtps_port{port}_el', os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:   # held by its live owner (or another guard): not abandoned
            os.close(fd)
            continue
        _held[port] = fd
        taken.append(port)
    return taken


def held_ports() -> list[int]:
    """The ports this process holds (sorted)."""
    return sorted(_held)


def release_held_ports() -> None:
    """Let go of every port :func:`hold_stale_ports` holds (after the participant exists)."""
    while _held:
        _, fd = _held.popitem()
        os.close(fd)   # closing the descriptor drops its flock


@contextlib.contextmanager
def fresh_ports():
    """Hold the abandoned ports while the block creates the process's participant (its first
    node after ``rclpy.init``), then let them go: :func:`hold_stale_ports`, then
    :func:`release_held_ports`."""
    hold_stale_ports()
    try:
        yield
    finally:
        release_held_ports()
