"""tools/fix_ros_wheels.py (fix-up A) on a fixture prefix: rewrites; a rerun changes nothing."""

import importlib.util
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / 'tests' / 'fixtures' / 'ros_wheels_prefix'
EXPORT = 'share/std_msgs/cmake/export_std_msgs__rosidl_generator_pyExport.cmake'
PARENT = 'share/ament_index/resource_index/parent_prefix_path/std_msgs'
CLEAN = 'share/std_msgs/cmake/std_msgsConfig-version.cmake'
OTHER = 'share/std_msgs/msg/NotACandidate.msg'
SITE = 'lib/python3.11/site-packages'
BOOT = SITE + '/ros_wheels_bootstrapper/__init__.py'


def load_tool():
    path = ROOT / 'tools' / 'fix_ros_wheels.py'
    spec = importlib.util.spec_from_file_location('fix_ros_wheels', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


fix = load_tool()


@pytest.fixture
def prefix(tmp_path):
    target = tmp_path / 'venv'
    shutil.copytree(FIXTURE, target)
    return target


def snapshot(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob('*') if p.is_file()}


def test_fixture_holds_the_build_prefix():
    assert fix.BUILD_NUMPY_INCLUDE in (FIXTURE / EXPORT).read_text()
    assert (FIXTURE / PARENT).read_text() == fix.BUILD_PREFIX


def test_rewrites_then_second_run_changes_nothing(prefix, tmp_path):
    repl = fix.Replacement(prefix=str(prefix), python_include='/py/include/python3.11',
                           numpy_include=str(tmp_path / 'np' / '_core' / 'include'))
    before = snapshot(prefix)

    changed = fix.fix_tree(prefix, repl)
    assert sorted(p.relative_to(prefix).as_posix() for p in changed) == sorted([EXPORT, PARENT])
    export = (prefix / EXPORT).read_text()
    assert fix.BUILD_PREFIX not in export
    assert f'INTERFACE_INCLUDE_DIRECTORIES "{repl.python_include};{repl.numpy_include}"' in export
    assert (prefix / PARENT).read_text() == str(prefix)
    after_first = snapshot(prefix)
    assert after_first[CLEAN] == before[CLEAN]
    assert after_first[OTHER] == before[OTHER]  # not a candidate file: left alone

    assert fix.fix_tree(prefix, repl) == []
    assert snapshot(prefix) == after_first


def test_rewrite_text_is_idempotent_and_only_touches_the_prefix():
    repl = fix.Replacement(prefix='/v', python_include='/inc', numpy_include='/np')
    text = f'a {fix.BUILD_PYTHON_INCLUDE};{fix.BUILD_NUMPY_INCLUDE} {fix.BUILD_PREFIX}/lib z'
    once = fix.rewrite_text(text, repl)
    assert once == 'a /inc;/np /v/lib z'
    assert fix.rewrite_text(once, repl) == once
    assert fix.rewrite_text('no prefix here', repl) == 'no prefix here'


def test_command_line_rewrites_and_check_mode(prefix):
    tool = [sys.executable, str(ROOT / 'tools' / 'fix_ros_wheels.py'), '--prefix', str(prefix)]
    check = subprocess.run(tool + ['--check'], capture_output=True, text=True)
    assert check.returncode == 1 and 'need 3 file(s)' in check.stdout
    assert fix.BUILD_PREFIX in (prefix / EXPORT).read_text()  # --check changed nothing

    first = subprocess.run(tool, capture_output=True, text=True, check=True)
    assert 'rewrote 3 file(s)' in first.stdout
    after_first = snapshot(prefix)
    second = subprocess.run(tool, capture_output=True, text=True, check=True)
    assert 'rewrote 0 file(s)' in second.stdout
    assert snapshot(prefix) == after_first
    assert subprocess.run(tool + ['--check'], capture_output=True).returncode == 0


def bootstrap_paths(monkeypatch, module_text: str, ld_library_path: str,
                    prefix: str) -> list[str]:
    """Run the (excerpted) bootstrapper's get_ros_paths() with the given environment."""
    namespace = {}
    exec(compile(module_text, 'bootstrapper', 'exec'), namespace)
    with monkeypatch.context() as patch:
        patch.setattr(namespace['os'], 'environ', {'LD_LIBRARY_PATH': ld_library_path})
        patch.setattr(namespace['sys'], 'prefix', prefix)
        return namespace['get_ros_paths']().split(':')


def test_bootstrapper_order_fix(prefix, monkeypatch):
    site = prefix / SITE
    for name in ('ros_a.libs', 'ros_b.libs'):
        (site / name).mkdir(parents=True)
    original = (prefix / BOOT).read_text()
    changed, warnings = fix.fix_bootstrapper(site)
    assert changed == [prefix / BOOT] and warnings == []
    fixed = (prefix / BOOT).read_text()
    assert fix.BOOTSTRAP_NEW in fixed and fix.BOOTSTRAP_OLD not in fixed
    assert fix.fix_bootstrapper(site) == ([], [])
    assert (prefix / BOOT).read_text() == fixed

    overlay = '/ws/install/pr_robot_msgs/lib:/ws/install/other/lib'
    paths = bootstrap_paths(monkeypatch, fixed, overlay, str(prefix))
    assert paths == ['/ws/install/pr_robot_msgs/lib', '/ws/install/other/lib',
                     *sorted([str(prefix / 'lib'), str(site / 'ros_a.libs'),
                              str(site / 'ros_b.libs')])]
    # The original keeps the same entries, in set order.
    assert sorted(bootstrap_paths(monkeypatch, original, overlay, str(prefix))) == sorted(paths)


def test_unknown_bootstrapper_is_reported_not_changed(tmp_path):
    module = tmp_path / fix.BOOTSTRAP_MODULE
    module.parent.mkdir(parents=True)
    module.write_text('final_parts = something_else\n')
    changed, warnings = fix.fix_bootstrapper(tmp_path)
    assert changed == [] and len(warnings) == 1 and 'unknown' in warnings[0]
    assert module.read_text() == 'final_parts = something_else\n'
