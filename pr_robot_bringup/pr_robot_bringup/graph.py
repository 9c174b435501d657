"""
The launcher's process graph: which console script each node is, how it is found (like
``ros2 run``), the run's parameters file, and starting and ending the processes by PID.
"""

from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
from typing import Any, Optional

#: (package, console script, node name) of the graph's processes.
NODES = {'sim': ('pr_robot_sim', 'pr_sim'), 'planner': ('pr_robot_planner', 'pr_planner'),
         'controller': ('pr_robot_control', 'pr_controller'),
         'record': ('pr_robot_bag', 'pr_record'),
         'container': ('pr_robot_bringup', 'pr_container')}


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


def node_command(package: str, executable: str) -> Optional[list[str]]:
    """
    Return the command that starts ``executable`` of ``package`` (:func:`find_executable`).

    The container (``pr_container``, added with issue 15) is also started as
    ``python -m pr_robot_bringup.container`` when its console script is not installed yet (a
    venv set up before it existed); None when neither is possible.
    """
    path = find_executable(package, executable)
    if path is not None:
        return [str(path)]
    if (package, executable) == NODES['container']:
        return [sys.executable, '-m', 'pr_robot_bringup.container']
    return None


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


#: Where each launched node's ``PARAMETER_SCHEMAS`` are (the (prefix, dataclass) pairs it
#: declares); imported only to check a given parameters file (they import rclpy and more).
NODE_SCHEMAS = {'pr_planner': 'pr_robot_planner.planner_node',
                'pr_sim': 'pr_robot_sim.sim_node',
                'pr_controller': 'pr_robot_control.controller_node',
                'pr_record': 'pr_robot_bag.recorder_node'}

#: The ROS type each declared default has, as ROS names it (no implicit conversions: an
#: integer for a DOUBLE parameter is refused at start, as ``sim.dt_s: 1`` was).
_ROS_KINDS = ((bool, 'BOOL', 'true or false'), (int, 'INTEGER', 'an integer'),
              (float, 'DOUBLE', 'a number with a decimal point'), (str, 'STRING', 'a string'))


def _ros_kind(value: Any) -> tuple[str, str]:
    for kind, name, words in _ROS_KINDS:   # bool before int: True is an int in Python
        if isinstance(value, kind):
            return name, words
    return 'OTHER', 'a value'


def _is_number(value: Any) -> bool:
    """A float, or a string ROS's parser reads as one ('1e9': a string to PyYAML)."""
    if isinstance(value, float):
        return True
    if isinstance(value, str):
        try:
            float(value)
            return True
        except ValueError:
            return False
    return False


def _ros_type_problem(key: str, value: Any, default: Any) -> str:
    """'' when ROS takes ``value`` (PyYAML's reading of the file) for a parameter declared
    with ``default``, else one phrase saying why not."""
    if isinstance(default, tuple):
        if not isinstance(value, list):
            return f'{key} = {value!r} is not a list'
        want = _ros_kind(default[0] if default else 0.0)
        if any(_ros_kind(v)[0] != want[0] and not (want[0] == 'DOUBLE' and _is_number(v))
               for v in value):
            return f'{key} = {value!r}: every element must be {want[1]} (ROS type {want[0]}_ARRAY)'
        return ''
    want, got = _ros_kind(default), _ros_kind(value)
    if want[0] == 'DOUBLE' and _is_number(value):
        return ''
    if want[0] != got[0]:
        hint = f' (write {value!r}.0)' if want[0] == 'DOUBLE' and got[0] == 'INTEGER' else ''
        return (f'{key} = {value!r} is {got[1]}, the parameter is {want[1]} '
                f'(ROS type {want[0]}){hint}')
    return ''


