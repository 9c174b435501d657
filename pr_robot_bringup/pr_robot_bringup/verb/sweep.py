"""
``pr-robot sweep``: robustness of the two modes against plant-model error and noise (issue 7).

Runs the offline move (:func:`pr_robot_control.offline.simulate`, force held every
``--control-period``) for every case × condition × mode, where the conditions are: the nominal
plant; each single parameter of ``--params`` scaled by 1 + each of ``--errors`` (the
controller and the planner keep the nominal model); σ = ``--noise`` on the measured q1, q2
for ``--seeds`` noise seeds; and (unless ``--no-combined``) each parameter error together
with that noise, for the same seeds. Prints one JSON object per run (``--jsonl``) or a table
of the final errors |q2 − q2_goal| (rad) and |q̇2| (rad/s) at tf, median and worst over the
seeds.

``--max-effort N`` is the runs' force bound (default: the config's ``limits.max_effort_n``,
shipped 2 N; 0 = none): the controller's saturation, the DE planner's ``max_effort`` and the
re-plan bound (``correction.max_effort``), in every mode.
``--latency S``: the corrected mode's run-ahead (``correction.latency_s``: a re-plan from the
state at t takes effect at t + S).

``--workers N`` runs the moves in N local processes. ``--scheduler ADDRESS`` runs them on a
Dask distributed cluster instead (``dask scheduler`` and ``dask worker ADDRESS`` on any
machines, docs/sweep.md): the same runs, the same records and, for the same seeds, the same
numbers (only the re-plans' measured wall and CPU times, :data:`TIMING_KEYS`, differ);
``--jsonl`` prints each run as it finishes, ``--out`` and the table keep the job order. The
scheduler and every worker need the suite's checkout and environment (``make setup``): before
it submits, the sweep compares their Python, packages and suite source with this machine's
and stops on a difference. This machine's parameter and case files travel with the runs.
``--connect-timeout S`` bounds the connection to the scheduler and the wait for a first
worker. The two flags are exclusive. Progress (runs done / total) goes to stderr.

Example::

    pr-robot sweep --cases case1 case2 --errors 0.05 0.1 --seeds 10 --workers 2 --out sweep.json
    pr-robot sweep --cases case1 case2 --errors 0.05 0.1 --seeds 10 --scheduler tcp://10.0.0.1:8786

Each record carries the verdict of the run as the controller node would give it (issue 13):
``success`` (true only when the move reached DONE with its errors at the end of the move
within the goal tolerances ``tolerance.*``), ``error_code`` / ``error_name`` /
``error_string`` and ``arrival`` (state, errors, tolerances at the end); the table's "done"
counts the runs that succeeded.

Exit 0 when every run arrived (success), 1 otherwise or when the cluster cannot run the sweep
(scheduler unreachable, no worker, the scheduler or a worker with other software, a run failed),
2 on bad usage (a malformed scheduler address included), 130 on Ctrl-C (pending runs cancelled,
no --out written).
"""

from __future__ import annotations

import argparse
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
import functools
import json
import math
import os
import re
import signal
import sys
from typing import Any, Callable, Optional

import numpy as np
from pr_robot_model.params import CORRECTION_MODES

from pr_robot_bringup.inputs import (
    UsageError,
    check_args,
    check_move,
    check_steps,
    ranged_options,
    slider_limits,
)

#: Record keys that measure the host (wall and CPU time of the re-plans): they differ between
#: two runs of the same job; every other value of a record is a function of the job alone.
TIMING_KEYS = ('replan_max_wall_s', 'replan_max_cpu_s', 'replan_median_wall_s')

#: Distributions whose versions every worker must share with this machine (with Python and the
#: suite's source, :func:`environment`).
ENV_DISTRIBUTIONS = ('numpy', 'scipy', 'numba', 'llvmlite', 'PyYAML', 'dask', 'distributed',
                     'cloudpickle', 'msgpack', 'tornado', 'toolz')

#: The suite's packages a run imports, whose source files :func:`environment` hashes.
SUITE_PACKAGES = ('pr_robot_model', 'pr_robot_planner', 'pr_robot_control', 'pr_robot_bringup')

