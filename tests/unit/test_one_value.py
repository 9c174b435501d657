"""
One definition per value (issue 12): each shared value has one key, every reader reads it,
and the keys it replaced are still read as aliases (pr_robot_model.params.ALIASES).
"""

from dataclasses import fields
import math

import pytest

from pr_robot_control import correction, laws, offline
from pr_robot_control.laws import ControlGains
from pr_robot_model import params
from pr_robot_model.params import load_robot, load_section
from pr_robot_planner import de_planner, direct_planner
from pr_robot_planner.direct_planner import DirectParams, plan_direct


def _file(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    return path


def _bounds(path):
    """The force bound as each reader sees it (controller, re-plans, DE plans, direct plans)."""
    return (laws.load_gains(path).max_effort, correction.load_correction(path).max_effort,
            de_planner.load_planner_params(path).max_effort,
            direct_planner.load_direct_params(path).max_effort_n)


def test_the_shipped_file_has_each_value_once():
    shared = load_section('/**')
    assert shared['limits.max_effort_n'] == 2.0   # issue 13: 2 N (the paper: none)
    assert (shared['controller.p2'], shared['controller.d2']) == (1.0, 1.8)
    assert _bounds(None) == (2.0, 2.0, 2.0, 2.0)
    for node in ('pr_controller', 'pr_planner', 'pr_sim'):
        section = load_section(node)
        assert not set(section) & set(params.ALIASES[node]), node   # no old key in the file
        assert {k for k in section if k.startswith('spin.')} == {
            f'spin.{name}' for name in params.SPIN_FIELDS}
    assert laws.load_gains().stage1_timeout_s == 60.0 == ControlGains().stage1_timeout_s


def test_one_force_bound_read_by_every_reader(tmp_path):
    path = _file(tmp_path, '/**:\n  ros__parameters:\n    limits:\n      max_effort_n: 7.5\n')
    assert _bounds(path) == (7.5, 7.5, 7.5, 7.5)
    # a node section may give the node its own value of a shared key (ROS semantics)
    path = _file(tmp_path, '/**:\n  ros__parameters:\n    limits:\n      max_effort_n: 7.5\n'
                 'pr_planner:\n  ros__parameters:\n    limits:\n      max_effort_n: 3.0\n')
    assert _bounds(path) == (7.5, 7.5, 3.0, 3.0)


def test_old_force_keys_are_aliases_of_the_one_bound(tmp_path):
    path = _file(tmp_path, 'pr_controller:\n  ros__parameters:\n    controller:\n'
                 '      max_effort: 5.0\n    correction:\n      max_effort: 0.0\n'
                 'pr_planner:\n  ros__parameters:\n    direct:\n      max_effort_n: 2.0\n')
    # correction.max_effort 0 meant "the controller's": not given
    assert _bounds(path) == (5.0, 5.0, 2.0, 2.0)
    assert load_section('pr_planner', path)['limits.max_effort_n'] == 2.0
    assert 'direct.max_effort_n' not in load_section('pr_planner', path)
    path = _file(tmp_path, 'pr_planner:\n  ros__parameters:\n    direct:\n      max_effort_n: '
                 '2.0\n    planner:\n      max_effort: 20.0\n')
    with pytest.raises(ValueError, match='give limits.max_effort_n once'):
        de_planner.load_planner_params(path)


def test_other_old_keys_are_aliases(tmp_path):
    path = _file(tmp_path, 'pr_controller:\n  ros__parameters:\n    node:\n'
                 '      stage1_timeout_s: 2.0\n      cpu: 1\n      executor: single\n'
                 'pr_planner:\n  ros__parameters:\n    direct:\n      p2: 4.0\n'
                 'pr_sim:\n  ros__parameters:\n    sim:\n      rt_priority: 20\n')
    ctl = load_section('pr_controller', path)
    assert laws.load_gains(path).stage1_timeout_s == 2.0
    assert (ctl['spin.cpu'], ctl['spin.executor']) == (1, 'single')
    assert not any(k.startswith('node.') for k in ctl)
    planner = load_section('pr_planner', path)
    assert planner['controller.p2'] == 4.0 and 'controller.d2' not in planner   # a file of its own
    direct_planner.load_direct_params(path)   # direct.p2 is not a DirectParams key any more
    assert load_section('pr_sim', path)['spin.rt_priority'] == 20


def test_declare_aliases_reads_old_keys_with_the_one_value_as_default():
    class FakeNode:
        def __init__(self, name, given):
            self.name, self.given, self.declared = name, given, {}

        def get_name(self):
            return self.name

        def declare_parameter(self, key, default):
            self.declared[key] = default
            value = self.given.get(key, default)
            return type('P', (), {'value': value})()

    node = FakeNode('pr_sim', {'sim.cpu': 1})
    one = params.declare_aliases(node, {'spin.cpu': -1, 'spin.loop': 'deadline'})
    assert one == {'spin.cpu': 1, 'spin.loop': 'deadline'}
    assert node.declared == {'sim.cpu': -1, 'sim.loop': 'deadline'}
    node = FakeNode('pr_controller', {})
    one = params.declare_aliases(node, {params.FORCE_KEY: 3.0, 'controller.max_effort': 0.0,
                                        'correction.max_effort': 0.0})
    assert one == {params.FORCE_KEY: 3.0}
    assert 'controller.max_effort' not in node.declared   # a schema declared it already


def test_controller_objective_in_a_params_file_is_accepted(tmp_path):
    """It is documented (docs/nodes.md) as a pr_controller key; load_gains used to raise."""
    path = _file(tmp_path, 'pr_controller:\n  ros__parameters:\n    controller:\n'
                 '      objective: min_time\n')
    assert laws.load_gains(path).objective == 'min_time'
    path.write_text('pr_controller:\n  ros__parameters:\n    controller:\n'
                    '      objective: fastest\n')
    with pytest.raises(ValueError, match='objective'):
        laws.load_gains(path)


def test_objective_and_mode_lists_are_defined_once():
    assert offline.OBJECTIVES is params.OBJECTIVES
    assert direct_planner.OBJECTIVES is params.DIRECT_OBJECTIVES
    assert set(params.DIRECT_OBJECTIVES) < set(params.OBJECTIVES)
    assert correction.MODES is params.CORRECTION_MODES
    choices = {f.name: f.metadata.get('choices') for f in fields(ControlGains)}
    assert choices['objective'] is params.OBJECTIVES


def test_offline_stage1_timeout_is_the_controller_key():
    """offline.simulate ends a stage 1 that never meets eq. (19) by controller.stage1_timeout_s
    (was a hard-coded 200 s, SAFE), FAILED with the measured miss as on the graph."""
    gains = ControlGains(e1=1e-12, e2=1e-12, stage1_timeout_s=3.0)
    res = offline.simulate([0.2, -0.1, 0.0, 0.0], (-0.3, 0.3), load_robot(), gains,
                           de_planner.PlannerParams(), seed=0, dt=0.01, mode='paper')
    assert res.final_stage.name == 'FAILED' and 'did not end within 3 s' in res.reason
    assert res.t[-1] == pytest.approx(3.0, abs=0.02)
    with pytest.raises(ValueError, match='stage1_timeout_s'):
        offline.simulate([0.2, -0.1, 0.0, 0.0], (-0.3, 0.3), load_robot(),
                         ControlGains(stage1_timeout_s=0.0), de_planner.PlannerParams(), 0,
                         mode='paper')


def test_direct_plans_without_a_force_bound():
    """The bound's 0 = none: min_effort is then unbounded, min_time refuses with the reason."""
    x0 = [0.2, -0.1, 0.0, 0.0]
    plan = plan_direct(x0, -0.3, 0.3, objective='min_time', robot=load_robot(),
                       params=DirectParams())
    assert not plan.success and 'min_time needs a force bound' in plan.reason
    plan = plan_direct(x0, -0.3, 0.3, objective='min_effort', robot=load_robot(),
                       params=DirectParams(time_budget_s=60.0), duration_s=12.0)
    assert plan.success, plan.reason
    assert math.isfinite(plan.peak_force_n) and plan.peak_force_n > 0.0
