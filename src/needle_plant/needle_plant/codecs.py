"""One reading of each message family of the graph (ROS-free: message objects by attribute).

Every node, the orchestrator's watcher and the bag analysis read messages through these
functions, so a message valid for one reader is valid for all of them. They work on rclpy's
message objects and on rosbags' deserialized ones alike (same field names), and raise
:class:`MessageError` naming the field, the value and the rule.

Rules:

- joint states and commands carry exactly the joints ``insertion`` (m) and ``rotation`` (rad),
  in that order (what the plant and the controller publish);
- a joint *state* has a finite position and velocity per joint;
- a joint *command* has 0 or one value per joint in ``position`` and in ``velocity``; NaN means
  "unused" (the plant checks the values against the robot's limits);
- a pose has a finite position and a finite quaternion of unit length (within
  :data:`UNIT_QUATERNION_TOL`), converted with :func:`needle_plant.kinematics.
  rotation_from_quaternion` (every consumer sees the same R);
- a desired path (nav_msgs/Path) has at least two poses with finite positions; its pose stamps
  are the sample times of a time-parametrised path, all zero for a depth-parametrised one;
- a target (geometry_msgs/PointStamped) has a finite point;
- a tip estimate (nav_msgs/Odometry) has a finite position and velocity, a 6 x 6 pose
  covariance whose rotation block is ``-1`` on the diagonal when the orientation is not
  estimated, and otherwise a pose orientation as above.
"""

from __future__ import annotations

import math
import struct
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from needle_plant.errors import NeedlePlantError
from needle_plant.kinematics import rotation_from_quaternion
from needle_plant.ticks import stamp_to_ns

__all__ = [
    'JOINT_NAMES',
    'UNIT_QUATERNION_TOL',
    'MessageError',
    'cdr_header',
    'cdr_joint_names',
    'cdr_pose_stamped',
    'cdr_string',
    'estimate',
    'joint_command',
    'joint_state',
    'path',
    'point',
    'pose',
    'stamp_ns',
]

JOINT_NAMES = ('insertion', 'rotation')
#: largest | |q| - 1 | of an accepted pose quaternion (the plant's are unit to ~1e-16)
UNIT_QUATERNION_TOL = 1e-3


class MessageError(NeedlePlantError, ValueError):
    """A message whose content breaks a rule of its family (module docstring)."""


def stamp_ns(header: Any) -> int:
    """Integer nanoseconds of a std_msgs/Header stamp."""
    return stamp_to_ns(header.stamp.sec, header.stamp.nanosec)


def _joint_order(msg: Any) -> list[int]:
    names = [str(n) for n in msg.name]
    if names != list(JOINT_NAMES):
        raise MessageError(f'joint names {names}, expected {list(JOINT_NAMES)}')
    return [0, 1]


def joint_state(msg: Any) -> tuple[float, float, float, float]:
    """(insertion_m, rotation_rad, insertion_mps, rotation_radps) of a sensor_msgs/JointState.

    Raises:
        MessageError: names other than JOINT_NAMES, arrays of another length, or non-finite
            values.
    """
    order = _joint_order(msg)
    pos, vel = list(msg.position), list(msg.velocity)
    if len(pos) != len(order) or len(vel) != len(order):
        raise MessageError(
            f'joint state position and velocity need {len(order)} values each, '
            f'got {len(pos)} and {len(vel)}'
        )
    q = (float(pos[order[0]]), float(pos[order[1]]), float(vel[order[0]]), float(vel[order[1]]))
    if not all(math.isfinite(v) for v in q):
        raise MessageError(f'joint state values must be finite, got {list(q)}')
    return q


def joint_command(msg: Any) -> tuple[float, float, float, float]:
    """(ins_pos, ins_vel, rot_pos, rot_vel) of a sensor_msgs/JointState command; NaN = unused.

    Raises:
        MessageError: names other than JOINT_NAMES, or position / velocity with a length other
            than 0 or one value per joint.
    """
    order = _joint_order(msg)
    out: dict[str, tuple[float, float]] = {}
    for label in ('position', 'velocity'):
        values = list(getattr(msg, label))
        if len(values) not in (0, len(order)):
            raise MessageError(
                f'command {label} must have 0 or {len(order)} entries (one per name), '
                f'got {len(values)}'
            )
        out[label] = (
            (float(values[order[0]]), float(values[order[1]])) if values else (math.nan,) * 2
        )
    pos, vel = out['position'], out['velocity']
    return pos[0], vel[0], pos[1], vel[1]


