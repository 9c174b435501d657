"""
A recorded lockstep move loses no command: with a CPU-bound process beside the graph, the bag has
exactly one effort command per joint_states sample (in lockstep each sample is answered once),
but for the last sample when the controller, idle after the move, left it unanswered; and the
launch summary and the bag's own loss accounting report no loss.
"""

import json
import subprocess
import sys

import pytest
from rosutil import run_pr_robot

# serial: the test loads one core itself; a second test beside it would be a second load
pytestmark = [pytest.mark.e2e, pytest.mark.slow, pytest.mark.serial, pytest.mark.timeout(600)]

BUSY = 'import time\nend = time.monotonic() + 300\nwhile time.monotonic() < end:\n    pass\n'


def test_a_loaded_launch_records_one_command_per_sample(ros_env, tmp_path):
    busy = subprocess.Popen([sys.executable, '-c', BUSY])   # one core kept busy throughout
    try:
        bag = tmp_path / 'run.mcap'
        out = run_pr_robot(['launch', '--case', 'case1', '--record', str(bag), '--json'],
                           ros_env, 500)
    finally:
        busy.kill()
        busy.wait()
    assert out.returncode in (0, 1), out.stderr[-3000:]
    summary = json.loads(out.stdout)
    info = run_pr_robot(['bag', 'info', str(bag), '--json'], ros_env, 120)
    assert info.returncode == 0, info.stderr
    counts = {t['name']: t['count'] for t in json.loads(info.stdout)['topics']}
    samples = counts['/joint_states']
    assert samples >= summary['trace']['samples'] > 20000, (counts, summary['trace'])
    # one command per sample, but for the last one when the controller left it unanswered:
    # after DONE, once the slider has settled, an idle graph holds time (issue 15); loss is
    # never silent: the summary and the bag report what the bag misses (none here; the newest
    # sample, which an idle controller leaves unanswered, is not counted)
    # (samples: distinct stamps; the bag's joint_states also hold the simulator's re-sends of
    # a state while the lockstep controller re-plans, corrected mode: issue 13)
    distinct = summary['trace']['samples']
    assert distinct - 1 <= counts['/effort_controller/commands'] <= distinct, (counts, distinct)
    assert summary['record_loss']['lost'] == {}, summary['record_loss']
    assert json.loads(info.stdout)['loss']['lost'] == {}
    assert counts['/controller/status'] > 10, counts
