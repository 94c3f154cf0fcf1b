"""needle_tracker: one tip estimate per control tick from the encoders and the sensor frames.

Inputs are buffered by stamp. With trigger 'joint_states' (the live graph) tick k is computed
when /needle/joint_states(t_k) is there and, on frame ticks, what the feedback measures:
the ultrasound image + probe pose of t_k, or the ground-truth pose of t_k (feedback em / kf /
ground_truth: this node simulates those sensors). If joint_states(t_(k+1)) arrives while tick
k still waits (realtime pacing only), tick k is computed without the missing frame. With
trigger 'image' (replayed bags) a tick is computed for every stamp with an image and a probe
pose, with the latest joint_states received, if any.

Per tick: /needle/tip_estimate (nav_msgs/Odometry), then /needle/tracker/status
(diagnostic_msgs/DiagnosticArray), /tf tissue -> needle_tip_estimate, and on frame ticks
/needle/tracker/debug_image (rgb8) when debug_image is true. Messages with an already
processed stamp are ignored; bad messages (wrong encoding or size, empty image, NaN pose,
stamp off the grid) are counted, warned about (throttled) and skipped.
"""

from __future__ import annotations

from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import sys
from collections.abc import Callable
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from needle_plant import codecs, messages
from needle_plant.graph_node import GraphNode
from needle_tracker.chain import TrackOutput
from needle_tracker.errors import NeedleTrackerError, TrackerConfigError
from needle_tracker.loop import Output, TrackerLoop
from needle_tracker.msg_conv import image_msg, mono8_from_msg, pose_from_msg, stamp_ns
from needle_tracker.params import TRACKER_BOUNDS as BOUNDS
from needle_tracker.params import TRACKER_PARAMETERS, validate_tracker
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import Image, JointState

WARN_THROTTLE_S = 2.0
ESTIMATE_FRAME = 'needle_tip_estimate'
TUNABLE = ('debug_image',)  # may change while running; every other parameter is read-only
_LEVEL = {
    'tracking': DiagnosticStatus.OK,
    'predicting': DiagnosticStatus.WARN,
    'lost': DiagnosticStatus.ERROR,
}


def _joints(msg: JointState) -> NDArray[np.float64]:
    """(insertion_m, rotation_rad, insertion_mps, rotation_radps) of a joint state."""
    return np.array(codecs.joint_state(msg))


def _pose(msg: PoseStamped) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(p (3,) [m], R (3, 3)) of a pose."""
    return pose_from_msg(msg.pose)


def _probe_depth_m(msg: PoseStamped) -> float:
    """The probe plane's depth z [m] of a probe pose."""
    p, _ = pose_from_msg(msg.pose)
    return float(p[2])