#: The port of ``dask scheduler`` when an address names none.
DEFAULT_SCHEDULER_PORT = 8786

_ADDRESS = re.compile(r'(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?'
                      r'(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)(?::(?P<port>[0-9]+))?')


class SweepError(RuntimeError):
    """The cluster cannot run the sweep (its message is one line, for the CLI)."""


def register(subparsers: Any) -> None:
    """Add the ``sweep`` subcommand to the ``pr-robot`` parser."""
    parser = subparsers.add_parser(
        'sweep', help='robustness sweep: cases x model error x noise, paper vs corrected mode',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--cases', nargs='+', default=['case1', 'case2', 'case3'])
    parser.add_argument('--params', nargs='*', default=['m2', 'l2', 'J2'],
                        help='plant parameters to perturb one at a time')
    parser.add_argument('--errors', nargs='*', type=float, default=[0.05, 0.10],
                        help='relative errors (0.1 = +10 %%)')
    parser.add_argument('--noise', type=float, default=1e-3,
                        help='sigma (m, rad) of the position noise condition (0: none)')
    parser.add_argument('--seeds', type=int, default=10, help='noise seeds (default 10)')
    parser.add_argument('--modes', nargs='+', choices=CORRECTION_MODES,
                        default=list(CORRECTION_MODES))
    parser.add_argument('--control-period', type=float, default=1e-3, metavar='S',
                        help='force hold of every run (default 0.001 s)')
    parser.add_argument('--hold', type=float, default=0.0, metavar='S',
                        help='hold after tf (default 0: the errors are taken at tf)')
    parser.add_argument('--workers', type=int, default=None,
                        help='local processes (default 1; not with --scheduler)')
    parser.add_argument('--scheduler', metavar='ADDRESS', default=None,
                        help='run on the Dask distributed cluster of this scheduler '
                             f'([tcp://|tls://]host[:port], port {DEFAULT_SCHEDULER_PORT} '
                             'by default; docs/sweep.md)')
    parser.add_argument('--connect-timeout', type=float, default=10.0, metavar='S',
                        help='--scheduler: bound of the connection and of the wait for a '
                             'first worker (default 10)')
    parser.add_argument('--out', metavar='FILE.json', help='write all runs as a JSON list (an '
                        'existing file only with --overwrite; checked before the sweep runs)')
    parser.add_argument('--overwrite', action='store_true', help='--out may replace an existing '
                        'file')
    parser.add_argument('--jsonl', action='store_true', help='print one JSON line per run')
    parser.add_argument('--params-file', metavar='FILE', default=None,
                        help='parameters file (default: config/pr_robot.yaml)')
    parser.add_argument('--cases-file', metavar='FILE', default=None,
                        help='cases file (default: config/cases.yaml)')
    parser.add_argument('--no-combined', dest='combined', action='store_false',
                        help='no parameter-error x noise conditions')
    parser.add_argument('--max-effort', type=float, default=None, metavar='N',
                        help='force bound of the plans and re-plans (default: the config)')
    parser.add_argument('--latency', type=float, default=None, metavar='S',
                        help='corrected mode: re-plans take effect S s after their state '
                             '(default: correction.latency_s of the config)')
    ranged_options(parser, 'errors', 'noise', 'seeds', 'control_period', 'hold', 'workers',
                   'connect_timeout', 'latency')
    for action in parser._actions:   # noqa: SLF001 - 0 = no bound here, as in the config
        if action.dest == 'max_effort':
            action.bound = 'plan_max_effort'
    parser.set_defaults(func=run, parser=parser)


def conditions(params, errors, noise: float, seeds: int,
               combined: bool = False) -> list[dict[str, Any]]:
    """
    Return the list of conditions {'label', 'factors', 'noise', 'noise_seed'}.

    Nominal; each single error (no noise); the noise alone for each seed; with ``combined``
    each single error with the noise for each seed (label '<error> + noise <σ>').
    """
    out = [{'label': 'nominal', 'factors': {}, 'noise': 0.0, 'noise_seed': 0}]
    singles = [(f'{name} {err * 100:+g} %', {name: 1.0 + err})
               for name in params for err in errors]
    for label, factors in singles:
        out.append({'label': label, 'factors': factors, 'noise': 0.0, 'noise_seed': 0})
    if noise > 0.0:
        for seed in range(seeds):
            out.append({'label': f'noise {noise:g}', 'factors': {}, 'noise': noise,
                        'noise_seed': seed})
        if combined:
            for label, factors in singles:
                for seed in range(seeds):
                    out.append({'label': f'{label} + noise {noise:g}', 'factors': factors,
                                'noise': noise, 'noise_seed': seed})
    return out


def make_jobs(cases, params, errors, noise, seeds, modes, control_period, hold,
              params_file: Optional[str] = None, combined: bool = False,
              max_effort: Optional[float] = None,
              latency: Optional[float] = None,
              cases_file: Optional[str] = None) -> list[dict[str, Any]]:
    """Return the sweep's jobs (the inputs of :func:`run_one`), in the order of its records."""
    return [{'case': case, 'mode': mode, 'control_period': control_period, 'hold': hold,
             'params_file': params_file, 'max_effort': max_effort, 'latency': latency,
             **({'cases_file': cases_file} if cases_file else {}), **cond}
            for case in cases for cond in conditions(params, errors, noise, seeds, combined)
            for mode in modes]


def run_one(job: dict[str, Any]) -> dict[str, Any]:
    """Run one move of the sweep and return its record (plain JSON types)."""
    from dataclasses import replace

    from pr_robot_control.correction import load_correction
    from pr_robot_control.laws import load_gains
    from pr_robot_control.offline import simulate
    from pr_robot_model.params import load_cases, load_robot, load_tolerance
    from pr_robot_planner.de_planner import load_planner_params
    path = job.get('params_file')
    robot = load_robot(path)
    # a job names a case of the cases file, or carries its own start and target (a pair)
    case = job if 'x0' in job else load_cases(job.get('cases_file'))[job['case']]
    planner, correction = load_planner_params(path), load_correction(path)
    # a plan that does not depend on the machine's speed: DE ends by its own rules, not by
    # the wall-time budget (the suite's plans take well under 2 s unloaded)
    planner = replace(planner, time_budget_s=max(planner.time_budget_s, 60.0))
    gains = load_gains(path)
    if job.get('max_effort') is not None:   # the runs' one force bound, for every reader
        gains = replace(gains, max_effort=job['max_effort'])
        planner = replace(planner, max_effort=job['max_effort'])
        correction = replace(correction, max_effort=job['max_effort'])
    if job.get('latency') is not None:
        correction = replace(correction, latency_s=job['latency'])
    res = simulate(case['x0'], case['target'], robot, gains, planner, 0,
                   control_period=job['control_period'], hold_s=job['hold'], case=job['case'],
                   mode=job['mode'], correction=correction,
                   plant=robot.scaled(**job['factors']), noise_std=job['noise'],
                   noise_seed=job['noise_seed'], tolerance=load_tolerance(path))
    summary = res.summary()
    err = summary['final']['error']
    return {**{k: job[k] for k in ('case', 'mode', 'label', 'factors', 'noise', 'noise_seed')},
            'success': bool(res.success), 'reason': res.reason,
            'q2_error': None if err['q2'] is None else abs(err['q2']),
            'dq2': None if err['dq2'] is None else abs(err['dq2']),
            'q1_error': None if err['q1'] is None else abs(err['q1']),
            'stage2_max_force': summary['stage2']['max_abs_force'],
            'stage1_max_force': summary['stage1']['max_abs_force'],
            'peak_force_n': summary['peak_force_n'],
            'replan_median_wall_s': summary.get('correction', {}).get('median_wall_s'),
            'stage1_s': summary['stage1']['end_s'],
            'tf_s': summary['stage2']['end_s'],
            'replans': summary.get('correction', {}).get('replans', 0),
            'replan_max_wall_s': summary.get('correction', {}).get('max_wall_s'),
            'replan_max_cpu_s': max((r.cpu_s for _, r in res.replans), default=None),
            'replan_max_sims': max((r.simulations for _, r in res.replans), default=None),
            'replan_first_sims': res.replans[0][1].simulations if res.replans else None,
            'latency_s': job.get('latency'),
            # issue 13: the verdict, as the controller node gives it ('success' is true only
            # for SUCCESSFUL: DONE with the errors at the end of the move within tolerance.*)
            'error_code': summary['error_code'], 'error_name': summary['error_name'],
            'error_string': summary['error_string'], 'arrival': summary['arrival']}


def table(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Group records by (case, label, mode): median and worst |q2 error|, |q̇2| at tf, and
    'done', the runs that succeeded (arrived within tolerance: ``success``)."""
    groups: dict[tuple, list] = {}
    for rec in records:
        groups.setdefault((rec['case'], rec['label'], rec['mode']), []).append(rec)
    rows = []
    for (case, label, mode), recs in groups.items():
        q2 = [r['q2_error'] if r['q2_error'] is not None else math.inf for r in recs]
        dq2 = [r['dq2'] if r['dq2'] is not None else math.inf for r in recs]
        rows.append({'case': case, 'condition': label, 'mode': mode, 'runs': len(recs),
                     'done': sum(r['success'] for r in recs),
                     'q2_median': float(np.median(q2)), 'q2_worst': float(np.max(q2)),
                     'dq2_median': float(np.median(dq2)), 'dq2_worst': float(np.max(dq2))})
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """Return the rows as a markdown table."""
    lines = ['| case | condition | mode | done | median abs q2 err (rad) | worst | '
             'median abs dq2 (rad/s) | worst |', '|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f"| {r['case']} | {r['condition']} | {r['mode']} | {r['done']}/{r['runs']}"
                     f" | {r['q2_median']:.1e} | {r['q2_worst']:.1e} | {r['dq2_median']:.1e} | "
                     f"{r['dq2_worst']:.1e} |")
    return '\n'.join(lines)


def sweep(cases, params, errors, noise, seeds, modes, control_period, hold, workers,
          params_file: Optional[str] = None, on_record=None, combined: bool = False,
          max_effort: Optional[float] = None, latency: Optional[float] = None,
          scheduler: Optional[str] = None, connect_timeout: float = 10.0,
          on_progress: Optional[Callable[[int, int], None]] = None,
          cases_file: Optional[str] = None) -> list[dict[str, Any]]:
    """
    Run the whole sweep; return the records (in job order).

    ``on_record(record)`` is called as each run finishes (in job order locally, in completion
    order on a cluster), ``on_progress(done, total)`` after it. With ``scheduler`` (an address,
    :func:`scheduler_address`) the runs go to that Dask cluster and ``workers`` is unused;
    :class:`SweepError` when the cluster cannot run them.
    """
    jobs = make_jobs(cases, params, errors, noise, seeds, modes, control_period, hold,
                     params_file, combined, max_effort, latency, cases_file)
    return run_jobs(jobs, workers, on_record, scheduler, connect_timeout, on_progress)


def run_jobs(jobs: list[dict[str, Any]], workers: int, on_record=None,
             scheduler: Optional[str] = None, connect_timeout: float = 10.0,
             on_progress: Optional[Callable[[int, int], None]] = None) -> list[dict[str, Any]]:
    """
    Run the jobs of :func:`make_jobs` (or like them: a job with ``x0`` and ``target`` runs
    that move instead of a case; bench/robustness_bench.py) as :func:`sweep` does; return the
    records in job order.
    """
    records: list[Optional[dict[str, Any]]] = [None] * len(jobs)
    done = 0

    def finished(index: int, rec: dict[str, Any]) -> None:
        nonlocal done
        records[index] = rec
        done += 1
        if on_record:
            on_record(rec)
        if on_progress:
            on_progress(done, len(jobs))
    if scheduler is not None:
        _sweep_on_cluster(jobs, scheduler_address(scheduler), connect_timeout, finished)
    elif workers <= 1:
        for index, job in enumerate(jobs):
            finished(index, run_one(job))
    else:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
        try:
            for index, rec in enumerate(pool.map(run_one, jobs)):
                finished(index, rec)
        except BaseException:
            # Ctrl-C: drop the queued runs (the running ones end in their process), no wait
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
    return records


def _ignore_sigint() -> None:
    """Initializer of the local pool's processes: Ctrl-C is the parent's to handle."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def scheduler_address(address: str) -> str:
    """
    Return ``address`` as ``scheme://host:port`` (tcp by default, port 8786 by default).

    ``ValueError`` (one line) for a malformed address or a scheme other than tcp or tls.
    """
    match = _ADDRESS.fullmatch(address.strip())
    if match is None:
        raise ValueError(f'malformed scheduler address {address!r} '
                         '(expected [tcp://|tls://]host[:port])')
    scheme = (match['scheme'] or 'tcp').lower()
    if scheme not in ('tcp', 'tls'):
        raise ValueError(f'scheduler address {address!r}: scheme must be tcp:// or tls://')
    port = int(match['port']) if match['port'] else DEFAULT_SCHEDULER_PORT
    if not 1 <= port <= 65535:
        raise ValueError(f'scheduler address {address!r}: port must be 1..65535')
    return f'{scheme}://{match["host"]}:{port}'


def environment() -> dict[str, Any]:
    """
    Return this process's software, as the sweep compares it with each worker's.

    ``software``: Python's version, the versions of :data:`ENV_DISTRIBUTIONS` and a hash of
    the source of :data:`SUITE_PACKAGES` (every ``.py`` file, by relative path), which must be
    equal on every machine; ``cpu``: the host CPU as LLVM (numba) names it, compared only to
    warn (numba compiles for the host CPU).
    """
    import hashlib
    from importlib import metadata, util
    from pathlib import Path
    import platform
    digest = hashlib.sha256()
    for name in SUITE_PACKAGES:
        spec = util.find_spec(name)
        for root in sorted((spec.submodule_search_locations or []) if spec else []):
            for path in sorted(Path(root).rglob('*.py')):
                digest.update(f'{name}/{path.relative_to(root).as_posix()}\0'.encode())
                digest.update(path.read_bytes())
    software = {'python': platform.python_version(), 'pr_robot source': digest.hexdigest()[:12]}
    for dist in ENV_DISTRIBUTIONS:
        try:
            software[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            software[dist] = None
    try:
        import llvmlite.binding
        cpu = llvmlite.binding.get_host_cpu_name()
    except Exception:   # noqa: BLE001 - the CPU name is informative only
        cpu = platform.machine()
    return {'software': software, 'cpu': cpu}


@functools.lru_cache(maxsize=1)
def process_environment() -> dict[str, Any]:
    """
    Return :func:`environment` as at this process's first call.

    A long-lived worker runs the suite it imported then, whatever its checkout holds later:
    its answer stays that of its first sweep, so a changed checkout shows as a difference
    until the worker restarts.
    """
    return environment()


def differences(theirs: dict[str, Any], ours: dict[str, Any], here: str = 'here') -> str:
    """Return ``'numpy 2.4.5 (here 2.4.6), ...'``: the values of ``theirs`` that differ."""
    return ', '.join(f'{key} {theirs.get(key)} ({here} {value})' for key, value in ours.items()
                     if theirs.get(key) != value)


def run_remote(job: dict[str, Any], config: dict[str, str],
               expected: dict[str, Any]) -> dict[str, Any]:
    """
    Run one job on a Dask worker: check the worker's software, then :func:`run_one`.

    ``config`` holds the texts of the client's ``pr_robot.yaml`` (or ``--params-file``) and
    ``cases.yaml``; they are written to a temporary directory for the run, so a worker runs
    the client's parameters whatever its own checkout holds.
    """
    import os
    import tempfile
    here = process_environment()['software']
    if here != expected:
        try:
            from distributed import get_worker
            where = f'worker {get_worker().address}'
        except Exception:   # noqa: BLE001 - only names the worker in the message
            where = 'a worker'
        raise SweepError(f'{where} differs from the client: '
                         f'{differences(here, expected, "client")} '
                         '(restart the workers after changing their checkout)')
    with tempfile.TemporaryDirectory(prefix='pr_robot_sweep_') as tmp:
        paths = {}
        for name, text in config.items():
            paths[name] = os.path.join(tmp, name)
            with open(paths[name], 'w', encoding='utf-8') as stream:
                stream.write(text)
        return run_one({**job, 'params_file': paths['pr_robot.yaml'],
                        'cases_file': paths['cases.yaml']})


def config_texts(params_file: Optional[str],
                 cases_file: Optional[str] = None) -> dict[str, str]:
    """Return the texts of the parameters file (default ``pr_robot.yaml``) and the cases file
    (default ``cases.yaml``)."""
    from pr_robot_model.params import config_dir
    sources = {'pr_robot.yaml': params_file or config_dir() / 'pr_robot.yaml',
               'cases.yaml': cases_file or config_dir() / 'cases.yaml'}
    texts = {}
    for name, path in sources.items():
        with open(path, encoding='utf-8') as stream:
            texts[name] = stream.read()
    return texts


def _probe(address: str, timeout: float) -> None:
    """Ask ``address`` its identity within ``timeout`` s; :class:`SweepError` if no scheduler."""
    import asyncio

    from distributed.comm import connect
    phase = 'connect'

    async def identity() -> Any:
        nonlocal phase
        comm = await connect(address, timeout=timeout)
        phase = 'answer'
        try:
            await comm.write({'op': 'identity', 'reply': True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> Any:
        # connect's own timeout says 'unreachable'; this bound ends a mute server's handshake
        return await asyncio.wait_for(identity(), timeout + 1.0)
    try:
        ident = asyncio.run(bounded())
    except Exception as exc:   # noqa: BLE001 - any failure means: no scheduler there
        if phase == 'connect' and isinstance(exc, OSError):
            raise SweepError(f'cannot reach a Dask scheduler at {address} within '
                             f'{timeout:g} s ({_one_line(exc)})') from None
        raise SweepError(f'{address} does not answer as a Dask scheduler '
                         f'({type(exc).__name__})') from None
    kind = ident.get('type') if isinstance(ident, dict) else None
    if kind != 'Scheduler':
        raise SweepError(f'{address} is a Dask {kind or "server"}, not the scheduler')


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split())
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


def _sweep_on_cluster(jobs: list[dict[str, Any]], address: str, timeout: float,
                      finished: Callable[[int, dict[str, Any]], None]) -> None:
    """Run ``jobs`` on the Dask cluster at ``address``; ``finished(index, record)`` per run."""
    import uuid
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SweepError('--scheduler needs dask.distributed: install requirements.txt '
                         '(make setup)') from None
    _probe(address, timeout)
    expected = process_environment()
    config = config_texts(jobs[0].get('params_file') if jobs else None,
                          jobs[0].get('cases_file') if jobs else None)
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except Exception as exc:   # noqa: BLE001 - the scheduler went away after the probe
        raise SweepError(f'cannot connect to the scheduler at {address}: '
                         f'{_one_line(exc)}') from None
    futures: dict[Any, int] = {}
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except Exception:   # noqa: BLE001 - distributed's TimeoutError
            raise SweepError(f'no worker joined the scheduler at {address} within {timeout:g} s '
                             f'(start `dask worker {address}` on the worker machines)') from None
        _check_workers(client, expected)
        token = uuid.uuid4().hex[:8]
        futures = {client.submit(run_remote, job, config, expected['software'], pure=False,
                                 key=f'pr-robot-sweep-{token}-{index}'): index
                   for index, job in enumerate(jobs)}
        done = 0
        for future in as_completed(futures, loop=client.loop):
            index = futures[future]
            if future.status != 'finished':
                if client.status != 'running':
                    raise SweepError(f'lost the scheduler at {address} after {done}/{len(jobs)} '
                                     'runs')
                raise SweepError(f'run {_describe(jobs[index])} {_failure(future)}')
            finished(index, future.result())
            done += 1
    except BaseException:
        if futures:
            if isinstance(sys.exc_info()[1], KeyboardInterrupt):
                _ignore_sigint()   # a second Ctrl-C must not break the cancel
            try:
                client.cancel(list(futures), force=True)
            except Exception:   # noqa: BLE001 - the scheduler may be gone already
                pass
        raise
    finally:
        try:
            client.close(timeout=timeout)
        except Exception:   # noqa: BLE001 - closing a client of a dead scheduler
            pass


def _check_workers(client: Any, expected: dict[str, Any]) -> None:
    """
    :class:`SweepError` unless the software of the scheduler (which unpickles the tasks) and of
    every worker equals this machine's; a note on stderr when the workers' CPUs differ.
    """
    try:
        env = client.run_on_scheduler(process_environment)
    except Exception as exc:   # noqa: BLE001 - whatever the scheduler failed with
        raise SweepError(f'the scheduler cannot run the suite ({_one_line(exc)}): it unpickles '
                         'the runs, so it needs the checkout and `make setup` too '
                         '(docs/sweep.md)') from None
    if env['software'] != expected['software']:
        raise SweepError('the scheduler differs from this machine: '
                         f'{differences(env["software"], expected["software"])} (it needs the '
                         'same checkout and `make setup`; restart it after changing them)')
    answers = client.run(process_environment, on_error='return')
    for worker, env in sorted(answers.items()):
        if isinstance(env, BaseException):
            raise SweepError(f'worker {worker} cannot run the suite ({_one_line(env)}): every '
                             'worker needs the checkout and `make setup` (docs/sweep.md)')
        if env['software'] != expected['software']:
            raise SweepError(f'worker {worker} differs from this machine: '
                             f'{differences(env["software"], expected["software"])} '
                             '(every worker needs the same checkout and `make setup`; '
                             'restart the workers after changing it)')
    cpus = sorted({env['cpu'] for env in answers.values()} - {expected['cpu']})
    if cpus:
        sys.stderr.write(f'pr-robot sweep: note: workers on other CPUs ({", ".join(cpus)}; '
                         f'here {expected["cpu"]}): numbers may differ in the last digits\n')


def _quiet_distributed() -> None:
    """Silence distributed's log lines (reconnects, closed comms): the verb says what failed."""
    import logging
    try:
        import distributed  # noqa: F401 - its import configures the loggers to silence
    except ImportError:
        return
    for name in ['distributed', *logging.root.manager.loggerDict]:
        if name == 'distributed' or name.startswith('distributed.'):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def _describe(job: dict[str, Any]) -> str:
    return f"{job['case']} {job['mode']} '{job['label']}' seed {job['noise_seed']}"


def _failure(future: Any) -> str:
    if future.status == 'error':
        exc = future.exception()
        if isinstance(exc, SweepError):
            return f'stopped: {exc}'
        return f'failed on the cluster: {_one_line(exc)}'
    return f'was {future.status} by the cluster (scheduler or workers lost?)'


#: Most runs one sweep may have (``pr-robot sweep`` refuses more before starting).
MAX_RUNS = 100_000


def check_sweep_inputs(args: argparse.Namespace) -> None:
    """``ValueError`` (one line) for inputs the runs could not use: a bad parameters or cases
    file, an unknown case or plant parameter, a case outside the configured ranges, a plant
    error that scales a parameter outside its range, a run of too many steps."""
    from dataclasses import fields, replace

    from pr_robot_control.laws import load_gains
    from pr_robot_model.params import flat, from_section, load_cases, load_robot
    from pr_robot_planner.de_planner import load_planner_params

    from pr_robot_bringup.move_args import check_params_apply, params_error
    path = args.params_file
    try:
        check_params_apply(path)
        robot, gains = load_robot(path), load_gains(path)
        planner, limits = load_planner_params(path), slider_limits(path)
    except (ValueError, OSError) as exc:
        raise UsageError(f'--params-file: {params_error(path, exc)}') from None
    try:
        known = load_cases(args.cases_file)
    except OSError as exc:
        raise UsageError(f'--cases-file: cases file {args.cases_file}: '
                         f'{exc.strerror or exc}') from None
    for case in args.cases:
        if case not in known:
            raise UsageError(f'unknown case {case!r} (known: {", ".join(sorted(known))})')
        check_move(known[case]['x0'], known[case]['target'], limits, f'case {case}: ')
    names = {f.name for f in fields(robot)}
    for name in args.params:
        if name not in names:
            raise UsageError(f'--params {name!r}: not a plant parameter (one of '
                             f'{", ".join(sorted(names))})')
        for err in args.errors:
            scaled = replace(robot, **{name: getattr(robot, name) * (1.0 + err)})
            try:
                from_section(type(robot), flat(scaled, 'robot'), 'robot')
            except ValueError as exc:
                raise UsageError(f'--errors {err:g} on {name}: {exc}') from None
    latency = args.latency or 0.0
    check_steps(gains.stage1_timeout_s + latency + 2.0 * planner.w_max + args.hold,
                args.control_period, 'each run')


def run(args: argparse.Namespace) -> int:
    """Run the ``sweep`` subcommand; return the exit code."""
    parser = args.parser
    if args.scheduler is not None and args.workers is not None:
        parser.error('--scheduler and --workers are exclusive (the cluster runs as many runs '
                     'at once as its workers have threads)')
    workers = 1 if args.workers is None else args.workers
    check_args(parser, args)   # every numeric option inside its range (pr_robot_bringup.inputs)
    if args.scheduler is not None:
        try:
            scheduler_address(args.scheduler)
        except ValueError as exc:
            parser.error(str(exc))
    try:
        check_sweep_inputs(args)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    if args.out:
        from pr_robot_bag.outputs import check_output, OutputError
        try:   # before the sweep, not after minutes of runs
            check_output(args.out, overwrite=args.overwrite)
        except OutputError as exc:
            parser.error(f'--out {exc}')
        if not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
            parser.error(f'--out {args.out}: no such directory '
                         f'{os.path.dirname(args.out) or "."}')
    if args.scheduler is not None:
        _quiet_distributed()

    def emit(rec):
        if args.jsonl:
            sys.stdout.write(json.dumps(rec) + '\n')
            sys.stdout.flush()
    tty = sys.stderr.isatty()
    progress = {'done': 0}

    def report(done: int, total: int) -> None:
        progress['done'] = done
        end = '\r' if tty and done < total else '\n'
        sys.stderr.write(f'pr-robot sweep: {done}/{total} runs done{end}')
        sys.stderr.flush()
    total = len(make_jobs(args.cases, args.params, args.errors, args.noise, args.seeds,
                          args.modes, args.control_period, args.hold, combined=args.combined))
    if total > MAX_RUNS:
        parser.error(f'the sweep is {total:,} runs, more than the {MAX_RUNS:,} allowed (fewer '
                     '--seeds, --errors or --cases)')
    try:
        records = sweep(args.cases, args.params, args.errors, args.noise, args.seeds,
                        args.modes, args.control_period, args.hold, workers, args.params_file,
                        emit, combined=args.combined, max_effort=args.max_effort,
                        latency=args.latency, scheduler=args.scheduler,
                        connect_timeout=args.connect_timeout, on_progress=report,
                        cases_file=args.cases_file)
    except KeyboardInterrupt:
        sys.stderr.write(f'{chr(10) if tty and progress["done"] else ""}pr-robot sweep: '
                         f'interrupted after {progress["done"]}/{total} runs; the pending runs '
                         'are cancelled, no table or --out written\n')
        return 130
    except SweepError as exc:
        sys.stderr.write(f'{chr(10) if tty and progress["done"] else ""}'
                         f'pr-robot sweep: {exc}\n')
        return 1
    if args.out:
        from pr_robot_bag.outputs import atomic_file
        with atomic_file(args.out, overwrite=args.overwrite) as tmp:
            with open(tmp, 'w', encoding='utf-8') as stream:
                json.dump(records, stream, indent=1)
    if not args.jsonl:
        print(format_table(table(records)))
    line = missed_line(records)
    if line:
        sys.stderr.write(f'pr-robot sweep: {line}\n')
    return 1 if line else 0


def missed_line(records: list[dict[str, Any]]) -> str:
    """Why the sweep exits 1, on one line ('' when every run arrived): how many runs did
    not, by error name, e.g. ``2 of 8 runs did not arrive (2 GOAL_TOLERANCE_VIOLATED); exit 1``
    (the reasons are in --out / --jsonl)."""
    missed = [r for r in records if not r['success']]
    if not missed:
        return ''
    codes = Counter(r.get('error_name') or str(r.get('error_code')) for r in missed)
    return (f'{len(missed)} of {len(records)} runs did not arrive '
            f'({", ".join(f"{n} {c}" for c, n in codes.most_common())}); exit 1')
