"""needle_controller node: tip estimate + joint states + path/target -> joint commands.

Thin: parameters -> :class:`~needle_controller.switching.ControllerCore`,
messages <-> arrays. Lockstep: tick k is computed exactly once, when the tip
estimate and the joint states stamped t_k are both there and the law has its
path (or target); then /needle/joint_commands and /needle/controller/state are
published with stamp t_k. The estimate watchdog is checked on every joint state
(realtime runs whose tracker died): while tripped the robot is held.
"""

from __future__ import annotations

from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry, Path
from needle_controller.base import JointCommand, JointReading, TipEstimate
from needle_controller.errors import ControllerConfigError
from needle_controller.loop import ControllerLoop, Output
from needle_controller.params import PARAMETERS
from needle_controller.registry import unknown_law
from needle_planner.plan import path_from_samples  # loaded at start, not at tick 0
from needle_plant import codecs, messages
from needle_plant.graph_node import GraphNode
from needle_plant.ticks import TickError, ns_to_s
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState

WARN_THROTTLE_S = 2.0
TUNABLE = ('controller_type',)  # may change while running; every other parameter is read-only


class ControllerNode(GraphNode):
    """The switchable steering law on the node graph (node name needle_controller)."""

    def __init__(self) -> None:
        super().__init__('needle_controller', warn_period_s=WARN_THROTTLE_S)
        self.declare(PARAMETERS, tunable=TUNABLE, error=ControllerConfigError)
        # ControllerConfigError / TickError: bad parameters, exit 2
        self.loop = ControllerLoop(self.parameter_values(PARAMETERS))
        self.core = self.loop.core
        self._last_command_msg: JointState | None = None
        self._cmd_pub = self.publisher('/needle/joint_commands')
        self._state_pub = self.publisher('/needle/controller/state')
        self.subscribe('/needle/tip_estimate', self._on_estimate)
        self.subscribe('/needle/joint_states', self._on_joints)
        self.subscribe('/needle/desired_path', self._on_path)
        self.subscribe('/needle/target', self._on_target)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f'controller_type {self.core.law_name}, control period {self.core.dt_s} s, '
            f'watchdog {self.core.watchdog_timeout_s} s'
        )
        self._warn_reaching()

    def _warn_reaching(self) -> None:
        """Fallahi's law: say once when its gains cannot meet the reaching condition."""
        why = getattr(self.core.law, 'reaching_warning', None)
        if why:
            self.get_logger().warning(f'{self.core.law_name}: {why}')

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        """controller_type may change while running (the rest is read-only by its descriptor)."""
        new_law: str | None = None
        for p in params:
            if p.name == 'controller_type':
                why = unknown_law(p.value) or self.loop.switch_refused(p.value)
                if why is not None:
                    return SetParametersResult(successful=False, reason=why)
                new_law = p.value
        if new_law is not None:
            self.core.request_switch(new_law)
            if self.core.pending is not None:
                self.get_logger().info(
                    f'controller_type {self.core.law_name} -> {new_law} requested; '
                    'switching at the next tick'
                )
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs

    def _on_estimate(self, msg: Odometry) -> None:
        t_ns = codecs.stamp_ns(msg.header)
        try:
            p, v, rotation = codecs.estimate(msg)
        except codecs.MessageError as err:
            self.drops.count('/needle/tip_estimate', str(err))
            return
        est = TipEstimate(position_m=p, velocity_mps=v, rotation=rotation, stamp_s=ns_to_s(t_ns))
        self._handle(self.loop.estimate(t_ns, est))

    def _on_joints(self, msg: JointState) -> None:
        try:
            joints = JointReading(*codecs.joint_state(msg))
        except codecs.MessageError as err:
            self.drops.count('/needle/joint_states', str(err))
            return
        self._handle(self.loop.joints(codecs.stamp_ns(msg.header), joints))

    def _on_path(self, msg: Path) -> None:
        try:
            points, stamps_s = codecs.path(msg)
        except codecs.MessageError as err:
            self.drops.count('/needle/desired_path', str(err))
            return
        n = len(points)
        try:
            path = path_from_samples(points, stamps_s)
        except (ImportError, ValueError) as err:
            self.get_logger().error(f'cannot rebuild the desired path ({n} poses): {err}')
            return
        kind = 'time' if stamps_s is not None else 'depth'
        self.get_logger().info(f'desired path received: {n} samples, {kind}-parametrised')
        self._handle(self.loop.set_path(path))

    def _on_target(self, msg: PointStamped) -> None:
        try:
            target = codecs.point(msg)
        except codecs.MessageError as err:
            self.drops.count('/needle/target', str(err))
            return
        self._handle(self.loop.set_target(target))

    # ------------------------------------------------------------------ outputs

    def _handle(self, out: Output) -> None:
        for topic, why in out.refused:
            self.drops.count(f'/needle/{topic}', why)
        self.log(out.log, WARN_THROTTLE_S)
        if out.resend and self._last_command_msg is not None:
            self._cmd_pub.publish(self._last_command_msg)  # the plant re-sent this tick
        for t_ns, cmd, values in out.commands:
            self._publish(t_ns, cmd, values)

    def _publish(self, t_ns: int, cmd: JointCommand, values: dict[str, float]) -> None:
        """Commands then state, stamp t_k."""
        out = messages.joint_state(
            t_ns,
            [cmd.insertion_position_m, cmd.rotation_position_rad],
            [cmd.insertion_velocity_mps, cmd.rotation_velocity_radps],
        )
        self._cmd_pub.publish(out)
        self._last_command_msg = out
        if values.get('law_error'):
            level = DiagnosticStatus.ERROR
        elif values['watchdog']:
            level = DiagnosticStatus.WARN
        else:
            level = DiagnosticStatus.OK
        law = self.core.law_name
        texts = {'controller_type': law}
        self._state_pub.publish(
            messages.diagnostics(t_ns, 'needle_controller', level, law, values, texts)
        )


def main(args: list[str] | None = None) -> int:
    """Console script controller_node (exit status 2 on bad parameters)."""
    return run_node(
        ControllerNode,
        args=args,
        logger_name='needle_controller',
        config_errors=(ControllerConfigError, TickError),
    )


if __name__ == '__main__':
    sys.exit(main())
