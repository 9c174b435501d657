"""pr_robot_runtime.shm_ports on a directory of its own: which lock files it holds and lets go."""

from __future__ import annotations

import fcntl
import os

import pytest

from pr_robot_runtime import shm_ports


def _locked_by_someone(path) -> bool:
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)   # (drops the probe's own lock, if it got one)
    return False


@pytest.fixture
def shm_dir(tmp_path):
    yield tmp_path
    shm_ports.release_held_ports()


def test_only_abandoned_port_locks_are_held_and_released(shm_dir):
    for name in ('fastrtps_port7411_el', 'fastrtps_port7413_el', 'fastrtps_port7413',
                 'fastrtps_port7415_sl', 'fastrtps_1a2b3c_el', 'other_port7417_el'):
        (shm_dir / name).touch()
    live = os.open(shm_dir / 'fastrtps_port7413_el', os.O_RDONLY)   # a live owner's lock
    fcntl.flock(live, fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        assert shm_ports.hold_stale_ports(shm_dir) == [7411]
        assert shm_ports.held_ports() == [7411]
        assert _locked_by_someone(shm_dir / 'fastrtps_port7411_el')
        assert shm_ports.hold_stale_ports(shm_dir) == []          # already held: not twice
        (shm_dir / 'fastrtps_port7419_el').touch()                 # abandoned since
        assert shm_ports.hold_stale_ports(shm_dir) == [7419]
        shm_ports.release_held_ports()
        assert shm_ports.held_ports() == []
        assert not _locked_by_someone(shm_dir / 'fastrtps_port7411_el')
        assert not _locked_by_someone(shm_dir / 'fastrtps_port7419_el')
        assert _locked_by_someone(shm_dir / 'fastrtps_port7413_el')   # the owner's, untouched
    finally:
        os.close(live)


def test_the_limit_and_a_missing_directory(shm_dir):
    for port in range(7411, 7421, 2):
        (shm_dir / f'fastrtps_port{port}_el').touch()
    assert shm_ports.hold_stale_ports(shm_dir, limit=3) == [7411, 7413, 7415]
    assert shm_ports.hold_stale_ports(shm_dir / 'absent') == []
