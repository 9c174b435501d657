"""A node started after a ``kill -9`` does not take over the dead process's shared-memory port.

Real Fast DDS participants (child processes on this run's isolated domain): one is killed with
SIGKILL and leaves its SHM port abandoned; a participant started the way the suite's nodes start
(``ros_io.init_ros``, the node, ``ros_io.nodes_created``) opens another port, and lets the
abandoned one go once its node exists; a plain ``rclpy.init`` participant started after it takes
an abandoned port, which is what ``pr_robot_runtime.shm_ports`` keeps the suite's nodes from
doing (Fast DDS 2.14.5 then leaves live peers writing into a deleted segment).
"""

from __future__ import annotations

import fcntl
import os
import signal
import sys

import pytest

pytestmark = [pytest.mark.ros]

CHILD = '''
import sys, time
import rclpy
from pr_robot_runtime import ros_io
if sys.argv[1] == 'suite':
    ros_io.init_ros([])
    node = rclpy.create_node('shm_probe')
    ros_io.nodes_created()
else:
    rclpy.init()
    node = rclpy.create_node('shm_probe')
print('node ready', flush=True)
while True:
    time.sleep(1.0)
'''


def _ports(pid, domain_id=None):
    """The Fast DDS SHM ports process ``pid`` has mapped (of ``domain_id``'s range if given).

    Alone in its domain a participant maps only its own ports; the domain-independent ones
    (7000 + n) as well as its domain's (7400 + 250 domain + ...)."""
    ports = set()
    with open(f'/proc/{pid}/maps') as maps:
        for line in maps:
            name = line.rsplit('/', 1)[-1].strip()
            if '/dev/shm/fastrtps_port' in line and name[len('fastrtps_port'):].isdigit():
                ports.add(int(name[len('fastrtps_port'):]))
    if domain_id is not None:
        low = 7400 + 250 * domain_id
        ports = {p for p in ports if low <= p < low + 250}
    return ports


def _abandoned():
    """The ports whose lock file exists and nobody holds (what hold_stale_ports takes)."""
    free = set()
    for name in os.listdir('/dev/shm'):
        if not (name.startswith('fastrtps_port') and name.endswith('_el')):
            continue
        try:
            fd = os.open(f'/dev/shm/{name}', os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            free.add(int(name[len('fastrtps_port'):-len('_el')]))
        except (OSError, ValueError):
            pass
        finally:
            os.close(fd)
    return free


def _start(processes, kind):
    proc = processes.start([sys.executable, '-c', CHILD, kind], name=f'shm_{kind}')
    assert proc.wait_for_output('node ready', 30.0), processes.describe()
    return proc


def _kill9(proc):
    os.kill(proc.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10.0)


def test_a_suite_node_does_not_reuse_a_killed_participants_port(processes, ros_domain_id):
    first = _start(processes, 'plain')
    first_ports = _ports(first.pid)
    assert _ports(first.pid, ros_domain_id), 'the participant mapped no SHM port of its domain'
    _kill9(first)
    abandoned = _abandoned()
    assert first_ports <= abandoned, (first_ports, abandoned)

    suite = _start(processes, 'suite')
    own = _ports(suite.pid)
    assert own and not own & abandoned, (own, abandoned)
    # once its node exists it holds nothing: the killed one's ports are abandoned again
    assert first_ports <= _abandoned()

    # what the guard prevents: with both gone, a plain participant takes an abandoned port of
    # its domain (the first one's: the lowest participant id is free again)
    _kill9(suite)
    abandoned = _abandoned()
    plain = _start(processes, 'plain')
    assert _ports(plain.pid, ros_domain_id) & abandoned, abandoned
