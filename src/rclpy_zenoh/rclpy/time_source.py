"""rclpy.time_source.TimeSource: `use_sim_time` drives ROS clocks from /clock."""

from __future__ import annotations

import struct
import weakref
from typing import TYPE_CHECKING, Any

from rclpy.clock import ROSClock
from rclpy.clock_type import ClockType
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ['CLOCK_TOPIC', 'USE_SIM_TIME_NAME', 'TimeSource']

CLOCK_TOPIC = '/clock'
USE_SIM_TIME_NAME = 'use_sim_time'
# rosgraph_msgs/Clock in CDR: 4-byte encapsulation header, then int32 sec, uint32 nanosec.
_CLOCK_CDR = {1: struct.Struct('<iI'), 0: struct.Struct('>iI')}
_CLOCK_CDR_SIZE = 12


class TimeSource:
    """Keeps attached ROS clocks on /clock time while `use_sim_time` is true.

    /clock samples update the clocks on the Zenoh thread as they arrive (rather than inside
    spin), so now() and sim-time timers follow /clock even while a long callback runs; the
    executor is woken to re-check its timers.
    """

    def __init__(self, *, node: Node | None = None) -> None:
        self._clock_sub: Any = None
        self._node_weak_ref: weakref.ref[Node] | None = None
        self._associated_clocks: list[ROSClock] = []
        self._last_time_set: Time | None = None
        self._ros_time_is_active = False
        if node is not None:
            self.attach_node(node)

    @property
    def ros_time_is_active(self) -> bool:
        """True while attached clocks follow /clock."""
        return self._ros_time_is_active

    @ros_time_is_active.setter
    def ros_time_is_active(self, enabled: bool) -> None:
        if self._ros_time_is_active == enabled:
            return
        self._ros_time_is_active = enabled
        for clock in self._associated_clocks:
            clock._set_ros_time_is_active(enabled)
        if enabled:
            self._subscribe_to_clock_topic()
        elif self._clock_sub is not None:
            node = self._get_node()
            if node is not None:
                node.destroy_subscription(self._clock_sub)
            self._clock_sub = None

    def _get_node(self) -> Node | None:
        return self._node_weak_ref() if self._node_weak_ref is not None else None

    def _subscribe_to_clock_topic(self) -> None:
        from rosgraph_msgs.msg import Clock

        node = self._get_node()
        if self._clock_sub is None and node is not None:
            # Raw: every node with use_sim_time gets every /clock sample, so the two stamp
            # fields are read straight from the CDR bytes instead of building a message.
            self._clock_sub = node._create_subscription_impl(
                Clock,
                CLOCK_TOPIC,
                self._on_clock_data,
                QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                raw=True,
                direct=True,
            )

    def attach_node(self, node: Node) -> None:
        """Read/declare `use_sim_time` on `node` and follow its changes."""
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.parameter import Parameter

        if self._node_weak_ref is not None:
            self.detach_node()
        self._node_weak_ref = weakref.ref(node)
        if not node.has_parameter(USE_SIM_TIME_NAME):
            node.declare_parameter(USE_SIM_TIME_NAME, False)
        param = node.get_parameter(USE_SIM_TIME_NAME)
        if param.type_ != Parameter.Type.NOT_SET:
            if param.type_ == Parameter.Type.BOOL:
                self.ros_time_is_active = param.value
            else:
                node.get_logger().error(
                    f"Invalid type for parameter '{USE_SIM_TIME_NAME}' {param.type_!r} "
                    'should be bool'
                )

        def on_set(parameters: list[Parameter]) -> Any:
            for p in parameters:
                if p.name != USE_SIM_TIME_NAME:
                    continue
                if p.type_ == Parameter.Type.BOOL:
                    self.ros_time_is_active = p.value
                elif p.type_ == Parameter.Type.NOT_SET:
                    self.ros_time_is_active = False
                else:
                    return SetParametersResult(
                        successful=False, reason='use_sim_time parameter must be a boolean'
                    )
            return SetParametersResult(successful=True)

        self._on_set = on_set
        node.add_on_set_parameters_callback(on_set)

    def detach_node(self) -> None:
        """Stop following the node's parameter and /clock."""
        node = self._get_node()
        if self._clock_sub is not None and node is not None:
            node.destroy_subscription(self._clock_sub)
        self._clock_sub = None
        if node is not None and getattr(self, '_on_set', None) is not None:
            node.remove_on_set_parameters_callback(self._on_set)
        self._node_weak_ref = None

    def attach_clock(self, clock: ROSClock) -> None:
        """Drive `clock` (a ROS_TIME clock) from this source."""
        if not isinstance(clock, ROSClock):
            raise ValueError('Only clocks with type ROS_TIME can be attached.')
        if self._last_time_set is not None:
            clock.set_ros_time_override(self._last_time_set)
        clock._set_ros_time_is_active(self.ros_time_is_active)
        self._associated_clocks.append(clock)

    def clock_callback(self, msg: Any) -> None:
        """Apply a rosgraph_msgs/msg/Clock to every attached clock."""
        self._apply(Time.from_msg(msg.clock))

    def _on_clock_data(self, data: bytes) -> None:
        """/clock as serialized CDR; anything but a plain 12-byte Clock takes the full path."""
        layout = _CLOCK_CDR.get(data[1]) if len(data) == _CLOCK_CDR_SIZE and not data[0] else None
        if layout is None:
            from rclpy_zenoh import typesupport
            from rosgraph_msgs.msg import Clock

            try:
                msg = typesupport.deserialize(data, Clock)
            except typesupport.DeserializationError:
                return  # malformed: ignored, as the typed subscription would drop it
            self.clock_callback(msg)
            return
        sec, nanosec = layout.unpack_from(data, 4)
        if sec < 0:
            return  # Time refuses negative stamps
        self._apply(Time(seconds=sec, nanoseconds=nanosec, clock_type=ClockType.ROS_TIME))

    def _apply(self, time_from_msg: Time) -> None:
        self._last_time_set = time_from_msg
        for clock in self._associated_clocks:
            clock.set_ros_time_override(time_from_msg)

    def destroy(self) -> None:
        """Detach everything."""
        self.detach_node()
        self._associated_clocks.clear()
