"""
Planning time per re-plan of the corrected mode (issue 7), warm numba kernel.

Times :func:`pr_robot_planner.replan.refine_trajectory` from the stage-2 start of each paper
case (all four parameters, the first re-plan) and from perturbed states later in stage 2
((B2, tf), the receding-horizon re-plans), 1 ms held force, integration step 1 ms.

    python bench/replan_bench.py
"""

import time

import numpy as np
from pr_robot_control.laws import load_gains
from pr_robot_control.offline import simulate
from pr_robot_control.simulate_cmd import load_planner_params
from pr_robot_control.stages import Stage
from pr_robot_planner.replan import closed_loop_end_states, refine_trajectory
from pr_robot_sim.params import load_cases, load_robot


def main():
    robot, gains, pp = load_robot(), load_gains(), load_planner_params(None)
    cases = load_cases()
    closed_loop_end_states(np.array([0, 0.5, 0, 0.0]), 0.0, [[0, .1, .1, 3, 6]], robot, 1, 1.8)
    for name, case in cases.items():
        run = simulate(case['x0'], case['target'], robot, gains, pp, 0, control_period=1e-3,
                       hold_s=0.0)
        t0 = run.stage_times[Stage.STAGE2]
        traj = run.plan.trajectory(case['target'][0])
        first, later = [], []
        for frac in (0.0, 0.3, 0.5, 0.7):
            tt = frac * (traj.tm + 0.7 * (traj.tf - traj.tm))
            i = int(np.argmin(np.abs(run.t - (t0 + tt))))
            x = run.x[i].copy()
            x[1] += 1e-3
            free = ('b1', 'b2', 'tm', 'tf') if frac == 0.0 else ('b2', 'tf')
            w = time.perf_counter()
            res = refine_trajectory(traj, x, float(run.t[i] - t0), run.plan.q2_goal, robot,
                                    gains.p2, gains.d2, free=free)
            (first if frac == 0.0 else later).append(
                (time.perf_counter() - w, res.simulations, res.k_before, res.k))
        print(f'{name}: first re-plan (4 params) {first[0][0] * 1e3:.0f} ms, {first[0][1]} '
              f'simulations, k {first[0][2]:.1e} -> {first[0][3]:.1e}; later (B2, tf): '
              + ', '.join(f'{w * 1e3:.0f} ms/{n} sims' for w, n, _, _ in later))


if __name__ == '__main__':
    main()
