"""
The one rule for the command's inputs (issue 16.5, ``pr_robot_bringup.inputs``): a value
outside its documented range, a bad parameters or cases file, a move outside the configured
ranges and a run too large to finish are refused before any work with one line naming the
input, the value and what is allowed, and exit 2. In-process: ``cli.main(argv)``.

Each row below was a traceback or an unbounded hang on main before (issue 16's list).
"""

import argparse
import time

from pr_robot_model.params import eval_number, load_cases, load_section
import pytest

from pr_robot_bringup import cli, inputs

X0 = ['--x0', '0.2', '0.1', '0', '0', '--target', '0', '0.3']
CASE = ['--case', 'case1', '--hold', '0']


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp('bad')
    texts = {
        'notyaml.yaml': '{{{: ][',
        'list.yaml': '- 1\n- 2\n',
        'heavy.yaml': '/**:\n  ros__parameters:\n    robot:\n      m1: heavy\n',
        'huge.yaml': '/**:\n  ros__parameters:\n    robot:\n      m1: 1.0e+308\n',
        'section.yaml': '/**: 5\n',
        'unknown.yaml': '/**:\n  ros__parameters:\n    robot:\n      m9: 1.0\n',
        'binary.yaml': b'\xff\xfe\x00garbage',
        'pow.yaml': "c:\n  x0: [0.2, '9**9**9', 0, 0]\n  target: [-0.3, 0.3]\n",
        'cases_list.yaml': '- 1\n',
        'short.yaml': 'c:\n  x0: [0.2]\n  target: [-0.3, 0.3]\n',
        'far.yaml': 'c:\n  x0: [0.2, 0.1, 0, 0]\n  target: [300.0, 0.3]\n',
        'final.yaml': 'case1:\n  x0: [0.2, 0.1, 0, 0]\n  target: [-0.3, 0.3]\n'
                      '  paper: {final_s: 1e300}\n',
        # a cases file given as --params: no section any node of the suite reads
        'cases_as_params.yaml': 'c1:\n  x0: [0.2, 0.1, 0, 0]\n  target: [-0.3, 0.3]\n',
    }
    for name, text in texts.items():
        path = d / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
    return d


def refused(capsys, argv, *words):
    """Run ``pr-robot argv``: exit 2, nothing on stdout, one stderr line holding ``words``."""
    t0 = time.monotonic()
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (argv, out, err)
    assert out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert time.monotonic() - t0 < 60.0   # refused before any work (imports included)
    return lines[0]


