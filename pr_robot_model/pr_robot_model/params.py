"""
Parameter schema and loader for the suite's one YAML file (``config/pr_robot.yaml``).

The file is a ROS 2 params file: a ``/**`` section with what every node shares (the robot)
and one ``<node_name>: ros__parameters:`` section per node. The offline core reads the very same
keys with :func:`load_section`, so the nodes and the library cannot disagree on a value.
No ROS import here.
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


def load_section(node_name: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """
    Return the flattened ``ros__parameters`` of ``node_name`` merged over ``/**``.

    Keys are dotted as ROS flattens nested parameters (``robot.m1``). A missing node section
    is not an error: the node then runs on the shared section and its schema defaults.
    """
    path = Path(path) if path is not None else config_dir() / 'pr_robot.yaml'
    with open(path, encoding='utf-8') as stream:
        doc = yaml.safe_load(stream) or {}
    out: dict[str, Any] = {}
    for section in ('/**', node_name, '/' + node_name.lstrip('/')):
        params = (doc.get(section) or {}).get('ros__parameters') or {}
        _flatten('', params, out)
    return out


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
    with open(path, encoding='utf-8') as stream:
        doc = yaml.safe_load(stream) or {}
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
    ``metadata['range']`` raise ``ValueError``. Missing keys take the schema default.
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
    obj = cls(**kwargs)
    for f in fields(cls):
        lo_hi = f.metadata.get('range')
        value = getattr(obj, f.name)
        if lo_hi is not None and isinstance(value, (int, float)):
            if not (lo_hi[0] <= value <= lo_hi[1]) or not math.isfinite(value):
                raise ValueError(f'{prefix}.{f.name} = {value!r} outside {lo_hi}')
    return obj


def load_robot(path: str | os.PathLike | None = None) -> RobotParams:
    """Return the robot parameters of ``config/pr_robot.yaml`` (``/**`` → ``robot.*``)."""
    return from_section(RobotParams, load_section('/**', path), 'robot')
