"""
The launcher's process graph: which console script each node is, how it is found (like
``ros2 run``), the run's parameters file, and starting and ending the processes by PID.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, Optional

#: (package, console script, node name) of the graph's processes.
NODES = {'sim': ('pr_robot_sim', 'pr_sim'), 'planner': ('pr_robot_planner', 'pr_planner'),
         'controller': ('pr_robot_control', 'pr_controller'),
         'record': ('pr_robot_bag', 'pr_record')}


def find_executable(package: str, executable: str) -> Optional[Path]:
    """
    Return the console script ``executable`` of ``package``, or None.

    Looked up like ``ros2 run``: ``<prefix>/lib/<package>/<executable>`` for every prefix of
    ``AMENT_PREFIX_PATH`` (colcon installs), then the ``console_scripts`` entry points of the
    installed distribution ``package`` next to this interpreter (pip / venv installs).
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            cand = Path(prefix) / 'lib' / package / executable
            if cand.is_file() and os.access(cand, os.X_OK):
                return cand
    from importlib.metadata import PackageNotFoundError, distribution
    try:
        dist = distribution(package)
    except PackageNotFoundError:
        return None
    if executable not in {ep.name for ep in dist.entry_points if ep.group == 'console_scripts'}:
        return None
    cand = Path(sys.executable).parent / executable
    return cand if cand.is_file() else None


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def write_params(path: Path, params_file: Optional[str], per_node: dict[str, dict]) -> None:
    """
    Write the run's parameters file: every node's config section plus the run's values.

    Sections are keyed ``/**/<node>`` so they also reach namespaced nodes (``/r1/pr_sim``),
    which a plain ``pr_sim:`` key does not; the run's values are written into the same
    sections, because a node section beats a plain ``-p`` override.
    """
    from pr_robot_model.params import load_section
    import yaml
    doc = {}
    for node, values in per_node.items():
        flat = dict(load_section(node, params_file))
        flat.update(values)
        doc[f'/**/{node}'] = {'ros__parameters': _nest(flat)}
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')


#: prctl(2) option: the signal a process gets when its parent thread ends.
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int):
    """Return a ``preexec_fn`` that makes the child get SIGTERM when the launcher dies."""
    def set_parent_death_signal() -> None:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent_pid:   # the launcher died before prctl: do not start
            os._exit(1)
    return set_parent_death_signal


class Graph:
    """The launched processes: started with ``start``, ended by PID with ``stop_all``."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, package: str, exe: str, ros_args: list[str]) -> None:
        path = find_executable(package, exe)
        if path is None:
            raise RuntimeError(f'{exe} of {package} is not installed')
        log = open(self.log_dir / f'{name}.log', 'wb')
        # own session: a terminal's Ctrl-C reaches the launcher only, which stops the nodes in
        # order (the recorder last); parent-death signal: a launcher killed outright still
        # takes its nodes with it (SIGTERM: each node shuts down cleanly, the bag is finished)
        proc = subprocess.Popen([str(path), '--ros-args', *ros_args], stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=_die_with_parent(os.getpid()))
        log.close()
        self.procs.append((name, proc))

    def dead(self) -> list[str]:
        return [f'{name} (exit {p.returncode})' for name, p in self.procs
                if p.poll() is not None]

    def stop_all(self, grace_s: float = 10.0) -> dict[str, int]:
        """End every process by PID: SIGINT (the recorder last, so it sees everything), then
        SIGKILL for any still running after ``grace_s``; return name -> exit code."""
        codes = {}
        nodes = [np for np in self.procs if np[0] != 'record']
        record = [np for np in self.procs if np[0] == 'record']
        for batch in (nodes, record):
            for _, proc in batch:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + grace_s
            for name, proc in batch:
                try:
                    proc.wait(timeout=max(deadline - time.monotonic(), 0.1))
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                codes[name] = proc.returncode
        return codes

    def tail(self, lines: int = 12) -> str:
        out = []
        for name, _ in self.procs:
            text = (self.log_dir / f'{name}.log').read_text(errors='replace').splitlines()
            out.append(f'--- {name}:\n' + '\n'.join(text[-lines:]))
        return '\n'.join(out)
