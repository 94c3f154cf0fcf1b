"""The messages the nodes publish, built from arrays (message packages only, no rclpy).

The inverse readers are in :mod:`needle_plant.codecs`; every stamp is a tick's integer
nanoseconds (:mod:`needle_plant.ticks`), every rotation goes through
:func:`needle_plant.kinematics.quaternion_from_rotation` (so every reader sees the same R).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from needle_plant.codecs import JOINT_NAMES
from needle_plant.kinematics import quaternion_from_rotation
from needle_plant.ticks import ns_to_stamp
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

__all__ = [
    'TISSUE_FRAME',
    'clock',
    'diagnostics',
    'estimate_covariances',
    'joint_state',
    'odometry',
    'pose_stamped',
    'quaternion',
    'stamp',
    'transforms',
]

TISSUE_FRAME = 'tissue'
#: the orientation of a pose that has none (identity)
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def stamp(header: Any, t_ns: int) -> None:
    """Set a std_msgs/Header stamp to the tick t_ns [ns]."""
    header.stamp.sec, header.stamp.nanosec = ns_to_stamp(t_ns)


def quaternion(R: NDArray[np.float64] | None) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (the identity for None)."""
    return IDENTITY if R is None else tuple(quaternion_from_rotation(R))  # type: ignore[return-value]


def clock(t_ns: int) -> Clock:
    """rosgraph_msgs/Clock at t_ns."""
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = ns_to_stamp(t_ns)
    return msg


def joint_state(t_ns: int, position: Iterable[float], velocity: Iterable[float]) -> JointState:
    """sensor_msgs/JointState of the two joints (insertion m, rotation rad); NaN = unused."""
    msg = JointState()
    stamp(msg.header, t_ns)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = []
    return msg


def pose_stamped(
    t_ns: int, p: Iterable[float], quat: Iterable[float], frame_id: str = TISSUE_FRAME
) -> PoseStamped:
    """geometry_msgs/PoseStamped of a position [m] and a quaternion (x, y, z, w)."""
    msg = PoseStamped()
    stamp(msg.header, t_ns)
    msg.header.frame_id = frame_id
    pos, ori = msg.pose.position, msg.pose.orientation
    pos.x, pos.y, pos.z = (float(v) for v in p)
    ori.x, ori.y, ori.z, ori.w = (float(v) for v in quat)
    return msg


def transforms(
    t_ns: int, child_frame_id: str, p: Iterable[float], quat: Iterable[float]
) -> TFMessage:
    """tf2_msgs/TFMessage with one transform tissue -> child_frame_id."""
    tf = TransformStamped()
    stamp(tf.header, t_ns)
    tf.header.frame_id = TISSUE_FRAME
    tf.child_frame_id = child_frame_id
    tr, rot = tf.transform.translation, tf.transform.rotation
    tr.x, tr.y, tr.z = (float(v) for v in p)
    rot.x, rot.y, rot.z, rot.w = (float(v) for v in quat)
    return TFMessage(transforms=[tf])


def odometry(
    t_ns: int,
    child_frame_id: str,
    p: Iterable[float],
    quat: Iterable[float],
    pose_cov: NDArray[np.float64],
    v: Iterable[float],
    twist_cov: NDArray[np.float64],
) -> Odometry:
    """nav_msgs/Odometry in the tissue frame (twist in the tissue frame too).

    Args:
        pose_cov, twist_cov: the 6 x 6 covariances (rows: x, y, z, rotation about x, y, z).
    """
    msg = Odometry()
    stamp(msg.header, t_ns)
    msg.header.frame_id = TISSUE_FRAME
    msg.child_frame_id = child_frame_id
    pos, ori = msg.pose.pose.position, msg.pose.pose.orientation
    pos.x, pos.y, pos.z = (float(x) for x in p)
    ori.x, ori.y, ori.z, ori.w = (float(x) for x in quat)
    msg.pose.covariance = np.asarray(pose_cov, dtype=float).reshape(-1).tolist()
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = (float(x) for x in v)
    msg.twist.covariance = np.asarray(twist_cov, dtype=float).reshape(-1).tolist()
    return msg


def estimate_covariances(
    position_cov: NDArray[np.float64],
    velocity_cov: NDArray[np.float64],
    rotation_cov: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The 6 x 6 pose and twist covariances of a tip estimate (nav_msgs/Odometry).

    Rows and columns: x, y, z, rotation about x, y, z. The pose covariance holds the position
    block (3, 3) [m^2] and the rotation block (3, 3) [rad^2], which is ``-1`` on the diagonal
    when the orientation is not estimated (`rotation_cov` None: the rule
    :func:`needle_plant.codecs.estimate` reads); the twist covariance holds the linear
    velocity block (3, 3) [m^2/s^2], zeros elsewhere.
    """
    pose_cov = np.zeros((6, 6))
    pose_cov[:3, :3] = position_cov
    pose_cov[3:, 3:] = -np.eye(3) if rotation_cov is None else rotation_cov
    twist_cov = np.zeros((6, 6))
    twist_cov[:3, :3] = velocity_cov
    return pose_cov, twist_cov


def diagnostics(
    t_ns: int,
    name: str,
    level: bytes,
    message: str,
    values: Mapping[str, float],
    texts: Mapping[str, str] | None = None,
) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray with one status; numbers as repr(float), then texts."""
    status = DiagnosticStatus()
    status.name = name
    status.level = level
    status.message = message
    status.values = [KeyValue(key=k, value=repr(float(v))) for k, v in values.items()]
    status.values += [KeyValue(key=k, value=v) for k, v in (texts or {}).items()]
    msg = DiagnosticArray()
    stamp(msg.header, t_ns)
    msg.status = [status]
    return msg
