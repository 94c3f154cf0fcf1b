"""needle_foxglove node: the live Foxglove view of the running graph (``needle run --foxglove``).

Serves every topic of the graph over the Foxglove WebSocket protocol as foxglove_bridge would
(ROS 2 ``cdr`` payloads, ``ros2msg`` schemas), plus the derived channels of
needle_bringup.foxglove.scene: ``/needle/scene`` (foxglove_msgs/msg/SceneUpdate),
``/needle/tracking_error`` and the JPEG copies of the ultrasound frame and the tracker overlay
(``<topic>/compressed``).

Cheap by design, so that the lockstep graph keeps its pace: a topic is subscribed only while a
client subscribes to it (raw bytes, handed on untouched), except the ground truth (one small pose
per tick: the shaft is the tip's history) and the latched plan; the derived channels are made
at most ``scene_rate_hz`` / ``error_rate_hz`` / ``image_rate_hz`` times per wall second from the
newest samples, so a fast graph is sampled, not queued behind. Message times are sim time (the
newest tick), and the server broadcasts it (Foxglove's ``time`` capability). What is done with
the samples is needle_bringup.foxglove.bridge (ROS-free); this module wires it to rclpy.

Parameters: ``port`` (8765; 0 picks a free one), ``host`` (127.0.0.1: loopback only unless set),
``scene_rate_hz``, ``error_rate_hz``, ``image_rate_hz``, ``jpeg_quality``, ``pixel_spacing_m``
(the image plane's size in the scene), ``discovery_period_s``, ``raw_rate_hz``.
"""

from __future__ import annotations

from needle_plant.adapters_node import declare_parameters, qos_profile
from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import time
from typing import Any

# imported here, not on first use: the first tracking error would otherwise stall the node's
# timer for the seconds these imports take, in the middle of a run
from needle_bringup import simulate as _simulate  # noqa: F401  (SceneBuilder.desired)
from needle_bringup.foxglove.bridge import (
    ERROR_INPUTS,
    LATCHED_INPUTS,
    PARAMETER_EVENTS,
    PARAMETERS,
    SCENE_INPUTS,
    TRUTH,
    GraphParameters,
    LiveScene,
    check_params,
    topic_type,
    warm_up,
)
from needle_bringup.foxglove.scene import (
    DERIVED_CHANNELS,
    IMAGE_TOPICS,
    TOPIC_ERROR,
    TOPIC_SCENE,
    compressed_topic,
)
from needle_bringup.foxglove.server import FoxgloveServer, LiveViewError
from rclpy.node import Node
from rclpy.qos import QoSProfile

TICK_S = 0.02  # the node's wall timer: subscriptions, discovery, derived channels


def _message_class(type_name: str) -> Any:
    from rosidl_runtime_py.utilities import get_message

    return get_message(type_name)


def _qos_for(topic: str) -> QoSProfile:
    from needle_plant import topics

    try:
        kind = topics.by_name(topic).qos
    except KeyError:
        return QoSProfile(depth=10)  # /rosout, /parameter_events, ...: rclpy's default
    return qos_profile(kind, 'sub')


class FoxgloveBridgeNode(Node):
    """Graph topics and the derived scene over the Foxglove WebSocket protocol."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('needle_foxglove', **kwargs)
        p = declare_parameters(self, PARAMETERS, error=LiveViewError)
        check_params(p)
        self.params = p
        self._requests: list[tuple[str, str]] = []  # (sub | unsub, topic) from the SDK thread
        self._subs: dict[str, Any] = {}  # topic -> rclpy subscription
        self._types: dict[str, str] = {}  # topic -> type name (advertised)
        self._last_discover = 0.0
        self.parameters: GraphParameters | None = None
        self.server = FoxgloveServer(
            host=str(p['host']),
            port=int(p['port']),
            on_subscribe=lambda topic: self._requests.append(('sub', topic)),
            on_unsubscribe=lambda topic: self._requests.append(('unsub', topic)),
            parameters=self,
            channels=DERIVED_CHANNELS,
        )
        self.live = LiveScene(p, self.server, self._types, self._warn)
        self.parameters = self.live.parameters = GraphParameters(self, self.server)
        for topic in (TRUTH, *LATCHED_INPUTS):  # types from the graph table
            self._subscribe(topic, str(topic_type(topic)))
        self._subscribe(PARAMETER_EVENTS, 'rcl_interfaces/msg/ParameterEvent')
        warm_up()
        self._discover()
        self.timer = self.create_timer(TICK_S, self._on_timer)
        self.get_logger().info(f'Foxglove WebSocket server on {self.server.url}')

    def _warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=5.0)

    # ---- subscriptions

    def _wanted(self) -> set[str]:
        """Topics that need a ROS subscription now."""
        srv = self.server
        wanted = {TRUTH, PARAMETER_EVENTS, *LATCHED_INPUTS}
        wanted |= {t for t in self._types if srv.subscribed(t)}
        if srv.subscribed(TOPIC_SCENE):
            wanted |= set(SCENE_INPUTS)
        if srv.subscribed(TOPIC_ERROR):
            wanted |= set(ERROR_INPUTS)
        wanted |= {t for t in IMAGE_TOPICS if srv.subscribed(compressed_topic(t))}
        return wanted

    def _subscribe(self, topic: str, type_name: str) -> None:
        if topic in self._subs:
            return
        try:
            msg_type = _message_class(type_name)
        except (AttributeError, ModuleNotFoundError, ValueError) as err:
            self.get_logger().warning(f'cannot subscribe to {topic} ({type_name}): {err}')
            return
        self._types.setdefault(topic, type_name)
        callback = self.live.raw_callback(topic)
        qos = _qos_for(topic)
        direct = getattr(self, '_create_subscription_impl', None)
        if direct is not None:  # rclpy_zenoh: callbacks on the transport thread, no hand-off
            self._subs[topic] = direct(msg_type, topic, callback, qos, raw=True, direct=True)
        else:
            self._subs[topic] = self.create_subscription(msg_type, topic, callback, qos, raw=True)

    def _update_subscriptions(self) -> None:
        self._requests.clear()
        wanted = self._wanted()
        for topic in wanted - set(self._subs):
            type_name = self._types.get(topic)
            if type_name is not None:
                self._subscribe(topic, type_name)
        for topic in set(self._subs) - wanted:
            self.destroy_subscription(self._subs.pop(topic))
            self.live.forget(topic)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in DERIVED_CHANNELS or not types or topic in self._types:
                continue
            type_name = types[0]
            try:
                self.server.channel(topic, type_name)
            except Exception as err:  # a type rosbags' Jazzy store does not know
                self.get_logger().warning(f'not serving {topic} ({type_name}): {err}')
            self._types[topic] = type_name

    def _on_timer(self) -> None:
        now = time.monotonic()
        if self._requests:
            self._update_subscriptions()
        if now - self._last_discover >= float(self.params['discovery_period_s']):
            self._last_discover = now
            self._discover()
            self._update_subscriptions()
            if self.parameters is not None:
                self.parameters.poll()
        self.live.tick(now)

    # ---- FoxgloveServer's parameter provider (delegates; built after the server)

    def get(self, names: list[str]) -> list[tuple[str, Any]]:
        return self.parameters.get(names) if self.parameters is not None else []

    def set(self, items: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
        return self.parameters.set(items) if self.parameters is not None else []

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Console script foxglove_node (exit status 2 on bad parameters)."""
    return run_node(
        FoxgloveBridgeNode, args=args, logger_name='needle_foxglove', config_errors=(LiveViewError,)
    )


if __name__ == '__main__':
    import sys

    sys.exit(main())