@pytest.mark.parametrize('argv, words', [
    (['simulate', '--x0', '1e308', '0.1', '0', '0', '--target', '0', '0.3'],
     ['x0 q1', '1e+308', '-2..2 m', 'limits.q1_min']),
    (['simulate', *X0[:5], '--target', '0', '1e300'], ['target q2', '1e+300', 'max_abs_q2']),
    (['simulate', '--x0', '0.2', '0.1', '1e10', '0', *X0[-3:]], ['x0 q1_dot', '-10..10 m/s']),
    (['simulate', '--x0', '-1e3', '0.1', '0', '0', *X0[-3:]], ['x0 q1 -1000']),
    (['simulate', '--x0', '0.2', '-inf', '0', '0', *X0[-3:]], ['x0 q2 -inf']),
    (['simulate', *X0[:5], '--target', 'nan', '0.3'], ['target q1 nan']),
    (['simulate', *CASE, '--noise', '1e300', '--control-period', '0.001'], ['--noise', '0..1']),
    (['simulate', *CASE, '--plant', 'm2=1e300'], ['--plant m2 factor', '0.001..1000']),
    (['simulate', *CASE, '--plant', 'm2=abc'], ["'abc' is not a number"]),
    (['simulate', *CASE, '--plant', 'mass=2'], ['bad --plant item']),
    (['simulate', *CASE, '--plot', '/nonexistent/dir/x.png'], ['no such directory']),
    (['simulate', *CASE, '--plot', 'x.unknownformat'], ['unknown figure format']),
    (['simulate', *CASE, '--control-period', '1e-300'], ['steps', '1,000,000']),
    (['simulate', '--case', 'case1', '--dt', '1e-300'], ['--dt', 'sim.dt_s']),
    (['simulate', '--case', 'case1', '--dt', '1e-6'], ['steps', '1,000,000']),
    (['simulate', '--case', 'case1', '--hold', '1e9'], ['--hold', '0..10000 s',
                                                         'controller.hold_s']),
    (['simulate', *CASE, '--plan-latency', '1e9'], ['--plan-latency', '0..60 s']),
    (['simulate', *CASE, '--plan-latency', '-1'], ['--plan-latency -1']),
    (['simulate', *CASE, '--seed', '-5'], ['--seed -5', 'planner.seed']),
    (['simulate', *CASE, '--seed', '99999999999999999999999'], ['--seed 1e+23']),
    (['simulate', *CASE, '--noise-seed', '-1'], ['--noise-seed -1']),
    (['simulate', *CASE, '--objective', 'min_effort', '--duration', '1e300'],
     ['--duration', 'direct.duration_s']),
    (['simulate', *CASE, '--objective', 'min_time', '--max-effort', '1e300'],
     ['--max-effort', 'limits.max_effort_n']),
    (['simulate', *CASE, '--objective', 'min_time', '--max-effort', '0'], ['> 0']),
    (['simulate', *CASE, '--noise', '1e-3'], ['--noise needs --control-period']),
    (['launch', '--timeout', 'nan', '--no-record'], ['--timeout nan', '1..86400 s']),
    (['launch', '--timeout', '-1e3', '--no-record'], ['--timeout -1000']),
    (['launch', '--hold', '1e9', '--no-record'], ['controller.hold_s']),
    (['launch', '--robots', '1000', '--no-record'], ['--robots 1000', '1..16']),
    (['launch', '--rt-priority', '-1', '--no-record'], ['spin.rt_priority']),
    (['launch', '--x0', '5', '0.1', '0', '0', '--target', '0', '1', '--no-record'],
     ['x0 q1 5']),
    (['plan', '--service', '', '--state', '0', '0', '0', '0', '--target', '0', '1'],
     ["--service ''", 'empty']),
    (['plan', '--state', '0', '0', '0', '0', '--target', '0', '1', '--wait', 'nan'],
     ['--wait nan']),
    (['plan', '--state', '0', '0', '0', '0', '--target', '0', '1', '--wait', '1e300'],
     ['--wait 1e+300']),
    (['plan', '--state', '1e308', '0', '0', '0', '--target', '0', '1'], ['state q1 1e+308']),
    (['plan', '--state', '0', '0', '0', '0', '--target', '0', '1', '--seed', '-2'],
     ['--seed -2', 'or -1']),
    (['sweep', '--control-period', '1e-300', '--cases', 'case1', '--seeds', '1'], ['steps']),
    (['sweep', '--hold', '1e9', '--cases', 'case1'], ['controller.hold_s']),
    (['sweep', '--seeds', '1000000000', '--cases', 'case1'], ['--seeds 1e+09']),
    (['sweep', '--errors', '1e300', '--cases', 'case1'], ['--errors 1e+300']),
    (['sweep', '--errors', '-1', '--cases', 'case1'], ['--errors -1']),
    (['sweep', '--noise', '1e300', '--cases', 'case1'], ['--noise 1e+300']),
    (['sweep', '--params', 'mass', '--cases', 'case1'], ["--params 'mass'"]),
    (['sweep', '--errors', '999', '--cases', 'case1', '--params', 'l2'],
     ['--errors 999 on l2', 'robot.l2']),
    (['sweep', '--workers', '0'], ['--workers 0']),
    (['bag', 'play', 'x.mcap', '--start-offset', 'nan'], ['--start-offset']),
    (['bag', 'play', 'x.mcap', '--rate', '1e-300'], ['--rate 1e-300', '0.001..1000']),
    (['bag', 'play', 'x.mcap', '--rate', '-1e3'], ['--rate -1000']),
    (['bag', 'play', 'x.mcap', '--delay', '1e300'], ['--delay 1e+300', '0..3600 s']),
    (['bag', 'play', 'x.mcap', '--wait-for-subscribers', '1e300'], ['--wait-for-subscribers']),
    (['bag', 'play', 'x.mcap', '--clock', '1e-9'], ['--clock 1e-09', 'Hz']),
    (['bag', 'play', 'x.mcap', '--max-loops', '-1'], ['--max-loops -1']),
])
def test_bad_arguments_are_refused_in_one_line(capsys, argv, words):
    refused(capsys, argv, *words)


