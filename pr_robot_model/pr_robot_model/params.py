"""
Parameter schema and loader for the suite's one YAML file (``config/pr_robot.yaml``).

The file is a ROS 2 params file: a ``/**`` section with what every node shares (the robot)
and one ``<node_name>: ros__parameters:`` section per node. The offline core reads the very same
keys with :func:`load_section`, so the nodes and the library cannot disagree on a value.

One definition per value (issue 12): a value that several nodes or the offline core read has
one key and one schema here, in the shared ``/**`` section: the force bound
(:class:`ForceLimit`, ``limits.max_effort_n``), the stage-2 gains the controller runs and the
planner plans for (:class:`TrackingGains`, ``controller.p2`` / ``controller.d2``); the names
of the objectives and modes are the tuples below. Keys that one key replaced are still read
as aliases (:data:`ALIASES`, :func:`resolve_aliases`). No ROS import here.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field, fields
import math
import os
from pathlib import Path
from typing import Any

import yaml

CONFIG_ENV = 'PR_ROBOT_CONFIG_DIR'

#: What a move may minimise (``controller.objective``, ``node.objective`` of pr_planner,
#: ``pr-robot simulate/launch/plan --objective``): the paper's cost k of eq. (8) after stage 1,
#: or a direct move (no stage 1) of least duration / least effort.
OBJECTIVES = ('paper_k', 'min_time', 'min_effort')
#: The objectives planned by ``pr_robot_planner.direct_planner.plan_direct``.
DIRECT_OBJECTIVES = ('min_time', 'min_effort')
#: Stage 2 open loop as published, or re-planned from the measured state (``correction.mode``).
CORRECTION_MODES = ('paper', 'corrected')
#: How pr_sim and pr_controller step (``sim.mode``, ``node.mode``): one step per exchanged
#: message, or on a wall-clock period.
LOOP_MODES = ('lockstep', 'realtime')


def config_dir() -> Path:
    """
    Return the directory that holds ``pr_robot.yaml`` and ``cases.yaml``.

    Looked up in this order: ``$PR_ROBOT_CONFIG_DIR``; the repository's ``config/`` (an
    editable install or a source checkout); ``<prefix>/share/pr_robot_model/config`` (a colcon
    install, where this package's setup.py puts it; or a pip install).
    """
    env = os.environ.get(CONFIG_ENV)
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    repo = here.parents[2] / 'config'
    if (repo / 'pr_robot.yaml').is_file():
        return repo
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [
            os.sys.prefix]:
        cand = Path(prefix) / 'share' / 'pr_robot_model' / 'config'
        if prefix and (cand / 'pr_robot.yaml').is_file():
            return cand
    raise FileNotFoundError(
        f'no pr_robot.yaml found: set {CONFIG_ENV} to the directory that holds it')


def _flatten(prefix: str, tree: dict[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            _flatten(name, value, out)
        else:
            out[name] = value


def read_yaml(path: str | os.PathLike) -> Any:
    """``yaml.safe_load`` of a file ({} when empty), with libyaml's parser when PyYAML has it
    (the same documents, ~10x faster than the pure-Python one: the launcher reads the params
    file once per node section)."""
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    with open(path, encoding='utf-8') as stream:
        return yaml.load(stream, Loader=loader) or {}   # noqa: S506 (a safe loader)


def load_section(node_name: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Return the flattened ``ros__parameters`` of ``node_name`` merged over ``/**``.

    Keys are dotted as ROS flattens nested parameters (``robot.m1``). A missing node section
    is not an error: the node then runs on the shared section and its schema defaults. Old
    keys of the node (:data:`ALIASES`) come back as the key that replaced them
    (:func:`resolve_aliases`).
    """
    path = Path(path) if path is not None else config_dir() / 'pr_robot.yaml'
    doc = read_yaml(path)
    out: dict[str, Any] = {}
    for section in ('/**', node_name, '/' + node_name.lstrip('/')):
        params = (doc.get(section) or {}).get('ros__parameters') or {}
        _flatten('', params, out)
    return resolve_aliases(out, node_name)


_PI_NAMES = {'pi': math.pi}


def eval_number(value: Any) -> float:
    """Evaluate a YAML number or a small expression of ``pi`` (``-pi/4``, ``7*pi/6``)."""
    if isinstance(value, (int, float)):
        return float(value)
    tree = ast.parse(str(value), mode='eval')
    allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Load,
               ast.Add, ast.Sub, ast.Mult, ast.Div, ast.USub, ast.UAdd, ast.Pow)
    for node in ast.walk(tree):
        if not isinstance(node, allowed) or (isinstance(node, ast.Name)
                                             and node.id not in _PI_NAMES):
            raise ValueError(f'not a number or an expression of pi: {value!r}')
    return float(eval(compile(tree, '<number>', 'eval'), {'__builtins__': {}}, _PI_NAMES))


