"""Helpers for tests that run real ROS 2 graphs: domain isolation, waiting, child processes.

Used by ``tests/conftest.py`` (fixtures ``ros_domain_id``, ``ros_env``, ``ros_context``,
``processes``) and importable from any test module as ``import rosutil``. Nothing here imports
rclpy at module level, so unit tests that never touch ROS do not pay for it.

Rules every ROS test follows (see docs/design.md and the project notes):
- its graph lives in the session's own ``ROS_DOMAIN_ID`` with discovery on localhost only;
- it waits on conditions with deadlines (``spin_until``, ``wait_until``), never on bare sleeps;
- every process it starts is ended by PID (SIGINT, then SIGTERM, then SIGKILL).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time
from typing import Any, Optional

# Fast DDS accepts domain ids 0..232; 1..101 keeps clear of the default 0 and of the ids
# (`domain_coordinator`, port 32768 + id) that other ROS test runners on this machine reserve.
DOMAIN_ID_MIN = 1
DOMAIN_ID_MAX = 101
DOMAIN_LOCK_PORT_BASE = 32768  # same scheme as ROS's domain_coordinator: hold TCP port base + id

# Environment of every ROS process of a test run (the domain id is added per run).
ROS_ISOLATION_ENV = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
    'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
    'PYTHONUNBUFFERED': '1',
}
# Variables that would widen discovery or redirect it; removed from the test environment.
ROS_UNSET_ENV = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                 'FASTDDS_DEFAULT_PROFILES_FILE', 'ROS_DISCOVERY_SERVER')


def reserve_domain_id(pid: Optional[int] = None) -> tuple[int, socket.socket]:
    """Reserve a ROS domain id for this process; return ``(domain_id, lock_socket)``.

    The first candidate is derived from ``pid`` (default: this process's) so parallel runs start
    far apart; a candidate is taken only if TCP port ``32768 + id`` on 127.0.0.1 can be bound,
    the same lock ROS's ``domain_coordinator`` uses. Keep the socket open as long as the id is in
    use; closing it releases the id. Raises ``RuntimeError`` if all 101 ids are taken.
    """
    pid = os.getpid() if pid is None else pid
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    for k in range(span):
        domain_id = DOMAIN_ID_MIN + (pid + k) % span
        lock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            lock.bind(('127.0.0.1', DOMAIN_LOCK_PORT_BASE + domain_id))
        except OSError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f'no free ROS domain id in {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX}')


def isolated_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> dict[str, str]:
    """Environment for a ROS process of this run: ``base`` (default os.environ) + isolation."""
    env = dict(os.environ if base is None else base)
    for name in ROS_UNSET_ENV:
        env.pop(name, None)
    env.update(ROS_ISOLATION_ENV)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    return env


def apply_isolation(domain_id: int) -> None:
    """Put the isolation variables into ``os.environ`` (call before the first rclpy import)."""
    for name in ROS_UNSET_ENV:
        os.environ.pop(name, None)
    os.environ.update(ROS_ISOLATION_ENV)
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)


def wait_until(predicate: Callable[[], Any], timeout_s: float, poll_s: float = 0.02) -> bool:
    """Poll ``predicate`` until it is truthy or ``timeout_s`` (wall clock) passes; say which."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)


def process_state(pid: int) -> Optional[str]:
    """'R', 'S', 'Z', ... from ``/proc/<pid>/stat``, or None once the process is gone (reaped)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return None


def spin_until(executor: Any, predicate: Callable[[], Any], timeout_s: float,
               step_s: float = 0.05) -> bool:
    """Spin ``executor`` (an rclpy executor) until ``predicate()`` holds or ``timeout_s`` passes.

    Each turn runs at most one ready callback, waiting at most ``step_s`` s for one. Returns True
    if the predicate held before the deadline (checked once more at the deadline), else False.
    """
    deadline = time.monotonic() + timeout_s
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(step_s, remaining))
    return True


class ManagedProcess:
    """A child process started by ``ProcessGroup``: its Popen, its name and its output log file."""

    def __init__(self, name: str, popen: subprocess.Popen, log_path: Path):
        self.name = name
        self.popen = popen
        self.log_path = log_path

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> Optional[int]:
        return self.popen.poll()

    def output(self) -> str:
        """Everything the process wrote so far (stdout and stderr, interleaved)."""
        try:
            return self.log_path.read_text(encoding='utf-8', errors='replace')
        except FileNotFoundError:
            return ''

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        """Wait until ``text`` appears in the output (False on timeout or if the process ended)."""
        return wait_until(lambda: text in self.output() or self.poll() is not None,
                          timeout_s) and text in self.output()

    def __repr__(self) -> str:
        return f'ManagedProcess({self.name!r}, pid={self.pid}, returncode={self.poll()})'


class ProcessGroup:
    """Starts child processes with a given environment and always ends them by PID.

    Each child runs in its own session (process group id == its PID), so ending it also reaches
    anything it started. ``stop`` sends SIGINT to that group, then SIGTERM after ``sigint_s``,
    then SIGKILL after ``sigterm_s`` more; ``stop_all`` does this for every child still running,
    in reverse start order. Output goes to one log file per child under ``log_dir`` (pipes could
    fill up and block a chatty child).
    """

    def __init__(self, env: Mapping[str, str], log_dir: Path, sigint_s: float = 5.0,
                 sigterm_s: float = 3.0):
        self.env = dict(env)
        self.log_dir = Path(log_dir)
        self.sigint_s = sigint_s
        self.sigterm_s = sigterm_s
        self.children: list[ManagedProcess] = []

    def start(self, argv: Sequence[str], name: Optional[str] = None,
              env: Optional[Mapping[str, str]] = None, cwd: Optional[os.PathLike] = None
              ) -> ManagedProcess:
        """Start ``argv`` (``env`` entries override the group's environment)."""
        name = name or Path(argv[0]).name
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f'{len(self.children):02d}_{name}.log'
        child_env = dict(self.env)
        child_env.update(env or {})
        with open(log_path, 'wb') as log:
            popen = subprocess.Popen(list(argv), env=child_env, cwd=cwd, stdin=subprocess.DEVNULL,
                                     stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        proc = ManagedProcess(name, popen, log_path)
        self.children.append(proc)
        return proc

    def start_python(self, script: os.PathLike, *args: str, **kwargs: Any) -> ManagedProcess:
        """Start ``script`` with this interpreter (the venv's python)."""
        return self.start([sys.executable, str(script), *args],
                          name=kwargs.pop('name', Path(script).stem), **kwargs)

    def _signal(self, proc: ManagedProcess, sig: int) -> None:
        try:
            os.killpg(proc.pid, sig)  # the child's own process group: pgid == its PID
        except ProcessLookupError:
            pass
        except PermissionError:  # the child left its group: signal the PID alone
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, proc: ManagedProcess) -> int:
        """End ``proc`` (SIGINT, SIGTERM, SIGKILL with deadlines); return its exit code."""
        for sig, grace_s in ((signal.SIGINT, self.sigint_s), (signal.SIGTERM, self.sigterm_s),
                             (signal.SIGKILL, 10.0)):
            if proc.poll() is not None:
                break
            self._signal(proc, sig)
            try:
                proc.popen.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                continue
        return proc.popen.wait()

    def stop_all(self) -> dict[str, int]:
        """End every child still running (reverse start order); return name -> exit code."""
        codes = {}
        for proc in reversed(self.children):
            codes[f'{proc.name}[{proc.pid}]'] = self.stop(proc)
        return codes

    def describe(self) -> str:
        """The children's names, exit codes and last output lines, for assertion messages."""
        parts = []
        for proc in self.children:
            tail = '\n    '.join(proc.output().splitlines()[-15:])
            parts.append(f'{proc!r}:\n    {tail}')
        return '\n'.join(parts)


PR_ROBOT = str(Path(sys.executable).parent / 'pr-robot')


def run_pr_robot(argv: Sequence[str], env: Mapping[str, str], timeout_s: float):
    """Run ``pr-robot ARGV`` of this venv with ``env``; return the CompletedProcess (text)."""
    return subprocess.run([PR_ROBOT, *argv], env=env, capture_output=True, text=True,
                          timeout=timeout_s, stdin=subprocess.DEVNULL)


def json_out(run) -> Any:
    """The JSON document on a ``pr-robot ... --json`` run's stdout; a run that printed none
    fails the test with its exit code and the tail of its stderr (the launcher's reason)."""
    import json
    assert run.stdout.strip(), f'exit {run.returncode}, no JSON; stderr: {run.stderr[-3000:]}'
    return json.loads(run.stdout)


def json_numbers(a: Any, b: Any, path: str = ''):
    """Yield (path, a, b) for every number present in both JSON trees ``a`` and ``b``."""
    if isinstance(a, dict):
        for key in a:
            if key in b:
                yield from json_numbers(a[key], b[key], f'{path}.{key}')
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from json_numbers(x, y, f'{path}[{i}]')
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and b is not None:
        yield path, float(a), float(b)