def check_node_sections(params_file: Optional[str], nodes) -> None:
    """
    ``ValueError`` (one line: the node, the key, the value, what is allowed) for the first value
    of ``params_file`` that a node of ``nodes`` would refuse at start: another ROS type than
    the declared one, outside the schema's range, choices or element ranges. What the nodes
    will read is checked the way they read it (``load_section`` of each node, old keys mapped,
    the node's ``PARAMETER_SCHEMAS``), so ``pr-robot launch`` refuses it before any process
    starts (exit 2) instead of a node failing after the others started (issue 16.5). Keys no
    schema declares are left alone (ROS ignores them). Nothing to check without a file: the
    shipped one is the schemas' own.
    """
    if params_file is None:
        return
    from dataclasses import MISSING, fields
    import importlib

    from pr_robot_model.params import from_section, load_section
    for node in nodes:
        section = load_section(node, params_file)
        for prefix, cls in importlib.import_module(NODE_SCHEMAS[node]).PARAMETER_SCHEMAS:
            given, checked = {}, False
            for f in fields(cls):
                key = f'{prefix}.{f.name}' if prefix else f.name
                checked |= any(m in f.metadata for m in ('range', 'choices', 'element_ranges'))
                if key not in section:
                    continue
                default = f.default if f.default is not MISSING else f.default_factory()
                why = _ros_type_problem(key, section[key], default)
                if why:
                    raise ValueError(f'{node}: {why}')
                value = section[key]
                if isinstance(default, tuple) and default and isinstance(default[0], float):
                    value = [float(v) for v in value]   # '1e300' is a DOUBLE to ROS
                given[f'{prefix or "_"}.{f.name}'] = value
            if checked:
                try:
                    from_section(cls, given, prefix or '_')
                except ValueError as exc:
                    raise ValueError(f'{node}: {exc}') from None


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
        self._interrupted: set[str] = set()
        #: s the recorder may take to end after SIGINT (it writes what is still queued)
        self.record_grace_s = 10.0

    def start(self, name: str, package: str, exe: str, ros_args: list[str],
              node_args: tuple[str, ...] = ()) -> None:
        """Start ``exe`` of ``package`` as ``name`` (log ``<name>.log``): ``node_args``
        (e.g. the container's node names), then ``--ros-args`` and ``ros_args``."""
        command = node_command(package, exe)
        if command is None:
            raise RuntimeError(f'{exe} of {package} is not installed')
        log = open(self.log_dir / f'{name}.log', 'wb')
        # own session: a terminal's Ctrl-C reaches the launcher only, which stops the nodes in
        # order (the recorder last); parent-death signal: a launcher killed outright still
        # takes its nodes with it (SIGTERM: each node shuts down cleanly, the bag is finished)
        proc = subprocess.Popen([*command, *node_args, '--ros-args', *ros_args],
                                stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=_die_with_parent(os.getpid()))
        log.close()
        self.procs.append((name, proc))

    def dead(self) -> list[str]:
        return [f'{name} (exit {p.returncode})' for name, p in self.procs
                if p.poll() is not None]

    def interrupt_nodes(self) -> None:
        """SIGINT every process but the recorder, without waiting: they shut down while the
        launcher builds its summary (:meth:`stop_all` then waits for them, the recorder last)."""
        for name, proc in self.procs:
            if name != 'record' and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                self._interrupted.add(name)

    def stop_all(self, grace_s: float = 10.0) -> dict[str, int]:
        """End every process by PID: SIGINT (the recorder last, so it sees everything), then
        SIGKILL for any still running after ``grace_s``; return name -> exit code."""
        codes = {}
        nodes = [np for np in self.procs if np[0] != 'record']
        record = [np for np in self.procs if np[0] == 'record']
        for batch, grace in ((nodes, grace_s), (record, max(grace_s, self.record_grace_s))):
            for name, proc in batch:
                if proc.poll() is None and name not in self._interrupted:
                    proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + grace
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


#: The log line with which each node says it is ready (its first line for pr_sim).
READY_LINES = {'pr_sim': ' at dt=', 'pr_controller': 'controller ready',
               'pr_planner': 'plan_move ready', 'pr_record': 'recording to '}
_LOG_LINE = re.compile(r'^\[\w+\] \[(\d+\.\d+)\] \[(?:[\w.]*\.)?(pr_\w+)\]: (.*)$', re.M)
_WARM_UP = re.compile(r'warm-up plan took ([\d.]+) s')


def _marked_lines(paths, marker: str):
    """``(stamp s, words)`` of every log line in ``paths`` whose message starts with
    ``marker`` (the words after it); a log not written yet is skipped."""
    for path in paths:
        try:
            text = Path(path).read_text(errors='replace')
        except OSError:
            continue
        for stamp, _, message in _LOG_LINE.findall(text):
            if message.startswith(marker):
                yield float(stamp), message[len(marker):].split()


def logged_topics(log_path: Path, marker: str) -> set[str]:
    """Topics named in the log lines of ``log_path`` whose message starts with ``marker``
    (``pr_record``'s ``matched publishers: /a /b``); empty if there is no log yet."""
    return {topic for _, words in _marked_lines([log_path], marker) for topic in words}


def logged_counts(log_dir: Path, marker: str) -> dict[str, int]:
    """``{topic: n}`` from the latest log line per topic, over every ``*.log`` of ``log_dir``,
    whose message starts with ``marker`` and names ``topic=n`` pairs (the nodes'
    ``subscribers matched: /joint_states=3 ...``)."""
    latest: dict[str, tuple[float, int]] = {}
    for stamp, words in _marked_lines(sorted(Path(log_dir).glob('*.log')), marker):
        for pair in words:
            topic, sep, n = pair.rpartition('=')
            if sep and n.isdigit() and stamp >= latest.get(topic, (-1.0, 0))[0]:
                latest[topic] = (stamp, int(n))
    return {topic: n for topic, (_, n) in latest.items()}


def ready_times(log_dir: Path, epoch0: float) -> dict[str, Any]:
    """
    When each node of a launch said it was ready, in s after ``epoch0`` (``time.time()``).

    Read from the nodes' logs (rclpy stamps every line with the wall clock): ``{node: s}`` for
    the nodes of :data:`READY_LINES` (the latest of a node's namespaced copies), and
    ``planner_warmup_s``, the planner's own figure for its warm-up plan (numba kernels loaded
    or compiled). A node that never said so is missing.
    """
    out: dict[str, Any] = {}
    for path in sorted(Path(log_dir).glob('*.log')):
        text = path.read_text(errors='replace')
        for stamp, node, message in _LOG_LINE.findall(text):
            marker = READY_LINES.get(node)
            if marker is not None and marker in message:
                out[node] = max(out.get(node, -1e9), float(stamp) - epoch0)
            warm = _WARM_UP.search(message)
            if node == 'pr_planner' and warm:
                out['planner_warmup_s'] = max(out.get('planner_warmup_s', 0.0),
                                              float(warm[1]))
    return out