def load_cases(path: str | os.PathLike | None = None) -> dict[str, dict[str, Any]]:
    """Return ``{name: {'x0': [4 floats], 'target': [2 floats], 'paper': {...}}}``."""
    path = Path(path) if path is not None else config_dir() / 'cases.yaml'
    doc = read_yaml(path)
    cases = {}
    for name, case in doc.items():
        cases[name] = {
            'x0': [eval_number(v) for v in case['x0']],
            'target': [eval_number(v) for v in case['target']],
            'paper': {k: eval_number(v) for k, v in (case.get('paper') or {}).items()},
        }
    return cases


@dataclass(frozen=True)
class RobotParams:
    """
    Physical parameters of the planar PR robot (Table 2), SI units.

    The YAML keys are ``robot.<field>`` in the ``/**`` section of ``config/pr_robot.yaml``.
    """

    m1: float = field(default=1.0, metadata={'doc': 'kg, mass of the slider', 'range': (1e-6, 1e3)})
    m2: float = field(default=1.0, metadata={'doc': 'kg, mass of link 2', 'range': (1e-6, 1e3)})
    l2: float = field(default=0.5, metadata={'doc': 'm, joint to link-2 centre of mass',
                                             'range': (1e-6, 1e2)})
    J2: float = field(default=0.0833, metadata={'doc': 'kg m^2, link-2 inertia about its centre'
                                                ' of mass', 'range': (0.0, 1e3)})
    L1: float = field(default=1.0, metadata={'doc': 'm, link-1 length (drawing only)',
                                             'range': (0.0, 1e2)})
    L2: float = field(default=1.0, metadata={'doc': 'm, link-2 length (drawing only)',
                                             'range': (0.0, 1e2)})

    @property
    def passive_inertia(self) -> float:
        """m2·l2² + J2 in kg m², the inertia of link 2 about the revolute joint."""
        return self.m2 * self.l2 ** 2 + self.J2

    @property
    def coupling_gain(self) -> float:
        """m2·l2 / (m2·l2² + J2) in 1/m, the factor of eq. (2): q̈2 = gain·sin(q2)·q̈1."""
        return self.m2 * self.l2 / self.passive_inertia

    def scaled(self, **factors: float) -> 'RobotParams':
        """Return a copy with fields multiplied by ``factors`` (model-error studies)."""
        return RobotParams(**{f.name: getattr(self, f.name) * factors.get(f.name, 1.0)
                              for f in fields(self)})


def from_section(cls, section: dict[str, Any], prefix: str):
    """
    Build the frozen dataclass ``cls`` from the flattened ``section`` keys ``prefix.<field>``.

    Unknown keys under ``prefix`` raise ``ValueError``; values outside a field's
    ``metadata['range']`` or ``metadata['choices']`` raise ``ValueError``. Missing keys take
    the schema default. A field with ``metadata['value_of']`` (e.g. ``ControlGains.max_effort``:
    ``limits.max_effort_n``) carries a value defined elsewhere: it takes that key's value from
    ``section`` when its own key is not there.
    """
    names = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in section.items():
        if not key.startswith(prefix + '.'):
            continue
        name = key[len(prefix) + 1:]
        if name not in names:
            raise ValueError(f'unknown parameter {key!r} (known: {sorted(names)})')
        kwargs[name] = value
    for f in fields(cls):   # a field that carries a shared value takes it from its one key
        one = f.metadata.get('value_of')
        if one is not None and one in section and f.name not in kwargs:
            kwargs[f.name] = section[one]
    obj = cls(**kwargs)
    for f in fields(cls):
        lo_hi = f.metadata.get('range')
        value = getattr(obj, f.name)
        if lo_hi is not None and isinstance(value, (int, float)):
            if not (lo_hi[0] <= value <= lo_hi[1]) or not math.isfinite(value):
                raise ValueError(f'{prefix}.{f.name} = {value!r} outside {lo_hi}')
        choices = f.metadata.get('choices')
        if choices and value not in choices:
            raise ValueError(f'{prefix}.{f.name} = {value!r} is not one of {choices}')
    return obj


