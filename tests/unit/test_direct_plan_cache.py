"""
The direct planner's NLP cache and time budget (issue 15 item 4, issue 16 item 3).

The collocation NLP is built once per (spans, steps, objective, IPOPT counts) and serves every
robot, gains, start and goal through its parameters; its build and the kernels' load run in
threads that a plan waits for only until its deadline; IPOPT stops at the deadline. Times are
the planner's own figures (``DirectPlan.wall_s``); speed figures are in bench/README.md.
"""

from dataclasses import replace
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
from pr_robot_control.laws import ControlGains
from pr_robot_model.params import RobotParams
from pr_robot_planner.direct_planner import DirectParams, plan_direct
import pytest

from pr_robot_planner import collocation

ROBOT = RobotParams()
GAINS = ControlGains()
PARAMS = DirectParams(time_budget_s=60.0, max_effort_n=2.0)
SMALL = {'spans': 6, 'steps': 40, 'min_time': True, 'max_iter': 50, 'tol': 1e-8}


def test_one_build_per_structure_even_when_asked_from_several_threads():
    collocation.forget()
    futures = []
    threads = [threading.Thread(target=lambda: futures.append(collocation.prepare(**SMALL)))
               for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(f) for f in futures}) == 1
    nlp = collocation.build(**SMALL)
    assert collocation.build(**SMALL) is nlp
    assert collocation.build(**{**SMALL, 'min_time': False}) is not nlp


def test_a_cached_nlp_gives_another_robot_and_gains_the_plan_of_a_fresh_build():
    # the robot and the gains are parameters of the NLP: a plan for a heavier link and other
    # gains from the NLP already used for the nominal robot equals one from a fresh build
    x0 = [0.3, 1.0, 0.0, 0.0]
    heavy = replace(ROBOT, m2=ROBOT.m2 * 1.1, l2=ROBOT.l2 * 0.95)
    nominal = plan_direct(x0, -0.2, -0.5, objective='min_time', robot=ROBOT, params=PARAMS)
    cached = plan_direct(x0, -0.2, -0.5, objective='min_time', robot=heavy, params=PARAMS,
                         p2=1.5 * GAINS.p2, d2=1.2 * GAINS.d2)
    collocation.forget()
    fresh = plan_direct(x0, -0.2, -0.5, objective='min_time', robot=heavy, params=PARAMS,
                        p2=1.5 * GAINS.p2, d2=1.2 * GAINS.d2)
    assert nominal.success and cached.success, (nominal.reason, cached.reason)
    assert cached.method.startswith('collocation'), cached.method
    assert cached.parameters == fresh.parameters
    assert cached.duration_s != nominal.duration_s   # the parameters reached the NLP


def test_ipopt_stops_at_the_deadline_and_a_later_deadline_changes_nothing():
    nlp = collocation.build(**SMALL)
    x0 = np.array([0.2, -0.1, 0.0, 0.0])
    c0 = np.linspace(0.2, -0.3, 7)[1:-1] + 0.6 * np.sin(np.linspace(0, np.pi, 7)[1:-1])
    args = (x0, -0.3, 0.4, 3.0, c0, 2.0, 0.1, 60.0)
    kw = {'robot': ROBOT, 'p2': GAINS.p2, 'd2': GAINS.d2}
    with pytest.raises(collocation.BudgetExceeded):
        nlp.solve(*args, **kw, deadline=time.perf_counter() - 1.0)
    with pytest.raises(collocation.BudgetExceeded):
        nlp.solve(*args, **kw, deadline=time.perf_counter() + 1e-4)
    far = nlp.solve(*args, **kw)
    later = nlp.solve(*args, **kw, deadline=time.perf_counter() + 600.0)
    assert far.iterations > 1
    assert (far.tf, far.iterations, far.status) == (later.tf, later.iterations, later.status)
    assert np.array_equal(far.c, later.c)


FRESH = r"""
import json, math, os, time
from pr_robot_model.params import RobotParams
from pr_robot_planner.direct_planner import DirectParams, plan_direct
budget = float(os.environ['PLAN_BUDGET_S'])
params = DirectParams(time_budget_s=60.0, max_effort_n=2.0)
out = []
for b in (budget, 60.0):
    plan = plan_direct([0.3, 1.0, 0.0, 0.0], -0.2, -0.5, objective='min_time',
                       robot=RobotParams(), params=params, time_budget_s=b)
    out.append({'budget': b, 'wall_s': plan.wall_s, 'success': plan.success,
                'reason': plan.reason, 'parameters': list(plan.parameters)})
print(json.dumps(out))
"""


def test_the_first_plan_of_a_fresh_process_keeps_its_budget():
    # a fresh process: kernels not loaded, NLPs not built; the first plan's own wall time stays
    # within its small budget (it fails, saying why) and the next one is the usual plan
    budget = 0.3
    env = {**os.environ, 'PLAN_BUDGET_S': str(budget), 'PYTHONPATH': os.pathsep.join(
        p for p in sys.path if 'pr_robot_' in p) + os.pathsep + os.environ.get('PYTHONPATH', '')}
    proc = subprocess.run([sys.executable, '-c', FRESH], capture_output=True, text=True,
                          env=env, cwd='/', timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    first, second = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not first['success'] and 'time budget exceeded' in first['reason'], first
    # the cap: the planner stops at its deadline (slack: the waiting thread's wake-up and one
    # unit of work that was running at the deadline)
    assert first['wall_s'] <= budget + 0.5, first
    assert second['success'], second['reason']
    here = plan_direct([0.3, 1.0, 0.0, 0.0], -0.2, -0.5, objective='min_time', robot=ROBOT,
                       params=PARAMS)
    assert second['parameters'] == list(here.parameters)   # same request, same plan
    assert math.isfinite(second['wall_s'])


def test_a_background_build_runs_at_the_lower_priority_asked(monkeypatch):
    # the planner node builds beside a running move at nice + 10 (Linux: per thread)
    seen = {}
    build = collocation._Nlp.__init__

    def spy(self, key):
        seen['nice'] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        build(self, key)

    monkeypatch.setattr(collocation._Nlp, '__init__', spy)
    collocation.forget()
    base = os.getpriority(os.PRIO_PROCESS, 0)
    collocation.prepare(**SMALL, nice=5).result()
    assert seen['nice'] == min(19, base + 5)
    assert os.getpriority(os.PRIO_PROCESS, 0) == base   # the caller's own priority unchanged
