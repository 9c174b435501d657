"""
Progress of a launched move on stderr, as it happens (issue 14.5): one line per stage change
of each robot (from its ``controller/status``), the planning time when stage 2 starts, and the
verdict with the final errors when the MoveTo result arrives. Each line starts with
``pr-robot launch: <namespace>`` (``/`` for a single robot); the JSON summary stays on stdout.

Example::

    pr-robot launch: /r1 t=0.000 s STAGE_1
    pr-robot launch: /r1 t=11.145 s STAGE_AWAIT_PLAN
    pr-robot launch: /r1 t=11.145 s STAGE_2 (planned in 0.41 s wall)
    pr-robot launch: /r1 t=24.750 s STAGE_HOLD
    pr-robot launch: /r1 t=34.750 s STAGE_DONE
    pr-robot launch: /r1 result SUCCESSFUL: final error q1 +1.2e-08 m, q2 +1.3e-05 rad, ...
"""

from __future__ import annotations

import sys
import time
from typing import Any, Optional, TextIO

#: ControllerStatus.stage values (the message's constants): waiting for the plan, and the
#: two ends whose reason is shown.
_AWAIT_PLAN, _FAILED, _SAFE = 2, 6, 7


class LaunchProgress:
    """Prints the progress lines; ``enabled=False`` (``--quiet``) prints nothing."""

    def __init__(self, enabled: bool = True, stream: Optional[TextIO] = None) -> None:
        self.enabled = enabled
        self.stream = stream
        self.stage: dict[str, int] = {}
        self.await_wall: dict[str, float] = {}

    def _print(self, ns: str, text: str) -> None:
        if self.enabled:
            print(f'pr-robot launch: {ns or "/"} {text}', file=self.stream or sys.stderr,
                  flush=True)

    def status(self, ns: str, msg: Any) -> None:
        """A ``ControllerStatus`` of robot ``ns``: a line when its stage changed."""
        stage = int(msg.stage)
        if self.stage.get(ns) == stage:
            return
        self.stage[ns] = stage
        name = str(msg.stage_name) or str(stage)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        text = f't={t:.3f} s {name}'
        now = time.monotonic()
        if stage == _AWAIT_PLAN:
            self.await_wall[ns] = now
        elif ns in self.await_wall:
            text += f' (planned in {now - self.await_wall.pop(ns):.2f} s wall)'
        if msg.reason and stage in (_FAILED, _SAFE):
            text += f': {msg.reason}'
        self._print(ns, text)

    def result(self, ns: str, result: Any) -> None:
        """The ``MoveTo.Result`` of robot ``ns``: the verdict and the final errors."""
        if result is None:
            self._print(ns, 'result: none (the goal ended without one)')
            return
        e = [float(v) for v in result.final_error]
        try:
            from pr_robot_control.outcome import ErrorCode
            verdict = ErrorCode(int(result.error_code)).name
        except ValueError:
            verdict = str(int(result.error_code))
        text = f'result {verdict}'
        if len(e) == 4:
            text += (f': final error q1 {e[0]:+.2e} m, q2 {e[1]:+.2e} rad, '
                     f'dq1 {e[2]:+.2e} m/s, dq2 {e[3]:+.2e} rad/s')
        plan = getattr(result, 'plan', None)
        if plan is not None and getattr(plan, 'success', False):
            text += f'; plan {float(plan.wall_s):.3f} s (planner wall)'
        if result.error_code != 0 and result.error_string:
            text += f' ({result.error_string})'
        self._print(ns, text)