def load_robot(path: str | os.PathLike | None = None) -> RobotParams:
    """Return the robot parameters of ``config/pr_robot.yaml`` (``/**`` → ``robot.*``)."""
    return from_section(RobotParams, load_section('/**', path), 'robot')


# ----------------------------------------------------------------------- shared values (/**)
#: The key of the one force bound.
FORCE_KEY = 'limits.max_effort_n'


@dataclass(frozen=True)
class ForceLimit:
    """
    The actuator's force bound, one value for the whole suite; YAML key ``limits.max_effort_n``
    in the ``/**`` section (every node and the offline core read it).

    Readers: the controller's saturation of tau1 (``ControlGains.max_effort``), the paper
    planner's rejection of stronger plans (``PlannerParams.max_effort``), the stage-2 re-plans
    (``CorrectionParams.max_effort``), the direct planner's bound
    (``DirectParams.max_effort_n``), and the PlanOptions.max_effort_n a request may give (at
    most this; 0 = this). 0 = no bound, as in the paper; a min_time move then needs a request
    bound.
    """

    max_effort_n: float = field(default=0.0, metadata={
        'doc': 'N, bound on the actuator force |tau1|: the controller saturates at it, plans '
               'and re-plans keep their peak within it, a request may ask no more (its '
               'options.max_effort_n; 0 there = this); 0 = none (the paper has none)',
        'range': (0.0, 1e6)})


@dataclass(frozen=True)
class TrackingGains:
    """
    The stage-2 gains of eq. (21), the loop that executes every plan: the controller runs
    them and the planner plans for them. YAML keys ``controller.p2``, ``controller.d2`` in the
    ``/**`` section; the controller also sends them with every plan request (PlanOptions.p2/d2),
    so a plan is made for the gains that execute it even when the nodes' files differ.
    """

    p2: float = field(default=1.0, metadata={
        'doc': '1/s^2, stage-2 position gain P2 (eq. 21); the planner plans for it',
        'range': (1e-6, 1e4)})
    d2: float = field(default=1.8, metadata={
        'doc': '1/s, stage-2 velocity gain D2 (eq. 21); the planner plans for it',
        'range': (1e-6, 1e4)})


#: The section and key prefix of :class:`GoalTolerance` (the controller node's section; the
#: offline run reads the same keys).
TOLERANCE_SECTION = 'pr_controller'
TOLERANCE_PREFIX = 'tolerance'


@dataclass(frozen=True)
class GoalTolerance:
    """
    What counts as arrival: the largest final errors of a move that succeeds (issue 13).

    YAML keys ``tolerance.<field>`` in the ``pr_controller`` section; the controller node
    judges every MoveTo goal with them (a goal's ``goal_tolerance`` entries > 0 override them)
    and ``pr-robot simulate`` / ``sweep`` judge their offline runs with the very same keys and
    defaults. The errors judged are the move's final error [q1 - q1d, q2 - q2_goal, q1_dot,
    q2_dot] at its end (the end of the hold, the state the MoveTo result reports).
    """

    q1_m: float = field(default=1e-3, metadata={
        'doc': 'm, largest |q1 - q1_target| at the end of a successful move',
        'range': (0.0, 1e6)})
    q2_rad: float = field(default=1e-3, metadata={
        'doc': 'rad, largest |q2 - q2_goal| at the end of a successful move',
        'range': (0.0, 1e6)})
    dq1_mps: float = field(default=1e-3, metadata={
        'doc': 'm/s, largest |q1_dot| at the end of a successful move', 'range': (0.0, 1e6)})
    dq2_radps: float = field(default=1e-3, metadata={
        'doc': 'rad/s, largest |q2_dot| at the end of a successful move',
        'range': (0.0, 1e6)})

    def as_list(self) -> list[float]:
        """[q1 m, q2 rad, q1_dot m/s, q2_dot rad/s], the order of MoveTo's goal_tolerance."""
        return [self.q1_m, self.q2_rad, self.dq1_mps, self.dq2_radps]

    def overridden(self, per_goal) -> 'GoalTolerance':
        """
        Return these tolerances with the entries of ``per_goal`` (4 numbers, the MoveTo
        goal's ``goal_tolerance``) that are > 0 in their place (0 / negative = configured).
        ValueError for a NaN entry (+inf is allowed: that component is not judged).
        """
        values = [float(v) for v in per_goal]
        if len(values) != 4 or any(math.isnan(v) for v in values):
            raise ValueError(f'goal_tolerance needs 4 numbers (not NaN), got {values}')
        mine = self.as_list()
        return GoalTolerance(*[v if v > 0.0 else c for v, c in zip(values, mine)])


