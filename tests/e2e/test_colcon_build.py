"""The repo as a colcon workspace: every package builds against the venv; install/ runs.

This is what a ROS user with Jazzy does (`colcon build`), with the venv standing in for
/opt/ros/jazzy (CMAKE_PREFIX_PATH and AMENT_PREFIX_PATH point at it). The build goes to a
temporary directory; the checkout is not written to (apart from setuptools' egg-info, ignored).
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: ament_python packages of the suite (with the interface package pr_robot_msgs: every package)
PYTHON_PACKAGES = ('pr_robot_model', 'pr_robot_runtime', 'pr_robot_sim', 'pr_robot_planner',
                   'pr_robot_control', 'pr_robot_bag', 'pr_robot_bringup')
PACKAGES = ('pr_robot_msgs', *PYTHON_PACKAGES)
SOURCES = ('pr_robot_msgs_py', *PYTHON_PACKAGES)
#: console script -> package, as `ros2 run <package> <script>` finds it in install/
SCRIPTS = {'pr_sim': 'pr_robot_sim', 'pr_planner': 'pr_robot_planner',
           'pr_controller': 'pr_robot_control', 'pr_record': 'pr_robot_bag',
           'pr-robot': 'pr_robot_bringup'}
BUILD_TIMEOUT_S = 900.0

pytestmark = [pytest.mark.e2e, pytest.mark.slow, pytest.mark.timeout(1200)]


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """colcon-build every package once; return the temporary workspace directory."""
    venv = Path(sys.prefix)
    colcon = venv / 'bin' / 'colcon'
    assert colcon.is_file(), f'colcon is not installed in {venv} (run make setup)'
    ws = tmp_path_factory.mktemp('colcon_ws')
    env = dict(os.environ, CMAKE_PREFIX_PATH=str(venv), AMENT_PREFIX_PATH=str(venv))
    flags = '-O1 -DNDEBUG'
    cmd = [str(colcon), '--log-base', str(ws / 'log'), 'build',
           '--base-paths', *(str(ROOT / s) for s in SOURCES),
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install'),
           '--event-handlers', 'console_cohesion-', 'summary+',
           '--cmake-args', f'-DPython3_EXECUTABLE={venv / "bin" / "python3"}',
           '-DCMAKE_BUILD_TYPE=Release', f'-DCMAKE_C_FLAGS_RELEASE={flags}',
           f'-DCMAKE_CXX_FLAGS_RELEASE={flags}', '-DBUILD_TESTING=OFF']
    out = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True,
                         timeout=BUILD_TIMEOUT_S)
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
    assert f'{len(PACKAGES)} packages finished' in out.stdout, out.stdout[-4000:]
    return ws


def in_overlay(ws: Path, command: str) -> subprocess.CompletedProcess:
    """Run a bash command after sourcing the workspace's install/setup.bash."""
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix)
    for name in ('PYTHONPATH', 'LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE'):
        env.pop(name, None)
    script = f'source {ws / "install" / "setup.bash"} && {command}'
    return subprocess.run(['bash', '-c', script], cwd=ws, env=env, capture_output=True,
                          text=True, timeout=120)


def test_every_package_is_installed(workspace):
    install = workspace / 'install'
    for name in PACKAGES:
        marker = install / name / 'share' / 'ament_index' / 'resource_index' / 'packages' / name
        assert marker.is_file(), marker
        assert (install / name / 'share' / name / 'package.xml').is_file()
    msgs = install / 'pr_robot_msgs'
    for iface in ('msg/Plan.msg', 'msg/PlanOptions.msg', 'msg/ControllerStatus.msg',
                  'msg/SimStatus.msg', 'srv/PlanMove.srv', 'srv/ResetState.srv',
                  'action/MoveTo.action'):
        assert (msgs / 'share' / 'pr_robot_msgs' / iface).is_file(), iface


def test_console_script_from_install_runs(workspace):
    for name, package in SCRIPTS.items():
        assert (workspace / 'install' / package / 'lib' / package / name).is_file(), name
    script = workspace / 'install' / 'pr_robot_bringup' / 'lib' / 'pr_robot_bringup' / 'pr-robot'
    out = in_overlay(workspace, f'{script} --help')
    assert out.returncode == 0, out.stderr
    assert 'usage: pr-robot' in out.stdout


def test_overlay_python_uses_the_workspace_build(workspace):
    """Inside the overlay, the packages and the typesupport libraries come from install/."""
    code = ('import pr_robot_msgs, pr_robot_control, pr_robot_model\n'
            'from rclpy.serialization import deserialize_message, serialize_message\n'
            'from pr_robot_msgs.srv import PlanMove\n'
            'req = PlanMove.Request(q1_target=0.5)\n'
            'back = deserialize_message(serialize_message(req), PlanMove.Request)\n'
            'assert back.q1_target == 0.5 and back.options.seed == -1, back\n'
            'print("FILE", pr_robot_msgs.__file__)\n'
            'print("FILE", pr_robot_control.__file__)\n'
            'print("FILE", pr_robot_model.__file__)\n'
            'libs = {l.split()[-1] for l in open("/proc/self/maps") if "pr_robot_msgs" in l}\n'
            'print("LIBS", len(libs))\n'
            'for lib in sorted(libs): print("LIB", lib)\n')
    out = in_overlay(workspace, f"{Path(sys.prefix) / 'bin' / 'python'} -c '{code}'")
    assert out.returncode == 0, out.stdout + out.stderr
    install = str(workspace / 'install') + os.sep
    files = [line.split(' ', 1)[1] for line in out.stdout.splitlines() if line.startswith('FILE ')]
    libs = [line.split(' ', 1)[1] for line in out.stdout.splitlines() if line.startswith('LIB ')]
    assert len(files) == 3 and all(f.startswith(install) for f in files), out.stdout
    assert libs and all(lib.startswith(install) for lib in libs), out.stdout


def test_installed_config_is_found_without_the_source_tree(workspace):
    """config/ is installed to share/pr_robot_model/config and config_dir() finds it there."""
    share = workspace / 'install' / 'pr_robot_model' / 'share' / 'pr_robot_model' / 'config'
    for name in ('pr_robot.yaml', 'cases.yaml'):
        assert (share / name).is_file(), name
        assert (share / name).read_text() == (ROOT / 'config' / name).read_text()
    code = ('from pr_robot_model.params import config_dir, load_robot\n'
            'print("DIR", config_dir())\n'
            'print("M1", load_robot().m1)\n')
    out = in_overlay(workspace, f"env -u PR_ROBOT_CONFIG_DIR {Path(sys.prefix) / 'bin' / 'python'}"
                                f" -c '{code}'")
    assert out.returncode == 0, out.stdout + out.stderr
    lines = dict(line.split(' ', 1) for line in out.stdout.splitlines() if ' ' in line)
    assert Path(lines['DIR']).resolve() == share.resolve(), out.stdout
    assert float(lines['M1']) > 0