class TrackerNode(GraphNode):
    """Decodes the tick's inputs and hands them to a TrackerLoop; publishes its estimates."""

    def __init__(self) -> None:
        super().__init__('needle_tracker', warn_period_s=WARN_THROTTLE_S)
        values = self.declare(
            TRACKER_PARAMETERS, tunable=TUNABLE, bounds=BOUNDS, error=TrackerConfigError
        )
        self.params = validate_tracker(values)  # TrackerConfigError -> main exits 2
        self.loop = TrackerLoop(self.params)
        self.core = self.loop.core
        self.feedback = self.params['feedback']
        self.debug_image = bool(self.params['debug_image'])
        self.shape = self.core.geometry.shape
        self._last_estimate_msg: Odometry | None = None  # re-sent when the plant re-sends
        self.bad_messages = 0
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.estimate_pub = self.publisher('/needle/tip_estimate')
        self.status_pub = self.publisher('/needle/tracker/status')
        self.debug_pub = self.publisher('/needle/tracker/debug_image')
        self.tf_pub = self.publisher('/tf')
        self._input('/needle/joint_states', _joints, self.loop.joints)
        if self.feedback == 'ultrasound':
            self._input('/ultrasound/image', self._mono8, self.loop.image)
            self._input('/ultrasound/probe_pose', _probe_depth_m, self.loop.probe)
        if self.feedback in ('em', 'kf', 'ground_truth'):
            self._input('/needle/tip_pose/ground_truth', _pose, self.loop.truth)
        if self.loop.needs_coil:
            self._input('/needle/em_coil_pose/ground_truth', _pose, self.loop.coil)
        self.get_logger().info(
            f'feedback {self.feedback}, frames every {self.loop.n_per_frame} ticks, '
            f'trigger {self.params["trigger"]}'
        )

    def on_set_parameters(self, params) -> SetParametersResult:
        """debug_image may change while running (the rest is read-only by its descriptor)."""
        for p in params:
            if p.name not in TUNABLE or p.value == self.params[p.name]:
                continue
            try:
                validate_tracker({**self.params, p.name: p.value})
            except TrackerConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        for p in params:
            if p.name == 'debug_image':
                self.debug_image = bool(p.value)
                self.params['debug_image'] = self.debug_image
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs

    def _bad(self, topic: str, why: str) -> None:
        self.bad_messages += 1
        self.drops.count(topic, why)

    def _input(
        self, topic: str, decode: Callable[[Any], Any], feed: Callable[[int, Any], Output]
    ) -> None:
        """Subscribe to `topic`: each message is decoded (a bad one is counted, warned about
        and skipped), then fed to the loop with its stamp [ns]."""

        def on_message(msg: Any) -> None:
            t_ns = stamp_ns(msg.header)
            try:
                value = decode(msg)
            except (NeedleTrackerError, codecs.MessageError) as err:
                self._bad(topic, f'at {t_ns} ns: {err}')
                return
            self._handle(feed(t_ns, value))

        self.subscribe(topic, on_message)

    def _mono8(self, msg: Image) -> NDArray[np.uint8]:
        return mono8_from_msg(msg, self.shape)

    # ------------------------------------------------------------------ outputs

    def _handle(self, out: Output) -> None:
        for topic, why in out.refused:
            self._bad(topic, why)
        if out.resend and self._last_estimate_msg is not None:
            self.estimate_pub.publish(self._last_estimate_msg)  # the plant re-sent the tick
        for t_ns, result, debug in out.estimates:
            self._publish(t_ns, result, debug=debug)

    def _publish(self, t_ns: int, out: TrackOutput, *, debug: bool) -> None:
        quat = messages.quaternion(out.rotation)
        cov, tcov = messages.estimate_covariances(
            out.position_cov, out.velocity_cov, out.rotation_cov
        )
        odom = messages.odometry(t_ns, ESTIMATE_FRAME, out.position, quat, cov, out.velocity, tcov)
        self.estimate_pub.publish(odom)
        self._last_estimate_msg = odom
        values = {'nis': out.nis, **out.counters, 'bad_messages': self.bad_messages}
        self.status_pub.publish(
            messages.diagnostics(
                t_ns,
                'needle_tracker',
                _LEVEL[out.status],
                out.status,
                values,
                {'feedback': self.feedback},
            )
        )
        self.tf_pub.publish(messages.transforms(t_ns, ESTIMATE_FRAME, out.position, quat))
        if debug and self.debug_image and self.feedback == 'ultrasound':
            # cv2 types its result as MatLike (any dtype); BGR2RGB keeps the uint8
            rgb = cast(
                'NDArray[np.uint8]', cv2.cvtColor(self.core.render_debug(), cv2.COLOR_BGR2RGB)
            )
            self.debug_pub.publish(image_msg(rgb, 'rgb8', t_ns, 'us_probe'))


def main(args: list[str] | None = None) -> int:
    """Console script tracker_node (exit status 2 on bad parameters)."""
    return run_node(
        TrackerNode, args=args, logger_name='needle_tracker', config_errors=(TrackerConfigError,)
    )


if __name__ == '__main__':
    sys.exit(main())
