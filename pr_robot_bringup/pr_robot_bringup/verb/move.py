"""
``pr-robot move``: one MoveTo goal to a running controller, like ``ros2 action send_goal``.

Examples::

    pr-robot move --target 0.3 1.2                      # the controller at /move_to
    pr-robot move --target 0 0.785 --namespace /r1 --objective min_time --json
    pr-robot move --target 0.1 1.0 --tolerance 1e-4 1e-4 1e-4 1e-4

Stage changes go to stderr as they come (the goal's feedback); the result is one line (or, with
``--json``, one JSON object on stdout: the MoveTo result's fields, ``status`` and
``error_name``). Ctrl-C cancels the goal and waits for its result. Exit codes: 0 the move
arrived (SUCCESSFUL), 1 it did not (the result says why), 2 no controller answered, the goal
was rejected, or bad usage; 130 after Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

from pr_robot_bringup.inputs import HelpFormatter, UsageError, check_args, ranged_options
from pr_robot_bringup.move_args import add_plan_option_arguments, fill_plan_options

#: GoalStatus codes by name, for the JSON (action_msgs/msg/GoalStatus).
STATUS_NAMES = {0: 'UNKNOWN', 1: 'ACCEPTED', 2: 'EXECUTING', 3: 'CANCELING', 4: 'SUCCEEDED',
                5: 'CANCELED', 6: 'ABORTED'}


def register(subparsers: Any) -> None:
    """Add ``move`` to the ``pr-robot`` parser."""
    move = subparsers.add_parser(
        'move', help='send one MoveTo goal to the running controller, like ros2 action '
                     'send_goal',
        description=__doc__, formatter_class=HelpFormatter)
    move.add_argument('--target', nargs=2, type=float, required=True, metavar=('Q1D', 'Q2D'),
                      help='target q1 (m) and q2 (rad; a 2*pi-equivalent goal may be used)')
    move.add_argument('--namespace', default='', metavar='NS',
                      help="the robot's namespace (pr-robot launch --robots N: /r1, /r2, ...)")
    move.add_argument('--action', default='move_to', help='action name (move_to), relative '
                      'to the namespace')
    add_plan_option_arguments(move, 'the controller (controller.objective)')
    move.add_argument('--time-budget', type=float, metavar='S', default=0.0,
                      help='planner wall budget for this move (0: configured)')
    move.add_argument('--tolerance', nargs=4, type=float, default=None,
                      metavar=('Q1_M', 'Q2_RAD', 'DQ1_MPS', 'DQ2_RADPS'),
                      help="goal tolerances (0: the controller's tolerance.*, 1e-3 shipped)")
    move.add_argument('--wait', type=float, default=30.0, metavar='S',
                      help='seconds to wait for the controller (default 30)')
    move.add_argument('--timeout', type=float, default=3600.0, metavar='S',
                      help='seconds (wall) to wait for the result; then the goal is cancelled '
                           '(default 3600)')
    move.add_argument('--json', action='store_true', help='print the result as JSON')
    ranged_options(move, 'wait', 'timeout')
    for action in move._actions:   # noqa: SLF001 - the PlanOptions ranges of pr-robot plan
        if action.dest in ('duration', 'max_effort'):
            action.bound = f'plan_{action.dest}'
    move.set_defaults(func=run_move, parser=move)


def _action_name(namespace: str, action: str) -> str:
    """The action's full name (UsageError if it is not a valid ROS name)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    ns = namespace.strip()
    if ns and not ns.startswith('/'):
        ns = '/' + ns
    name = action if action.startswith('/') else f'{ns.rstrip("/")}/{action}'
    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException as exc:
        raise UsageError(f'--namespace / --action {name!r}: '
                         f'{str(exc).splitlines()[0].rstrip(":")}') from None
    return name


def result_dict(result: Any, status: int) -> dict[str, Any]:
    """The MoveTo result as JSON-ready values, with ``status`` and ``error_name`` by name."""
    from pr_robot_control.outcome import ErrorCode
    from pr_robot_planner.ros_io import response_dict
    try:
        name = ErrorCode(result.error_code).name
    except ValueError:
        name = str(result.error_code)
    return {'status': STATUS_NAMES.get(status, str(status)), 'success': bool(result.success),
            'error_code': int(result.error_code), 'error_name': name,
            'error_string': result.error_string, 'reason': result.reason,
            'goal_tolerance': [float(v) for v in result.goal_tolerance],
            'final_state': [float(v) for v in result.final_state],
            'final_error': [float(v) for v in result.final_error],
            'q2_goal': float(result.q2_goal), 'stage1_end_s': float(result.stage1_end_s),
            'stage2_end_s': float(result.stage2_end_s),
            'plan': response_dict(result.plan) if result.plan.success else None}


