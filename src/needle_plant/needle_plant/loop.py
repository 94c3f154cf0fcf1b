"""What the plant node does with each command and timer tick, without ROS (unit-tested).

The plant node decodes /needle/joint_commands with :func:`needle_plant.codecs.joint_command`
and hands the result (or the decoding error) to a :class:`PlantLoop`; each call says whether a
new tick was stepped (the node then publishes the state) and what to log. The rules:

- **lockstep** (pacing max): the command stamped with the current tick steps the plant; one
  for an earlier tick is a duplicate (ignored), one for a later tick is refused; a bad command
  is counted and does *not* step the tick (it waits for a valid one);
- **realtime**: the newest command is held and a timer steps; a command older than the one in
  use is ignored; when the command in use is older than ``command_timeout_s`` the robot is
  held (insertion stopped, rotation held) until commands come again;
- the run ends at the scenario's end (depth, time, the safety depth limit): no more steps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from needle_plant.errors import CommandError, PlantConfigError
from needle_plant.params import RUNTIME_TUNABLE, validate
from needle_plant.sim import WATCHDOG_COMMAND, PlantSim
from needle_plant.ticks import NS_PER_S

__all__ = ['PlantLoop', 'Step']


@dataclass
class Step:
    """What one command or timer tick led to."""

    stepped: bool = False  # a new tick: publish the state
    log: list[tuple[str, str]] = field(default_factory=list)  # (level, text)
    rejected: tuple[int, str] | None = None  # (stamp, why) of a refused command


class PlantLoop:
    """The PlantSim and the pacing rules of the plant node.

    Args:
        values: validated plant parameters (needle_plant.params.validate).
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.sim = PlantSim(dict(values))
        self.started = False
        self.finished = False
        self.rejected = 0
        self._next_preroll_ns: int | None = None  # steady clock
        self.command_stamp_ns: int | None = None  # realtime: stamp of the command in use
        self.watchdog_active = False

    @property
    def lockstep(self) -> bool:
        return self.sim.params['pacing'] == 'max'

    def start(self, values: Mapping[str, Any]) -> None:
        """Start at tick 0 (with `values`, when the parameters changed before the start)."""
        if dict(values) != self.sim.params:
            self.sim = PlantSim(dict(values))
        self.started = True

    def change_parameters(
        self, current: Mapping[str, Any], changes: Mapping[str, Any]
    ) -> str | None:
        """A parameter set request: `changes` (name -> value) over the `current` values. Return
        why it is refused, or None when it is accepted.

        Before the start every parameter may change (the start reads them all again); while
        running only RUNTIME_TUNABLE ones, and a new realtime_factor takes effect at once (the
        node then restarts its pacer with ``sim.params['realtime_factor']``).
        """
        if not changes:
            return None
        if self.started:
            refused = sorted(n for n in changes if n not in RUNTIME_TUNABLE)
            if refused:
                return (
                    f'{", ".join(refused)}: read-only while running '
                    f'(tunable: {", ".join(RUNTIME_TUNABLE)})'
                )
        try:
            new = validate({**current, **changes})
        except PlantConfigError as err:
            return str(err)
        if self.started and 'realtime_factor' in changes:
            self.sim.params['realtime_factor'] = new['realtime_factor']
        return None

    def preroll_due(self, now_ns: int, period_s: float) -> bool:
        """Whether the pre-start /clock of 1 ns is due at steady time `now_ns` (one every
        `period_s` of wall time).

        rcl counts a ROS clock as started only above 0, and rosbag2's recorder with
        --use-sim-time subscribes to nothing before that; tick 0 is at t = 0. So without a
        clock before the start, such a recorder would miss the first tick (or, if the start
        waits for it, never start). The pre-roll is the only /clock not on the tick grid; the
        step back to t = 0 at the start is the one jump back in time of a run.
        """
        if self._next_preroll_ns is not None and now_ns < self._next_preroll_ns:
            return False
        self._next_preroll_ns = now_ns + round(period_s * 1e9)
        return True

    def resend_due(self, waited_s: float) -> str | None:
        """Lockstep with lockstep_resend_s > 0: the warning to log when the current tick is to
        be published again, `waited_s` wall seconds after it was; else None."""
        p = self.sim.params
        if not self.started or self.finished or p['pacing'] != 'max':
            return None
        resend_s = p['lockstep_resend_s']
        if resend_s <= 0.0 or waited_s < resend_s:
            return None
        return (
            f'no joint command for t = {self.sim.t_ns} ns within {waited_s:.2f} s '
            f'(lockstep_resend_s {resend_s} s); re-publishing'
        )

    def _reject(self, t_ns: int, why: str, step: Step) -> Step:
        self.rejected += 1
        step.rejected = (t_ns, why)
        n = self.rejected
        if n <= 3 or n % 100 == 0:  # throttled by count: the sim may run far faster than wall
            then = (
                'waiting for a valid command for this tick'
                if self.lockstep
                else 'keeping the previous command'
            )
            step.log.append(
                ('warning', f'rejected joint command {n} (stamp {t_ns} ns): {why}; {then}')
            )
        return step

    def _finish(self, step: Step) -> bool:
        reason = self.sim.finished_reason()
        if reason is None:
            return False
        self.finished = True
        step.log.append(
            (
                'info',
                f'insertion finished: {reason} (t = {self.sim.t_ns} ns, tick {self.sim.k}, '
                f'depth {self.sim.plant.p[2]:.6f} m, {self.rejected} rejected commands)',
            )
        )
        return True

    def command(self, t_ns: int, cmd: Sequence[float] | Exception) -> Step:
        """A command stamped t_ns: the decoded (ins_pos, ins_vel, rot_pos, rot_vel), or the
        error that decoding it raised."""
        step = Step()
        if not self.started or self.finished:
            return step
        if self.lockstep:
            if t_ns < self.sim.t_ns:
                return step  # a duplicate for a tick already stepped
            if t_ns > self.sim.t_ns:
                return self._reject(t_ns, f'stamp ahead of the plant at {self.sim.t_ns} ns', step)
        elif self.command_stamp_ns is not None and t_ns < self.command_stamp_ns:
            return step  # older than the command in use
        if isinstance(cmd, Exception):
            return self._reject(t_ns, str(cmd), step)
        try:
            self.sim.apply(cmd)
        except CommandError as err:
            return self._reject(t_ns, str(err), step)
        if not self.lockstep:
            self.command_stamp_ns = t_ns
            if self.watchdog_active:
                self.watchdog_active = False
                step.log.append(('info', f'joint commands resumed at t = {t_ns} ns'))
            return step
        if not self._finish(step):
            self.sim.step()
            step.stepped = True
        return step

    def timer_tick(self) -> Step:
        """The realtime pacer fired: step with the command in use (or hold the robot)."""
        step = Step()
        if self.finished or self._finish(step):
            return step
        timeout_ns = round(self.sim.params['command_timeout_s'] * NS_PER_S)
        # Before the first command its age counts from t = 0: a grace period at the start.
        last_ns = 0 if self.command_stamp_ns is None else self.command_stamp_ns
        if self.sim.t_ns - last_ns > timeout_ns:
            self.sim.apply(WATCHDOG_COMMAND)
            if not self.watchdog_active:
                self.watchdog_active = True
                step.log.append(
                    (
                        'warning',
                        f'command watchdog: no joint command newer than '
                        f'{self.sim.params["command_timeout_s"]} s at t = {self.sim.t_ns} ns; '
                        'insertion stopped, rotation held',
                    )
                )
        self.sim.step()
        step.stepped = True
        return step
