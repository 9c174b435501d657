"""
``pr-robot plan``: one PlanMove call to the running planner, like ``ros2 service call``.

Examples::

    pr-robot plan --state -0.3 0.11 0 0.017 --target -0.3 0.3 --seed 1 --json
    pr-robot plan --state 0 0.5 0 0 --target 0.3 1.2 --objective min_effort --duration 20

Exit codes: 0 success, 1 failure response, 2 no planner answered (or bad usage).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from pr_robot_bringup.inputs import (
    HelpFormatter,
    UsageError,
    check_args,
    ranged_options,
    request_bounds,
)
from pr_robot_bringup.move_args import add_plan_option_arguments, fill_plan_options


def register(subparsers: Any) -> None:
    """Add ``plan`` to the ``pr-robot`` parser."""
    plan = subparsers.add_parser(
        'plan', help='call the running planner (PlanMove), like ros2 service call',
        description='Exit 0 on a successful plan, 1 on a failure response, 2 if no planner '
                    'answers (or bad usage). The state and target must be finite and inside '
                    'the widest limits a planner may be configured with (the ranges of its '
                    'limits.* parameters); the planner then checks them against its own.',
        formatter_class=HelpFormatter)
    plan.add_argument('--state', nargs=4, type=float, required=True,
                      metavar=('Q1', 'Q2', 'DQ1', 'DQ2'), help='measured state')
    plan.add_argument('--target', nargs=2, type=float, required=True, metavar=('Q1D', 'Q2D'))
    plan.add_argument('--seed', type=int, default=-1, help="DE seed (default: the planner's)")
    add_plan_option_arguments(plan, 'the planner (node.objective, paper_k)')
    plan.add_argument('--service', default='/plan_move', help='service name (/plan_move)')
    plan.add_argument('--wait', type=float, default=30.0, metavar='S',
                      help='seconds to wait for the service and the answer (default 30; a '
                           'direct plan may use its whole direct.time_budget_s, 10 s)')
    plan.add_argument('--json', action='store_true', help='print the response as JSON')
    ranged_options(plan, 'wait')
    for action in plan._actions:   # noqa: SLF001 - PlanOptions fields: 0 / -1 = the planner's
        if action.dest in ('seed', 'duration', 'max_effort'):
            action.bound = f'plan_{action.dest}'
    plan.set_defaults(func=run_plan, parser=plan)


def run_plan(args: argparse.Namespace) -> int:
    """``pr-robot plan``: one PlanMove call; print the response (``--json``: one object)."""
    from pr_robot_msgs.srv import PlanMove
    from pr_robot_planner.ros_io import response_dict
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    values = list(args.state) + list(args.target)
    check_args(args.parser, args)
    try:
        names = ('state q1', 'state q2', 'state q1_dot', 'state q2_dot', 'target q1', 'target q2')
        for name, b, value in zip(names, request_bounds(), values):
            b.check(name, value)
        from rclpy.exceptions import InvalidServiceNameException
        from rclpy.validate_topic_name import validate_topic_name
        try:
            validate_topic_name(args.service, is_service=True)
        except InvalidServiceNameException as exc:
            raise UsageError(f'--service {args.service!r}: '
                             f'{str(exc).splitlines()[0].rstrip(":")}') from None
    except UsageError as exc:
        args.parser.error(str(exc))
    rclpy.init(args=[])
    node = rclpy.create_node(f'pr_robot_plan_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        try:
            client = node.create_client(PlanMove, args.service)
        except Exception as exc:   # noqa: BLE001 - rclpy's name exceptions share no base
            print(f'pr-robot plan: error: --service {args.service!r}: '
                  f'{str(exc).splitlines()[0]}', file=sys.stderr)
            return 2
        if not client.wait_for_service(timeout_sec=args.wait):
            print(f'pr-robot plan: no planner answers on {args.service}', file=sys.stderr)
            return 2
        req = PlanMove.Request()
        req.stamp = node.get_clock().now().to_msg()
        req.state = values[:4]
        req.q1_target, req.q2_target = values[4], values[5]
        req.options.seed = args.seed
        fill_plan_options(req.options, args)
        future = client.call_async(req)
        executor.spin_until_future_complete(future, timeout_sec=args.wait)
        if not future.done() or future.result() is None:
            print(f'pr-robot plan: no answer from {args.service} within {args.wait} s',
                  file=sys.stderr)
            return 2
        resp = future.result()
        out = response_dict(resp)
        if args.json:
            sys.stdout.write(json.dumps(out) + '\n')
        else:
            for key, value in out.items():
                print(f'{key}: {value}')
        if not resp.success:   # the planner's refusal, on one line (the response above)
            print(f'pr-robot plan: no plan: {resp.reason}', file=sys.stderr)
        return 0 if resp.success else 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
