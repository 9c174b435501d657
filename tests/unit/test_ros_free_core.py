"""
The ROS-free rule, per package: every module of the core packages imports with rclpy and every
ROS package of the installation blocked, except the ROS shell modules, which are named for it
(``*_node`` or ``ros_*``). The modules are found by walking the packages, not listed by hand.
"""

import json
import os
import subprocess
import sys

#: Packages whose modules are the functional core (the model, planners, control, bag I/O).
CORE_PACKAGES = ('pr_robot_model', 'pr_robot_planner', 'pr_robot_control', 'pr_robot_bag')

#: Runs in a fresh interpreter: block ROS, walk the core packages, import each module.
PROBE = r'''
import importlib, importlib.abc, json, os, pkgutil, sys

core = json.loads(os.environ['PR_ROBOT_CORE_PACKAGES'])
index = os.path.join(sys.prefix, 'share', 'ament_index', 'resource_index', 'packages')
ros = {n for n in os.listdir(index) if not n.startswith('pr_robot_')} | {'pr_robot_msgs'}
blocked = ros | {'rclpy', 'rpyutils', 'rosidl_runtime_py', 'rosidl_parser'}


class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in blocked:
            raise ImportError(f'ROS blocked: {name}')
        return None


sys.meta_path.insert(0, Blocker())
out = {'blocked': sorted(blocked), 'ok': [], 'shell': [], 'failed': {}}
for pkg in core:
    root = importlib.import_module(pkg)
    names = [pkg] + [m.name for m in pkgutil.walk_packages(root.__path__, pkg + '.')]
    for name in names:
        last = name.rsplit('.', 1)[-1]
        if last.endswith('_node') or last.startswith('ros_'):
            out['shell'].append(name)
            continue
        try:
            importlib.import_module(name)
            out['ok'].append(name)
        except ImportError as exc:
            out['failed'][name] = str(exc)
for name in out['shell']:          # the block works: a shell module cannot import
    try:
        importlib.import_module(name)
        out['failed'][name] = 'a ROS shell module imported with ROS blocked'
    except ImportError:
        pass
print(json.dumps(out))
'''


def _probe() -> dict:
    env = dict(os.environ, PR_ROBOT_CORE_PACKAGES=json.dumps(CORE_PACKAGES))
    # cwd '/': from the checkout, the project folders (pr_robot_model/ ...) would be namespace
    # packages shadowing the installed ones
    proc = subprocess.run([sys.executable, '-c', PROBE], env=env, cwd='/', capture_output=True,
                          text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_core_modules_import_without_ros():
    out = _probe()
    assert {'rclpy', 'sensor_msgs', 'std_msgs', 'pr_robot_msgs'} <= set(out['blocked'])
    assert out['failed'] == {}
    for pkg in CORE_PACKAGES:   # every package has core modules, and they were all imported
        assert any(m.startswith(pkg + '.') for m in out['ok']), pkg
    assert len(out['ok']) >= 25, out['ok']
    assert 'pr_robot_control.controller_node' in out['shell']
