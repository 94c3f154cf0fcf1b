"""needle_imager: transverse B-mode frames of the needle at the probe plane.

Subscribes to the true tip pose (/needle/tip_pose/ground_truth), records it in the
ImagerCore's shaft history every tick and, on frame ticks (k % N == 0), publishes
/ultrasound/image (mono8, frame 'us_probe') and then /ultrasound/probe_pose (frame 'tissue'),
both with the stamp of the pose. Bad poses (NaN, off the tick grid) are counted and skipped.
"""

from __future__ import annotations

from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import sys

from geometry_msgs.msg import PoseStamped
from needle_plant import messages
from needle_plant.graph_node import GraphNode
from needle_plant.lockstep import OLD, TickBuffer
from needle_plant.ticks import frames_per_tick, is_frame_tick, period_ns, tick_index
from needle_tracker.chain import ImagerCore
from needle_tracker.errors import NeedleTrackerError, TrackerConfigError
from needle_tracker.msg_conv import image_msg, pose_from_msg, stamp_ns
from needle_tracker.params import IMAGER_PARAMETERS, validate_imager

WARN_THROTTLE_S = 2.0


class ImagerNode(GraphNode):
    """Renders a frame from the ground-truth pose of every frame tick."""

    def __init__(self) -> None:
        super().__init__('needle_imager', warn_period_s=WARN_THROTTLE_S)
        # every imager parameter shapes the images already drawn: all read-only
        values = self.declare(IMAGER_PARAMETERS, error=TrackerConfigError)
        self.params = validate_imager(values)  # TrackerConfigError -> main exits 2
        self.core = ImagerCore(self.params)
        self.dt_ns = period_ns('control_period_s', self.params['control_period_s'])
        self.n_per_frame = frames_per_tick(
            self.params['control_period_s'], self.params['frame_period_s']
        )
        self.grid = TickBuffer(self.dt_ns, ())  # the stamp rules of the chain (lockstep.py)
        self._last_frame_msgs: tuple | None = None  # (image, probe pose) of the last frame tick
        self.frames = 0
        self.bad_messages = 0

        self.image_pub = self.publisher('/ultrasound/image')
        self.probe_pub = self.publisher('/ultrasound/probe_pose')
        self.subscribe('/needle/tip_pose/ground_truth', self.on_pose)
        self.get_logger().info(
            f'imaging every {self.n_per_frame} ticks of {self.params["control_period_s"]} s, '
            f'probe lag {self.params["probe_lag_m"]} m'
        )

    def _bad(self, why: str) -> None:
        self.bad_messages += 1
        self.drops.count('/needle/tip_pose/ground_truth', why)

    def on_pose(self, msg: PoseStamped) -> None:
        """Record the pose; render and publish on frame ticks."""
        t_ns = stamp_ns(msg.header)
        try:
            p, R = pose_from_msg(msg.pose)
        except NeedleTrackerError as err:
            self._bad(f'ground-truth pose at {t_ns} ns: {err}')
            return
        why = self.grid.check(t_ns)
        if why == OLD:
            if t_ns == self.grid.last_ns and self._last_frame_msgs is not None:
                # the plant re-sends a tick when its command did not come: the frame may be
                # what was lost, so send it again (consumers ignore what they already have)
                image, probe = self._last_frame_msgs
                self.image_pub.publish(image)
                self.probe_pub.publish(probe)
            return  # a re-sent tick (lockstep) or an old message: already imaged
        if why is not None:
            self._bad(f'ground-truth pose: stamp {t_ns} ns is {why.replace("_", " ")}')
            return
        k = tick_index(t_ns, self.dt_ns)
        t_s = t_ns * 1e-9
        try:
            self.core.observe(t_s, p, R)
        except NeedleTrackerError as err:
            self._bad(f'ground-truth pose at {t_ns} ns: {err}')
            return
        self.grid.done(t_ns)
        if not is_frame_tick(k, self.n_per_frame):
            self._last_frame_msgs = None
            return
        frame = self.core.render(t_s)
        image = image_msg(frame.image, 'mono8', t_ns, 'us_probe')
        self.image_pub.publish(image)
        probe = messages.pose_stamped(t_ns, (0.0, 0.0, frame.probe_depth_m), messages.IDENTITY)
        self.probe_pub.publish(probe)
        self._last_frame_msgs = (image, probe)
        self.frames += 1


def main(args: list[str] | None = None) -> int:
    """Console script imager_node (exit status 2 on bad parameters)."""
    return run_node(
        ImagerNode, args=args, logger_name='needle_imager', config_errors=(TrackerConfigError,)
    )


if __name__ == '__main__':
    sys.exit(main())
