"""
Fuzz of the command line (issue 16.6): generated argument lists and parameter documents for
``pr-robot simulate`` and generated cases files for ``pr-robot sweep``, in-process
(``cli.main(argv)``). Every example must end with exit 0, 1 or 2 — never another exception,
never a traceback on stderr — within a bound.

Fixed seed (``derandomize``) and a small example count keep CI short; a longer run:

    PR_ROBOT_FUZZ_EXAMPLES=500 .venv/bin/python -m pytest -q tests/unit/test_cli_fuzz.py

The accepted runs are kept short: a move that starts with q1 at its target (stage 1 ends at
once), no hold, a 5 ms step and a 5 ms control period (the default corrected mode otherwise
steps its controller every 1 ms: 3.2 s of CPU per accepted run instead of 1.2 s), and the work
cap (``inputs.MAX_STEPS``) lowered to 40,000 steps so a generated tiny step or long hold is
refused instead of run. A generated option comes after these and so overrides them.
"""

import os
import time

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
import pytest
import yaml

from pr_robot_bringup import cli, inputs

EXAMPLES = int(os.environ.get('PR_ROBOT_FUZZ_EXAMPLES', '25'))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])
#: s, wall-clock bound of one example (a full accepted move on a loaded 2-core machine)
EXAMPLE_BOUND_S = 60.0

BASE = ['--x0', '0.1', '0.6', '0', '0', '--target', '0.1', '1.0', '--hold', '0', '--dt',
        '0.005', '--control-period', '0.005']

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 1e-3, 0.01, 1.0, -1.0, 2.0,
                     60.0, 1e4, 1e9]),
    st.integers(min_value=-2 ** 70, max_value=2 ** 70))
TEXT_NUMBERS = st.one_of(
    NUMBERS.map(repr), NUMBERS.map(str),
    st.sampled_from(['nan', '-inf', 'inf', '-1e3', '1e-300', '', 'abc', '0x10', '1_000',
                     '--', '-', '9**9**9', 'm2=1e300', '-pi']))
OPTIONS = ['--x0', '--target', '--seed', '--hold', '--control-period', '--plan-latency',
           '--noise', '--noise-seed', '--max-effort', '--duration', '--dt', '--plant',
           '--mode', '--objective', '--no-predict', '--case']
ARITY = {'--x0': 4, '--target': 2, '--no-predict': 0}


@st.composite
def argument_lists(draw):
    argv = list(BASE)
    for option in draw(st.lists(st.sampled_from(OPTIONS), max_size=5)):
        argv.append(option)
        if option == '--mode':
            argv.append(draw(st.sampled_from(['paper', 'corrected', 'bogus'])))
        elif option == '--objective':
            argv.append(draw(st.sampled_from(['paper_k', 'min_time', 'bogus'])))
        elif option == '--case':
            argv.append(draw(st.sampled_from(['case1', 'case9', ''])))
        elif option == '--plant':
            name = draw(st.sampled_from(['m1', 'm2', 'l2', 'J2', 'mass', '']))
            argv.append(f'{name}={draw(TEXT_NUMBERS)}')
        else:
            argv += [draw(TEXT_NUMBERS) for _ in range(ARITY.get(option, 1))]
    return argv


KEYS = ['robot.m1', 'robot.m2', 'robot.l2', 'robot.J2', 'robot.m9', 'controller.p2',
        'controller.hold_s', 'limits.max_effort_n', 'limits.q1_min', 'limits.q1_max']
NODE_KEYS = ['controller.p1', 'controller.e1', 'controller.stage1_timeout_s',
             'tolerance.q2_rad', 'planner.restarts', 'planner.w_max', 'planner.popsize',
             'planner.time_budget_s', 'correction.mode', 'controller.max_effort']
VALUES = st.one_of(NUMBERS, st.text(max_size=8), st.booleans(), st.none(),
                   st.lists(NUMBERS, max_size=3), st.dictionaries(st.text(max_size=3), NUMBERS,
                                                                  max_size=2))


def nested(flat):
    out = {}
    for key, value in flat.items():
        head, _, tail = key.partition('.')
        out.setdefault(head, {})[tail] = value
    return out


