"""
The planner node ``pr_planner``: the ``plan_move`` service over the core DE planner (§3).

Interfaces (relative names)

* service ``plan_move`` (pr_robot_msgs/PlanMove): runs
  :func:`pr_robot_planner.de_planner.plan_move` from the request's measured state towards its
  target, for the stage-2 gains ``controller.p2`` / ``controller.d2`` of the shared ``/**``
  section, or the ones a request carries (``options.p2`` / ``d2``: the controller sends the gains
  it runs), and within the force
  bound ``limits.max_effort_n``; the trajectory parameters (B1, B2, tm, tf) come back relative
  to the request's ``stamp``. A bad request (NaN state, unsupported option, ...) gets
  ``success=false`` and a reason; no exception escapes to the caller.
* publishes every answered request on ``planner/plans`` (pr_robot_msgs/Plan), so the recorder
  captures each plan with the state it started from.

Concurrency. The service callback is a coroutine: it hands the DE run to a thread pool of
``node.workers`` threads and awaits it, so the executor stays free while DE runs — other
PlanMove requests are accepted (up to ``node.workers`` plans run at once, more wait in the
pool's FIFO queue and are answered in turn) and parameter services keep answering. DE's
progress (generation, best k) is logged every ``node.progress_every`` generations.

Executor: the SingleThreadedExecutor, because the EventsExecutor of rclpy 7.1.6 cannot send the
response of a coroutine service callback (measured: TypeError in ``send_response``). The
planner is not on the control loop's path, so its latency does not matter here.
"""

from __future__ import annotations

from collections import OrderedDict
import concurrent.futures as cf
from dataclasses import dataclass, field, replace
import itertools
import math
import threading
import time
from types import SimpleNamespace
from typing import Optional

from pr_robot_model.params import (
    FORCE_KEY,
    OBJECTIVES,
    ForceLimit,
    RobotParams,
    TrackingGains,
    declare_aliases,
    flat,
    from_section,
)
from pr_robot_msgs.msg import Plan
from pr_robot_msgs.srv import PlanMove
from pr_robot_runtime.ros_io import declare_schema, run_node
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.task import Future

from pr_robot_planner import direct_planner, plan_metrics, ros_io
from pr_robot_planner.de_planner import PlannerParams, plan_move
from pr_robot_planner.direct_planner import DirectParams, plan_direct
from pr_robot_planner.plan_reference import reference_from_plan


@dataclass(frozen=True)
class PlannerNodeParams:
    """Node-only settings of ``pr_planner``; YAML keys ``node.<field>`` in ``pr_planner``."""

    workers: int = field(default=2, metadata={
        'doc': 'plans that run at once (threads); more requests wait in FIFO order',
        'range': (1, 64)})
    progress_every: int = field(default=10, metadata={
        'doc': 'log DE progress (generation, best k) every this many generations; 0 = never',
        'range': (0, 100000)})
    request_depth: int = field(default=1000, metadata={
        'doc': 'history depth of the plan_move request queue (the rmw default, 10, drops '
               'the oldest of a burst of more than 10 requests before the executor takes them)',
        'range': (1, 100000)})
    objective: str = field(default='paper_k', metadata={
        'doc': "objective of a request with OBJECTIVE_DEFAULT: 'paper_k' (k of eq. 8, "
               "the paper's two-stage plan), 'min_time' or 'min_effort' (direct move)",
        'choices': OBJECTIVES})
    control_period_s: float = field(default=1e-3, metadata={
        'doc': 's, control period (force hold) a direct plan assumes when the request gives '
               "none (the controller's tick); also the tick of the paper plans' effort figures",
        'range': (1e-6, 0.1)})
    max_queue: int = field(default=64, metadata={
        'doc': 'plans at most in each lane (running + waiting): a request beyond it gets an '
               'immediate failure "planner busy" with the reason instead of waiting (or being '
               'lost in the request queue)', 'range': (1, 100000)})
    answer_cache: int = field(default=256, metadata={
        'doc': 'answers kept for re-sent requests (PlanMove attempt > 0, same stamp and '
               'fields): a re-send is answered from them, or joins the run in progress',
        'range': (1, 100000)})
    warm_up_direct: str = field(default='auto', metadata={
        'doc': "direct plans' warm-up (CasADi NLP builds ~1-1.5 s each, started first thing "
               "in threads; the direct kernels): 'first' = plan_move appears once it is done; "
               "'background' = plan_move serves as soon as the paper planner is warm, a direct "
               "request that comes earlier waits for the builds within its budget; 'auto' = "
               "'first' when node.objective is a direct objective, else 'background'",
        'choices': ('auto', 'first', 'background')})


def _objective_code(request: PlanMove.Request) -> int:
    """The request's objective as sent (DEFAULT stays 0 in a refusal)."""
    try:
        return int(request.options.objective)
    except (TypeError, ValueError):
        return 0


