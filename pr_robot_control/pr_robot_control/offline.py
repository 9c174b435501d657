"""
The whole two-stage move without a ROS graph: stage 1 → plan → stage 2 → hold.

System state / input / parameters
---------------------------------
x = [q1, q2, q1_dot, q2_dot] in m, rad, m/s, rad/s; tau1 in N; time t in s from the start of
the run (t = 0 at x0). Model :class:`pr_robot_model.params.RobotParams`, gains
:class:`pr_robot_control.laws.ControlGains`, planner settings ``PlannerParams`` of
:mod:`pr_robot_planner.de_planner`.

The run drives exactly the :class:`pr_robot_control.stages.TwoStageController` that the
controller node wraps, with the suite's one integrator
:func:`pr_robot_model.dynamics.rk4_step`:

* default (``control_period=None``): the law is evaluated at every RK4 stage inside each step,
  the continuous controller of the paper's Simulink model;
* ``control_period=T``: tau1 is computed once every T seconds and held over the steps in
  between (zero-order hold, what the nodes do).

Either way the plant applies at most its actuator limit ``robot.max_force_n`` of ``plant``
(:func:`pr_robot_model.dynamics.actuator_force`, the saturation pr_sim applies to every
command; issue 16); ``tau1`` of the result is the force applied.

Objectives (issue 7): ``objective='paper_k'`` (default) is the paper's two-stage method above;
``'min_time'`` and ``'min_effort'`` run the **direct** path instead: no stage 1, the direct
planner (:func:`pr_robot_planner.direct_planner.plan_direct`) is called at t = 0 with the
measured start state and the controller's sampling, and stage 2 tracks its B-spline reference
with the same law (eq. 21) from there; then hold and done as before.

The stage machine is updated at every sample. Planning takes zero simulated time: at the
sample where eq. (19) first holds, the planner is called with that measured state and stage 2
starts at the same instant (trajectory clock t1 = 0 there). Steps are shortened so that a
sample falls exactly on tf (the "final" state of the summary) and on the end of the hold.
A stage 1 that has not met eq. (19) after ``gains.stage1_timeout_s`` (the controller node's
``controller.stage1_timeout_s``, 60 s) ends the run FAILED with the measured miss, as on the
graph.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
import math
import time  # wall time of a run, for the report only (the simulation never reads it)
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
from pr_robot_planner.plan_reference import SECH_FAMILY
from pr_robot_planner.sech_trajectory import sech_reference
from pr_robot_model.dynamics import actuator_force, rk4_step
from pr_robot_model.params import GoalTolerance, OBJECTIVES, RobotParams

from pr_robot_control.laws import ControlGains
from pr_robot_control.fallback import fallback_plan, wants_fallback
from pr_robot_control.outcome import COMPONENTS, judge, Outcome
from pr_robot_control.stages import Failure, Stage, TwoStageController

FloatArray = npt.NDArray[np.float64]

#: Planner signature: plan(x_start, q1d, q2d, robot, planner_params, p2=, d2=, seed=) -> result.
PlanFn = Callable[..., Any]


def _number(value: Any) -> Optional[float]:
    """Return ``value`` as a float, or None when it is missing or not finite (JSON-safe)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _trajectory_dict(trajectory: Any) -> Optional[dict[str, Any]]:
    """The tracked reference's parameters for the summary: (b1, b2, tm, tf) of a sech one;
    family, tf and flat parameters of a direct plan's spline."""
    if trajectory is None:
        return None
    if hasattr(trajectory, 'parameters'):
        return {'family': trajectory.family, 'tf': float(trajectory.tf),
                'parameters': [float(v) for v in trajectory.parameters()]}
    return {k: float(getattr(trajectory, k)) for k in ('b1', 'b2', 'tm', 'tf')}


def default_planner() -> PlanFn:
    """Return ``pr_robot_planner.de_planner.plan_move`` (imported only when needed)."""
    from pr_robot_planner.de_planner import plan_move
    return plan_move


