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
from dataclasses import MISSING, dataclass, field, fields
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


#: yaml.safe_load's loader, libyaml's C one where PyYAML was built with it.
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def _read_yaml(path: Path, what: str) -> Any:
    """Return the YAML document of ``path``; ValueError (one line) if it cannot be read."""
    try:
        with open(path, encoding='utf-8') as stream:
            # libyaml's parser when PyYAML has it: the same documents, ~10x faster than the
            # pure-Python one (the launcher reads the params file once per node section)
            return yaml.load(stream, Loader=_SAFE_LOADER)   # noqa: S506 (a safe loader)
    except FileNotFoundError:
        raise
    except IsADirectoryError:
        raise ValueError(f'{what} {path}: is a directory, not a YAML file') from None
    except OSError as exc:
        raise ValueError(f'{what} {path}: {exc.strerror or exc}') from None
    except UnicodeDecodeError:
        raise ValueError(f'{what} {path}: not a text (UTF-8) file') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        problem = getattr(exc, 'problem', None) or type(exc).__name__
        raise ValueError(f'{what} {path}: not valid YAML{where}: {problem}') from None


def _read_mapping(path: Path, what: str, of: str) -> dict:
    """:func:`_read_yaml`, which must be a mapping (an empty file is an empty one)."""
    doc = _read_yaml(path, what)
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ValueError(f'{what} {path}: a {type(doc).__name__}, not a mapping of {of}')
    return doc


def read_params_file(path: str | os.PathLike) -> dict:
    """The document of a ROS params file, a mapping; ``ValueError`` (one line naming the file)
    when it is not YAML or not a mapping, ``OSError`` when it cannot be read."""
    return _read_mapping(Path(path), 'parameters file', "node sections ('/**:', 'pr_sim:', "
                         "... each with 'ros__parameters:')")


