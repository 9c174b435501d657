"""The Makefile's contracts: a good venv is recognised without rebuilding; "no tests" fails;
``make test`` runs a parallel pass and a serial pass and fails if either fails."""

import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(300)]


def test_venv_running_the_tests_is_marked_good():
    assert Path(sys.prefix).resolve() == (ROOT / '.venv').resolve(), 'run the tests via make test'
    out = subprocess.run(['bash', 'tools/setup_venv.sh', '--check'], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'up to date' in out.stdout


def _make_test(test_paths, pytest_args, **env):
    # not this run's PYTEST_XDIST_WORKER etc.: this test itself may run on an xdist worker
    env = dict({k: v for k, v in os.environ.items() if not k.startswith('PYTEST_')},
               MAKEFLAGS='', **env)
    return subprocess.run(['make', '--no-print-directory', 'test', f'TEST_PATHS={test_paths}',
                           f'PYTEST_ARGS=-q -p no:cacheprovider {pytest_args}'],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)


def test_make_test_fails_when_no_test_is_collected():
    # one light test file: collecting the whole suite only to deselect it cost minutes in CI
    out = _make_test('tests/unit/test_outcome.py', '-k no_test_has_this_name')
    assert out.returncode != 0, out.stdout[-2000:]
    assert 'pytest collected no tests' in out.stderr, out.stderr[-2000:]
    assert 'parallel pass exit 5' in out.stdout, out.stdout[-2000:]   # both passes ran
    assert 'deselected' in out.stdout, out.stdout[-2000:]


# A parallel test that must run on an xdist worker, a serial one that must not; FAIL names the
# one that fails.
TWO_PASSES = """
import os
import pytest

def test_parallel():
    assert os.environ.get('PYTEST_XDIST_WORKER'), 'not on a worker'
    assert os.environ['FAIL'] != 'parallel'

@pytest.mark.serial
def test_serial():
    assert 'PYTEST_XDIST_WORKER' not in os.environ, 'on a worker'
    assert os.environ['FAIL'] != 'serial'
"""


def test_make_test_runs_serial_tests_alone_after_the_parallel_pass_and_fails_if_either_fails(
        tmp_path):
    (tmp_path / 'pytest.ini').write_text('[pytest]\nmarkers =\n    serial: alone\n')
    (tmp_path / 'test_two_passes.py').write_text(TWO_PASSES)
    out = _make_test(tmp_path, '', FAIL='none')
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert out.stdout.count('1 passed') == 2, out.stdout[-2000:]
    out = _make_test(tmp_path, '', FAIL='parallel')   # a failed first pass is not hidden
    assert out.returncode != 0, out.stdout[-2000:]
    assert out.stdout.count('1 failed') == 1 and out.stdout.count('1 passed') == 1, out.stdout
    assert 'parallel pass exit 1, serial pass exit 0' in out.stderr, out.stderr[-2000:]


def test_make_demo_keeps_an_earlier_bag_and_its_plot_together(tmp_path):
    """A second ``make demo`` failed (session 10): the earlier bag was moved aside but not its
    plot, and ``bag plot`` refused to overwrite it. ``demo-keep`` (run first by ``demo``) moves
    both under the bag's time of change, and a plot left alone under its own, never over a
    file kept before."""
    bag = tmp_path / 'demo_case1'
    bag.mkdir()
    (bag / 'demo_case1_0.mcap').write_bytes(b'bag')
    (tmp_path / 'demo_case1.png').write_bytes(b'plot')
    stamp = 1767323045   # 2026-01-02 03:04:05 UTC
    os.utime(bag, (stamp, stamp))

    def keep():
        env = dict({k: v for k, v in os.environ.items() if not k.startswith('PYTEST_')},
                   MAKEFLAGS='')
        out = subprocess.run(['make', '--no-print-directory', '-s', 'demo-keep',
                              f'DEMO_RUNS={tmp_path}'], cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
        return out.stdout

    said = keep()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        'demo_case1.20260102_030405', 'demo_case1.20260102_030405.png']
    assert (tmp_path / 'demo_case1.20260102_030405' / 'demo_case1_0.mcap').read_bytes() == b'bag'
    assert 'kept the earlier demo_case1.png' in said
    assert keep() == ''   # nothing left to keep: nothing moved
    # a plot without its bag, stamped like the one kept before: kept beside it, not over it
    png = tmp_path / 'demo_case1.png'
    png.write_bytes(b'plot 2')
    os.utime(png, (stamp, stamp))
    keep()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert len(names) == 3 and 'demo_case1.png' not in names, names
    assert (tmp_path / 'demo_case1.20260102_030405.png').read_bytes() == b'plot'
