"""The Makefile's contracts: a good venv is recognised without rebuilding; "no tests" fails."""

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


def test_make_test_fails_when_no_test_is_collected():
    env = dict(os.environ, MAKEFLAGS='')
    out = subprocess.run(['make', '--no-print-directory', 'test',
                          'PYTEST_ARGS=-q -p no:cacheprovider -k no_test_has_this_name'],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert out.returncode != 0, out.stdout[-2000:]
    assert 'pytest collected no tests' in out.stderr, out.stderr[-2000:]
    assert 'deselected' in out.stdout, out.stdout[-2000:]
