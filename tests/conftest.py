"""Session-wide ROS isolation and the fixtures every ROS test uses.

At import time (before any test module can import rclpy) this reserves a ROS domain id unique to
this pytest run and puts ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and
``RMW_IMPLEMENTATION`` into ``os.environ``, so in-process nodes and child processes alike stay in
this run's graph, on loopback.

Fixtures:
- ``ros_domain_id``: the reserved id (int).
- ``ros_env``: a dict environment for ROS child processes (os.environ + isolation).
- ``ros_context``: a private, initialised ``rclpy.context.Context`` (shut down afterwards). Make
  nodes with ``rclpy.create_node(name, context=ros_context)`` and executors with
  ``SingleThreadedExecutor(context=ros_context)``.
- ``processes``: a ``rosutil.ProcessGroup`` whose children get ``ros_env``; all of them are ended
  by PID (SIGINT, SIGTERM, SIGKILL with deadlines) when the test ends, pass or fail.
- ``spin_until``: the ``rosutil.spin_until(executor, predicate, timeout_s)`` helper.
"""

from __future__ import annotations

from pathlib import Path
import sys

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import rosutil  # noqa: E402  (tests/ holds the helpers; no package __init__ there)

ROS_DOMAIN_ID, _DOMAIN_LOCK = rosutil.reserve_domain_id()
rosutil.apply_isolation(ROS_DOMAIN_ID)


def pytest_report_header(config):
    return f'ROS isolation: ROS_DOMAIN_ID={ROS_DOMAIN_ID}, discovery LOCALHOST'


def pytest_unconfigure(config):
    _DOMAIN_LOCK.close()


@pytest.fixture(scope='session')
def ros_domain_id() -> int:
    return ROS_DOMAIN_ID


@pytest.fixture(scope='session')
def ros_env(ros_domain_id) -> dict:
    return rosutil.isolated_env(ros_domain_id)


@pytest.fixture
def ros_context(ros_domain_id):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(args=[], context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        context.destroy()


@pytest.fixture
def processes(ros_env, tmp_path):
    group = rosutil.ProcessGroup(ros_env, tmp_path / 'process-logs')
    try:
        yield group
    finally:
        group.stop_all()


@pytest.fixture
def spin_until():
    return rosutil.spin_until