def load_section(node_name: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Return the flattened ``ros__parameters`` of ``node_name`` merged over ``/**``.

    Keys are dotted as ROS flattens nested parameters (``robot.m1``). A missing node section
    is not an error: the node then runs on the shared section and its schema defaults. Old
    keys of the node (:data:`ALIASES`) come back as the key that replaced them
    (:func:`resolve_aliases`). A file that is not a params file (not YAML, not a mapping of
    sections with a ``ros__parameters`` mapping each) raises ``ValueError`` naming it.
    """
    path = Path(path) if path is not None else config_dir() / 'pr_robot.yaml'
    doc = read_params_file(path)
    out: dict[str, Any] = {}
    for section in ('/**', node_name, '/' + node_name.lstrip('/')):
        body = doc.get(section)
        if body is None:
            continue
        params = body.get('ros__parameters') if isinstance(body, dict) else None
        if params is None and isinstance(body, dict) and 'ros__parameters' not in body:
            continue
        if not isinstance(params, dict):
            raise ValueError(f'parameters file {path}: section {section!r} needs '
                             "'ros__parameters:' with a mapping of parameters")
        _flatten('', params, out)
    return resolve_aliases(out, node_name)


_PI_NAMES = {'pi': math.pi}


#: Longest expression :func:`eval_number` evaluates (characters).
MAX_EXPRESSION = 200

_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}


def _evaluate(node: ast.AST, text: str) -> float:
    """Float arithmetic over the parsed expression (so ``9**9**9`` overflows at once)."""
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, text)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id in _PI_NAMES:
        return _PI_NAMES[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _evaluate(node.operand, text)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        left, right = _evaluate(node.left, text), _evaluate(node.right, text)
        try:
            value = _BINARY[type(node.op)](left, right)
        except OverflowError:
            raise ValueError(f'{text!r} overflows (not a finite number)') from None
        except ZeroDivisionError:
            raise ValueError(f'{text!r} divides by zero') from None
        if isinstance(value, complex):
            raise ValueError(f'{text!r} is not a real number')
        return value
    raise ValueError(f'not a number or an expression of pi: {text!r}')


def _float(value: Any) -> float:
    """``float(value)``; an int beyond the float range gives inf (then refused as such)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


def eval_number(value: Any) -> float:
    """
    Evaluate a YAML number or a small expression of ``pi`` (``-pi/4``, ``7*pi/6``).

    Float arithmetic (``+ - * / **``, unary ``-``) on numbers and ``pi`` only, at most
    :data:`MAX_EXPRESSION` characters; anything else, or a result that is not finite (``1e308*10``,
    ``9**9**9``), raises ``ValueError``.
    """
    if isinstance(value, bool):
        raise ValueError(f'not a number: {value!r}')
    if isinstance(value, (int, float)):
        out = _float(value)
    else:
        text = str(value)
        if len(text) > MAX_EXPRESSION:
            raise ValueError(f'expression longer than {MAX_EXPRESSION} characters: '
                             f'{text[:40]!r}...')
        try:
            tree = ast.parse(text, mode='eval')
        except (SyntaxError, ValueError, RecursionError, MemoryError):
            raise ValueError(f'not a number or an expression of pi: {text!r}') from None
        out = _evaluate(tree, text)
    if not math.isfinite(out):
        raise ValueError(f'not a finite number: {_short(value)}')
    return out


def load_cases(path: str | os.PathLike | None = None) -> dict[str, dict[str, Any]]:
    """
    Return ``{name: {'x0': [4 floats], 'target': [2 floats], 'paper': {...}}}``.

    ``ValueError`` naming the file, the case and the entry for anything else (not YAML, not a
    mapping of cases, x0 not 4 numbers, target not 2, a value that is no finite number).
    """
    path = Path(path) if path is not None else config_dir() / 'cases.yaml'
    doc = _read_mapping(path, 'cases file', "cases ('case1: {x0: [...], target: [...]}')")
    cases = {}
    for name, case in doc.items():
        where = f'cases file {path}: case {name!r}'
        if not isinstance(case, dict):
            raise ValueError(f'{where}: not a mapping with x0 and target')
        entry: dict[str, Any] = {}
        for key, size in (('x0', 4), ('target', 2)):
            values = case.get(key)
            if not isinstance(values, list) or len(values) != size:
                raise ValueError(f'{where}: {key} must be a list of {size} numbers, got '
                                 f'{_short(values)}')
            try:
                entry[key] = [eval_number(v) for v in values]
            except ValueError as exc:
                raise ValueError(f'{where}: {key}: {exc}') from None
        paper = case.get('paper') or {}
        if not isinstance(paper, dict):
            raise ValueError(f'{where}: paper must be a mapping of numbers')
        try:
            entry['paper'] = {str(k): eval_number(v) for k, v in paper.items()}
        except ValueError as exc:
            raise ValueError(f'{where}: paper: {exc}') from None
        cases[str(name)] = entry
    return cases


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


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
    max_force_n: float = field(default=200.0, metadata={
        'doc': 'N, actuator limit of the slider drive: the plant applies at most this |tau1| '
               '(pr_sim saturates a stronger command, counts and reports it; issue 16). Not '
               "the controller's design bound limits.max_effort_n (0 = none), which must not "
               'exceed it to be executed as planned', 'range': (1e-3, 1e6)})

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
    ``section`` when its own key is not there, else that key's schema default
    (:data:`ONE_VALUE_DEFAULTS`: a file without ``limits.max_effort_n`` gets the shipped 2 N).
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
        if one is not None and f.name not in kwargs:
            if one in section:
                kwargs[f.name] = section[one]
            elif one in ONE_VALUE_DEFAULTS:
                kwargs[f.name] = ONE_VALUE_DEFAULTS[one]()
    for f in fields(cls):
        if f.name in kwargs:
            kwargs[f.name] = _typed(f, kwargs[f.name], f'{prefix}.{f.name}')
    obj = cls(**kwargs)
    for f in fields(cls):
        lo_hi = f.metadata.get('range')
        value = getattr(obj, f.name)
        if lo_hi is not None and isinstance(value, (int, float)):
            if not (lo_hi[0] <= value <= lo_hi[1]) or not math.isfinite(value):
                raise ValueError(f'{prefix}.{f.name} = {value!r} is outside the allowed '
                                 f'{lo_hi[0]:g}..{lo_hi[1]:g}')
        choices = f.metadata.get('choices')
        if choices and value not in choices:
            raise ValueError(f'{prefix}.{f.name} = {value!r} is not one of {choices}')
        elements = f.metadata.get('element_ranges')
        if elements is not None:
            check_elements(f'{prefix}.{f.name}', value, elements)
    return obj


def check_elements(key: str, value: Any, elements: Any) -> None:
    """``ValueError`` (one line naming ``key``, the element and its range) unless ``value``
    has one finite number per entry ``(name, unit, lo, hi)`` of ``elements``, inside it
    (a vector parameter's per-element range, ``metadata['element_ranges']``)."""
    names = ', '.join(name for name, *_ in elements)
    if len(value) != len(elements):
        raise ValueError(f'{key} = {_short(value)} needs {len(elements)} numbers [{names}]')
    for i, (v, (name, unit, lo, hi)) in enumerate(zip(value, elements)):
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f'{key}[{i}] ({name}) = {v!r} {unit} is outside the allowed '
                             f'{lo:g}..{hi:g} {unit}')


def _typed(f, value: Any, key: str) -> Any:
    """``value`` as the type of ``f``'s default (an int for a float is fine); ``ValueError``
    naming ``key`` when it is of another type (``robot.m1: heavy``)."""
    default = f.default if f.default is not MISSING else (
        f.default_factory() if f.default_factory is not MISSING else None)
    if default is None:
        return value
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        if isinstance(value, str):   # '1.0e308': a number to ROS's parser, a string to PyYAML
            try:
                value = float(value)
            except ValueError:
                pass
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok:
            value = _float(value)
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, tuple):
        ok = isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if ok:
            value = tuple(float(v) for v in value)
    else:
        return value
    if not ok:
        kind = {bool: 'true or false', int: 'an integer', float: 'a number', str: 'a string',
                tuple: 'a list of numbers'}[type(default)]
        raise ValueError(f'{key} = {_short(value)} is not {kind}')
    return value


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
    most this; 0 = this). Default 2 N, the paper's stage-2 figure (issue 13); 0 = no bound,
    as in the paper's simulations (``--mode paper --max-effort 0`` reproduces them).
    """

    max_effort_n: float = field(default=2.0, metadata={
        'doc': 'N, bound on the actuator force |tau1|: the controller saturates at it, plans '
               'and re-plans keep their peak within it, a request may ask no more (its '
               'options.max_effort_n; 0 there = this); 0 = none (the paper has none)',
        'range': (0.0, 1e6)})


#: The schema default of each one-key value (by key) that a ``value_of`` field takes when a
#: section lacks the key (:func:`from_section`); looked up at call time.
ONE_VALUE_DEFAULTS = {FORCE_KEY: lambda: ForceLimit().max_effort_n}


@dataclass(frozen=True)
class GoalLimits(ForceLimit):
    """
    What a move may ask, one definition for the controller and the planner (issue 16); YAML
    keys ``limits.<field>`` in the ``/**`` section (the keys were ``pr_planner``'s before, same
    names; a ``pr_planner`` section that still sets one overrides it for the planner only).

    The controller checks every MoveTo goal against them when it arrives (before anything
    moves), the planner every PlanMove request (``pr_robot_planner.ros_io.check_request``).
    Every ``PlanOptions`` field has its range here: a value > 0 (0 = the configured one) must
    lie in [lower, upper]. SI units: m, rad, s, N, 1/s^2, 1/s.
    """

    q1_min: float = field(default=-2.0, metadata={
        'doc': 'm, lower end of the slider range: goal and plan targets, plan starts, and '
               'every planned slider position', 'range': (-1e3, 1e3)})
    q1_max: float = field(default=2.0, metadata={
        'doc': 'm, upper end of the slider range', 'range': (-1e3, 1e3)})
    max_abs_q2: float = field(default=100.0, metadata={
        'doc': 'rad, |q2| and |q2_target| at most this (angles count modulo 2 pi anyway)',
        'range': (1.0, 1e6)})
    max_time_budget_s: float = field(default=60.0, metadata={
        'doc': 's, options.time_budget_s at most this', 'range': (1e-3, 3600.0)})
    max_b_m: float = field(default=10.0, metadata={
        'doc': 'm, options.b_max_m at most this', 'range': (1e-3, 1e3)})
    min_pulse_s: float = field(default=0.1, metadata={
        'doc': 's, options.pulse_min_s / pulse_max_s (when given) at least this',
        'range': (1e-3, 1e3)})
    max_pulse_s: float = field(default=100.0, metadata={
        'doc': 's, options.pulse_min_s / pulse_max_s at most this', 'range': (1e-3, 1e3)})
    max_duration_s: float = field(default=600.0, metadata={
        'doc': 's, options.duration_s (direct objectives) at most this', 'range': (1e-3, 1e5)})
    min_control_period_s: float = field(default=1e-4, metadata={
        'doc': 's, options.control_period_s (direct objectives, when given) at least this: '
               'the plan simulates duration / period ticks (1e-6 s took 77 s and 3.75 GB)',
        'range': (1e-6, 1.0)})
    max_control_period_s: float = field(default=0.1, metadata={
        'doc': 's, options.control_period_s (direct objectives) at most this',
        'range': (1e-6, 1.0)})
    max_control_ticks: int = field(default=1_000_000, metadata={
        'doc': 'longest plan a request may ask, in control ticks: options.duration_s (else '
               'the configured duration) / control period at most this (memory per request)',
        'range': (1000, 100_000_000)})
    min_effort_n: float = field(default=0.01, metadata={
        'doc': 'N, options.max_effort_n (when given) at least this (a 1e-5 N min_time '
               'request took 141 s)', 'range': (0.0, 1e6)})
    max_stage2_gain: float = field(default=1e4, metadata={
        'doc': '1/s^2 (P2), 1/s (D2): options.p2 / options.d2 at most this',
        'range': (0.0, 1e6)})
    min_stage2_gain: float = field(default=1e-6, metadata={
        'doc': '1/s^2 (P2), 1/s (D2): options.p2 / options.d2 (when given) at least this '
               '(the range of controller.p2 / d2)', 'range': (0.0, 1e6)})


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