@dataclass
class SimResult:
    """
    A finished offline run: the trace sampled at every step, the plan and the key instants.

    ``t`` (N,) s; ``x`` (N, 4) states; ``tau1`` (N,) N, the force at each sample (for a held
    force the value held from that sample on); ``stage`` (N,) int :class:`Stage` used from that
    sample on; ``plan`` the planner's result (None if stage 1 never ended).
    """

    case: str
    x0: list[float]
    target: list[float]
    seed: Optional[int]
    t: FloatArray
    x: FloatArray
    tau1: FloatArray
    stage: npt.NDArray[np.int_]
    plan: Any
    stage_times: dict[Stage, float]
    final_stage: Stage
    reason: str
    q2_goal: float
    hold_s: float
    control_period: Optional[float]
    dt: float
    wall_s: float = field(default=math.nan)
    #: 'paper' or 'corrected' (issue 7) and the trajectory tracked at the end (after re-plans)
    mode: str = 'paper'
    trajectory: Any = None
    #: (trajectory time s, RefineResult) of every stage-2 re-plan (corrected mode)
    replans: list = field(default_factory=list)
    #: 'paper_k' (two-stage method) or the direct planner's 'min_time' / 'min_effort'
    objective: str = 'paper_k'
    #: why a FAILED / SAFE run ended (the core's :attr:`TwoStageController.failure`)
    failure: Failure = Failure.NONE
    #: the goal tolerances the run is judged with (issue 13; None: the schema's defaults)
    tolerance: Optional[GoalTolerance] = None
    #: a verdict made elsewhere and the state it judged, (t s, [4 floats]) at the end of the
    #: move: ``pr-robot launch`` passes the controller node's MoveTo result (its error_code,
    #: error_string, final_state), so the graph's summary reports what the node decided
    given_outcome: Optional[Outcome] = None
    given_end: Optional[tuple[float, list[float]]] = None

    @property
    def end_t_s(self) -> Optional[float]:
        """Time (s) of the end of the move: the sample at which it reached DONE (the end of
        the hold) or FAILED / SAFE; the state there is what :attr:`outcome` judges."""
        if self.given_end is not None:
            return self.given_end[0]
        return float(self.t[-1]) if len(self.t) else None

    @property
    def end_state(self) -> Optional[list[float]]:
        """The state [q1, q2, q1_dot, q2_dot] at :attr:`end_t_s` (the MoveTo final_state)."""
        if self.given_end is not None:
            return [float(v) for v in self.given_end[1]]
        return [float(v) for v in self.x[-1]] if len(self.x) else None

    @property
    def end_error(self) -> list[float]:
        """[q1 - q1d, q2 - q2_goal, q1_dot, q2_dot] at the end (the MoveTo final_error)."""
        x = self.end_state
        if x is None:
            return [math.nan] * 4
        return [x[0] - self.target[0], x[1] - self.q2_goal, x[2], x[3]]

    @property
    def goal_tolerance(self) -> GoalTolerance:
        """The tolerances judged against (the run's, else the schema's defaults)."""
        return self.tolerance if self.tolerance is not None else GoalTolerance()

    @property
    def outcome(self) -> Outcome:
        """
        The run's error code and error string, judged exactly as the controller node judges
        a MoveTo goal (:func:`pr_robot_control.outcome.judge` of the final stage and the
        error at the end of the move), unless :attr:`given_outcome` carries the node's.
        """
        if self.given_outcome is not None:
            return self.given_outcome
        return judge(self.final_stage, self.failure, self.reason, self.end_error,
                     self.goal_tolerance)

    @property
    def success(self) -> bool:
        """True only when the move reached DONE with every final error within tolerance."""
        return self.outcome.success

    def _index_at(self, time_s: float) -> int:
        return int(np.argmin(np.abs(self.t - time_s)))

    def _state_at(self, time_s: Optional[float]) -> Optional[list[float]]:
        if time_s is None or not math.isfinite(time_s):
            return None
        return [float(v) for v in self.x[self._index_at(time_s)]]

    def _max_force(self, stage: Stage) -> Optional[float]:
        mask = self.stage == int(stage)
        return float(np.max(np.abs(self.tau1[mask]))) if np.any(mask) else None

    @property
    def switch_s(self) -> Optional[float]:
        """Time (s) at which stage 1 ended (eq. 19), None if it never did."""
        return self.stage_times.get(Stage.AWAIT_PLAN)

    @property
    def tf_s(self) -> Optional[float]:
        """Time (s) at which stage 2 ended (t0 + tf of the plan), None without stage 2."""
        if Stage.STAGE2 not in self.stage_times:
            return None
        tf = self.trajectory.tf if self.trajectory is not None else self.plan.tf
        return self.stage_times[Stage.STAGE2] + float(tf)

    def events(self) -> list[tuple[float, str]]:
        """Return the stage switches as (time s, label) for :func:`plotting.plot_run`."""
        labels = {Stage.STAGE1: 'stage 1', Stage.STAGE2: 'stage 2', Stage.HOLD: 'hold',
                  Stage.DONE: 'done', Stage.FAILED: 'failed', Stage.SAFE: 'safe'}
        times = self.stage_times
        if Stage.AWAIT_PLAN in times and times.get(Stage.STAGE2) != times[Stage.AWAIT_PLAN]:
            labels[Stage.AWAIT_PLAN] = 'plan'  # stage 2 started later than the switch
        return [(t, labels[s]) for s, t in sorted(times.items(), key=lambda i: i[1])
                if s in labels]

    def reference(self, n: int = 2000) -> Optional[tuple[FloatArray, FloatArray]]:
        """Return (t s, Tr m) of the planned stage-2 reference on the run's clock, or None."""
        if Stage.STAGE2 not in self.stage_times:
            return None
        t0 = self.stage_times[Stage.STAGE2]
        tr = self.trajectory if self.trajectory is not None else self.plan
        tt = np.linspace(0.0, float(tr.tf), n)
        if hasattr(tr, 'sample_array'):   # a direct plan's B-spline
            pos = tr.sample_array(tt)[0]
        else:
            pos, _, _ = sech_reference(tt, self.target[0], float(tr.b1), float(tr.b2),
                                       float(tr.tm), float(tr.tf))
        return tt + t0, np.asarray(pos, dtype=float)

    def maneuver(self) -> dict[str, Optional[float]]:
        """
        Return the executed move's duration_s (run start to tf, s), effort_n2s (∫τ1² dt over
        it, N² s, the force as applied: held per tick or the law at each sample) and
        peak_force_n (max |τ1| over it, N); None without a stage 2.
        """
        tf_s = self.tf_s
        if tf_s is None:
            return {'duration_s': None, 'effort_n2s': None, 'peak_force_n': None}
        upto = int(np.searchsorted(self.t, tf_s - 1e-9))   # samples before tf
        upto = min(upto, len(self.t) - 1)   # a trace that ends before tf (a move cut short)
        tau = self.tau1[:upto]
        widths = np.diff(self.t[:upto + 1])
        if self.control_period is None:   # the law at each sample: trapezoid rule
            sq = self.tau1[:upto + 1] ** 2
            effort = float(np.sum(0.5 * (sq[:-1] + sq[1:]) * widths))
        else:                             # held force: exact for the zero-order hold
            effort = float(np.sum(tau ** 2 * widths))
        return {'duration_s': float(tf_s - self.t[0]), 'effort_n2s': effort,
                'peak_force_n': float(np.max(np.abs(tau))) if tau.size else 0.0}

    def summary(self) -> dict[str, Any]:
        """
        Return the run as the JSON object of issue 2 (SI units, times from the run's start).

        "final" is the state at tf with errors against q1d and the plan's q2_goal; "hold" is
        the state at the end of the hold; "correction" (corrected mode only) the re-plans.
        "success" is true only for error_code 0 (issue 13): "error_code" / "error_name" /
        "error_string" are the MoveTo result's, judged on "arrival" (the state at the end of
        the move, its errors and the tolerances). Entries that do not exist for a failed run
        are None.
        """
        q1d = self.target[0]
        switch = self.switch_s
        tf_s = self.tf_s
        plan = self.plan
        plan_d = {k: None for k in ('b1', 'b2', 'tm', 'tf', 'cost', 'evaluations', 'wall_s',
                                     'q2_goal')}
        if plan is not None:
            for key in plan_d:
                value = getattr(plan, key, None)
                plan_d[key] = int(value) if key == 'evaluations' else _number(value)
        final_state = self._state_at(tf_s)
        if final_state is not None:
            error = {'q1': final_state[0] - q1d, 'q2': final_state[1] - self.q2_goal,
                     'dq1': final_state[2], 'dq2': final_state[3]}
        else:
            error = {'q1': None, 'q2': None, 'dq1': None, 'dq2': None}
        hold_end = self.stage_times.get(Stage.DONE)
        # no HOLD stage seen (hold_s = 0: a graph reports STAGE2 -> DONE in one tick): none held
        hold_start = self.stage_times.get(Stage.HOLD, hold_end)
        outcome = self.outcome
        out = {
            'case': self.case,
            'x0': [float(v) for v in self.x0],
            'target': [float(v) for v in self.target],
            'success': bool(self.success),
            'stage1': {'end_s': switch, 'state': self._state_at(switch),
                       'max_abs_force': self._max_force(Stage.STAGE1)},
            'plan': plan_d,
            'stage2': {'end_s': tf_s, 'max_abs_force': self._max_force(Stage.STAGE2)},
            'final': {'t_s': tf_s, 'state': final_state, 'error': error},
            'hold': {'duration_s': (hold_end - hold_start) if hold_end is not None else None,
                     'state': self._state_at(hold_end)},
        }
        out['objective'] = self.objective
        # the family stage 2 tracked (issue 13: a sech plan, or a direct plan's spline: a
        # direct move or the corrected mode's fallback); the MoveTo result's plan.family
        out['family'] = None if plan is None or not getattr(plan, 'success', False) else (
            getattr(plan, 'family', SECH_FAMILY))
        out.update(self.maneuver())
        # issue 13: what the move means (the MoveTo result's error_code, error_string and
        # final_error against goal_tolerance, judged at the end of the move)
        out['error_code'] = int(outcome.code)
        out['error_name'] = outcome.code.name
        out['error_string'] = outcome.error_string
        out['arrival'] = {
            't_s': _number(self.end_t_s), 'state': self.end_state,
            'error': {k: _number(v) for k, v in zip(COMPONENTS, self.end_error)},
            'tolerance': dict(zip(COMPONENTS, self.goal_tolerance.as_list()))}
        if plan is not None and (self.objective != 'paper_k'
                                 or out['family'] not in (None, SECH_FAMILY)):
            out['plan']['family'] = getattr(plan, 'family', None)
            out['plan']['parameters'] = [float(v) for v in getattr(plan, 'parameters', ())]
            out['plan']['reason'] = getattr(plan, 'reason', '')
        if self.mode != 'paper':  # issue 2's schema unchanged in the paper mode
            walls = [r.wall_s for _, r in self.replans]
            out['correction'] = {
                'mode': self.mode, 'replans': len(self.replans),
                'max_wall_s': max(walls, default=None),
                'median_wall_s': float(np.median(walls)) if walls else None,
                'trajectory': _trajectory_dict(self.trajectory)}
        return out


