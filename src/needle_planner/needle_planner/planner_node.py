"""needle_planner node: publishes the desired path, the target and the obstacles.

Thin: parameters -> :func:`needle_planner.plan.build_plan`, the plan -> messages.
All three topics are reliable, transient-local, depth 1, published once at
start, so a late subscriber (the controller, the recorder) still gets them. A
moving target (target_motion other than 'none') is re-published every
target_update_period_s of sim time (the node clock follows /clock).
"""

from __future__ import annotations

from needle_plant.run_node import defer_signals, run_node

if __name__ == '__main__':
    defer_signals()  # before the imports below: a stop while they load is a clean exit 0

import sys

from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from needle_planner.errors import PlannerConfigError
from needle_planner.params import PARAMETERS
from needle_planner.plan import Plan, build_plan
from needle_plant.graph_node import GraphNode
from needle_plant.ticks import ns_to_stamp
from visualization_msgs.msg import Marker, MarkerArray

TISSUE_FRAME = 'tissue'


def path_msg(plan: Plan) -> Path:
    """nav_msgs/Path of the plan's samples; pose stamps = sample times for time paths."""
    msg = Path()
    msg.header.frame_id = TISSUE_FRAME
    poses = []
    stamps_ns = None
    if plan.stamps_s is not None:
        stamps_ns = [round(float(s) * 1e9) for s in plan.stamps_s]
    for i, point in enumerate(plan.samples):
        pose = PoseStamped()
        pose.header.frame_id = TISSUE_FRAME
        if stamps_ns is not None:
            pose.header.stamp.sec, pose.header.stamp.nanosec = ns_to_stamp(stamps_ns[i])
        pos = pose.pose.position
        pos.x, pos.y, pos.z = (float(v) for v in point)
        poses.append(pose)
    msg.poses = poses
    return msg


def obstacles_msg(plan: Plan) -> MarkerArray:
    """One SPHERE marker per obstacle (scale = diameter) in the tissue frame."""
    markers = []
    for i, obstacle in enumerate(plan.obstacles):
        m = Marker()
        m.header.frame_id = TISSUE_FRAME
        m.ns = 'obstacles'
        m.id = i
        m.type = Marker.SPHERE
        m.action = Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (
            float(v) for v in obstacle.center_m
        )
        m.scale.x = m.scale.y = m.scale.z = 2.0 * obstacle.radius_m
        m.color.r, m.color.g, m.color.b, m.color.a = 0.9, 0.2, 0.2, 0.8
        markers.append(m)
    return MarkerArray(markers=markers)


class PlannerNode(GraphNode):
    """Publishes the plan (path, target, obstacles) on latched topics."""

    def __init__(self, **kwargs) -> None:
        super().__init__('needle_planner', **kwargs)
        try:
            # every planner parameter is read-only: the plan is published once, latched
            values = self.declare(PARAMETERS, error=PlannerConfigError)
            self.plan = build_plan(values)
        except PlannerConfigError:
            self.destroy_node()
            raise
        self._path_pub = self.publisher('/needle/desired_path')
        self._target_pub = self.publisher('/needle/target')
        self._obstacles_pub = self.publisher('/needle/obstacles')
        self._clock_sub = None
        if self.get_parameter('use_sim_time').value:
            # With sim time the plan goes out when simulated time starts (the first /clock):
            # by then every subscriber, the bag recorder included, is matched, so a latched
            # message does not depend on the late-joiner history fetch racing the publication.
            self._clock_sub = self.subscribe('/clock', self._on_first_clock)
            self.get_logger().info(
                f'plan ready ({len(self.plan.samples)} path samples): published when simulated '
                'time starts (the first /clock)'
            )
        else:
            self._publish_plan()

    def _on_first_clock(self, _msg) -> None:
        if self._clock_sub is None:
            return
        self.destroy_subscription(self._clock_sub)
        self._clock_sub = None
        self._publish_plan()

    def _publish_plan(self) -> None:
        if self.plan.path is not None:
            self._path_pub.publish(path_msg(self.plan))
        self._obstacles_pub.publish(obstacles_msg(self.plan))
        self._publish_target(0)
        self.get_logger().info(
            f'plan published: path {self.get_parameter("path").value} '
            f'({len(self.plan.samples)} samples), target '
            f'{None if self.plan.target_m is None else self.plan.target_m.tolist()}, '
            f'{len(self.plan.obstacles)} obstacle(s)'
        )
        if self.plan.moving_target:
            period_s = self.get_parameter('target_update_period_s').value
            self.create_timer(period_s, self._on_target_timer)

    def _publish_target(self, t_ns: int) -> None:
        target = self.plan.target_at(t_ns * 1e-9)
        if target is None:
            return
        msg = PointStamped()
        msg.header.frame_id = TISSUE_FRAME
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_stamp(t_ns)
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in target)
        self._target_pub.publish(msg)

    def _on_target_timer(self) -> None:
        self._publish_target(self.get_clock().now().nanoseconds)


def main(args: list[str] | None = None) -> int:
    """Console script planner_node (exit status 2 on bad parameters or an infeasible plan)."""
    return run_node(
        PlannerNode, args=args, logger_name='needle_planner', config_errors=(PlannerConfigError,)
    )


if __name__ == '__main__':
    sys.exit(main())
