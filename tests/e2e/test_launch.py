"""``pr-robot launch`` / ``plan`` / ``run`` as console-script processes over real DDS.

One full launched move (sim, planner, controller and recorder as separate processes, lockstep at
1 kHz) must report exactly what ``pr-robot simulate --control-period 0.001`` computes for the
same move and seed: the same core, the same arithmetic, only carried over DDS. The move starts
with q1 at its target so it is short (stage 1 ends at once, then stage 2 and a 1 s hold).
"""

import json
import math
from pathlib import Path
import sys

import pytest
from rosutil import PR_ROBOT, json_numbers, json_out, run_pr_robot

pytestmark = [pytest.mark.e2e, pytest.mark.ros, pytest.mark.timeout(400)]

MOVE = ['--x0', '0.1', '0.6', '0.0', '0.0', '--target', '0.1', '1.0', '--seed', '4',
        '--hold', '1.0']


@pytest.mark.parametrize('graph_kind', ['composed', 'separate'])
def test_launched_move_equals_the_offline_simulation(ros_env, tmp_path, graph_kind):
    # composed (the lockstep default, issue 15): pr_sim and pr_controller in one pr_container
    # process; separate: each its own process. Both must give the offline run's numbers.
    bag = tmp_path / 'move.mcap'
    chosen = ['--separate'] if graph_kind == 'separate' else ['--compose']
    # the paper's stage 2, so every number of the summary (the plan too) is the planner's and
    # comparable with the offline run; the corrected default through the graph:
    # tests/e2e/test_launch_corrected.py
    launch = run_pr_robot(['launch', *MOVE, *chosen, '--correction', 'paper', '--json',
                           '--record', str(bag),
                   '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    graph = json_out(launch)
    assert graph['graph'] == graph_kind
    assert (tmp_path / 'logs' / ('pair.log' if graph_kind == 'composed' else 'sim.log')).is_file()
    timing = graph['timing']   # the launch's walls, measured separately (issue 15)
    assert 0.0 < timing['startup_s'] < timing['startup_s'] + timing['move_s'] <= graph['wall_s']
    assert timing['move_s'] == pytest.approx(graph['move_wall_s'], abs=1e-3)
    assert set(timing['nodes_ready_s']) == {'pr_sim', 'pr_controller', 'pr_planner', 'pr_record'}
    assert timing['planner_warmup_s'] > 0.0 and timing['shutdown_s'] > 0.0
    # what the graph wait was spent on: each condition, last seen missing before the resume
    assert isinstance(timing['awaited_s'], dict)
    assert all(0.0 < t <= timing['startup_s'] for t in timing['awaited_s'].values())
    # issue 13: this move ends ~3e-3 rad off q2 after its 1 s hold (a miss of the 1e-3
    # tolerance): what is checked is that the graph and offline give the same verdict
    assert launch.returncode == (0 if graph['success'] else 1), launch.stderr[-3000:]
    offline = json.loads(run_pr_robot(['simulate', *MOVE, '--json', '--control-period', '0.001',
                                       '--mode', 'paper'], ros_env, 120).stdout)
    assert graph['success'] == offline['success']
    assert graph['error_code'] == offline['error_code'] in (0, -5), graph['error_string']
    assert 'result ' + graph['error_name'] in launch.stderr   # the verdict line
    # issue 14.5: progress on stderr as it happened, one line per stage change (prefixed with
    # the robot's namespace, '/' here), the plan time at stage 2, then the result
    lines = [line for line in launch.stderr.splitlines()
             if line.startswith('pr-robot launch: / ')]
    stages = {line.split()[5].rstrip(':'): float(line.split()[3][2:]) for line in lines if ' t=' in line}
    assert list(stages)[0] == 'STAGE_1' and list(stages)[-1] == 'STAGE_DONE', lines
    assert stages['STAGE_HOLD'] == pytest.approx(graph['stage2']['end_s'], abs=2e-3)
    assert any('STAGE_2 (planned in ' in line for line in lines), lines
    results = [line for line in lines if line.startswith('pr-robot launch: / result ')]
    assert len(results) == 1 and results[0].startswith(
        f'pr-robot launch: / result {graph["error_name"]}: final error q1 '), lines
    assert graph['mode'] == 'lockstep' and graph['wall_s'] > 0.0
    assert graph['trace']['complete'] and graph['trace']['dt_s'] == pytest.approx(1e-3)
    compared = 0
    for path, a, b in json_numbers(graph, offline):
        if path in ('.plan.wall_s', '.wall_s') or path.startswith(('.hold.', '.timing.')) or (
                path.startswith('.arrival.') and not path.startswith('.arrival.tolerance')):
            continue  # wall clock; the hold starts (and so the move ends: arrival, the
            # node's DONE sample) at the first 1 ms sample after tf
        assert a == pytest.approx(b, rel=0.0, abs=1e-6), path
        compared += 1
    assert compared >= 25
    # lockstep through the graph is the offline arithmetic: the state at tf to 1e-9
    assert max(abs(a - b) for a, b in zip(graph['final']['state'],
                                          offline['final']['state'])) <= 1e-9
    err = graph['final']['error']
    assert abs(err['q1']) <= 1e-3 and abs(err['dq1']) <= 1e-3
    assert bag.is_file() and bag.stat().st_size > 0


def test_plan_cli_exit_codes(ros_env, processes, tmp_path):
    from pr_robot_model.params import config_dir

    missing = run_pr_robot(['plan', '--state', '0', '0.5', '0', '0', '--target', '0', '1',
                    '--wait', '1'], ros_env, 60)
    assert missing.returncode == 2, missing.stderr
    params = str(Path(config_dir()) / 'pr_robot.yaml')
    planner = processes.start([str(Path(sys.executable).parent / 'pr_planner'), '--ros-args',
                               '--params-file', params])
    assert planner.wait_for_output('plan_move ready', 60.0), planner.output()
    ok = run_pr_robot(['plan', '--state', '-0.3', '0.11', '0.0', '0.017', '--target', '-0.3', '0.3',
               '--seed', '1', '--json', '--wait', '30'], ros_env, 60)
    assert ok.returncode == 0, ok.stderr
    resp = json.loads(ok.stdout)
    assert resp['success'] and resp['seed'] == 1 and 0.0 < resp['tm'] < resp['tf']
    assert set(resp) >= {'reason', 'b1', 'b2', 'cost', 'evaluations', 'generations',
                         'wall_s', 'q2_goal'}
    # a state the planner refuses (q1 outside its configured slider range): its answer, exit 1
    bad = run_pr_robot(['plan', '--state', '5', '0', '0', '0', '--target', '5', '1', '--json',
                '--wait', '30'], ros_env, 60)
    assert bad.returncode == 1 and not json.loads(bad.stdout)['success']
    assert 'slider range' in json.loads(bad.stdout)['reason']
    # ... and the refusal on one stderr line
    assert [line for line in bad.stderr.splitlines() if line.startswith('pr-robot plan: no plan: ')
            and 'slider range' in line], bad.stderr
    # a NaN is no number the request could carry: refused before any call (issue 16.5), exit 2
    nan = run_pr_robot(['plan', '--state', 'nan', '0', '0', '0', '--target', '0', '1', '--json',
                '--wait', '30'], ros_env, 60)
    assert nan.returncode == 2 and nan.stdout == '' and 'state q1 nan' in nan.stderr
    assert math.isfinite(resp['cost'])


def test_run_starts_a_node_with_ros_args_and_it_ends_cleanly(ros_env, processes):
    bad = run_pr_robot(['run', 'pr_robot_sim', 'no_such_node'], ros_env, 30)
    assert bad.returncode == 2 and 'no executable' in bad.stderr
    node = processes.start([PR_ROBOT, 'run', 'pr_robot_sim', 'pr_sim', '--ros-args',
                            '-r', '__ns:=/run_test', '-p', 'sim.mode:=realtime'])
    assert node.wait_for_output('realtime at dt=0.001', 60.0), node.output()
    assert '[run_test.pr_sim]' in node.output()
    assert processes.stop(node) == 0, node.output()


def test_launch_exits_non_zero_when_the_move_fails(ros_env, tmp_path):
    # q2 = 0 at rest never moves (the coupling is sin q2): the planner must fail, the
    # controller ends FAILED, the launch says so and exits 1 with the planner's reason
    run = run_pr_robot(['launch', '--x0', '0.1', '0.0', '0.0', '0.0', '--target', '0.1', '1.0',
                '--json', '--no-record', '--hold', '0.5', '--log-dir', str(tmp_path)],
               ros_env, 300)
    assert run.returncode == 1, run.stderr[-3000:]
    summary = json_out(run)
    assert not summary['success'] and summary['reason']
    assert summary['plan']['tf'] is None and summary['final']['state'] is None


def test_two_namespaced_robots_share_one_planner_and_are_recorded(ros_env, tmp_path):
    from mcap.reader import make_reader

    bag = tmp_path / 'two.mcap'
    run = run_pr_robot(['launch', *MOVE, '--robots', '2', '--json', '--record', str(bag),
                '--log-dir', str(tmp_path / 'logs')], ros_env, 300)
    out = json_out(run)
    # issue 13: the move misses q2 by ~3e-3 rad (see above): exit 1 then, with the code
    assert run.returncode == (0 if out['success'] else 1), (
        [line for line in run.stderr.splitlines() if 'exited with' in line],
        run.stderr[-3000:])
    assert out['success'] == all(r['success'] for r in out['robots'])
    # a fault (-12) is a failure of the graph, not of the move: the reasons and the nodes'
    # fault lines say which input was lost
    faults = [line for log in sorted((tmp_path / 'logs').glob('*.log'))
              for line in log.read_text(errors='replace').splitlines()
              if 'fault' in line or 'SAFE' in line or 'lost' in line]
    assert {r['error_code'] for r in out['robots']} <= {0, -5}, \
        ([(r['robot'], r['error_code'], r.get('reason')) for r in out['robots']], faults[-20:])
    assert [r['robot'] for r in out['robots']] == ['/r1', '/r2']
    finals = [r['final']['state'] for r in out['robots']]
    assert finals[0] == finals[1], 'same move, same seed, same arithmetic'
    counts = {}
    with open(bag, 'rb') as stream:
        for _, channel, _ in make_reader(stream).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for ns in ('/r1', '/r2'):
        assert counts.get(f'{ns}/joint_states', 0) > 1000, counts
    assert counts.get('/planner/plans', 0) == 2, counts