#: The parameter schemas pr_planner declares, (prefix, dataclass) in order: what the node reads
#: and what ``pr-robot launch`` checks a parameters file against before it starts anything.
PARAMETER_SCHEMAS = (('robot', RobotParams), ('planner', PlannerParams),
                     ('node', PlannerNodeParams), ('limits', ros_io.RequestLimits),
                     ('direct', DirectParams), ('controller', TrackingGains))


class PlannerNode(Node):
    """The planner node ``pr_planner`` (see the module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__('pr_planner', **node_kwargs)
        decl = {prefix: declare_schema(self, cls, prefix) for prefix, cls in PARAMETER_SCHEMAS}
        self.robot, self.planner_params, self.node_params, self.limits, self.direct_params = (
            decl[k] for k in ('robot', 'planner', 'node', 'limits', 'direct'))
        # the shared values (/**): the stage-2 gains every plan is made for (the controller's
        # controller.p2/d2) and the one force bound; old keys (direct.p2, planner.max_effort,
        # direct.max_effort_n) still read
        gains = decl['controller']
        one = declare_aliases(self, {
            **flat(gains, 'controller'), FORCE_KEY: self.limits.max_effort_n,
            'planner.max_effort': self.planner_params.max_effort,
            'direct.max_effort_n': self.direct_params.max_effort_n})
        self.gains = from_section(TrackingGains, one, 'controller')
        bound = from_section(ForceLimit, one, 'limits').max_effort_n
        self.limits = replace(self.limits, max_effort_n=bound)
        self.planner_params = replace(self.planner_params, max_effort=bound)
        self.direct_params = replace(self.direct_params, max_effort_n=bound)
        # two lanes (issue 16): a request asking more time than the configured budget runs in
        # the long lane (one worker), so a flood of long requests never takes every worker
        # from the default-budget ones a controller sends
        self._pool = cf.ThreadPoolExecutor(max_workers=self.node_params.workers,
                                           thread_name_prefix='de')
        self._long_pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix='de_long')
        self._lane_load = {False: 0, True: 0}   # plans per lane (running or waiting)
        self.busy = 0               # requests answered "busy" (lane full)
        self._ids = itertools.count(1)
        self.running = 0            # plans in the pools (running or queued)
        # identical requests (a client's re-sends, or two robots in the same state): one run,
        # every copy answered from it (request_key -> waiting futures / the answer)
        self._lock = threading.Lock()
        self._inflight: dict[tuple, list[Future]] = {}
        self._answers: OrderedDict[tuple, object] = OrderedDict()
        self._published: OrderedDict[tuple, tuple[int, int]] = OrderedDict()
        # the CasADi NLPs of direct plans (issue 15): built in threads (CasADi releases the
        # GIL) while the paper planner warms up below; parameters of the NLP carry the robot
        # and gains, so these serve every request
        mode = self.node_params.warm_up_direct
        if mode == 'auto':
            mode = 'background' if self.node_params.objective == 'paper_k' else 'first'
        # background: at a lower CPU priority (nice + 10), as they may overlap a move's start
        t_direct = time.perf_counter()
        direct_planner.warm_up_collocation(self.direct_params, wait=False,
                                           nice=10 if mode == 'background' else 0)
        self._warm_up()
        if mode == 'first':
            self._warm_up_direct(t_direct)
        else:
            threading.Thread(target=self._warm_up_direct, args=(t_direct,), daemon=True,
                             name='direct-warm-up').start()
        # transient local: a recorder that matched late still gets the plans (each is published
        # once; a volatile writer lost one now and then to discovery lag)
        self._plans_pub = self.create_publisher(
            Plan, 'planner/plans',
            QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # reentrant: a request awaiting its DE run must not keep the next one from being taken
        self.create_service(PlanMove, 'plan_move', self._on_plan_move,
                            qos_profile=QoSProfile(depth=self.node_params.request_depth,
                                                   history=HistoryPolicy.KEEP_ALL),
                            callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f'plan_move ready ({self.node_params.workers} plans at once)')

    def _warm_up(self) -> None:
        """
        Run one small plan before the service exists.

        The first plan in a process loads (or compiles) the numba kernels: ~1 s here against
        ~20 ms afterwards. Paying that before ``plan_move`` appears on the graph keeps it out
        of the first request's time budget (which would otherwise make that plan depend on
        the machine's load). Direct plans warm up in :meth:`_warm_up_direct`.
        """
        t0 = time.perf_counter()
        plan_move((0.0, 0.5, 0.0, 0.0), 0.0, 0.6, self.robot, self.planner_params, seed=0,
                  time_budget_s=30.0)
        plan_metrics.warm_up()
        self.get_logger().info(f'warm-up plan took {time.perf_counter() - t0:.2f} s')

    def _warm_up_direct(self, t0: float) -> None:
        """Load the direct planner's kernels and wait for its NLP builds (started at ``t0``)."""
        try:
            direct_planner.kernels_ready()
            direct_planner.warm_up_collocation(self.direct_params)
        except Exception as exc:   # noqa: BLE001 - a failed build is retried by the first plan
            self.get_logger().error(f'direct plans warm-up failed: {exc}')
            return
        self.get_logger().info(f'direct plans ready {time.perf_counter() - t0:.2f} s after '
                               'their warm-up started')

    def _remember(self, cache: OrderedDict, key: tuple, value) -> None:
        cache[key] = value
        cache.move_to_end(key)
        while len(cache) > self.node_params.answer_cache:
            cache.popitem(last=False)

    async def _result_for(self, key: Optional[tuple], plan_id: int, job: ros_io.PlanJob):
        """
        Return the result of ``job``: a run in the pool, shared by identical requests.

        A request equal to one answered recently (or being planned) gets that answer: a
        controller re-sends its request when it may have been lost (docs/nodes.md), and a
        re-send must not start a second run.
        """
        executor = self.executor
        done = Future(executor=executor)
        with self._lock:
            if key is not None and key in self._answers:
                return self._answers[key]
            start = key is None or key not in self._inflight
            if key is not None:
                self._inflight.setdefault(key, []).append(done)
        long = self._is_long(job)
        if start and self._lane_load[long] >= self.node_params.max_queue:
            with self._lock:
                if key is not None:
                    waiting = self._inflight.pop(key, [])
                    waiting.remove(done)
                    if waiting:        # others wait for the same question: keep theirs
                        self._inflight[key] = waiting
            self.busy += 1
            self.get_logger().warning(
                f'plan {plan_id}: planner busy, answered at once ({self.busy} so far)',
                throttle_duration_sec=1.0)
            return ros_io.Answer(ros_io.failure_result(
                f'planner busy: {self._lane_load[long]} plans running or waiting in the '
                f'{"long" if long else "default"}-budget lane (node.max_queue = '
                f'{self.node_params.max_queue}); try again later', job.seed), job.objective)
        if start:
            def finished(worker: cf.Future) -> None:
                result = worker.result()
                with self._lock:
                    self._lane_load[long] -= 1
                    waiters = self._inflight.pop(key, [done]) if key is not None else [done]
                    if key is not None:
                        self._remember(self._answers, key, result)
                for fut in waiters:
                    fut.set_result(result)
                executor.wake()  # the executor does not wake on a Future set from a thread

            self.running += 1
            with self._lock:
                self._lane_load[long] += 1
            try:
                pool = self._long_pool if long else self._pool
                pool.submit(self._run, plan_id, job).add_done_callback(finished)
            except RuntimeError:  # pool shut down (node ending)
                self.running -= 1
                with self._lock:
                    self._lane_load[long] -= 1
                with self._lock:
                    if key is not None:
                        self._inflight.pop(key, None)
                return ros_io.Answer(ros_io.failure_result('planner shutting down',
                                                            job.seed), job.objective)
            try:
                return await done
            finally:
                self.running -= 1
        return await done

    def _is_long(self, job: ros_io.PlanJob) -> bool:
        """True for a job asking more wall time than the configured budget of its planner."""
        if job.objective in ros_io.DIRECT_OBJECTIVES:
            return job.time_budget_s > self.direct_params.time_budget_s
        return job.time_budget_s > self.planner_params.time_budget_s

    def destroy_node(self) -> None:
        """Stop taking work and let running plans finish before the node goes away."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._long_pool.shutdown(wait=True, cancel_futures=True)
        super().destroy_node()

    def _progress(self, plan_id: int):
        every = self.node_params.progress_every
        logger = self.get_logger()

        def report(generation: int, best_k: float) -> None:
            if every and generation % every == 0:
                logger.info(f'plan {plan_id}: generation {generation}, best k={best_k:.3g}')
        return report

    def _direct_progress(self, plan_id: int, name: str):
        logger = self.get_logger()
        every = self.node_params.progress_every

        def report(start: int, best: float) -> None:
            if every:
                logger.info(f'plan {plan_id}: start {start}, best {name}={best:.4g}')
        return report

    def _run(self, plan_id: int, job: ros_io.PlanJob) -> ros_io.Answer:
        """Worker thread: one planner run; never raises (a crash becomes a failed result)."""
        try:
            if job.objective in ros_io.DIRECT_OBJECTIVES:
                name = job.objective_name
                plan = plan_direct(job.x_start, job.q1d, job.q2d, objective=name,
                                   robot=self.robot, params=job.direct,
                                   max_effort_n=job.max_effort_n, duration_s=job.duration_s,
                                   control_period_s=job.control_period_s, seed=job.seed,
                                   time_budget_s=job.time_budget_s,
                                   progress=self._direct_progress(plan_id, name),
                                   p2=job.p2, d2=job.d2)
                return self._in_range(ros_io.direct_answer(plan, job), job)
            result = plan_move(job.x_start, job.q1d, job.q2d, self.robot, job.params,
                               p2=job.p2, d2=job.d2, seed=job.seed,
                               time_budget_s=job.time_budget_s,
                               progress=self._progress(plan_id))
            effort = peak = math.nan
            if result.success:   # ~10 ms: the planned loop once more, at the control tick
                effort, peak = plan_metrics.sech_effort(
                    job.x_start, job.q1d, result.b1, result.b2, result.tm, result.tf,
                    self.robot, p2=job.p2, d2=job.d2,
                    period=self.node_params.control_period_s)
            return self._in_range(ros_io.sech_answer(result, job, effort, peak), job)
        except Exception as exc:  # noqa: BLE001 - reported to the caller, not swallowed
            return ros_io.Answer(ros_io.failure_result(
                f'planner error: {type(exc).__name__}: {exc}', job.seed), job.objective)

    def _in_range(self, answer: ros_io.Answer, job: ros_io.PlanJob) -> ros_io.Answer:
        """The answer, or a failure when its slider reference leaves limits.q1_min/q1_max."""
        if not answer.result.success:
            return answer
        fields = SimpleNamespace(success=True, reason='', family=answer.family,
                                 parameters=answer.parameters, q2_goal=answer.result.q2_goal,
                                 b1=answer.result.b1 if answer.family == ros_io.SECH_FAMILY
                                 else math.nan,
                                 b2=getattr(answer.result, 'b2', math.nan),
                                 tm=getattr(answer.result, 'tm', math.nan),
                                 tf=getattr(answer.result, 'tf', math.nan))
        _, _, why = reference_from_plan(fields, job.q1d, (self.limits.q1_min,
                                                           self.limits.q1_max))
        if not why:
            return answer
        return ros_io.Answer(replace(answer.result, success=False, reason=why), job.objective)

    async def _on_plan_move(self, request: PlanMove.Request,
                            response: PlanMove.Response) -> PlanMove.Response:
        plan_id = next(self._ids)
        try:
            key = ros_io.request_key(request)
        except Exception:  # noqa: BLE001 - unhashable garbage: no sharing, checked below
            key = None
        try:
            job, why = ros_io.job_from_request(
                request, self.planner_params, self.limits, direct=self.direct_params,
                default_objective=ros_io.OBJECTIVE_CODES[self.node_params.objective],
                control_period_s=self.node_params.control_period_s, gains=self.gains)
        except Exception as exc:  # noqa: BLE001 - a malformed request is a failure response
            job, why = None, f'bad request: {type(exc).__name__}: {exc}'
        if job is None:
            answer = ros_io.Answer(ros_io.failure_result(why), _objective_code(request))
        else:
            answer = await self._result_for(key, plan_id, job)
        ros_io.fill_response(response, answer)
        # planner/plans: one message per first send (two robots asking the same get two),
        # and one for a question whose first send never arrived; re-sends add none
        firsts, published = self._published.get(key, (0, 0)) if key is not None else (0, 0)
        firsts += request.attempt == 0
        if key is None or published < max(firsts, 1):
            self._plans_pub.publish(ros_io.plan_msg(request, response))
            published += 1
        if key is not None:
            self._remember(self._published, key, (firsts, published))
        if request.attempt > 0:
            self.get_logger().info(f'plan {plan_id}: re-sent request (attempt '
                                   f'{request.attempt}) answered from the same run')
        r = response
        if r.success and r.family == ros_io.SECH_FAMILY:
            self.get_logger().info(
                f'plan {plan_id}: k={r.cost:.3g} tm={r.tm:.3f} s tf={r.tf:.3f} s '
                f'({r.generations} generations, {r.wall_s * 1e3:.1f} ms)')
        elif r.success:
            self.get_logger().info(
                f'plan {plan_id} ({ros_io.OBJECTIVE_NAMES[r.objective]}): tf={r.tf:.3f} s '
                f'effort={r.effort_n2s:.4g} N^2 s peak={r.peak_force_n:.3g} N k={r.cost:.2g} '
                f'({r.evaluations} evaluations, {r.wall_s * 1e3:.1f} ms)')
        else:
            self.get_logger().warning(f'plan {plan_id} failed: {response.reason}')
        return response


def main(args=None) -> None:
    """Console script ``pr_planner``: ``pr_planner --ros-args --params-file config/...``."""
    run_node('pr_planner', PlannerNode, executor_kind='single', args=args)


if __name__ == '__main__':
    main()
