"""The pure side of issue 16: one set of goal limits, option rules, the range check, CDR readers.

* ``GoalLimits`` (``limits.*`` in ``/**``) is what both the controller and the planner read; the
  shipped file has every field there once, and the planner's ``RequestLimits`` extends it;
* ``check_options`` gives every PlanOptions field a lower and an upper bound;
* ``range_violation`` refuses a reference that leaves the slider range;
* the raw CDR readers and ``deserialize_or_none`` never raise on any bytes (hypothesis).
"""

from dataclasses import fields
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pr_robot_model.params import GoalLimits, RobotParams, load_section
from pr_robot_planner.plan_reference import range_violation
from pr_robot_planner.sech_trajectory import SechTrajectory
import pytest


def test_goal_limits_are_shared_and_the_actuator_limit_is_a_plant_property():
    shared = load_section('/**')
    for f in fields(GoalLimits):
        assert f'limits.{f.name}' in shared, f.name
        assert f.metadata.get('doc') and f.metadata.get('range'), f.name
    planner_only = {k for k in load_section('pr_planner') if k.startswith('limits.')} - set(shared)
    assert planner_only == {'limits.max_start_offset', 'limits.max_start_q1_speed',
                            'limits.max_start_q2_speed'}
    assert shared['robot.max_force_n'] == RobotParams().max_force_n == 200.0


def _options(**values):
    from pr_robot_msgs.msg import PlanOptions
    opts = PlanOptions()
    for name, value in values.items():
        setattr(opts, name, value)
    return opts


@pytest.mark.parametrize('values, objective, word', [
    ({'control_period_s': 1e-6}, 2, 'below its limit 0.0001'),
    ({'control_period_s': 0.5}, 2, 'exceeds its limit 0.1'),
    ({'max_effort_n': 1e-5}, 2, 'min_effort_n'),
    ({'max_effort_n': 1e7}, 2, 'exceeds the force bound'),
    ({'time_budget_s': math.nan}, 1, 'must be finite'),
    ({'time_budget_s': 61.0}, 1, 'max_time_budget_s'),
    ({'p2': 1e-300}, 1, 'min/max_stage2_gain'),
    ({'duration_s': 600.0, 'control_period_s': 1e-4}, 3, 'max_control_ticks'),
    ({'b_max_m': 1.0}, 2, 'not used by the min_time'),
    ({'duration_s': 10.0}, 1, 'not supported by the paper_k'),
])
def test_every_option_has_a_range(values, objective, word):
    from pr_robot_planner.ros_io import check_options
    why = check_options(_options(**values), GoalLimits(), objective)
    assert word in why, why


def test_options_inside_their_ranges_pass_and_targets_are_checked():
    from pr_robot_planner.ros_io import check_options, check_target
    assert check_options(_options(), GoalLimits(), 1) == ''
    assert check_options(_options(max_effort_n=2.0, control_period_s=1e-3, duration_s=30.0),
                         GoalLimits(), 3) == ''
    assert check_target(0.3, 1.0, GoalLimits()) == ''
    assert 'slider range' in check_target(5.0, 1.0, GoalLimits())
    assert 'not finite' in check_target(0.0, math.inf, GoalLimits())
    assert 'max_abs_q2' in check_target(0.0, 1e12, GoalLimits())


def test_range_violation_of_a_sech_reference():
    ref = SechTrajectory(q1d=1.9, b1=1.0, b2=0.5, tm=4.0, tf=8.0)
    lo = min(ref.sample(8.0 * k / 1000)[0] for k in range(1001))
    hi = max(ref.sample(8.0 * k / 1000)[0] for k in range(1001))
    assert hi > 2.0
    assert 'leaves the slider range' in range_violation(ref, -2.0, 2.0)
    assert range_violation(ref, lo - 0.01, hi + 0.01) == ''


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
@given(st.one_of(st.binary(max_size=200),
                 st.binary(max_size=120).map(lambda b: b'\x00\x01\x00\x00' + b)))
def test_raw_cdr_readers_never_raise(payload):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from pr_robot_runtime import ros_io

    ros_io.joint_state_from_cdr(payload)
    ros_io.effort_from_cdr(payload)
    for cls in (JointState, Float64MultiArray):
        ros_io.deserialize_or_none(payload, cls)


@pytest.mark.parametrize('x0, words', [
    ([1e300, 0.0, 0.0, 0.0], 'sim.x0[0] (q1) = 1e+300 m is outside the allowed -1000..1000 m'),
    ([0.0, math.nan, 0.0, 0.0], 'sim.x0[1] (q2) = nan rad'),
    ([0.0, 0.0, 0.0, -2e3], 'sim.x0[3] (q2_dot) = -2000.0 rad/s'),
    ([0.0, 0.0, 0.0], 'needs 4 numbers [q1, q2, q1_dot, q2_dot]'),
])
def test_every_element_of_sim_x0_has_a_range(x0, words):
    """Issue 16: sim.x0 is checked per element (schema metadata 'element_ranges')."""
    from pr_robot_model.params import from_section
    from pr_robot_sim.sim_node import SimNodeParams
    assert from_section(SimNodeParams, {'sim.x0': [1e3, -1e3, 0.5, 0.0]}, 'sim').x0[0] == 1e3
    with pytest.raises(ValueError) as err:
        from_section(SimNodeParams, {'sim.x0': x0}, 'sim')
    assert words in str(err.value) and '\n' not in str(err.value)
