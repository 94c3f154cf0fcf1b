"""The orchestrator's hidden node `_needle_run`: graph queries, the plant's start call, and raw
subscriptions to the three per-tick topics `needle run` watches for its end rules.

The only rclpy user in needle_bringup; `needle_bringup.run` drives it from its main loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from needle_plant.adapters_node import qos_profile
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

__all__ = ['RunWatcher']

#: topic -> message type of what the watcher reads (raw bytes: a stamp and one field each)
WATCHED = {
    '/needle/tip_pose/ground_truth': PoseStamped,
    '/needle/joint_commands': JointState,
    '/needle/controller/state': DiagnosticArray,
}


class RunWatcher:
    """A private context + node + executor, so `needle run` keeps its own signal handling.

    Args:
        name: node name (hidden: leading underscore).
        callbacks: topic -> callback(data: bytes) for each topic of WATCHED.
    """

    def __init__(self, name: str, callbacks: dict[str, Callable[[bytes], None]]) -> None:
        self.context = Context()
        rclpy.init(args=[], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context, start_parameter_services=False)
        # Raised when an end rule is first met, so the watch loop sees it at once.
        self.end_guard = self.node.create_guard_condition(lambda: None)
        qos = qos_profile('tick', 'sub')
        # Raw subscriptions: the watcher reads a header stamp and one field of three per-tick
        # topics, so it parses those bytes instead of deserializing whole messages. With
        # rclpy_zenoh the callbacks run on the transport thread (direct: no executor hand-off,
        # and the watch loop is not woken per message; the caller guards its state with a
        # lock); with the real rclpy they run in spin_once as usual.
        subscribe = getattr(self.node, '_create_subscription_impl', None)
        for topic, callback in callbacks.items():
            msg_type = WATCHED[topic]
            if subscribe is not None:
                subscribe(msg_type, topic, callback, qos, raw=True, direct=True)
            else:
                self.node.create_subscription(msg_type, topic, callback, qos, raw=True)
        #: node name -> {key: value} of its latest /diagnostics status (what it skipped)
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            self._on_diagnostics,
            qos_profile('diagnostics', 'sub'),
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[str(status.name)] = {
                str(kv.key): str(kv.value) for kv in status.values
            }

    def drain(self, max_callbacks: int = 200) -> None:
        """Run the callbacks of what has already arrived (e.g. the final /diagnostics)."""
        for _ in range(max_callbacks):
            before = dict(self.diagnostics)
            self.executor.spin_once(timeout_sec=0.05)
            if self.diagnostics == before:
                break

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def trigger_async(self, service: str, timeout_s: float) -> Any | None:
        """Call a std_srvs/Trigger service; the future, or None when it is not offered."""
        client = self.node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=timeout_s):
            return None
        return client.call_async(Trigger.Request())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def router_check() -> tuple[Callable[[float], bool], list[str]] | None:
    """With rclpy_zenoh: (router_answers(timeout_s), the configured connect endpoints), so
    `needle run` can start a router where none answers; None with a real ROS 2 (the user runs
    rmw_zenohd, or another middleware needs none)."""
    try:
        from rclpy_zenoh.session import config_endpoints, router_answers, session_config
    except ImportError:
        return None
    return router_answers, config_endpoints(session_config(), 'connect/endpoints')


#: `python -m` targets of rclpy_zenoh's router and ros2 CLI (where no ros2 script is found)
ROUTER_MODULE = 'rclpy_zenoh.router'
ROS2CLI_MODULE = 'rclpy_zenoh.ros2cli.main'
