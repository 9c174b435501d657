"""
``pr_container``: nodes of the suite composed in one process, on one executor.

The ROS 2 component-container pattern (``rclcpp_components``' ``component_container``) for
rclpy, which has none: ``pr_container pr_sim pr_controller --ros-args ...`` builds the named
nodes in one process with one rclpy context (one DDS participant) and spins them on one
executor. Each node is the same class its own console script runs (``pr_sim``,
``pr_controller``), with the same topics, services and parameters; the ``--ros-args`` apply to
every node of the container (``-r __ns:=/r1``, ``--params-file``, ``-p use_sim_time:=true``;
``-p pr_sim:name:=value`` to one), as they do in a component container.

Why: in lockstep every step is a message from the simulator to the controller and one back.
Between two processes each hop goes through Fast DDS's transport and wakes the other process;
within one participant Fast DDS delivers a message in memory to the reader (intra-process
delivery, in the writer's thread) and the one executor thread runs the next callback at once.
Measured side by side (``bench/graph_bench.py --graphs separate composed``): see
``bench/README.md``.

Spinning: the first node's ``spin.*`` settings (scheduling, CPU, memory locking) apply to the
process (:func:`pr_robot_runtime.ros_io.spin_node`); the executor is the first node's
``spin.executor``. Nodes in ``realtime`` mode tick on their executor wall timers here (one
thread cannot run two deadline loops); a realtime graph with ``spin.loop: deadline`` runs each
node as its own process.

Exit codes: 0 after SIGINT/SIGTERM, 2 for a bad node name or a bad parameter.
"""

from __future__ import annotations

import importlib
import sys
from typing import Optional

#: Node name -> (module, class) of the nodes a container can hold. The planner is not one of
#: them: its asynchronous service callbacks need the SingleThreadedExecutor, and a plan's
#: seconds of CPU would stall the lockstep pair's only thread.
COMPONENTS = {'pr_sim': ('pr_robot_sim.sim_node', 'SimNode'),
              'pr_controller': ('pr_robot_control.controller_node', 'ControllerNode')}

USAGE = ('usage: pr_container NODE [NODE ...] [--ros-args ...]  (NODE: '
         + ', '.join(COMPONENTS) + ')')


def node_names(argv: list[str]) -> Optional[list[str]]:
    """The node names given before ``--ros-args``; None when one is unknown or none given."""
    names = []
    for arg in argv:
        if arg == '--ros-args':
            break
        names.append(arg)
    if not names or any(n not in COMPONENTS for n in names) or len(set(names)) < len(names):
        return None
    return names


def _maker(name: str):
    module, cls = COMPONENTS[name]
    return getattr(importlib.import_module(module), cls)


def spin(nodes: list, executor) -> None:
    """Spin the container with its first node's ``spin.*`` settings (see the module doc)."""
    from pr_robot_runtime.ros_io import spin_node
    spin_node(nodes[0], executor, nodes[0].params)


def main(argv: Optional[list[str]] = None) -> int:
    """Console script ``pr_container``: ``pr_container pr_sim pr_controller --ros-args ...``."""
    argv = sys.argv[1:] if argv is None else argv
    names = node_names(argv)
    if names is None:
        print(f'pr_container: {USAGE}', file=sys.stderr)
        return 2
    from pr_robot_runtime.ros_io import run_nodes
    run_nodes('pr_container', [_maker(n) for n in names], spin=spin,
              args=[sys.argv[0], *argv])
    return 0


if __name__ == '__main__':
    sys.exit(main())