def simulate(x0: Sequence[float], target: Sequence[float], robot: RobotParams,
             gains: ControlGains, planner_params: Any, seed: Optional[int],
             dt: float = 1e-3, control_period: Optional[float] = None,
             hold_s: Optional[float] = None, case: str = 'custom',
             plan_fn: Optional[PlanFn] = None, plan_latency_s: float = 0.0,
             predict: bool = True, mode: Optional[str] = None, correction: Any = None,
             plant: Optional[RobotParams] = None, noise_std: float = 0.0,
             noise_seed: int = 0, objective: str = 'paper_k', direct_params: Any = None,
             max_effort_n: Optional[float] = None,
             duration_s: Optional[float] = None,
             tolerance: Optional[GoalTolerance] = None) -> SimResult:
    """
    Run one whole move from ``x0`` to ``target`` = (q1d, q2d) and return its :class:`SimResult`.

    Parameters
    ----------
    x0 : sequence of 4 floats
        Initial state [q1, q2, q1_dot, q2_dot] (m, rad, m/s, rad/s).
    target : sequence of 2 floats
        (q1d, q2d) in m, rad.
    robot, gains, planner_params
        Model, controller gains and the planner's settings (passed on to ``plan_fn``).
    seed : int or None
        Planner seed (the run is deterministic given it).
    dt : float
        Integration step (s).
    control_period : float or None
        None: law evaluated inside each RK4 step; otherwise the force is held for this many
        seconds (≥ dt is sensible; steps are cut to land on each control instant).
    hold_s : float or None
        Hold after tf (s); default ``gains.hold_s``.
    case : str
        Label copied into the summary.
    plan_fn : callable, optional
        The planner (default :func:`pr_robot_planner.de_planner.plan_move`); tests inject one.
    plan_latency_s : float
        Simulated planning time (s): stage 2 starts this long after the switch, q1 held at q1d
        meanwhile (what happens on a ROS graph). Default 0: planning takes no sim time.
    predict : bool
        With a latency, plan from the state predicted at the start of stage 2
        (``plan_request(lead_s=plan_latency_s)``, the default) or, if False, from the state
        measured at the switch (shows the error the link's drift then causes).
    mode : str or None
        'paper' (open loop in q2) or 'corrected': a
        :class:`pr_robot_control.correction.Corrector` re-plans stage 2 from the measured
        state (issue 7), with the settings ``correction`` (``CorrectionParams``; default
        its defaults) and this run's control period. None (the default): the mode of
        ``correction``, i.e. the schema's ``correction.mode`` default ('corrected', what the
        CLI and the shipped config run) unless ``correction`` says otherwise.
    plant : RobotParams or None
        The simulated robot when it differs from the controller's and planner's model
        ``robot`` (model-error studies); default ``robot``.
    noise_std : float
        σ (m, rad) of Gaussian noise added to the measured q1 and q2 the controller sees
        (velocities unchanged); needs ``control_period``. ``noise_seed`` seeds it.
    objective : str
        'paper_k' (the two-stage method, default) or 'min_time' / 'min_effort': the direct
        path (no stage 1; ``plan_fn`` defaults to ``plan_direct``, called as
        ``plan_fn(x, q1d, q2d, objective=, robot=, params=direct_params, max_effort_n=,
        duration_s=, control_period_s=, seed=, p2=, d2=)``). In the corrected mode the
        spline is re-planned (:func:`pr_robot_planner.spline_replan.refine_spline`).
    direct_params, max_effort_n, duration_s
        The direct planner's ``DirectParams`` (default: the parameters file's), force bound
        (N) and min_effort duration (s); None takes the planner's defaults.
    tolerance : GoalTolerance or None
        What counts as arrival (``tolerance.*`` of the parameters file, as the controller
        node reads it); None: the schema's defaults (1e-3 each, the file's values too).

    """
    wall0 = time.perf_counter()
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f'dt must be > 0, got {dt!r}')
    if not (math.isfinite(plan_latency_s) and plan_latency_s >= 0.0):
        raise ValueError(f'plan_latency_s must be >= 0, got {plan_latency_s!r}')
    if control_period is not None and not (control_period > 0.0
                                           and math.isfinite(control_period)):
        raise ValueError(f'control_period must be > 0, got {control_period!r}')
    x = np.asarray(x0, dtype=float).reshape(4)
    q1d, q2d = (float(v) for v in target)
    if not (np.all(np.isfinite(x)) and math.isfinite(q1d) and math.isfinite(q2d)):
        raise ValueError(f'x0 and target must be finite, got {list(x0)}, {list(target)}')
    if objective not in OBJECTIVES:
        raise ValueError(f'objective must be one of {OBJECTIVES}, got {objective!r}')
    direct = objective != 'paper_k'
    if direct:
        from pr_robot_planner.direct_planner import load_direct_params, plan_direct
        plan_fn = plan_fn or plan_direct
        direct_params = direct_params if direct_params is not None else load_direct_params()
    plan_fn = plan_fn or default_planner()
    if noise_std > 0.0 and control_period is None:
        raise ValueError('noise_std needs a control_period (noise is drawn per control tick)')
    plant = robot if plant is None else plant
    if not direct and not gains.stage1_timeout_s > 0.0:
        # the stage machine's timeout (FAILED with the measured miss) is what ends a run whose
        # stage 1 never meets eq. (19), e.g. under model error (docs/robustness.md)
        raise ValueError('an offline run needs controller.stage1_timeout_s > 0 (0 = wait for '
                         'ever would never end)')
    from pr_robot_control.correction import CorrectionParams, corrected_gains, Corrector, MODES
    params = correction if correction is not None else CorrectionParams()
    mode = params.mode if mode is None else mode   # one default: CorrectionParams.mode
    if mode not in MODES:
        raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
    params = replace(params, mode=mode)
    gains = corrected_gains(gains, params)
    corrector = Corrector(robot, gains, params,
                          period=0.0 if control_period is None else control_period)
    noise_rng = np.random.default_rng(noise_seed)
    plan_bound = max_effort_n
    if direct and corrector.enabled:   # force left for the re-plans (CorrectionParams)
        bound = max_effort_n or gains.max_effort or direct_params.max_effort_n
        plan_bound = bound * params.direct_headroom if bound else max_effort_n
    ctl = TwoStageController(robot, gains, hold_s)
    if direct:
        ctl.start_direct(q1d, q2d, 0.0)
    else:
        ctl.start(q1d, q2d, 0.0)

    def applied_law(t_s: float, x_s: FloatArray) -> float:
        """The law as the plant applies it: within the actuator limit (as in pr_sim)."""
        return actuator_force(ctl.force(t_s, x_s), plant)

    ts: list[float] = []
    xs: list[FloatArray] = []
    taus: list[float] = []
    stages: list[int] = []
    plan = None
    t = 0.0
    tick, next_tick = 0, 0.0
    origin, n_steps = 0.0, 0
    held = 0.0
    eps = 1e-12
    while True:
        on_tick = control_period is None or t >= next_tick - eps
        x_meas = x
        if noise_std > 0.0 and on_tick:
            x_meas = x.copy()
            x_meas[:2] += noise_std * noise_rng.standard_normal(2)
        stage = ctl.update(t, x_meas)
        if ctl.wants_plan():
            req = ctl.plan_request(lead_s=plan_latency_s if predict else 0.0)
            if direct:
                plan = plan_fn(np.array(req.x_start), q1d, q2d, objective=objective,
                               robot=robot, params=direct_params, max_effort_n=plan_bound,
                               duration_s=duration_s,
                               control_period_s=0.0 if control_period is None
                               else control_period, seed=seed or 0, p2=req.p2, d2=req.d2)
            else:
                plan = plan_fn(np.array(req.x_start), q1d, q2d, robot, planner_params,
                               p2=req.p2, d2=req.d2, seed=seed)
                bound = gains.max_effort or getattr(planner_params, 'max_effort', 0.0)
                if wants_fallback(plan, bound, corrector.enabled and params.fallback):
                    from pr_robot_planner.direct_planner import load_direct_params
                    plan = fallback_plan(
                        req, plan, robot, bound, params.direct_headroom,
                        params.fallback_duration_s, direct_params or load_direct_params(),
                        0.0 if control_period is None else control_period, seed)
            ctl.accept_plan(plan, t + plan_latency_s)
            stage = ctl.stage
        if on_tick and corrector.step(ctl, t, x_meas) is not None:
            stage = ctl.stage
        if control_period is None:
            tau = applied_law(t, x)
            law: Any = applied_law
        else:
            if t >= next_tick - eps:  # a control instant: compute the force and hold it
                held = actuator_force(ctl.force(t, x_meas), plant)
                while next_tick <= t + eps:
                    tick += 1
                    next_tick = tick * control_period
            tau = law = held
        ts.append(t)
        xs.append(x)
        taus.append(tau)
        stages.append(int(stage))
        if stage not in (Stage.STAGE1, Stage.STAGE2, Stage.HOLD) and not ctl.plan_pending:
            break
        h = dt
        if control_period is not None:
            h = min(h, next_tick - t)
        if stage is Stage.STAGE2:
            h = min(h, ctl.stage2_end - t)
        elif stage is Stage.HOLD:
            h = min(h, ctl.hold_end - t)
        elif stage is Stage.AWAIT_PLAN:  # a pending plan: land a sample on its start time
            h = min(h, ctl.plan_t0 - t)
        if h > dt - eps:  # a full step (cuts that differ from dt by rounding count as none)
            h = dt
        h = max(h, eps)  # deadlines within TIME_EPS_S were already taken by update()
        x = rk4_step(x, t, h, law, plant)
        if h == dt:  # count full steps from the last cut so the sample times do not drift
            n_steps += 1
            t = origin + n_steps * dt
        else:
            origin, n_steps = t + h, 0
            t = origin
        if stage is Stage.STAGE2 and abs(t - ctl.stage2_end) < 1e-9:
            t = ctl.stage2_end
        elif stage is Stage.HOLD and abs(t - ctl.hold_end) < 1e-9:
            t = ctl.hold_end
        elif stage is Stage.AWAIT_PLAN and abs(t - ctl.plan_t0) < 1e-9:
            t = ctl.plan_t0

    return SimResult(
        case=case, x0=[float(v) for v in x0], target=[q1d, q2d], seed=seed,
        t=np.array(ts), x=np.array(xs), tau1=np.array(taus),
        stage=np.array(stages, dtype=int), plan=plan, stage_times=ctl.stage_times,
        final_stage=ctl.stage, reason=ctl.reason, q2_goal=ctl.q2_goal, hold_s=ctl.hold_s,
        control_period=control_period, dt=dt, wall_s=time.perf_counter() - wall0, mode=mode,
        trajectory=ctl.trajectory, replans=list(corrector.history), objective=objective,
        failure=ctl.failure, tolerance=tolerance)
