"""Load: 3 robots and 20 concurrent PlanMove requests against one live ``pr_planner`` process.

Uses ``bench/load_bench.py`` (the same code the benchmark reports from): three namespaced client
nodes send 20 requests at once, from the three cases' measured stage-1 end states, each with its
own seed. Every request must be answered, by the response to that very request (its seed), and
every plan must succeed; the latency distribution is printed (figures: bench/README.md).
"""

from pathlib import Path
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'bench'))


def test_twenty_concurrent_requests_from_three_robots_all_answered(processes, ros_context):
    import load_bench
    from pr_robot_model.params import config_dir
    planner = processes.start([str(Path(sys.executable).parent / 'pr_planner'), '--ros-args',
                               '--params-file', str(Path(config_dir()) / 'pr_robot.yaml')],
                              name='pr_planner')
    assert planner.wait_for_output('plan_move ready', 60.0), planner.output()
    states = load_bench.switch_states()
    assert len(states) == 3
    result = load_bench.run_load(ros_context, robots=3, requests=20, budget_s=10.0,
                                 states=states, timeout_s=120.0)
    print(result)
    assert result['sent'] == 20
    assert result['answered'] == 20 and result['matched'] == 20, result
    assert result['success'] == 20, result['reasons']
    lat = result['latency_s']
    assert 0.0 < lat['min'] <= lat['p50'] <= lat['p90'] <= lat['max'] <= 120.0
    assert planner.poll() is None and 'Traceback' not in planner.output()