def pose(msg: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(p (3,) [m], R (3, 3)) of a geometry_msgs/Pose.

    Raises:
        MessageError: non-finite position, or a quaternion that is not unit length.
    """
    p = np.array([msg.position.x, msg.position.y, msg.position.z], dtype=float)
    o = msg.orientation
    q = (float(o.x), float(o.y), float(o.z), float(o.w))
    if not (np.all(np.isfinite(p)) and all(math.isfinite(v) for v in q)):
        raise MessageError(f'pose must be finite, got position {p.tolist()}, quaternion {q}')
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > UNIT_QUATERNION_TOL:
        raise MessageError(
            f'pose orientation must be a unit quaternion (|q| within {UNIT_QUATERNION_TOL} of '
            f'1), got |q| = {norm:.6g}'
        )
    return p, rotation_from_quaternion(*q)


def path(msg: Any) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """(points (n, 3) [m], sample times (n,) [s] or None) of a nav_msgs/Path desired path (None:
    every pose stamp is zero, a depth-parametrised path).

    Raises:
        MessageError: fewer than two poses, or a non-finite position.
    """
    n = len(msg.poses)
    points = np.array(
        [[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z] for ps in msg.poses],
        dtype=float,
    ).reshape(n, 3)
    if n < 2 or not np.all(np.isfinite(points)):
        raise MessageError(f'{n} poses, need >= 2 finite ones')
    stamps = np.array([stamp_ns(ps.header) for ps in msg.poses], dtype=np.int64)
    return points, None if not np.any(stamps) else cast('NDArray[np.float64]', stamps * 1e-9)


def point(msg: Any) -> NDArray[np.float64]:
    """The point (3,) [m] of a geometry_msgs/PointStamped.

    Raises:
        MessageError: a non-finite coordinate.
    """
    t = np.array([msg.point.x, msg.point.y, msg.point.z], dtype=float)
    if not np.all(np.isfinite(t)):
        raise MessageError(f'non-finite point {t.tolist()}')
    return t


def estimate(
    msg: Any,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
    """(p (3,) [m], v (3,) [m/s], R (3, 3) or None) of a nav_msgs/Odometry tip estimate.

    Raises:
        MessageError: non-finite position / velocity, a covariance that is not 6 x 6, or an
            estimated orientation that is not a unit quaternion.
    """
    pos, lin = msg.pose.pose.position, msg.twist.twist.linear
    p = np.array([pos.x, pos.y, pos.z], dtype=float)
    v = np.array([lin.x, lin.y, lin.z], dtype=float)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        raise MessageError(
            f'estimate position and velocity must be finite, got {p.tolist()} {v.tolist()}'
        )
    cov = np.asarray(msg.pose.covariance, dtype=float)
    if cov.shape != (36,):
        raise MessageError(f'estimate pose covariance has {cov.size} elements, expected 36')
    if np.all(cov[[21, 28, 35]] == -1.0):  # rotation block diag(-1): not estimated
        return p, v, None
    _, R = pose(msg.pose.pose)
    return p, v, R


def cdr_header(data: bytes) -> tuple[str, int, int]:
    """(byte order, header stamp [ns], offset after header.frame_id) of serialized CDR whose
    message starts with a std_msgs/Header (offsets count the 4-byte encapsulation).

    Raises:
        MessageError: too short, or a frame_id that overruns the data.
    """
    try:
        order = '<' if data[1] == 1 else '>'
        sec, nanosec, n = struct.unpack_from(order + 'iII', data, 4)
    except (IndexError, struct.error):
        raise MessageError(f'CDR of {len(data)} bytes is too short for a header') from None
    end = 16 + n
    if end > len(data):
        raise MessageError(f'header frame_id of {n} bytes overruns {len(data)} bytes')
    return order, sec * 1_000_000_000 + nanosec, end


def cdr_string(data: bytes, order: str, offset: int) -> tuple[bytes, int]:
    """(bytes without the NUL, offset after) of the CDR string at `offset` (4-aligned).

    Raises:
        MessageError: the string overruns the data.
    """
    offset = 4 + ((offset - 4 + 3) & ~3)
    try:
        (n,) = struct.unpack_from(order + 'I', data, offset)
    except struct.error:
        raise MessageError(f'no string length at byte {offset} of {len(data)}') from None
    start = offset + 4
    if start + n > len(data):
        raise MessageError(f'string of {n} bytes at {start} overruns {len(data)} bytes')
    return data[start : start + max(n - 1, 0)], start + n


def cdr_pose_stamped(data: bytes) -> tuple[int, NDArray[np.float64], NDArray[np.float64]]:
    """(stamp [ns], p (3,) [m], R (3, 3)) of a serialized geometry_msgs/PoseStamped, by the rules
    of :func:`pose` (for readers of raw CDR, e.g. the orchestrator's watcher).

    Raises:
        MessageError: too short, or a pose that breaks the rules.
    """
    order, stamp, offset = cdr_header(data)
    start = 4 + ((offset - 4 + 7) & ~7)  # geometry_msgs/Pose: seven float64, 8-aligned
    try:
        x, y, z, qx, qy, qz, qw = struct.unpack_from(order + '7d', data, start)
    except struct.error:
        raise MessageError(f'PoseStamped CDR of {len(data)} bytes is too short') from None
    p = np.array([x, y, z])
    q = (qx, qy, qz, qw)
    if not (np.all(np.isfinite(p)) and all(math.isfinite(v) for v in q)):
        raise MessageError(f'pose must be finite, got position {p.tolist()}, quaternion {q}')
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > UNIT_QUATERNION_TOL:
        raise MessageError(f'pose orientation must be a unit quaternion, got |q| = {norm:.6g}')
    return stamp, p, rotation_from_quaternion(*q)


def cdr_joint_names(data: bytes) -> tuple[int, list[str]]:
    """(stamp [ns], joint names) of a serialized sensor_msgs/JointState, the names checked as
    :func:`joint_command` checks them.

    Raises:
        MessageError: malformed, or names other than JOINT_NAMES.
    """
    order, stamp, offset = cdr_header(data)
    offset = 4 + ((offset - 4 + 3) & ~3)
    try:
        (n,) = struct.unpack_from(order + 'I', data, offset)
    except struct.error:
        raise MessageError(f'JointState CDR of {len(data)} bytes has no name list') from None
    if n != len(JOINT_NAMES):
        raise MessageError(f'{n} joint names, expected {list(JOINT_NAMES)}')
    offset += 4
    names = []
    for _ in range(n):
        raw, offset = cdr_string(data, order, offset)
        names.append(raw.decode('utf8', errors='replace'))
    if names != list(JOINT_NAMES):
        raise MessageError(f'joint names {names}, expected {list(JOINT_NAMES)}')
    return stamp, names
