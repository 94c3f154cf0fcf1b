"""What the tracker node does with each input, without ROS (unit-tested without processes).

The node decodes messages (needle_plant.codecs, needle_tracker.msg_conv) and hands the values
to a :class:`TrackerLoop`; each call returns the estimates to publish. The rules:

- inputs are paired by stamp in a :class:`needle_plant.lockstep.TickBuffer` (only valid ones:
  a bad message never stands in for a tick's input);
- tick t is computed when its joint state is there and, on a frame tick, the frame's inputs
  (image and probe pose for ultrasound; the true pose for em / kf / ground_truth; the true pose
  on every tick for an EM on its own clock or a position sensor with a latency, and the EM
  coil's true pose when the coil sits behind the tip); a joint state
  of a later tick means this tick's frame is not coming (realtime) and the tick is computed
  without it (predict only);
- with trigger 'image' (a replayed bag without joint states) each image with its probe pose
  is a tick, with the latest joint state (zeros before any);
- a core error holds the last estimate (status 'predicting') so the loop never stalls;
- a joint state of the last computed tick again is the plant re-sending it (``resend``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from needle_plant.lockstep import OLD, LoopOutput, TickBuffer
from needle_plant.ticks import frames_per_tick, is_frame_tick, period_ns, tick_index
from needle_tracker.chain import TrackerCore, TrackOutput
from needle_tracker.errors import NeedleTrackerError

__all__ = ['Output', 'TrackerLoop']


@dataclass
class Output(LoopOutput):
    """What one input led to: estimates to publish (stamp, output, frame used), inputs refused."""

    estimates: list[tuple[int, TrackOutput, bool]] = field(default_factory=list)


class TrackerLoop:
    """The TrackerCore, its inputs and the tick rules of the tracker node.

    Args:
        params: validated tracker parameters (needle_tracker.params.validate_tracker).
    """

    def __init__(self, params: Mapping[str, Any]) -> None:
        self.params = dict(params)
        self.core = TrackerCore(self.params)
        self.feedback = self.params['feedback']
        self.image_trigger = self.params['trigger'] == 'image'
        self.dt_ns = period_ns('control_period_s', self.params['control_period_s'])
        self.n_per_frame = frames_per_tick(
            self.params['control_period_s'], self.params['frame_period_s']
        )
        self.inputs = TickBuffer(self.dt_ns, ('joints', 'image', 'probe', 'truth', 'coil'))
        # sensors that read the truth on every tick, not only on frame ticks: the EM on its own
        # clock, a position sensor with a latency (needle_tracker.params, realism)
        self.truth_every_tick = self.feedback == 'ground_truth' or (
            (self.feedback == 'em' and self.params['em_rate_hz'] > 0.0)
            or (self.feedback == 'kf' and self.params['sensor_latency_s'] > 0.0)
        )
        self.needs_coil = self.feedback == 'em' and self.params['em_coil_offset_m'] > 0.0
        self.latest_joints: NDArray[np.float64] | None = None
        self.last_output: TrackOutput | None = None
        self.ticks = 0

    # ------------------------------------------------------------------ inputs

    def joints(self, t_ns: int, q: NDArray[np.float64]) -> Output:
        """A valid joint state (insertion m, rotation rad, and their rates) of tick t_ns."""
        out = Output()
        why = self.inputs.check(t_ns)
        if why == OLD:
            out.resend = t_ns == self.inputs.last_ns
            return out
        if self.image_trigger:
            if why is None:
                self.latest_joints = q
            return out
        if self.inputs.store('joints', t_ns, q, out, '/needle/joint_states'):
            self.latest_joints = q
            self._process(out)
        return out

    def image(self, t_ns: int, image: NDArray[np.uint8]) -> Output:
        """A valid mono8 frame of tick t_ns."""
        return self._frame('image', '/ultrasound/image', t_ns, image)

    def probe(self, t_ns: int, depth_m: float) -> Output:
        """A valid probe-plane depth [m] of tick t_ns."""
        return self._frame('probe', '/ultrasound/probe_pose', t_ns, float(depth_m))

    def truth(self, t_ns: int, pose: tuple[NDArray[np.float64], NDArray[np.float64]]) -> Output:
        """A valid true tip pose (p, R) of tick t_ns (em / kf / ground_truth feedback)."""
        return self._frame('truth', '/needle/tip_pose/ground_truth', t_ns, pose)

    def coil(self, t_ns: int, pose: tuple[NDArray[np.float64], NDArray[np.float64]]) -> Output:
        """A valid true pose (p, R) of the EM coil of tick t_ns (em with a coil offset)."""
        return self._frame('coil', '/needle/em_coil_pose/ground_truth', t_ns, pose)

    def _frame(self, kind: str, topic: str, t_ns: int, value: Any) -> Output:
        out = Output()
        if self.inputs.store(kind, t_ns, value, out, topic):
            self._process(out)
        return out

    # ------------------------------------------------------------------ ticks

    def frame_tick(self, t_ns: int) -> bool:
        return is_frame_tick(tick_index(t_ns, self.dt_ns), self.n_per_frame)

    def _complete(self, t_ns: int) -> bool:
        has = self.inputs.has
        if self.needs_coil and not has('coil', t_ns):
            return False
        if self.truth_every_tick:
            return has('truth', t_ns)
        if not self.frame_tick(t_ns):
            return True
        if self.feedback == 'ultrasound':
            return has('image', t_ns) and has('probe', t_ns)
        return has('truth', t_ns)

    def _process(self, out: Output) -> None:
        if self.image_trigger:
            for t_ns in self.inputs.common('image', 'probe'):
                q = self.latest_joints if self.latest_joints is not None else np.zeros(4)
                self._tick(t_ns, q, True, out)
            return
        while pending := self.inputs.stamps('joints'):
            t_ns = pending[0]
            # A later tick's joint_states means this tick's frame is not coming (realtime).
            if not self._complete(t_ns) and len(pending) == 1:
                return
            self._tick(t_ns, self.inputs.get('joints', t_ns), self.frame_tick(t_ns), out)

    def _tick(self, t_ns: int, q: NDArray[np.float64], frame_tick: bool, out: Output) -> None:
        get = self.inputs.get
        image, probe, truth = get('image', t_ns), get('probe', t_ns), get('truth', t_ns)
        if image is None or probe is None:
            image = probe = None
        truth_p, truth_R = (None, None) if truth is None else truth
        coil = get('coil', t_ns)
        coil_p, coil_R = (None, None) if coil is None else coil
        if self.feedback in ('em', 'kf') and truth is None:
            frame_tick = False  # no true pose to simulate the sensor from: predict only
        self.inputs.done(t_ns)
        try:
            result = self.core.step(
                t_ns * 1e-9,
                q,
                frame_tick=frame_tick,
                image=image,
                probe_depth_m=probe,
                truth_p=truth_p,
                truth_R=truth_R,
                truth_coil_p=coil_p,
                truth_coil_R=coil_R,
            )
        except NeedleTrackerError as err:
            out.refused.append(('tick', f'{t_ns} ns: {err}'))
            if self.last_output is None:
                return
            result = self.last_output  # hold the last estimate so the loop does not stall
            result.status = 'predicting'
        self.last_output = result
        self.ticks += 1
        out.estimates.append((t_ns, result, frame_tick and image is not None))
