"""
Planning time per re-plan of the corrected mode (issue 7), warm numba kernel.

For each paper case and plant condition (nominal; m2 +10 % with σ = 1e-3 noise) runs the
offline corrected move (1 ms held force, re-plan force bound ``--max-effort``, plant
identification on) and reports every re-plan's cost from the Corrector's history: the first
one (all four parameters, at the start of stage 2) and the receding-horizon ones (B2, tf):
closed-loop integrations (simulations), CPU time of the re-planning thread (``thread_time``,
what it costs on a core of its own) and wall time (what it took on this shared machine). It
also times one closed-loop integration of the remaining stage 2 (the unit of work).

    nice -n 19 python bench/replan_bench.py [--max-effort 20] [--latency 0.5]

The budget the corrected mode needs: a re-plan computed from the state at t takes effect at
t + L (``correction.latency_s``), so L must exceed the worst re-plan time; the script prints
the worst CPU time against L.
"""

import argparse
from dataclasses import replace
import time

import numpy as np
from pr_robot_control.correction import load_correction
from pr_robot_control.laws import load_gains
from pr_robot_control.offline import simulate
from pr_robot_planner.de_planner import load_planner_params
from pr_robot_control.stages import Stage
from pr_robot_planner.replan import closed_loop_end_states, warm_up
from pr_robot_model.params import load_cases, load_robot


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--max-effort', type=float, default=20.0, metavar='N')
    parser.add_argument('--latency', type=float, default=0.5, metavar='S',
                        help='run-ahead L of the closed loop (s)')
    args = parser.parse_args()
    robot, gains = load_robot(), load_gains()
    pp = replace(load_planner_params(None), max_effort=args.max_effort, time_budget_s=60.0)
    corr = replace(load_correction(), max_effort=args.max_effort, latency_s=args.latency)
    print(f'warm-up (JIT or cache load): {warm_up():.2f} s')
    worst_cpu = 0.0
    for name, case in load_cases().items():
        for label, factors, noise in (('nominal', {}, 0.0), ('m2 +10 % + noise', {'m2': 1.1},
                                                              1e-3)):
            run = simulate(case['x0'], case['target'], robot, gains, pp, 0,
                           control_period=1e-3, hold_s=0.0, mode='corrected',
                           correction=corr, plant=robot.scaled(**factors), noise_std=noise,
                           noise_seed=0)
            res = [r for _, r in run.replans]
            first, later = res[0], res[1:]
            cpu = np.array([r.cpu_s for r in later]) * 1e3
            wall = np.array([r.wall_s for r in later]) * 1e3
            sims = np.array([r.simulations for r in later])
            worst_cpu = max(worst_cpu, first.cpu_s, *(r.cpu_s for r in later))
            err = run.summary()['final']['error']
            print(f'{name} {label}: first re-plan {first.simulations} sims, '
                  f'{first.cpu_s * 1e3:.0f} ms CPU ({first.wall_s * 1e3:.0f} ms wall); '
                  f'{len(later)} later re-plans: sims median {np.median(sims):.0f} max '
                  f'{sims.max()}, CPU median {np.median(cpu):.0f} max {cpu.max():.0f} ms '
                  f'(wall median {np.median(wall):.0f} max {wall.max():.0f} ms); '
                  f'final |q2 err| {abs(err["q2"]):.1e} rad')
        # one integration of the remaining stage 2 (the unit of work)
        t0 = run.stage_times[Stage.STAGE2]
        traj = run.trajectory
        x = run.x[int(np.argmin(np.abs(run.t - t0)))]
        row = [[traj.q1d, traj.b1, traj.b2, traj.tm, traj.tf]]
        c0 = time.thread_time()
        for _ in range(20):
            closed_loop_end_states(x, 0.0, row, robot, gains.p2, gains.d2)
        per = (time.thread_time() - c0) / 20
        print(f'{name}: one closed-loop integration of stage 2 ({traj.tf:.1f} s of 1 ms '
              f'ticks): {per * 1e3:.1f} ms CPU')
    print(f'worst re-plan CPU time {worst_cpu * 1e3:.0f} ms; run-ahead L = {args.latency:g} s '
          f'({"fits" if worst_cpu < args.latency else "DOES NOT fit"})')


if __name__ == '__main__':
    main()
