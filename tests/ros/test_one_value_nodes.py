"""
The nodes read each shared value from its one key, and the keys it replaced as aliases (issue 12).

Each node is built in-process with parameter overrides as ``--params-file`` gives them (the
config's section) plus the keys under test; only the parameters the node resolved are checked.
"""

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


def _overrides(node_name, **extra):
    from pr_robot_model.params import load_section
    from rclpy.parameter import Parameter
    values = dict(load_section(node_name))
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


def test_sim_reads_spin_settings_and_their_old_sim_keys(ros_context):
    from pr_robot_sim.sim_node import SimNode

    node = SimNode(context=ros_context, parameter_overrides=_overrides(
        'pr_sim', **{'spin.busy_wait_s': 2e-4, 'sim.executor': 'single'}))
    try:
        assert node.params.busy_wait_s == 2e-4 and node.params.executor == 'single'
        assert node.params.mode == 'lockstep' and node.params.cpu == -1
    finally:
        node.destroy_node()


def test_controller_reads_the_one_bound_timeout_and_spin_keys(ros_context):
    from pr_robot_control.controller_node import ControllerNode

    node = ControllerNode(context=ros_context, parameter_overrides=_overrides(
        'pr_controller', **{'limits.max_effort_n': 6.0, 'spin.cpu': 1,
                            'controller.objective': 'min_effort'}))
    try:
        assert node.gains.max_effort == 6.0 == node.correction.max_effort
        assert node._corrector.effort_limit == 6.0
        assert node.core.stage1_timeout_s == 60.0 and node.params.cpu == 1
        assert node.objective == 'min_effort'
    finally:
        node.destroy_node()
    # the old keys: saturation, stage-1 timeout and a spin setting under node.*
    node = ControllerNode(context=ros_context, parameter_overrides=_overrides(
        'pr_controller', **{'controller.max_effort': 5.0, 'node.stage1_timeout_s': 2.0,
                            'node.rt_priority': 0, 'node.lock_memory': True}))
    try:
        assert node.gains.max_effort == 5.0 == node.correction.max_effort
        assert node.core.stage1_timeout_s == 2.0
        assert node.params.lock_memory is True and node.params.rt_priority == 0
    finally:
        node.destroy_node()


def test_planner_reads_the_one_bound_and_gains_and_their_old_keys(ros_context):
    from pr_robot_planner.planner_node import PlannerNode

    node = PlannerNode(context=ros_context, parameter_overrides=_overrides(
        'pr_planner', **{'direct.max_effort_n': 2.0, 'direct.p2': 4.0}))
    try:
        assert node.limits.max_effort_n == 2.0 == node.planner_params.max_effort
        assert node.direct_params.max_effort_n == 2.0
        assert (node.gains.p2, node.gains.d2) == (4.0, 1.8)
    finally:
        node.destroy_node()
