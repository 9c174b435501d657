"""
One definition per equation (issue 12): the compiled kernels equal the plain definitions.

Each equation is a plain function (eq. 9-10 ``dynamics.drift_gain``/``derivative``, eq. 13/21
``feedback.stage1_tau``/``stage2_tau``, eq. 4-7 ``sech_trajectory``); the planners' numba
kernels are plain loops over them compiled by ``pr_robot_model.jit.kernel``. These tests run
each definition and each loop both ways, check that the kernels are built from (and their disk
cache keyed on) the definitions' files, and that an edit of a definition in another file
recompiles a cached kernel.
"""

import os
from pathlib import Path
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from pr_robot_control import laws
from pr_robot_control.laws import ControlGains
from pr_robot_model import dynamics, feedback, jit
from pr_robot_model.params import RobotParams
from pr_robot_planner import closed_loop, cost, replan, sech_trajectory
from pr_robot_planner.sech_trajectory import SechTrajectory

# numba is a runtime requirement (requirements.txt, installed by make setup): without it these
# tests fail rather than skip, so a venv that lost it cannot pass as green


def test_numba_is_installed():
    assert jit.HAVE_NUMBA, 'numba is missing: run make setup'

RNG = np.random.default_rng(12)
ROBOT = RobotParams(m1=1.3, m2=0.7, l2=0.37, J2=0.05)
PARAMS = (ROBOT.m1, ROBOT.m2, ROBOT.l2, ROBOT.J2)
STATES = RNG.uniform(-3.0, 3.0, (40, 4))


def _same(fast, slow, rel=1e-15):
    fast, slow = np.asarray(fast, dtype=float), np.asarray(slow, dtype=float)
    np.testing.assert_allclose(fast, slow, rtol=rel, atol=rel * np.max(np.abs(slow)))


@pytest.mark.parametrize('fn, args', [
    (dynamics.drift_gain, lambda x: (x[1], x[3]) + PARAMS),
    (dynamics.derivative, lambda x: (x[1], x[2], x[3], 0.7) + PARAMS),
    (feedback.stage1_tau, lambda x: (x[0], x[1], x[2], x[3], 0.4, 1.0, 1.8, 2.0) + PARAMS),
    (feedback.stage2_tau, lambda x: (x[0], x[1], x[2], x[3], 0.1, -0.2, 0.3, 1.0, 1.8, 0.0)
     + PARAMS),
    (sech_trajectory.sech_pulse, lambda x: (4.0 * x[0],)),
    (sech_trajectory.sech_reference, lambda x: (x[0] + 3.0, 0.1, x[1], x[2], 2.5, 7.0)),
    (sech_trajectory.sech_sample, lambda x: (3.0 * x[0] + 3.0, 0.1, x[1], x[2], 2.5, 7.0)),
    (cost.transient_coefficients, lambda x: (x[0], x[1], 1.0, 1.0 + abs(x[2]))),
    (cost.transient_at, lambda x: (x[0] + 3.0,) + cost.transient_coefficients(
        1e-3 * x[1], 1e-3 * x[2], 1.0, 1.5 + abs(x[3])) + (1.0, 1.5 + abs(x[3]))),
])
def test_each_definition_compiled_equals_the_plain_function(fn, args):
    fast = jit.kernel(fn)
    assert fast is not fn and fast.py_func is fn
    for x in STATES:
        _same(fast(*args(x)), fn(*args(x)))


def test_the_public_wrappers_are_the_definitions():
    """laws, dynamics and SechTrajectory apply the single definitions (bitwise)."""
    gains = ControlGains(max_effort=2.5)
    traj = SechTrajectory(0.1, 0.6, -0.4, 3.0, 8.0)
    for k, x in enumerate(STATES):
        assert dynamics.drift_and_gain(x, ROBOT) == dynamics.drift_gain(x[1], x[3], *PARAMS)
        assert np.array_equal(dynamics.state_derivative(x, 0.3, ROBOT),
                              dynamics.derivative(x[1], x[2], x[3], 0.3, *PARAMS))
        assert laws.stage1_force(x, 0.2, gains, ROBOT) == feedback.stage1_tau(
            *x, 0.2, gains.p1, gains.d1, gains.max_effort, *PARAMS)
        ref = traj.sample(0.25 * k - 1.0)
        assert ref == sech_trajectory.sech_sample(0.25 * k - 1.0, 0.1, 0.6, -0.4, 3.0, 8.0)
        assert laws.stage2_force(x, ref, gains, ROBOT) == feedback.stage2_tau(
            *x, *ref, gains.p2, gains.d2, gains.max_effort, *PARAMS)


