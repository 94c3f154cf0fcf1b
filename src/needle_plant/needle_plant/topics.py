"""The graph in one table (ROS-free): every topic with its type, QoS kind, publisher and
subscribers, and the QoS of each kind as plain values.

Nodes make their publishers and subscriptions from a topic's row
(``needle_plant.graph_node.GraphNode``; rclpy profiles from :data:`QOS` by
``needle_plant.adapters_node.qos_profile``),
``needle run`` derives what it waits for, the recorder's QoS override file and its expected
counts from :data:`TOPICS`, and the README's topic table is checked against it by a test.

QoS kinds:

- ``tick``: the per-tick and per-frame streams of the lockstep chain. Publishers are RELIABLE +
  KEEP_ALL: rmw_zenoh maps that to Zenoh congestion control BLOCK, so a sample is never
  dropped under momentary congestion (reliable KEEP_LAST maps to DROP there, which loses a
  sample when a transmit queue is full: a 65 kB frame followed by a small pose is enough on a
  loaded host). Subscriptions are RELIABLE + KEEP_LAST 50 (a bounded receive queue).
- ``latched``: published once (or on change) and kept for late joiners: RELIABLE +
  TRANSIENT_LOCAL + KEEP_LAST 1 on both sides.
- ``clock``: /clock, RELIABLE + KEEP_LAST 10, volatile.
- ``diagnostics``: /diagnostics (every node's health report, 1 Hz wall), RELIABLE + KEEP_LAST
  10, volatile.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    'NODES',
    'QOS',
    'RECORDER_DEPTH',
    'TOPICS',
    'Topic',
    'by_name',
    'published_by',
    'recorder_qos_overrides',
    'subscribed_by',
]


@dataclass(frozen=True)
class Topic:
    """One topic of the graph."""

    name: str
    type: str  # ROS 2 type name, e.g. 'sensor_msgs/msg/JointState'
    qos: str  # a key of QOS
    publishers: tuple[str, ...]  # node names
    subscribers: tuple[str, ...]  # nodes that always subscribe
    when: str  # for people: the publication rate / condition
    optional: tuple[str, ...] = ()  # nodes that subscribe in some configurations


def _reliable_keep_last(depth: int, durability: str) -> dict[str, dict[str, object]]:
    """RELIABLE + KEEP_LAST `depth` with `durability`, alike for publishers and subscriptions."""
    policies = {
        'reliability': 'RELIABLE',
        'history': 'KEEP_LAST',
        'depth': depth,
        'durability': durability,
    }
    return {role: dict(policies) for role in ('pub', 'sub')}


#: QoS kind -> role ('pub' / 'sub') -> policies (rclpy enum member names; depth for KEEP_LAST)
QOS: dict[str, dict[str, dict[str, object]]] = {
    'tick': {
        'pub': {'reliability': 'RELIABLE', 'history': 'KEEP_ALL', 'durability': 'VOLATILE'},
        'sub': {
            'reliability': 'RELIABLE',
            'history': 'KEEP_LAST',
            'depth': 50,
            'durability': 'VOLATILE',
        },
    },
    'latched': _reliable_keep_last(1, 'TRANSIENT_LOCAL'),
    'clock': _reliable_keep_last(10, 'VOLATILE'),
    'diagnostics': _reliable_keep_last(10, 'VOLATILE'),
}

#: the orchestrator's nodes, in their shutdown order (plant first: nothing moves after it)
NODES = (
    'needle_plant',
    'needle_controller',
    'needle_tracker',
    'needle_imager',
    'needle_planner',
)

TOPICS: tuple[Topic, ...] = (
    Topic('/clock', 'rosgraph_msgs/msg/Clock', 'clock', ('needle_plant',), (), 'every tick'),
    Topic(
        '/needle/joint_states',
        'sensor_msgs/msg/JointState',
        'tick',
        ('needle_plant',),
        ('needle_tracker', 'needle_controller'),
        'every tick',
    ),
    Topic(
        '/needle/tip_pose/ground_truth',
        'geometry_msgs/msg/PoseStamped',
        'tick',
        ('needle_plant',),
        ('needle_imager',),
        'every tick',
        optional=('needle_tracker',),  # feedback em / kf / ground_truth
    ),
    Topic(
        '/needle/em_coil_pose/ground_truth',
        'geometry_msgs/msg/PoseStamped',
        'tick',
        ('needle_plant',),
        (),
        'every tick when em_coil_offset_m > 0',
        optional=('needle_tracker',),  # feedback em with a coil offset
    ),
    Topic(
        '/tf',
        'tf2_msgs/msg/TFMessage',
        'tick',
        ('needle_plant', 'needle_tracker'),
        (),
        'every tick',
    ),
    Topic(
        '/ultrasound/image',
        'sensor_msgs/msg/Image',
        'tick',
        ('needle_imager',),
        (),
        'frame ticks',
        optional=('needle_tracker',),  # feedback ultrasound
    ),
    Topic(
        '/ultrasound/probe_pose',
        'geometry_msgs/msg/PoseStamped',
        'tick',
        ('needle_imager',),
        (),
        'frame ticks',
        optional=('needle_tracker',),  # feedback ultrasound
    ),
    Topic(
        '/needle/tip_estimate',
        'nav_msgs/msg/Odometry',
        'tick',
        ('needle_tracker',),
        ('needle_controller',),
        'every tick',
    ),
    Topic(
        '/needle/tracker/status',
        'diagnostic_msgs/msg/DiagnosticArray',
        'tick',
        ('needle_tracker',),
        (),
        'every tick',
    ),
    Topic(
        '/needle/tracker/debug_image',
        'sensor_msgs/msg/Image',
        'tick',
        ('needle_tracker',),
        (),
        'frame ticks',
    ),
    Topic(
        '/needle/desired_path',
        'nav_msgs/msg/Path',
        'latched',
        ('needle_planner',),
        ('needle_controller',),
        'once',
    ),
    Topic(
        '/needle/target',
        'geometry_msgs/msg/PointStamped',
        'latched',
        ('needle_planner',),
        ('needle_controller',),
        'once (moving target: periodically)',
    ),
    Topic(
        '/needle/obstacles',
        'visualization_msgs/msg/MarkerArray',
        'latched',
        ('needle_planner',),
        (),
        'once',
    ),
    Topic(
        '/needle/joint_commands',
        'sensor_msgs/msg/JointState',
        'tick',
        ('needle_controller',),
        ('needle_plant',),
        'every tick',
    ),
    Topic(
        '/needle/controller/state',
        'diagnostic_msgs/msg/DiagnosticArray',
        'tick',
        ('needle_controller',),
        (),
        'every tick',
    ),
    Topic(
        '/diagnostics',
        'diagnostic_msgs/msg/DiagnosticArray',
        'diagnostics',
        NODES,
        (),
        '1 Hz (wall): what each node skipped, per topic',
    ),
)

_BY_NAME = {t.name: t for t in TOPICS}

#: the recorder's queue per topic: deep enough that nothing is lost when it falls behind for a
#: moment (rosbag2's default depth of 10 lost the first ~50 ms of a burst on real ROS 2)
RECORDER_DEPTH = 1000


def by_name(name: str) -> Topic:
    """The topic called `name` (KeyError for an unknown one)."""
    return _BY_NAME[name]


def published_by(node: str) -> tuple[str, ...]:
    """Names of the topics `node` publishes."""
    return tuple(t.name for t in TOPICS if node in t.publishers)


def subscribed_by(node: str, *, optional: bool = False) -> tuple[str, ...]:
    """Names of the topics `node` always subscribes to (with `optional`: those it subscribes
    to in some configurations only)."""
    return tuple(t.name for t in TOPICS if node in (t.optional if optional else t.subscribers))


def recorder_qos_overrides() -> dict[str, dict[str, object]]:
    """rosbag2 ``--qos-profile-overrides-path`` content for every topic of the graph: reliable,
    keep-last RECORDER_DEPTH, transient-local where the publisher latches."""
    out: dict[str, dict[str, object]] = {}
    for t in TOPICS:
        out[t.name] = {
            'history': 'keep_last',
            'depth': RECORDER_DEPTH,
            'reliability': 'reliable',
            'durability': 'transient_local' if t.qos == 'latched' else 'volatile',
        }
    return out