@st.composite
def params_documents(draw):
    kind = draw(st.integers(0, 9))
    if kind == 0:   # not a mapping of sections at all
        return draw(st.one_of(st.lists(NUMBERS, max_size=3), NUMBERS, st.text(max_size=10)))
    if kind == 1:   # a section that is not a mapping
        return {'/**': draw(VALUES)}
    shared = draw(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=3))
    node = draw(st.dictionaries(st.sampled_from(NODE_KEYS), VALUES, max_size=3))
    doc = {'/**': {'ros__parameters': nested(shared)}}
    for section in ('pr_controller', 'pr_planner'):
        doc[section] = {'ros__parameters': nested(node)}
    return doc


def run_cli(argv):
    """``cli.main(argv)`` -> exit code; any exception other than SystemExit fails the test."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


def judge(capsys, argv, t0):
    code = run_cli(argv)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code, err[-2000:])
    assert 'Traceback' not in err and 'Traceback' not in out, (argv, err[-3000:])
    if code == 2:
        assert len(err.strip().splitlines()) == 1, (argv, err)
    assert time.monotonic() - t0 < EXAMPLE_BOUND_S, argv
    event(f'exit {code}')   # --hypothesis-show-statistics: how many runs got how far
    return code


@pytest.fixture
def small_work(monkeypatch):
    monkeypatch.setattr(inputs, 'MAX_STEPS', 40_000)


@FUZZ
@given(argv=argument_lists())
def test_generated_simulate_arguments(capsys, small_work, argv):
    judge(capsys, ['simulate', *argv], time.monotonic())


@FUZZ
@given(doc=params_documents(), as_text=st.booleans())
def test_generated_params_documents(capsys, small_work, tmp_path, doc, as_text):
    path = tmp_path / 'params.yaml'
    text = yaml.safe_dump(doc) if as_text or not isinstance(doc, dict) else (
        yaml.safe_dump(doc)[:max(1, len(yaml.safe_dump(doc)) // 2)])   # or cut in the middle
    path.write_text(text)
    judge(capsys, ['simulate', *BASE, '--params', str(path)], time.monotonic())
    assert path.read_text() == text   # the input file is left as it was


CASE_VALUES = st.one_of(NUMBERS, TEXT_NUMBERS, st.none(), st.booleans())


@st.composite
def cases_documents(draw):
    kind = draw(st.integers(0, 7))
    if kind == 0:
        return draw(st.one_of(st.lists(NUMBERS, max_size=2), st.text(max_size=8), NUMBERS))
    case = {'x0': draw(st.one_of(st.lists(CASE_VALUES, min_size=3, max_size=5),
                                 st.just([0.1, 0.6, 0, 0]), CASE_VALUES)),
            'target': draw(st.one_of(st.lists(CASE_VALUES, min_size=1, max_size=3),
                                     st.just([0.1, 1.0]), CASE_VALUES))}
    if draw(st.booleans()):
        case['paper'] = draw(st.one_of(
            st.dictionaries(st.sampled_from(['final_s', 'stage1_s']), CASE_VALUES, max_size=2),
            CASE_VALUES))
    return {'c': case} if kind > 1 else {'c': draw(CASE_VALUES)}


@FUZZ
@given(doc=cases_documents())
def test_generated_sweep_cases_files(capsys, small_work, tmp_path, doc):
    cases = tmp_path / 'cases.yaml'
    cases.write_text(yaml.safe_dump(doc))
    params = tmp_path / 'small.yaml'   # a small DE: an accepted case plans quickly
    params.write_text(yaml.safe_dump({'pr_planner': {'ros__parameters': {'planner': {
        'restarts': 2, 'maxiter': 30}}}}))
    before = cases.read_bytes()
    judge(capsys, ['sweep', '--cases-file', str(cases), '--cases', 'c', '--errors',
                   '--noise', '0', '--modes', 'paper', '--hold', '0', '--control-period',
                   '0.005', '--params-file', str(params), '--jsonl'], time.monotonic())
    assert cases.read_bytes() == before
