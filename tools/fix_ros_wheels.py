#!/usr/bin/env python3
"""Fix-ups of the ROS 2 Jazzy PyPI wheels in a venv: A (build prefix) and D (library path order).

Fix-up A: rewrite the build machine's hard-coded prefix.

The ``ros-*`` wheels were built under ``/opt/python/cp311-cp311``. Their CMake exports
(``share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake``) list that prefix's Python and
numpy include directories in ``INTERFACE_INCLUDE_DIRECTORIES``, which makes CMake's generate step
abort ("includes non-existent path") when an interface package is built against the venv. The
``share/ament_index/resource_index/parent_prefix_path/*`` entries hold the same prefix (harmless,
rewritten anyway).

The rewrite is plain text and idempotent: in every candidate file that still contains the build
prefix, the numpy include path becomes ``numpy.get_include()``, the Python include path becomes
``sysconfig.get_paths()['include']`` and any remaining occurrence of the prefix becomes the venv's
``sys.prefix``. A second run finds nothing to change. Re-run it after installing any new ``ros-*``
message wheel.

Fix-up D: ``ros-wheels-bootstrapper`` re-execs every Python started from the venv with an
``LD_LIBRARY_PATH`` built from a *set* of the existing entries plus the venv's library
directories, so the order (and with it which copy of a library wins) changes from run to run with
string hash randomisation. In a colcon overlay over the venv (``source install/setup.bash``) an
interface package present in both would load its C libraries from either copy at random. The
rewrite keeps the existing entries first, in their order (overlay before underlay, as ROS does),
then the venv's directories sorted. It is one line, rewritten only if the pinned version's line
is found; any other bootstrapper version is reported and left alone.

Usage: ``python tools/fix_ros_wheels.py [--prefix DIR] [--check]`` (run with the venv's python).
"""

import argparse
from dataclasses import dataclass
from pathlib import Path
import sys
import sysconfig
from typing import Optional

BUILD_PREFIX = '/opt/python/cp311-cp311'
BUILD_PYTHON_INCLUDE = BUILD_PREFIX + '/include/python3.11'
BUILD_NUMPY_INCLUDE = BUILD_PREFIX + '/lib/python3.11/site-packages/numpy/_core/include'

# Fix-up D: the bootstrapper's ordering line (ros-wheels-bootstrapper 0.1.2) and its replacement.
BOOTSTRAP_MODULE = 'ros_wheels_bootstrapper/__init__.py'
BOOTSTRAP_OLD = ('    final_parts = list(ld_path_set)'
                 ' # This set already includes the original parts\n')
BOOTSTRAP_NEW = ('    final_parts = ld_path_parts + sorted(ld_path_set - set(ld_path_parts))'
                 '  # pr_robot fix-up D: deterministic order\n')

# Globs relative to the install prefix of the files that may hold the build prefix.
CANDIDATE_GLOBS = (
    'share/*/cmake/*.cmake',
    'share/ament_index/resource_index/parent_prefix_path/*',
)


@dataclass(frozen=True)
class Replacement:
    """Target paths of the rewrite on this machine (all absolute)."""

    prefix: str          # the venv's install prefix (sys.prefix)
    python_include: str  # directory holding Python.h
    numpy_include: str   # directory holding numpy/arrayobject.h


def rewrite_text(text: str, repl: Replacement) -> str:
    """Return ``text`` with the build prefix rewritten; unchanged text if it holds none.

    Longest paths first, so the include directories map to their real locations rather than to
    ``<prefix>/include/...`` paths that need not exist in a venv.
    """
    if BUILD_PREFIX not in text:
        return text
    text = text.replace(BUILD_NUMPY_INCLUDE, repl.numpy_include)
    text = text.replace(BUILD_PYTHON_INCLUDE, repl.python_include)
    return text.replace(BUILD_PREFIX, repl.prefix)


def candidate_files(prefix: Path) -> list[Path]:
    """All files under ``prefix`` that the rewrite looks at, sorted."""
    found = set()
    for pattern in CANDIDATE_GLOBS:
        found.update(p for p in prefix.glob(pattern) if p.is_file())
    return sorted(found)


def fix_tree(prefix: Path, repl: Replacement, dry_run: bool = False) -> list[Path]:
    """Rewrite every candidate file under ``prefix``; return the files that changed (or would)."""
    if repl.prefix == BUILD_PREFIX:
        return []  # running inside the build machine's own prefix: nothing is wrong
    changed = []
    for path in candidate_files(prefix):
        try:
            text = path.read_text(encoding='utf-8')
        except UnicodeDecodeError:
            continue
        new_text = rewrite_text(text, repl)
        if new_text != text:
            changed.append(path)
            if not dry_run:
                path.write_text(new_text, encoding='utf-8')
    return changed


def rewrite_bootstrapper_text(text: str) -> Optional[str]:
    """Fix-up D on the bootstrapper's source; None if it is neither the known nor the fixed one."""
    if BOOTSTRAP_NEW in text:
        return text
    if BOOTSTRAP_OLD in text:
        return text.replace(BOOTSTRAP_OLD, BOOTSTRAP_NEW)
    return None


def fix_bootstrapper(site_packages: Path, dry_run: bool = False) -> tuple[list[Path], list[str]]:
    """Apply fix-up D under ``site_packages``; return (changed files, warnings)."""
    path = site_packages / BOOTSTRAP_MODULE
    if not path.is_file():
        return [], []
    text = path.read_text(encoding='utf-8')
    new_text = rewrite_bootstrapper_text(text)
    if new_text is None:
        return [], [f'{path}: unknown ros-wheels-bootstrapper version, fix-up D not applied']
    if new_text == text:
        return [], []
    if not dry_run:
        path.write_text(new_text, encoding='utf-8')
    return [path], []


def this_interpreter(prefix: Path) -> Replacement:
    """The replacement paths of the running interpreter, for install prefix ``prefix``."""
    import numpy  # imported here: the rewrite itself must be testable without the venv's numpy

    return Replacement(prefix=str(prefix), python_include=sysconfig.get_paths()['include'],
                       numpy_include=numpy.get_include())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--prefix', type=Path, default=Path(sys.prefix),
                        help='install prefix holding share/ (default: sys.prefix)')
    parser.add_argument('--check', action='store_true',
                        help='change nothing; exit 1 if any file still needs the rewrite')
    args = parser.parse_args(argv)
    prefix = args.prefix.resolve()
    if not (prefix / 'share').is_dir():
        print(f'fix_ros_wheels: {prefix}/share does not exist', file=sys.stderr)
        return 2
    changed = fix_tree(prefix, this_interpreter(prefix), dry_run=args.check)
    site_packages = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}'
    boot_changed, warnings = fix_bootstrapper(site_packages / 'site-packages', args.check)
    changed += boot_changed
    for warning in warnings:
        print(f'fix_ros_wheels: warning: {warning}', file=sys.stderr)
    verb = 'need' if args.check else 'rewrote'
    print(f'fix_ros_wheels: {verb} {len(changed)} file(s) under {prefix}')
    return 1 if (args.check and changed) else 0


if __name__ == '__main__':
    sys.exit(main())
