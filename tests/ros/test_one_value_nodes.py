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


def test_requests_carry_and_respect_the_one_bound():
    """The controller sends its bound when a goal has none; the planner caps a request at its
    bound, and a paper_k request's bound now bounds its plan (was refused)."""
    from pr_robot_control.ros_io import options_from_goal
    from pr_robot_msgs.action import MoveTo
    from pr_robot_msgs.msg import PlanOptions
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner import ros_io
    from pr_robot_planner.de_planner import PlannerParams
    from pr_robot_planner.direct_planner import DirectParams
    from pr_robot_model.params import TrackingGains

    assert options_from_goal(MoveTo.Goal(), -1, 0.0, 1, 6.0).max_effort_n == 6.0
    goal = MoveTo.Goal(options=PlanOptions(max_effort_n=3.0))
    assert options_from_goal(goal, -1, 0.0, 1, 6.0).max_effort_n == 3.0
    assert options_from_goal(MoveTo.Goal(), -1, 0.0, 1, 0.0).max_effort_n == 0.0

    def request(**options):
        req = PlanMove.Request(state=[-0.3, 0.11, 0.0, 0.017], q1_target=-0.3, q2_target=0.3)
        for name, value in options.items():
            setattr(req.options, name, value)
        return req

    pp, dp = PlannerParams(max_effort=6.0), DirectParams(max_effort_n=6.0)
    limits = ros_io.RequestLimits(max_effort_n=6.0)
    gains = TrackingGains(p2=2.0, d2=3.0)
    job, why = ros_io.job_from_request(request(), pp, limits, dp, gains=gains)
    assert why == '' and job.params.max_effort == 6.0 and (job.p2, job.d2) == (2.0, 3.0)
    job, why = ros_io.job_from_request(request(max_effort_n=4.0), pp, limits, dp)
    assert why == '' and job.params.max_effort == 4.0
    job, why = ros_io.job_from_request(request(max_effort_n=7.0), pp, limits, dp)
    assert job is None and 'exceeds the force bound limits.max_effort_n = 6' in why
    # no bound configured: a min_time request must bring one; the cap is the key's range
    none = ros_io.RequestLimits()
    direct = request(objective=PlanOptions.OBJECTIVE_MIN_TIME)
    job, why = ros_io.job_from_request(direct, PlannerParams(), none, DirectParams())
    assert job is None and 'min_time needs a force bound' in why
    direct.options.max_effort_n = 2.0
    job, why = ros_io.job_from_request(direct, PlannerParams(), none, DirectParams(),
                                       gains=gains)
    assert why == '' and job.max_effort_n == 2.0 and (job.p2, job.d2) == (2.0, 3.0)
    job, why = ros_io.job_from_request(request(max_effort_n=1e9), PlannerParams(), none,
                                       DirectParams())
    assert job is None and 'options.max_effort_n' in why
