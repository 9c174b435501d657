"""
Tests of ``pr-robot sweep --scheduler``: a sweep on a Dask ``LocalCluster`` (two worker
processes of one thread, on 127.0.0.1) gives the local run's records; the address, the
connection and the workers' environment fail in one line; Ctrl-C cancels the runs.
"""

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time

from distributed import Client, LocalCluster
from pr_robot_bringup.cli import main
from pr_robot_bringup.verb import sweep as sweep_verb
import pytest

#: One case, the paper mode, one error and one noise seed: three short runs.
SMALL = ['--cases', 'case1', '--modes', 'paper', '--params', 'm2', '--errors', '0.1',
         '--noise', '1e-3', '--seeds', '1', '--no-combined']


@pytest.fixture(scope='module')
def cluster():
    """A scheduler and two worker processes (one thread each) on loopback."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      scheduler_port=0, dashboard_address=':0',
                      silence_logs=logging.CRITICAL) as local:
        yield local.scheduler_address


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in text, text
    return lines[0]


def test_the_flags_default_to_the_local_pool():
    from pr_robot_bringup.cli import build_parser
    args = build_parser().parse_args(['sweep'])
    assert args.scheduler is None and args.workers is None and args.connect_timeout == 10.0


def test_scheduler_addresses_are_normalised_or_refused():
    norm = sweep_verb.scheduler_address
    assert norm('10.0.0.1') == 'tcp://10.0.0.1:8786'
    assert norm('tcp://host-a.lan:9000') == 'tcp://host-a.lan:9000'
    assert norm('TLS://[::1]:8786') == 'tls://[::1]:8786'
    for bad in ('', 'foo:bar:baz', 'http://h:1', 'h:notaport', 'h:70000', 'h:0', 'a b:1'):
        with pytest.raises(ValueError):
            norm(bad)


@pytest.mark.parametrize('argv, message', [
    (['--scheduler', 'foo:bar:baz'], 'malformed scheduler address'),
    (['--scheduler', 'http://127.0.0.1:1'], 'scheme must be tcp:// or tls://'),
    (['--scheduler', '127.0.0.1:1', '--workers', '2'], 'exclusive'),
    (['--scheduler', '127.0.0.1:1', '--connect-timeout', '0'], '--connect-timeout'),
    (['--params-file', '/nonexistent/pr_robot.yaml'], '--params-file'),
])
def test_bad_usage_exits_2_with_argparse_message(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['sweep', *SMALL, *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err.strip().splitlines()[-1] and 'Traceback' not in err


def test_unreachable_scheduler_is_one_line_and_bounded(capsys):
    start = time.monotonic()
    rc = main(['sweep', *SMALL, '--scheduler', f'127.0.0.1:{free_port()}',
               '--connect-timeout', '1'])
    assert rc == 1 and time.monotonic() - start < 10.0
    assert one_line(capsys.readouterr().err).startswith(
        'pr-robot sweep: cannot reach a Dask scheduler at tcp://127.0.0.1:')


def test_a_server_that_is_no_scheduler_is_one_line(capsys):
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen()

    def answer():
        with server:
            conn, _ = server.accept()
            with conn:
                conn.sendall(b'HTTP/1.0 200 OK\r\n\r\nhello')
                time.sleep(3.0)
    threading.Thread(target=answer, daemon=True).start()
    rc = main(['sweep', *SMALL, '--connect-timeout', '2',
               '--scheduler', f'127.0.0.1:{server.getsockname()[1]}'])
    assert rc == 1
    assert 'does not answer as a Dask scheduler' in one_line(capsys.readouterr().err)


def test_a_scheduler_without_workers_is_one_line(capsys):
    with LocalCluster(n_workers=0, processes=False, protocol='tcp://', host='127.0.0.1',
                      scheduler_port=0, dashboard_address=':0',
                      silence_logs=logging.CRITICAL) as empty:
        rc = main(['sweep', *SMALL, '--scheduler', empty.scheduler_address,
                   '--connect-timeout', '1'])
    assert rc == 1
    assert 'no worker joined the scheduler' in one_line(capsys.readouterr().err)


def test_the_cluster_gives_the_local_records(cluster, tmp_path, capsys):
    """Same runs, every JSON value equal; --jsonl streams them all, --out keeps job order."""
    local = sweep_verb.sweep(['case1'], ['m2'], [0.1], 1e-3, 1, ['paper'], 1e-3, 0.0, 1)
    capsys.readouterr()
    out = tmp_path / 'cluster.json'
    rc = main(['sweep', *SMALL, '--scheduler', cluster, '--jsonl', '--out', str(out)])
    captured = capsys.readouterr()
    streamed = [json.loads(line) for line in captured.out.splitlines()]
    records = json.loads(out.read_text())
    local = json.loads(json.dumps(local))      # the JSON values, as --out writes them
    assert [(r['label'], r['noise_seed']) for r in local] == [
        ('nominal', 0), ('m2 +10 %', 0), ('noise 0.001', 0)]
    assert records == local                    # every key, every value, in job order
    # exit 1 when a run missed its tolerance (with the 2 N bound the paper mode misses m2 +10 %)
    assert rc == (0 if all(r['success'] for r in local) else 1)
    assert sorted(map(json.dumps, streamed)) == sorted(map(json.dumps, local))
    from pr_robot_bringup.verb.sweep import missed_line
    missed = [f'pr-robot sweep: {missed_line(local)}'] if missed_line(local) else []
    assert captured.err.splitlines() == [f'pr-robot sweep: {k}/3 runs done'
                                         for k in (1, 2, 3)] + missed


def test_a_worker_with_other_source_stops_the_sweep(cluster, monkeypatch, capsys):
    # this process hashes one package less than the workers: their source "differs"
    sweep_verb.process_environment.cache_clear()
    monkeypatch.setattr(sweep_verb, 'SUITE_PACKAGES', ('pr_robot_model',))
    try:
        rc = main(['sweep', *SMALL, '--scheduler', cluster])
    finally:
        sweep_verb.process_environment.cache_clear()
    assert rc == 1
    line = one_line(capsys.readouterr().err)
    assert 'differs from this machine: pr_robot source' in line and 'make setup' in line


class FakeClient:
    """What _check_workers asks of a Client: the scheduler's and the workers' environment."""

    def __init__(self, scheduler, workers):
        self.scheduler, self.workers = scheduler, workers

    def run_on_scheduler(self, function):
        if isinstance(self.scheduler, BaseException):
            raise self.scheduler
        return self.scheduler

    def run(self, function, on_error):
        assert on_error == 'return'
        return self.workers


def test_the_scheduler_and_each_worker_are_checked(capsys):
    here = sweep_verb.process_environment()
    older = {**here, 'software': {**here['software'], 'numba': '0.1'}}
    check = sweep_verb._check_workers
    with pytest.raises(sweep_verb.SweepError, match='the scheduler cannot run the suite'):
        check(FakeClient(ImportError('no pr_robot_bringup'), {}), here)
    with pytest.raises(sweep_verb.SweepError, match=r'the scheduler differs .*numba 0\.1'):
        check(FakeClient(older, {}), here)
    with pytest.raises(sweep_verb.SweepError, match='worker tcp://w:1 cannot run the suite'):
        check(FakeClient(here, {'tcp://w:1': ImportError('no pr_robot_bringup')}), here)
    with pytest.raises(sweep_verb.SweepError, match=r'worker tcp://w:2 differs .*numba 0\.1'):
        check(FakeClient(here, {'tcp://w:1': here, 'tcp://w:2': older}), here)
    check(FakeClient(here, {'tcp://w:1': here}), here)
    assert capsys.readouterr().err == ''
    check(FakeClient(here, {'tcp://w:1': {**here, 'cpu': 'other-cpu'}}), here)
    assert 'note: workers on other CPUs (other-cpu' in one_line(capsys.readouterr().err)


def test_a_run_on_a_worker_of_other_software_refuses(monkeypatch):
    job = sweep_verb.make_jobs(['case1'], [], [], 0.0, 1, ['paper'], 1e-3, 0.0)[0]
    other = {**sweep_verb.process_environment()['software'], 'numpy': '0.0'}
    monkeypatch.setattr(sweep_verb, 'run_one', lambda job: pytest.fail('ran'))
    with pytest.raises(sweep_verb.SweepError,
                       match=r'differs from the client: numpy .* \(client 0\.0\)'):
        sweep_verb.run_remote(job, sweep_verb.config_texts(None), other)


def test_the_client_parameters_travel_with_the_runs(tmp_path, monkeypatch):
    params = tmp_path / 'mine.yaml'
    params.write_text('# my parameters\n' + sweep_verb.config_texts(None)['pr_robot.yaml'])
    texts = sweep_verb.config_texts(str(params))
    assert texts['pr_robot.yaml'].startswith('# my parameters') and 'case1' in texts['cases.yaml']
    seen = {}

    def fake_run_one(job):
        for key in ('params_file', 'cases_file'):
            with open(job[key], encoding='utf-8') as stream:
                seen[key] = stream.read()
        return {'ok': True}
    monkeypatch.setattr(sweep_verb, 'run_one', fake_run_one)
    job = sweep_verb.make_jobs(['case1'], [], [], 0.0, 1, ['paper'], 1e-3, 0.0,
                               params_file='/elsewhere/on/the/client.yaml')[0]
    assert sweep_verb.run_remote(job, texts, sweep_verb.process_environment()['software']) == {
        'ok': True}
    assert seen == {'params_file': texts['pr_robot.yaml'], 'cases_file': texts['cases.yaml']}


def test_ctrl_c_cancels_the_runs_in_one_line(cluster):
    cmd = [sys.executable, '-m', 'pr_robot_bringup.cli', 'sweep', '--cases', 'case1', 'case2',
           '--modes', 'paper', '--params', 'm2', '--errors', '0.1', '--noise', '1e-3',
           '--seeds', '2', '--scheduler', cluster, '--jsonl']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy(), preexec_fn=lambda: signal.signal(
                                signal.SIGINT, signal.SIG_DFL))
    try:
        first = proc.stderr.readline()
        assert first == 'pr-robot sweep: 1/12 runs done\n'
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    assert one_line(err).startswith('pr-robot sweep: interrupted after ')
    assert 1 <= len(out.splitlines()) < 12
    with Client(cluster, set_as_default=False, timeout=10) as client:
        deadline = time.monotonic() + 20.0
        while client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)):
            assert time.monotonic() < deadline, 'the sweep left tasks on the scheduler'
            time.sleep(0.2)