@pytest.mark.parametrize('held', [True, False])
def test_loop_step_is_the_suite_rk4_step_under_the_law(held):
    """One closed-loop step equals dynamics.rk4_step with laws.stage2_force (≤ 1e-15)."""
    gains = ControlGains()
    traj = SechTrajectory(0.1, 0.6, -0.4, 3.0, 8.0)
    step = jit.kernel(closed_loop.loop_step)
    h, t = 1e-2, 2.0
    for x in STATES[:10]:
        tau = laws.stage2_force(x, traj.sample(t), gains, ROBOT)
        want = dynamics.rk4_step(x, t, h, tau if held else (
            lambda s, y: laws.stage2_force(y, traj.sample(s), gains, ROBOT)), ROBOT)
        args = (*x, h, tau, held, traj.sample(t + 0.5 * h), traj.sample(t + h), gains.p2,
                gains.d2, 0.0, PARAMS, PARAMS)
        _same(closed_loop.loop_step(*args), want)
        _same(step(*args), want)


@pytest.mark.parametrize('period', [1e-3, 0.0])
def test_replan_kernel_equals_its_plain_loop(period):
    rows = np.array([[0.1, 0.4, -0.3, 1.0, 2.2], [0.1, -0.6, 0.5, 1.2, 2.0]])
    args = (np.array([0.1, 0.5, 0.01, -0.2]), 0.0, 0.3, rows[0].copy(), rows,
            np.array(PARAMS), np.array(PARAMS) * 1.01, np.array([1.0, 1.8, 3.0]), period,
            1e-3)
    fast, slow = np.empty((2, 6)), np.empty((2, 6))
    replan._loop(*args, fast)
    replan._py_loop(*args, slow)
    _same(fast, slow, rel=1e-12)


def test_cost_kernel_equals_its_plain_loop():
    n = 3
    b1, b2 = RNG.uniform(-1.0, 1.0, n), RNG.uniform(-1.0, 1.0, n)
    tm = RNG.uniform(2.0, 5.0, n)
    tf = tm + RNG.uniform(2.0, 5.0, n)
    u, du, phi = cost.stage_grid(20, 3.0)
    for p2, d2 in ((1.0, 1.8), (1.0, 2.0), (1.0, 3.0)):
        args = (3.39, 0.39, 0.1, 5e-5, 0.1, b1, b2, tm, tf, ROBOT.coupling_gain, p2, d2, u, du,
                phi)
        fast, slow = (np.empty(n), np.empty(n)), (np.empty(n), np.empty(n))
        cost._kernel(*args, *fast)
        cost._py_kernel(*args, *slow)
        _same(fast, slow, rel=1e-12)


def test_kernels_are_built_from_the_definitions_files():
    """The replan kernel compiles in the single definitions; its cache is keyed on their files."""
    names = {f'{f.__module__}.{f.__name__}' for f in jit.callees(replan._loop)}
    assert {'pr_robot_model.dynamics.drift_gain', 'pr_robot_model.dynamics.derivative',
            'pr_robot_model.feedback.stage2_tau', 'pr_robot_model.feedback.saturate',
            'pr_robot_planner.sech_trajectory.sech_reference',
            'pr_robot_planner.sech_trajectory.sech_sample',
            'pr_robot_planner.closed_loop.loop_step'} <= names
    files = {Path(f.__code__.co_filename).name for f in jit.callees(cost._kernel)}
    assert files == {'cost.py', 'sech_trajectory.py'}
    assert jit.kernel(dynamics.drift_gain) is jit.kernel(dynamics.drift_gain)


def test_editing_a_definition_in_another_file_recompiles_the_cached_kernel(tmp_path):
    """numba alone would load the stale kernel from its disk cache; jit.kernel must not."""
    pkg = tmp_path / 'pr_robot_jitcheck'
    pkg.mkdir()
    (pkg / '__init__.py').write_text('')
    (pkg / 'defs.py').write_text('def term(x):\n    return x + 1.0\n')
    (pkg / 'kern.py').write_text(textwrap.dedent('''
        from pr_robot_model.jit import kernel
        from pr_robot_jitcheck.defs import term
        def _py_total(n):
            s = 0.0
            for i in range(n):
                s += term(float(i))
            return s
        total = kernel(_py_total)
        '''))
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path / 'cache'),
           'PYTHONPATH': os.pathsep.join([str(tmp_path)] + sys.path)}
    code = 'from pr_robot_jitcheck.kern import total; print(total(4))'

    def run():
        out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                             text=True, check=True)
        return float(out.stdout)

    assert run() == 10.0
    assert any((tmp_path / 'cache').rglob('*.nbc'))   # compiled and saved: kern.py unchanged
    (pkg / 'defs.py').write_text('def term(x):\n    return x + 2.0\n')
    assert run() == 14.0