@pytest.mark.parametrize('verb', [['simulate', '--case', 'case1'],
                                  ['launch', '--case', 'case1', '--no-record']])
@pytest.mark.parametrize('name, words', [
    ('notyaml.yaml', ['not valid YAML (line 1']),
    ('list.yaml', ['a list, not a mapping']),
    ('heavy.yaml', ["robot.m1 = 'heavy' is not a number"]),
    ('huge.yaml', ['robot.m1 = 1e+308 is outside the allowed 1e-06..1000']),
    ('section.yaml', ["section '/**' needs 'ros__parameters:'"]),
    ('unknown.yaml', ["unknown parameter 'robot.m9'"]),
    ('binary.yaml', ['not a text (UTF-8) file']),
    ('.', ['is a directory']),
    ('missing.yaml', ['No such file']),
    ('cases_as_params.yaml', ["no section the suite reads", "it has 'c1'"]),
])
def test_bad_parameters_files_are_refused_in_one_line(capsys, files, verb, name, words):
    refused(capsys, [*verb, '--params', str(files / name)], 'parameters file', *words)


def _node_file(tmp_path, node, body):
    path = tmp_path / f'{node}.yaml'
    path.write_text(f'{node}:\n  ros__parameters:\n' + ''.join(
        f'    {line}\n' for line in body.splitlines()))
    return path


@pytest.mark.parametrize('node, body, words', [
    # each of these started the other nodes, then the node failed: exit 1 on main
    ('pr_sim', 'sim:\n  dt_s: abc', ["pr_sim: sim.dt_s = 'abc' is a string", 'DOUBLE']),
    ('pr_sim', 'sim:\n  dt_s: 1', ['pr_sim: sim.dt_s = 1 is an integer', 'write 1.0']),
    ('pr_sim', 'sim:\n  x0: [1.0e300, 0.0, 0.0, 0.0]',
     ['pr_sim: sim.x0[0] (q1) = 1e+300 m is outside the allowed -1000..1000 m']),
    ('pr_sim', 'spin:\n  executor: fast', ["spin.executor = 'fast' is not one of"]),
    ('pr_planner', 'node:\n  max_queue: -3',
     ['pr_planner: node.max_queue = -3 is outside the allowed 1..100000']),
    ('pr_controller', 'robot:\n  m1: heavy', ["pr_controller: robot.m1 = 'heavy' is a string"]),
    ('pr_controller', 'node:\n  joint_state_timeout_s: -1.0',
     ['pr_controller: node.joint_state_timeout_s = -1.0 is outside']),
    ('pr_record', 'chunk_size: big', ["pr_record: chunk_size = 'big' is a string", 'INTEGER']),
])
def test_launch_refuses_a_bad_node_section_before_any_process_starts(capsys, tmp_path, node,
                                                                    body, words):
    """Issue 16.5: one rule for launch's --params, node sections included: exit 2, one line
    naming the file, the node, the key and what is allowed (no process is started: the check
    runs before the graph; a started node would have made this test take seconds)."""
    path = _node_file(tmp_path, node, body)
    record = [] if node != 'pr_record' else ['--record', str(tmp_path / 'bag')]
    refused(capsys, ['launch', '--case', 'case1', *(record or ['--no-record']),
                     '--params', str(path)], f'bad parameters file {path}', *words)
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('name, words', [
    ('pow.yaml', ["'9**9**9' overflows"]),
    ('cases_list.yaml', ['a list, not a mapping of cases']),
    ('short.yaml', ['x0 must be a list of 4 numbers']),
    ('far.yaml', ['case c: target q1 300', 'limits.q1_min']),
    ('.', ['is a directory']),
    ('missing.yaml', ['No such file']),
])
def test_bad_cases_files_are_refused_in_one_line(capsys, files, name, words):
    refused(capsys, ['simulate', '--cases', str(files / name), '--case', 'c'], *words)
    refused(capsys, ['launch', '--cases-file', str(files / name), '--case', 'c',
                     '--no-record'], *words)   # sweep's name for it, also here
    refused(capsys, ['sweep', '--cases-file', str(files / name), '--cases', 'c'], *words)