def result_line(out: dict[str, Any]) -> str:
    """One line: the error code and the final errors against the tolerances (the verdict
    line of simulate and launch, :func:`pr_robot_bringup.report.arrival_line`)."""
    from pr_robot_bringup.report import arrival_line
    keys = ('q1', 'q2', 'dq1', 'dq2')
    line = arrival_line({'error_name': out['error_name'], 'error_code': out['error_code'],
                         'arrival': {'error': dict(zip(keys, out['final_error'])),
                                     'tolerance': dict(zip(keys, out['goal_tolerance']))}})
    why = f" — {out['error_string']}" if out['error_string'] else ''
    return line.strip() + why


def run_move(args: argparse.Namespace) -> int:
    """``pr-robot move``: one MoveTo goal; print feedback stages and the result."""
    check_args(args.parser, args)
    try:
        for name, value in zip(('target q1', 'target q2'), args.target):
            if not math.isfinite(value):
                raise UsageError(f'--target: {name} {value} is not a finite number')
        for name, value in (('--time-budget', args.time_budget), *(
                                (f'--tolerance {i + 1}', v) for i, v in
                                enumerate(args.tolerance or ()))):
            if not math.isfinite(value) or value < 0.0:
                raise UsageError(f'{name} {value}: must be a finite number >= 0 '
                                 '(0 = configured)')
        name = _action_name(args.namespace, args.action)
    except UsageError as exc:
        args.parser.error(str(exc))

    from pr_robot_msgs.action import MoveTo
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from pr_robot_bringup.discovery import announcing_often
    # no rclpy signal handlers: Ctrl-C is a KeyboardInterrupt here, and cancels the goal
    with announcing_often():   # its participant re-announced every 0.25 s (discovery.py)
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(f'pr_robot_move_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    client = ActionClient(node, MoveTo, name)
    try:
        if not client.wait_for_server(timeout_sec=args.wait):
            print(f'pr-robot move: no controller answers on {name} within {args.wait:g} s',
                  file=sys.stderr)
            return 2
        goal = MoveTo.Goal(q1_target=float(args.target[0]), q2_target=float(args.target[1]))
        fill_plan_options(goal.options, args)
        goal.options.time_budget_s = float(args.time_budget)
        if args.tolerance is not None:
            goal.goal_tolerance = [float(v) for v in args.tolerance]
        last = ['']

        def on_feedback(msg: Any) -> None:
            fb = msg.feedback
            if fb.stage_name != last[0]:
                last[0] = fb.stage_name
                print(f'pr-robot move: {fb.stage_name}', file=sys.stderr, flush=True)
        sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        executor.spin_until_future_complete(sent, timeout_sec=args.wait)
        handle = sent.result() if sent.done() else None
        if handle is None:
            print(f'pr-robot move: no answer to the goal from {name} within {args.wait:g} s',
                  file=sys.stderr)
            return 2
        if not handle.accepted:
            print(f'pr-robot move: goal rejected by {name} (its log says why: target or '
                  'options outside its limits)', file=sys.stderr)
            return 2
        result = handle.get_result_async()
        deadline = time.monotonic() + args.timeout
        interrupted = False
        try:
            while not result.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
        except KeyboardInterrupt:
            interrupted = True
        if not result.done():   # Ctrl-C or --timeout: cancel, then wait for the result
            why = 'interrupted' if interrupted else f'no result within --timeout {args.timeout:g} s'
            print(f'pr-robot move: {why}; cancelling the goal', file=sys.stderr, flush=True)
            cancel = handle.cancel_goal_async()
            executor.spin_until_future_complete(cancel, timeout_sec=args.wait)
            end = time.monotonic() + args.wait
            while not result.done() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.1)
            if not result.done():
                print(f'pr-robot move: no result from {name} after the cancel',
                      file=sys.stderr)
                return 130 if interrupted else 2
        wrapped = result.result()
        out = result_dict(wrapped.result, wrapped.status)
        if args.json:
            sys.stdout.write(json.dumps(out) + '\n')
        else:
            print(result_line(out))
        if interrupted:
            return 130
        return 0 if out['success'] else 1
    except KeyboardInterrupt:
        print('pr-robot move: interrupted', file=sys.stderr)
        return 130
    finally:
        client.destroy()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
