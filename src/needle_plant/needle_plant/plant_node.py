"""needle_plant node: the robot + tissue plant, owner of simulated time (/clock).

Thin: parameters -> :class:`needle_plant.sim.PlantSim`, messages <-> arrays.
Per tick k it publishes /clock (t_k), /needle/joint_states, the ground-truth
tip pose and /tf (tissue -> needle_tip), all stamped t_k. With pacing 'max'
(lockstep) it steps when the /needle/joint_commands message stamped t_k
arrives, inside that subscription callback; with 'realtime' a steady-clock
timer of period control_period_s / realtime_factor steps with the latest
command. Its own timers run on the steady clock: with use_sim_time the node
clock follows the /clock this node publishes.
"""

from __future__ import annotations

from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import sys

from needle_plant import codecs, messages
from needle_plant.errors import PlantConfigError
from needle_plant.graph_node import GraphNode
from needle_plant.loop import PlantLoop, Step
from needle_plant.params import PARAMETERS, validate
from needle_plant.ticks import NS_PER_S
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

TISSUE_FRAME = 'tissue'
TIP_FRAME = 'needle_tip'
COMMAND_TOPIC = '/needle/joint_commands'
# How often the supervisor checks autostart and the lockstep resend [wall s].
SUPERVISOR_PERIOD_S = 0.02
#: the pre-roll clock (see _preroll): above rcl's "started" (> 0), below tick 0's successor
PREROLL_CLOCK_NS = 1
PREROLL_PERIOD_S = 0.5


class PlantNode(GraphNode):
    """The simulated robot and tissue; publishes sim time and the plant state per tick."""

    def __init__(self, **kwargs) -> None:
        super().__init__('needle_plant', **kwargs)
        try:
            # settable until ~/start (the plant's own rule below), so no read_only descriptor
            values = self.declare(PARAMETERS, read_only=False, error=PlantConfigError)
            self.loop = PlantLoop(values)
        except PlantConfigError:
            self.destroy_node()
            raise
        self._last_publish_ns: int | None = None  # steady clock
        self._pacer = None

        self._clock_pub = self.publisher('/clock')
        self._joint_pub = self.publisher('/needle/joint_states')
        self._truth_pub = self.publisher('/needle/tip_pose/ground_truth')
        self._tf_pub = self.publisher('/tf')
        # the EM coil's true pose for the tracker's EM model (published when the coil is
        # offset behind the tip: only the plant knows the shaft inside the moving tissue)
        self._coil_pub = self.publisher('/needle/em_coil_pose/ground_truth')
        self.subscribe(COMMAND_TOPIC, self._on_command)
        self.create_service(Trigger, '~/start', self._on_start)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._supervisor = self.create_timer(
            SUPERVISOR_PERIOD_S, self._supervise, clock=self._steady
        )
        sim = self.loop.sim
        p = sim.params
        self.get_logger().info(
            f'plant ready: tissue {p["tissue"]} (k = {sim.tissue.curvature_per_m:.4g} 1/m), '
            f'pacing {p["pacing"]}, dt {sim.dt_ns} ns, '
            f'{"autostart" if p["autostart"] else "waiting for ~/start"}'
        )

    # ------------------------------------------------------------------ parameters

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in PARAMETERS}
        why = self.loop.change_parameters(self.parameter_values(PARAMETERS), changes)
        if why is not None:
            return SetParametersResult(successful=False, reason=why)
        if self.loop.started and 'realtime_factor' in changes and self._pacer is not None:
            self._start_pacer(self.loop.sim.params['realtime_factor'])
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ start

    def _on_start(self, request, response):
        if self.loop.started:
            response.success = False
            response.message = 'already started'
            return response
        try:
            self._start()
        except PlantConfigError as err:
            response.success = False
            response.message = str(err)
            return response
        response.success = True
        response.message = f'started at t = {self.loop.sim.t_ns} ns'
        return response

    def _start(self) -> None:
        self.loop.start(validate(self.parameter_values(PARAMETERS)))
        self.get_logger().info(f'insertion started ({self.loop.sim.params["pacing"]} pacing)')
        self._publish_tick()
        if not self.loop.lockstep:
            self._start_pacer(self.loop.sim.params['realtime_factor'])

    def _start_pacer(self, factor: float) -> None:
        if self._pacer is not None:
            self.destroy_timer(self._pacer)
        period_s = self.loop.sim.dt_ns / NS_PER_S / factor
        self._pacer = self.create_timer(period_s, self._realtime_tick, clock=self._steady)

    def _supervise(self) -> None:
        if not self.loop.started:
            autostart = self.get_parameter('autostart').value  # may change before the start
            if autostart and self.count_publishers(COMMAND_TOPIC) >= 1:
                self._start()
            elif self.loop.sim.params['clock_preroll']:
                self._preroll()
            return
        waited_ns = self._steady.now().nanoseconds - (self._last_publish_ns or 0)
        why = self.loop.resend_due(waited_ns / NS_PER_S)
        if why is not None:
            self.get_logger().warning(why)
            self._publish_tick()

    def _preroll(self) -> None:
        """Before the start: /clock = 1 ns, every PREROLL_PERIOD_S of wall time (see
        needle_plant.loop: rcl counts a ROS clock as started only above 0)."""
        if self.loop.preroll_due(self._steady.now().nanoseconds, PREROLL_PERIOD_S):
            self._clock_pub.publish(messages.clock(PREROLL_CLOCK_NS))

    # ------------------------------------------------------------------ ticks

    def _publish_tick(self) -> None:
        s = self.loop.sim.state()
        self._clock_pub.publish(messages.clock(s.t_ns))
        self._joint_pub.publish(messages.joint_state(s.t_ns, s.joints[:2], s.joints[2:]))
        quat = messages.quaternion(s.R)
        self._truth_pub.publish(messages.pose_stamped(s.t_ns, s.p, quat))
        self._tf_pub.publish(messages.transforms(s.t_ns, TIP_FRAME, s.p, quat))
        if s.coil_p is not None:
            cquat = messages.quaternion(s.coil_R)
            self._coil_pub.publish(messages.pose_stamped(s.t_ns, s.coil_p, cquat))
        self._last_publish_ns = self._steady.now().nanoseconds

    def _handle(self, step: Step) -> None:
        self.log(step.log)
        if step.rejected is not None:  # warned (throttled) through step.log
            t_ns, why = step.rejected
            self.drops.count(COMMAND_TOPIC, f'stamp {t_ns} ns: {why}', log=False)
        if self.loop.finished and self._pacer is not None:
            self.destroy_timer(self._pacer)
            self._pacer = None
        if step.stepped:
            self._publish_tick()

    def _on_command(self, msg: JointState) -> None:
        try:
            cmd: tuple[float, ...] | Exception = codecs.joint_command(msg)
        except codecs.MessageError as err:
            cmd = err
        self._handle(self.loop.command(codecs.stamp_ns(msg.header), cmd))

    def _realtime_tick(self) -> None:
        self._handle(self.loop.timer_tick())


def main(args: list[str] | None = None) -> int:
    """Console script plant_node (exit status 2 on bad parameters)."""
    return run_node(
        PlantNode, args=args, logger_name='needle_plant', config_errors=(PlantConfigError,)
    )


if __name__ == '__main__':
    sys.exit(main())