def test_sweep_refuses_a_parameters_file_the_suite_does_not_read(capsys, files):
    refused(capsys, ['sweep', '--cases', 'case1', '--params-file',
                     str(files / 'cases_as_params.yaml')], 'no section the suite reads')


def test_an_existing_output_file_is_refused_before_the_run_and_kept(capsys, tmp_path):
    """simulate --plot and sweep --out replaced an existing file without a word (a verb
    never destroys a file unless asked: --overwrite)."""
    kept = tmp_path / 'kept.png'
    kept.write_bytes(b'not to be lost')
    refused(capsys, ['simulate', *CASE, '--plot', str(kept)], '--plot', 'exists',
            '--overwrite')
    refused(capsys, ['sweep', '--cases', 'case1', '--seeds', '1', '--out', str(kept)],
            '--out', 'exists', '--overwrite')
    refused(capsys, ['sweep', '--cases', 'case1', '--out', str(tmp_path / 'no' / 'x.json')],
            '--out', 'no such directory')
    assert kept.read_bytes() == b'not to be lost'
    assert cli.main(['simulate', *CASE, '--plot', str(kept), '--overwrite']) == 0
    assert kept.read_bytes()[:4] == b'\x89PNG'   # replaced, as asked


def test_a_case_duration_outside_its_range_is_refused(capsys, files):
    refused(capsys, ['simulate', '--cases', str(files / 'final.yaml'), '--case', 'case1',
                     '--objective', 'min_effort'], 'case case1 duration (paper.final_s)')


def test_every_default_is_inside_its_range():
    # check_args skips values equal to the default: every default must be allowed
    parser = cli.build_parser()
    checked = 0
    stack = [parser]
    while stack:
        p = stack.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            name = getattr(action, 'bound', None)
            if name is not None and action.default is not None:
                for v in (action.default if isinstance(action.default, list)
                          else [action.default]):
                    assert inputs.bound(name).contains(v), (p.prog, action.dest, v)
                    checked += 1
    assert checked >= 15


def test_every_ranged_option_documents_its_range():
    parser = cli.build_parser()
    for verb in ('simulate', 'launch', 'sweep', 'plan'):
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        text = sub.choices[verb].format_help()
        ranged = [a for a in sub.choices[verb]._actions if getattr(a, 'bound', None)]
        assert ranged, verb
        assert text.count('[allowed:') == len(ranged), verb
    assert '[allowed: 0..10000 s (controller.hold_s)]' in ' '.join(
        sub.choices['simulate'].format_help().split())


def test_negative_numbers_in_any_notation_are_values():
    parser = cli.build_parser()
    args = parser.parse_args(['simulate', '--x0', '-1e-1', '-.5', '-0', '-1E0', '--target',
                              '-inf', '-1.5e+0'])
    assert args.x0 == [-0.1, -0.5, 0.0, -1.0] and args.target == [float('-inf'), -1.5]
    assert parser.parse_args(['sweep', '--errors', '-1e-2', '-.05']).errors == [-0.01, -0.05]


def test_numbers_and_expressions_of_the_files():
    assert eval_number('-pi/4') == pytest.approx(-0.785398163)
    assert eval_number(7) == 7.0
    for bad in ['9**9**9', '10**500', 10 ** 500, '1e308*10', '1/0', '(-8)**0.5',
                '__import__("os")', 'x', '1+' * 200 + '1', True, float('nan'), '(' * 5000]:
        with pytest.raises(ValueError):
            eval_number(bad)
    assert set(load_cases()) >= {'case1', 'case2', 'case3'}
    assert load_section('pr_sim')['robot.m1'] == 1.0


def test_work_bound_message():
    with pytest.raises(inputs.UsageError, match='more than the 1,000,000 allowed'):
        inputs.check_steps(100.0, 1e-5, 'simulate')
    inputs.check_steps(86.0, 1e-3, 'simulate')

