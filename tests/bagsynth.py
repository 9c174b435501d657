"""Write a bag shaped like a recorded move, from the offline simulator (tests and bench only).

The messages are what the ROS nodes publish (design.md topics) at every simulation step
(the header stamps are the sim time of the sample; log times equal them, plus ``t0_ns``):
``/joint_states`` and ``/effort_controller/commands`` at 1/dt, ``/controller/status`` every
``status_every`` steps and at each stage change, one ``/planner/plans`` at the stage-2 start,
with log times on the sim clock. They are CDR-encoded with mcap-ros2-support's dynamic encoder
from the installed ``.msg`` definitions, so no rclpy is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

from mcap_ros2._dynamic import serialize_dynamic
import numpy as np

from pr_robot_bag import definitions as bag_definitions
from pr_robot_bag import metadata as bag_metadata
from pr_robot_bag import writer as bag_writer

TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/effort_controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/controller/status': 'pr_robot_msgs/msg/ControllerStatus',
    '/planner/plans': 'pr_robot_msgs/msg/Plan',
}
STAGE_NAMES = {0: 'STAGE_IDLE', 1: 'STAGE_1', 2: 'STAGE_AWAIT_PLAN', 3: 'STAGE_2',
               4: 'STAGE_HOLD', 5: 'STAGE_DONE', 6: 'STAGE_FAILED', 7: 'STAGE_SAFE'}


def offline_run(case: str = 'case1', seed: int = 0):
    """Run the offline simulator for ``case`` with the suite's config."""
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import load_cases, load_robot
    from pr_robot_planner.de_planner import load_planner_params

    c = load_cases()[case]
    return simulate(c['x0'], c['target'], load_robot(), load_gains(), load_planner_params(),
                    seed, case=case, mode='paper')


def _stamp(t_ns: int) -> dict:
    return {'sec': int(t_ns // 1_000_000_000), 'nanosec': int(t_ns % 1_000_000_000)}


def write_move_bag(path: str | Path, result=None, case: str = 'case1', seed: int = 0,
                   status_every: int = 20, t0_ns: int = 0, every: int = 1,
                   **writer_kwargs) -> dict:
    """
    Write ``path``; return ``{'result', 'counts', 'path', 'samples'}``.

    ``every`` > 1 keeps every ``every``-th sample plus the samples where the stage changes and
    the last one (``samples`` = their indices), as if the loop ran that much slower.
    ``writer_kwargs`` go to :class:`BagWriter` (``chunk_size``, ``compression``).
    """
    result = result if result is not None else offline_run(case, seed)
    enc = {}
    for topic, type_name in TYPES.items():
        _, text = bag_definitions.message_definition(type_name)
        enc[topic] = serialize_dynamic(type_name, text)[type_name]
    custom = {'case': result.case, 'seed': str(seed), 'source': 'offline simulator'}
    counts = {t: 0 for t in TYPES}
    q1d, q2d = (float(v) for v in result.target)
    with bag_writer.BagWriter(path, custom_data=custom, **writer_kwargs) as w:
        for topic, type_name in TYPES.items():
            w.add_topic(topic, type_name, [bag_metadata.qos_profile()])

        def put(topic, msg, t_ns):
            w.write(topic, enc[topic](msg), t_ns + log_shift)
            counts[topic] += 1

        t_ns_all = np.round(np.asarray(result.t) * 1e9).astype(np.int64)
        log_shift = int(t0_ns)
        stage_start = {}
        last_stage = None
        plan_sent = False
        n = len(t_ns_all)
        st_arr = np.asarray(result.stage)
        samples = [i for i in range(n) if i % every == 0 or i == n - 1
                   or (i > 0 and st_arr[i] != st_arr[i - 1])]
        prev = None
        for k, i in enumerate(samples):
            t_ns = int(t_ns_all[i])
            x = [float(v) for v in result.x[i]]
            tau = float(result.tau1[i])
            stage = int(result.stage[i])
            # as pr_sim: effort = the force applied over the step that led to this sample
            applied = float(result.tau1[prev]) if prev is not None else 0.0
            prev = i
            put('/joint_states', {
                'header': {'stamp': _stamp(t_ns), 'frame_id': 'base_link'},
                'name': ['prismatic_joint', 'revolute_joint'],
                'position': x[:2], 'velocity': x[2:], 'effort': [applied, 0.0]}, t_ns)
            put('/effort_controller/commands',
                {'layout': {'dim': [], 'data_offset': 0}, 'data': [tau]}, t_ns)
            if stage != last_stage:
                stage_start[stage] = t_ns
            if stage == 3 and not plan_sent and result.plan is not None:
                p = result.plan
                put('/planner/plans', {
                    'header': {'stamp': _stamp(t_ns), 'frame_id': ''},
                    'start_state': x, 'q1_target': q1d, 'q2_target': q2d,
                    'success': bool(p.success), 'reason': str(p.reason), 'b1': float(p.b1),
                    'b2': float(p.b2), 'tm': float(p.tm), 'tf': float(p.tf),
                    'cost': float(p.cost), 'evaluations': int(p.evaluations),
                    'generations': int(p.generations), 'wall_s': float(p.wall_s),
                    'q2_goal': float(p.q2_goal), 'seed': int(p.seed)}, t_ns)
                plan_sent = True
            if stage != last_stage or k % status_every == 0:
                put('/controller/status', {
                    'header': {'stamp': _stamp(t_ns), 'frame_id': ''}, 'stage': stage,
                    'stage_name': STAGE_NAMES.get(stage, str(stage)),
                    'time_in_stage_s': (t_ns - stage_start[stage]) * 1e-9, 'state': x,
                    'error': [x[0] - q1d, x[1] - float(result.q2_goal)
                              if math.isfinite(result.q2_goal) else math.nan, x[2], x[3]],
                    'effort': tau, 'q1_target': q1d, 'q2_target': q2d,
                    'q2_goal': float(result.q2_goal), 'reason': ''}, t_ns)
            last_stage = stage
    return {'result': result, 'counts': counts, 'path': str(path), 'samples': samples}