def load_tolerance(path: str | os.PathLike | None = None) -> GoalTolerance:
    """Return the goal tolerances of ``config/pr_robot.yaml`` (``pr_controller`` →
    ``tolerance.*``)."""
    return from_section(GoalTolerance, load_section(TOLERANCE_SECTION, path), TOLERANCE_PREFIX)


#: The fields of ``pr_robot_runtime.ros_io.SpinSettings`` (``spin.*``), which were ``sim.*``
#: on pr_sim and ``node.*`` on pr_controller before issue 12.
SPIN_FIELDS = ('executor', 'loop', 'busy_wait_s', 'rt_priority', 'cpu', 'lock_memory',
               'idle_poll')

#: Keys replaced by one key (issue 12), per node section: old key -> the key that holds the
#: value now. The old keys are still read; see :func:`resolve_aliases`.
ALIASES: dict[str, dict[str, str]] = {
    'pr_controller': {
        'controller.max_effort': FORCE_KEY,
        'correction.max_effort': FORCE_KEY,
        'node.stage1_timeout_s': 'controller.stage1_timeout_s',
        **{f'node.{name}': f'spin.{name}' for name in SPIN_FIELDS},
    },
    'pr_planner': {
        'planner.max_effort': FORCE_KEY,
        'direct.max_effort_n': FORCE_KEY,
        'direct.p2': 'controller.p2',
        'direct.d2': 'controller.d2',
    },
    'pr_sim': {f'sim.{name}': f'spin.{name}' for name in SPIN_FIELDS},
}


def _node_aliases(node_name: str) -> dict[str, str]:
    return ALIASES.get(node_name.strip('/').rsplit('/', 1)[-1], {})


def resolve_aliases(section: dict[str, Any], node_name: str) -> dict[str, Any]:
    """
    Return ``section`` (flattened keys of ``node_name``) with its old keys replaced.

    An old key counts when it is given with a value other than its one key's (the value in
    ``section``, if any) and, for the force bound, other than 0 (the old keys' 0 meant "none"
    or "the other key's", which is the one key's value now); it then sets its one key, for
    this node: ``pr_controller: controller: max_effort: 5.0`` saturates at 5 N whatever
    ``limits.max_effort_n`` says. Two old keys of one value given different values raise
    ``ValueError`` (say it once, with the one key). Old keys never remain in the result.
    """
    aliases = _node_aliases(node_name)
    if not any(key in aliases for key in section):
        return dict(section)
    out = {key: value for key, value in section.items() if key not in aliases}
    given: dict[str, tuple[str, Any]] = {}
    for old, new in aliases.items():
        if old not in section:
            continue
        value = section[old]
        if (new == FORCE_KEY and value == 0) or (new in section and value == section[new]):
            continue
        if new in given and given[new][1] != value:
            raise ValueError(
                f'{node_name}: {given[new][0]} = {given[new][1]!r} and {old} = {value!r} are '
                f'both {new} now (one value, issue 12): give {new} once')
        given[new] = (old, value)
    for new, (_, value) in given.items():
        out[new] = value
    return out


def declare_aliases(node, values: dict[str, Any]) -> dict[str, Any]:
    """
    ROS side of :func:`resolve_aliases`: declare the node's old keys, return ``values`` resolved.

    ``values`` holds what the node declared (its schemas' flattened keys, at least every one
    key of :data:`ALIASES` it reads, and the old keys a schema already declared, e.g.
    ``controller.max_effort`` of ``ControlGains``). The other old keys of the node (by its name)
    are declared here with their one key's value as default, so a params file or ``-p`` that
    still sets one is read; ``node`` needs only ``declare_parameter`` and ``get_name``.
    """
    name = node.get_name()
    values = dict(values)
    for old, new in _node_aliases(name).items():
        if old not in values and new in values:
            values[old] = node.declare_parameter(old, values[new]).value
    return resolve_aliases(values, name)


def flat(obj, prefix: str) -> dict[str, Any]:
    """Return the dataclass ``obj`` as flattened keys ``prefix.<field>`` (from_section's input)."""
    return {f'{prefix}.{f.name}': getattr(obj, f.name) for f in fields(obj)}
