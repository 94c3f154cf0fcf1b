"""needle_plant.codecs: one rule per message family, on rosbags' messages and on raw CDR bytes
made by rosbags' type support (independent of the ROS runtime)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from needle_plant import codecs
from needle_plant.kinematics import quaternion_from_rotation, rotation_from_quaternion

STORE = get_typestore(Stores.ROS2_JAZZY)
Time = STORE.types['builtin_interfaces/msg/Time']
Header = STORE.types['std_msgs/msg/Header']
JointState = STORE.types['sensor_msgs/msg/JointState']
PoseStamped = STORE.types['geometry_msgs/msg/PoseStamped']
Pose = STORE.types['geometry_msgs/msg/Pose']
Point = STORE.types['geometry_msgs/msg/Point']
Quaternion = STORE.types['geometry_msgs/msg/Quaternion']
Path = STORE.types['nav_msgs/msg/Path']
PointStamped = STORE.types['geometry_msgs/msg/PointStamped']


def header(t_ns: int, frame: str = 'tissue') -> Header:
    return Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame)


def joint_state(names, position, velocity, t_ns: int = 20_000_000) -> JointState:
    return JointState(
        header=header(t_ns),
        name=list(names),
        position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float),
        effort=np.array([], dtype=float),
    )


def pose_stamped(p, q, t_ns: int = 30_000_000) -> PoseStamped:
    return PoseStamped(
        header=header(t_ns),
        pose=Pose(position=Point(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(*q)),
    )


def test_joint_state_reads_the_two_joints() -> None:
    msg = joint_state(codecs.JOINT_NAMES, [0.01, 0.5], [0.002, -1.0])
    assert codecs.joint_state(msg) == (0.01, 0.5, 0.002, -1.0)
    assert codecs.stamp_ns(msg.header) == 20_000_000


@pytest.mark.parametrize(
    ('names', 'position', 'velocity', 'match'),
    [
        (('rotation', 'insertion'), [0, 0], [0, 0], r"joint names \['rotation', 'insertion'\]"),
        (('insertion',), [0], [0], 'expected'),
        (('insertion', 'rotation', 'extra'), [0, 0, 0], [0, 0, 0], 'expected'),
        (codecs.JOINT_NAMES, [0], [0, 0], 'need 2 values each, got 1 and 2'),
        (codecs.JOINT_NAMES, [0, math.nan], [0, 0], 'must be finite'),
        (codecs.JOINT_NAMES, [0, 0], [math.inf, 0], 'must be finite'),
    ],
)
def test_joint_state_rule(names, position, velocity, match) -> None:
    with pytest.raises(codecs.MessageError, match=match):
        codecs.joint_state(joint_state(names, position, velocity))


def test_joint_command_nan_means_unused_and_lengths_are_checked() -> None:
    cmd = codecs.joint_command(joint_state(codecs.JOINT_NAMES, [], [0.002, math.nan]))
    assert math.isnan(cmd[0]) and cmd[1] == 0.002 and math.isnan(cmd[2]) and math.isnan(cmd[3])
    with pytest.raises(codecs.MessageError, match='0 or 2 entries'):
        codecs.joint_command(joint_state(codecs.JOINT_NAMES, [1.0], []))


def test_pose_is_the_plants_rotation_and_needs_a_unit_quaternion() -> None:
    R = rotation_from_quaternion(0.1, -0.2, 0.3, 0.9)
    q = quaternion_from_rotation(R)
    p, R2 = codecs.pose(pose_stamped([0.001, -0.002, 0.05], q).pose)
    np.testing.assert_array_equal(p, [0.001, -0.002, 0.05])
    np.testing.assert_array_equal(R2, rotation_from_quaternion(*q))
    with pytest.raises(codecs.MessageError, match='unit quaternion'):
        codecs.pose(pose_stamped([0, 0, 0], (0.0, 0.0, 0.0, 2.0)).pose)
    with pytest.raises(codecs.MessageError, match='finite'):
        codecs.pose(pose_stamped([math.nan, 0, 0], (0.0, 0.0, 0.0, 1.0)).pose)


def test_path_times_from_pose_stamps_and_depth_paths_without() -> None:
    points = [[0.0, 0.0, 0.01], [0.001, 0.0, 0.02], [0.002, 0.0, 0.03]]
    unit = (0.0, 0.0, 0.0, 1.0)
    timed = Path(
        header=header(0),
        poses=[pose_stamped(p, unit, t_ns=i * 10**9 + 5) for i, p in enumerate(points)],
    )
    got, stamps_s = codecs.path(timed)
    np.testing.assert_array_equal(got, points)
    np.testing.assert_array_equal(stamps_s, [5e-9, 1.000000005, 2.000000005])
    depth = Path(header=header(0), poses=[pose_stamped(p, unit, t_ns=0) for p in points])
    assert codecs.path(depth)[1] is None
    with pytest.raises(codecs.MessageError, match='1 poses, need >= 2 finite ones'):
        codecs.path(Path(header=header(0), poses=[pose_stamped(points[0], unit)]))
    bad = [pose_stamped(p, unit) for p in [points[0], [math.nan, 0.0, 0.02]]]
    with pytest.raises(codecs.MessageError, match='2 poses, need >= 2 finite ones'):
        codecs.path(Path(header=header(0), poses=bad))


def test_point_must_be_finite() -> None:
    target = PointStamped(header=header(0), point=Point(x=0.001, y=-0.002, z=0.08))
    np.testing.assert_array_equal(codecs.point(target), [0.001, -0.002, 0.08])
    with pytest.raises(codecs.MessageError, match='non-finite point'):
        codecs.point(PointStamped(header=header(0), point=Point(x=math.inf, y=0.0, z=0.0)))


def test_raw_cdr_readers_agree_with_the_type_support() -> None:
    q = quaternion_from_rotation(rotation_from_quaternion(0.0, 0.3, 0.0, 0.95))
    msg = pose_stamped([0.004, 0.005, 0.071], q, t_ns=1_230_000_000)
    data = bytes(STORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))
    stamp, p, R = codecs.cdr_pose_stamped(data)
    assert stamp == 1_230_000_000
    np.testing.assert_array_equal(p, [0.004, 0.005, 0.071])
    np.testing.assert_array_equal(R, codecs.pose(msg.pose)[1])
    cmd = joint_state(codecs.JOINT_NAMES, [], [0.002, math.nan], t_ns=40_000_000)
    raw = bytes(STORE.serialize_cdr(cmd, 'sensor_msgs/msg/JointState'))
    assert codecs.cdr_joint_names(raw) == (40_000_000, list(codecs.JOINT_NAMES))
    bad = bytes(
        STORE.serialize_cdr(joint_state(('a', 'b'), [], [], t_ns=0), 'sensor_msgs/msg/JointState')
    )
    with pytest.raises(codecs.MessageError, match='expected'):
        codecs.cdr_joint_names(bad)


@pytest.mark.parametrize('cut', [0, 3, 10, 20, 40])
def test_raw_cdr_readers_refuse_truncated_data(cut: int) -> None:
    msg = pose_stamped([0, 0, 0], (0.0, 0.0, 0.0, 1.0))
    data = bytes(STORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))[:cut]
    with pytest.raises(codecs.MessageError):
        codecs.cdr_pose_stamped(data)
    with pytest.raises(codecs.MessageError):
        codecs.cdr_joint_names(data)
