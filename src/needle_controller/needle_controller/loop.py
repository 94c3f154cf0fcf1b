"""What the controller node does with each input, without ROS (unit-tested without processes).

The node converts messages with :mod:`needle_plant.codecs` and hands the values to a
:class:`ControllerLoop`; each call returns the commands to publish (stamp, JointCommand, the
law's state) and what to log. The rules:

- estimates and joint states are paired by stamp in a :class:`needle_plant.lockstep.TickBuffer`
  (only valid ones: a bad message never stands in for a tick's input); each complete tick is
  computed once, oldest first, when the law has the path / target it needs;
- a joint state with no estimate newer than the watchdog timeout gets the hold command
  (insertion stopped, rotation held) at once: the needle never advances blind;
- a law that refuses its input (ControllerInputError, ...) is answered with the hold command,
  and counted;
- a joint state of the last computed tick again means the plant re-sent that tick: the last
  command is sent again (``resend``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from needle_controller.base import DesiredPathLike, JointCommand, JointReading, TipEstimate
from needle_controller.errors import NeedleControllerError
from needle_controller.switching import ControllerCore
from needle_plant.lockstep import OLD, LoopOutput, TickBuffer
from needle_plant.ticks import ns_to_s, period_ns

__all__ = ['MAX_BUFFERED', 'ControllerLoop', 'Output']

#: how far ahead of the last tick an input may be [ticks] (realtime runs can lose partners)
MAX_BUFFERED = 200


@dataclass
class Output(LoopOutput):
    """What one input led to: commands to publish, messages to log (and inputs refused)."""

    commands: list[tuple[int, JointCommand, dict[str, float]]] = field(default_factory=list)
    log: list[tuple[str, str]] = field(default_factory=list)  # (level, text)


class ControllerLoop:
    """The law, its inputs and the tick rules of the controller node.

    Args:
        params: validated controller parameters (needle_controller.params.validate).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.core = ControllerCore(dict(params))
        self.dt_ns = period_ns('control_period_s', self.core.dt_s)
        self.inputs = TickBuffer(self.dt_ns, ('estimate', 'joints'), window_ticks=MAX_BUFFERED)
        self.path: DesiredPathLike | None = None
        self.target_m: NDArray[np.float64] | None = None
        self.last_estimate_ns: int | None = None
        self.last_estimate: TipEstimate | None = None
        self.law_errors = 0
        self._waiting_logged = False

    # ------------------------------------------------------------------ inputs

    def estimate(self, t_ns: int, est: TipEstimate) -> Output:
        """A valid tip estimate of tick t_ns."""
        out = Output()
        if not self.inputs.store('estimate', t_ns, est, out, 'tip_estimate'):
            return out
        if self.last_estimate_ns is None or t_ns > self.last_estimate_ns:
            self.last_estimate_ns, self.last_estimate = t_ns, est
        self._ticks(out)
        return out

    def joints(self, t_ns: int, joints: JointReading) -> Output:
        """A valid joint state of tick t_ns."""
        out = Output()
        if self.inputs.check(t_ns) == OLD:
            out.resend = t_ns == self.inputs.last_ns  # the plant re-sent this tick
            return out
        if not self.inputs.store('joints', t_ns, joints, out, 'joint_states'):
            return out
        t_s = ns_to_s(t_ns)
        was_tripped = self.core.tripped
        last_s = None if self.last_estimate_ns is None else ns_to_s(self.last_estimate_ns)
        if self.core.watchdog(t_s, last_s):
            if not was_tripped:
                age = 'none received' if last_s is None else f'newest at t={last_s:.3f} s'
                out.log.append(
                    (
                        'warning',
                        f'watchdog: no tip estimate within {self.core.watchdog_timeout_s} s at '
                        f't={t_s:.3f} s ({age}); holding the robot',
                    )
                )
            self._emit(t_ns, self.core.hold_command(joints), out)
            return out
        if was_tripped:
            out.log.append(('info', f'watchdog re-armed at t={t_s:.3f} s: estimates are back'))
        self._ticks(out)
        return out

    def set_path(self, path: DesiredPathLike) -> Output:
        """The planner's path (rebuilt from its samples)."""
        self.path = path
        out = Output()
        self._ticks(out)
        return out

    def set_target(self, target_m: NDArray[np.float64]) -> Output:
        """The planner's target [m] (finite)."""
        self.target_m = np.asarray(target_m, dtype=float)
        out = Output()
        self._ticks(out)
        return out

    def switch_refused(self, name: str) -> str | None:
        """Why controller_type `name` cannot be switched to now (None: it can)."""
        return self.core.missing_inputs(name, self.path, self.target_m, self.last_estimate)

    # ------------------------------------------------------------------ ticks

    def _ticks(self, out: Output) -> None:
        """Compute every tick whose estimate and joints are both here, oldest first."""
        if self.core.tripped:
            return
        for t_ns in self.inputs.common('estimate', 'joints'):
            if not self.core.ready(self.path, self.target_m):
                if not self._waiting_logged:
                    self._waiting_logged = True
                    out.log.append(
                        (
                            'info',
                            f'{self.core.pending or self.core.law_name}: waiting for the desired '
                            'path / target before the first command',
                        )
                    )
                return
            self._tick(t_ns, out)

    def _tick(self, t_ns: int, out: Output) -> None:
        est, joints = self.inputs.get('estimate', t_ns), self.inputs.get('joints', t_ns)
        t_s = ns_to_s(t_ns)
        switches = self.core.switches
        try:
            cmd = self.core.update(t_s, est, joints, self.path, self.target_m)
        except NeedleControllerError as err:
            self.law_errors += 1
            out.log.append(
                (
                    'throttled_warning',
                    f'{self.core.law_name} refused the input at t={t_s:.3f} s: {err}; holding '
                    f'the robot ({self.law_errors} such ticks)',
                )
            )
            cmd = self.core.hold_command(joints, law_error=True)
        if self.core.switches != switches and self.core.last_switch is not None:
            old, new, t_sw = self.core.last_switch
            out.log.append(('info', f'controller_type: {old} -> {new} at t={t_sw:.3f} s'))
            why = getattr(self.core.law, 'reaching_warning', None)
            if why:  # Fallahi's gains beyond the reaching condition (fallahi.py)
                out.log.append(('warning', f'{new}: {why}'))
        self._emit(t_ns, cmd, out)

    def _emit(self, t_ns: int, cmd: JointCommand, out: Output) -> None:
        out.commands.append((t_ns, cmd, self.core.state(cmd)))
        self.inputs.done(t_ns)
