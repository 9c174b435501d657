"""The human summary of `pr-robot simulate` (pr_robot_bringup.report) for every plan family."""

from pr_robot_bringup.report import human_summary
from pr_robot_control import offline
from pr_robot_control.laws import load_gains
from pr_robot_model.params import load_robot
from pr_robot_planner.de_planner import load_planner_params


def _summary():
    """A short real run (paper mode, 0.5 s hold) of a hand-free move: its JSON summary."""
    res = offline.simulate([0.2, -0.1, 0.0, 0.0], [-0.3, 0.3], load_robot(), load_gains(),
                           load_planner_params(None), 0, case='t', hold_s=0.5, mode='paper')
    return res.summary()


def test_a_sech_plan_prints_its_parameters_and_a_b_spline_under_paper_k_its_family():
    summary = _summary()
    assert summary['plan']['b1'] is not None
    assert 'plan b1=' in human_summary(summary, 'done')
    # the stage-2 fallback runs a B-spline under the paper_k objective: no sech parameters
    # (it raised TypeError on plan['b1'] = None before)
    summary['plan'].update(b1=None, b2=None, tm=None, family='bspline5')
    text = human_summary(summary, 'done')
    assert 'paper_k plan: bspline5 tf=' in text and 'b1=' not in text
