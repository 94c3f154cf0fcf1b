"""The derived channels, built from the graph's messages (ROS-free core; numpy + rosbags types).

:class:`SceneBuilder` keeps what the 3-D scene needs (the shaft as the tip's history, the tip
frame, the estimate, the desired path, the target, the obstacles, the probe plane) and makes

- ``/needle/scene`` (``foxglove_msgs/msg/SceneUpdate``, frame ``tissue``): every entity each
  time, replacing the previous ones by id, so that the last message alone shows the whole
  scene (what Foxglove keeps after a seek);
- ``/needle/tracking_error`` (``needle_msgs/msg/TrackingError``): tip minus desired point, as
  ``needle analyze`` measures it (the target where the run has one, else the desired path at
  the tip's depth or time: needle_bringup.simulate.desired_at), estimate minus tip, the
  controller's mode and the base angle, with the depth to plot against;
- ``<image>/compressed`` (``sensor_msgs/msg/CompressedImage``, JPEG): the ultrasound frame and
  the tracker's overlay (:func:`compress_image`).

The same builder serves the live view (fed from subscriptions) and the bag writer
(needle_bringup.foxglove.bagscene, fed from the recorded messages), so a bag and the live view
show the same scene for the same ticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from needle_bringup.foxglove.schemas import (
    COMPRESSED_IMAGE,
    SCENE_UPDATE,
    TRACKING_ERROR,
    typestore,
)
from needle_plant.kinematics import quaternion_from_rotation

if TYPE_CHECKING:
    from needle_planner.paths import DesiredPath

__all__ = [
    'DERIVED_CHANNELS',
    'FRAME',
    'SceneBuilder',
    'SceneStyle',
    'compress_image',
    'compressed_topic',
]

FRAME = 'tissue'
TOPIC_SCENE = '/needle/scene'
TOPIC_ERROR = '/needle/tracking_error'
IMAGE_TOPICS = ('/ultrasound/image', '/needle/tracker/debug_image')


def compressed_topic(topic: str) -> str:
    """image_transport's name of the compressed stream of an image topic."""
    return f'{topic}/compressed'


#: derived topic -> ROS 2 type
DERIVED_CHANNELS: dict[str, str] = {
    TOPIC_SCENE: SCENE_UPDATE,
    TOPIC_ERROR: TRACKING_ERROR,
    **{compressed_topic(t): COMPRESSED_IMAGE for t in IMAGE_TOPICS},
}

# Arrow poses point along +x; these rotations turn +x onto the tip frame's x, y and z axes.
_AXES = {
    'x': np.eye(3),
    'y': np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # +90 deg about z
    'z': np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),  # -90 deg about y
}


@dataclass(frozen=True)
class SceneStyle:
    """Sizes [m] and decimation of the scene (for people; SI).

    Args:
        needle_diameter_m: drawn shaft thickness (18 G, 1.27 mm, the imager's needle).
        shaft_spacing_m: the shaft keeps a tip position every this much travel.
        path_points: at most this many points of the desired path are drawn.
        axis_length_m: length of the tip frame's axes.
        fov_m: (width, height) of the image plane (x, y); None until an image is seen.
    """

    needle_diameter_m: float = 1.27e-3
    shaft_spacing_m: float = 1e-3
    path_points: int = 150
    axis_length_m: float = 5e-3
    target_diameter_m: float = 2e-3
    estimate_diameter_m: float = 0.8e-3
    plane_thickness_m: float = 0.2e-3


def _time(stamp_ns: int, T: Any) -> Any:
    return T(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


class SceneBuilder:
    """Incremental state of the scene; call the ``on_*`` methods with SI values as they come."""

    def __init__(self, style: SceneStyle | None = None) -> None:
        self.style = style or SceneStyle()
        store = typestore()
        self._t = store.types
        self._serialize = store.serialize_cdr
        self.shaft: list[NDArray[np.float64]] = []
        self.tip: NDArray[np.float64] | None = None
        self.tip_R: NDArray[np.float64] = np.eye(3)
        self.tip_stamp_ns = -1
        self.estimate: NDArray[np.float64] | None = None
        self.path_points: NDArray[np.float64] | None = None
        self.path: DesiredPath | None = None  # the planner's path, for the desired point
        self.target: NDArray[np.float64] | None = None
        self.obstacles: list[tuple[NDArray[np.float64], float]] = []
        self.probe: NDArray[np.float64] | None = None  # probe pose position [m]
        self.probe_q: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)  # (x, y, z, w)
        self.fov_m: tuple[float, float] | None = None
        self.mode = math.nan
        self.rotation_rad = math.nan

    # ---- inputs

    def on_tip(
        self, stamp_ns: int, p: NDArray[np.float64], R: NDArray[np.float64] | None = None
    ) -> None:
        """A ground-truth tip pose: position (3,) [m], rotation tissue <- tip (3, 3) (as
        needle_plant.codecs reads it)."""
        p = np.asarray(p, dtype=float)
        if not np.all(np.isfinite(p)) or stamp_ns < self.tip_stamp_ns:
            return  # a bad or older pose changes nothing (the nodes count those)
        self.tip, self.tip_stamp_ns = p, stamp_ns
        self.tip_R = np.eye(3) if R is None else np.asarray(R, dtype=float)
        if not self.shaft or np.linalg.norm(p - self.shaft[-1]) >= self.style.shaft_spacing_m:
            self.shaft.append(p)

    def on_estimate(self, p: NDArray[np.float64]) -> None:
        p = np.asarray(p, dtype=float)
        self.estimate = p if np.all(np.isfinite(p)) else None

    def on_path(self, points: NDArray[np.float64], stamps_s: NDArray[np.float64] | None) -> None:
        """The desired path's samples (n, 3) [m] and their times (None: depth-parametrised)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if points.shape[0] == 0:
            self.path_points, self.path = None, None
            return
        step = max(1, math.ceil(points.shape[0] / self.style.path_points))
        self.path_points = np.vstack([points[::step], points[-1:]])
        self.path = None
        if points.shape[0] >= 2:
            from needle_planner.plan import path_from_samples

            try:
                self.path = path_from_samples(points, stamps_s)
            except ValueError:
                self.path = None  # a path the planner's own reader refuses: drawn, not scored

    def on_target(self, p: NDArray[np.float64]) -> None:
        p = np.asarray(p, dtype=float)
        if np.all(np.isfinite(p)):
            self.target = p

    def on_obstacles(self, spheres: list[tuple[NDArray[np.float64], float]]) -> None:
        """Obstacles as (centre (3,) [m], diameter [m])."""
        self.obstacles = [(np.asarray(c, dtype=float), float(d)) for c, d in spheres]

    def on_probe(self, p: NDArray[np.float64], q=(0.0, 0.0, 0.0, 1.0)) -> None:
        self.probe, self.probe_q = np.asarray(p, dtype=float), tuple(float(v) for v in q)

    def on_image_size(self, width_px: int, height_px: int, pixel_spacing_m: float) -> None:
        self.fov_m = (width_px * pixel_spacing_m, height_px * pixel_spacing_m)

    def on_controller(self, mode: float, rotation_rad: float | None = None) -> None:
        self.mode = float(mode)
        if rotation_rad is not None:
            self.rotation_rad = float(rotation_rad)

    def on_rotation(self, rotation_rad: float) -> None:
        self.rotation_rad = float(rotation_rad)

    # ---- outputs

    def desired(self, stamp_ns: int) -> NDArray[np.float64] | None:
        """The point the tip is compared with at this tick (as needle analyze)."""
        if self.target is not None:
            return self.target
        if self.tip is None:
            return None
        from needle_bringup.simulate import desired_at

        return desired_at(self.path, stamp_ns * 1e-9, float(self.tip[2]))

    def tracking_error(self, stamp_ns: int) -> Any | None:
        """A needle_msgs/msg/TrackingError for the newest tip, or None before the first."""
        if self.tip is None:
            return None
        t = self._t
        tip = self.tip
        desired = self.desired(stamp_ns)
        nan = math.nan
        d = desired if desired is not None else np.full(3, nan)
        e = tip - d
        est = self.estimate
        ee = (est - tip) if est is not None else np.full(3, nan)
        header = t['std_msgs/msg/Header'](
            stamp=_time(stamp_ns, t['builtin_interfaces/msg/Time']), frame_id=FRAME
        )
        return t[TRACKING_ERROR](
            header=header,
            depth_m=float(tip[2]),
            tip_x_m=float(tip[0]),
            tip_y_m=float(tip[1]),
            desired_x_m=float(d[0]),
            desired_y_m=float(d[1]),
            error_x_m=float(e[0]),
            error_y_m=float(e[1]),
            error_lateral_m=float(math.hypot(e[0], e[1])),
            estimate_error_x_m=float(ee[0]),
            estimate_error_y_m=float(ee[1]),
            mode=float(self.mode),
            rotation_rad=float(self.rotation_rad),
        )

    def scene_update(self, stamp_ns: int) -> Any:
        """A foxglove_msgs/msg/SceneUpdate with every entity known so far."""
        t = self._t
        s = self.style
        Time = t['builtin_interfaces/msg/Time']
        stamp = _time(stamp_ns, Time)
        forever = t['builtin_interfaces/msg/Duration'](sec=0, nanosec=0)
        Point, Pose, Vector3 = (
            t['geometry_msgs/msg/Point'],
            t['geometry_msgs/msg/Pose'],
            t['geometry_msgs/msg/Vector3'],
        )
        Quaternion, Color = t['geometry_msgs/msg/Quaternion'], t['foxglove_msgs/msg/Color']
        Line = t['foxglove_msgs/msg/LinePrimitive']
        Sphere, Cube, Arrow = (
            t['foxglove_msgs/msg/SpherePrimitive'],
            t['foxglove_msgs/msg/CubePrimitive'],
            t['foxglove_msgs/msg/ArrowPrimitive'],
        )
        no_colors = np.zeros(0, dtype=np.uint32)

        def pose(p=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)):
            return Pose(
                position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
            )

        def color(r, g, b, a=1.0):
            return Color(r=r, g=g, b=b, a=a)

        def line(points, col, thickness):
            return Line(
                type=Line.LINE_STRIP,
                pose=pose(),
                thickness=float(thickness),
                scale_invariant=False,
                points=[Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points],
                color=col,
                colors=[],
                indices=no_colors,
            )

        def sphere(p, diameter, col):
            return Sphere(pose=pose(p), size=Vector3(x=diameter, y=diameter, z=diameter), color=col)

        def entity(eid, **prims):
            fields = {
                k: prims.get(k, [])
                for k in (
                    'arrows',
                    'cubes',
                    'spheres',
                    'cylinders',
                    'lines',
                    'triangles',
                    'texts',
                    'models',
                )
            }
            return t['foxglove_msgs/msg/SceneEntity'](
                timestamp=stamp,
                frame_id=FRAME,
                id=eid,
                lifetime=forever,
                frame_locked=False,
                metadata=[],
                **fields,
            )

        entities = []
        if self.tip is not None:
            shaft = [*self.shaft, self.tip] if self.shaft[-1] is not self.tip else self.shaft
            shaft = [np.zeros(3), *shaft] if shaft[0][2] > 0.0 else shaft  # from the entry
            entities.append(
                entity('shaft', lines=[line(shaft, color(0.8, 0.8, 0.85), s.needle_diameter_m)])
            )
            R = self.tip_R
            axis_colors = {
                'x': color(0.9, 0.2, 0.2),
                'y': color(0.2, 0.8, 0.2),
                'z': color(0.2, 0.4, 1.0),
            }
            arrows = [
                Arrow(
                    pose=pose(self.tip, quaternion_from_rotation(R @ _AXES[a])),
                    shaft_length=0.7 * s.axis_length_m,
                    shaft_diameter=0.15 * s.axis_length_m,
                    head_length=0.3 * s.axis_length_m,
                    head_diameter=0.3 * s.axis_length_m,
                    color=axis_colors[a],
                )
                for a in ('x', 'y', 'z')
            ]
            entities.append(entity('tip_frame', arrows=arrows))
        if self.estimate is not None:
            orange = color(1.0, 0.6, 0.0)
            entities.append(
                entity('estimate', spheres=[sphere(self.estimate, s.estimate_diameter_m, orange)])
            )
        if self.path_points is not None and len(self.path_points) >= 2:
            entities.append(
                entity(
                    'desired_path',
                    lines=[line(self.path_points, color(0.1, 0.9, 0.4, 0.8), 0.4e-3)],
                )
            )
        if self.target is not None:
            red = color(1.0, 0.1, 0.1)
            entities.append(
                entity('target', spheres=[sphere(self.target, s.target_diameter_m, red)])
            )
        if self.obstacles:
            pink = color(0.9, 0.3, 0.3, 0.5)
            entities.append(
                entity('obstacles', spheres=[sphere(c, dia, pink) for c, dia in self.obstacles])
            )
        if self.probe is not None and self.fov_m is not None:
            w, h = self.fov_m
            entities.append(
                entity(
                    'probe_plane',
                    cubes=[
                        Cube(
                            pose=pose(self.probe, self.probe_q),
                            size=Vector3(x=w, y=h, z=s.plane_thickness_m),
                            color=color(0.3, 0.6, 1.0, 0.25),
                        )
                    ],
                )
            )
        return t[SCENE_UPDATE](deletions=[], entities=entities)

    def serialize(self, msg: Any, type_name: str) -> bytes:
        return bytes(self._serialize(msg, type_name))


def compress_image(msg: Any, quality: int = 90) -> tuple[bytes, str] | None:
    """JPEG bytes and the CompressedImage format string of a sensor_msgs/Image (mono8 / rgb8 /
    bgr8), or None for an encoding or size it cannot take (counted by the caller)."""
    import cv2

    enc = str(msg.encoding).lower()
    channels = {'mono8': 1, '8uc1': 1, 'rgb8': 3, 'bgr8': 3}.get(enc)
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if channels is None or h <= 0 or w <= 0 or step < w * channels or data.size < h * step:
        return None
    img = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if enc == 'rgb8':
        img = img[:, :, ::-1]  # OpenCV encodes BGR
    ok, buf = cv2.imencode('.jpg', img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        return None
    return buf.tobytes(), f'{enc}; jpeg compressed {"bgr8" if channels == 3 else "mono8"}'


def compressed_message(msg: Any, quality: int = 90) -> Any | None:
    """sensor_msgs/msg/CompressedImage of a sensor_msgs/Image (header kept), or None."""
    out = compress_image(msg, quality)
    if out is None:
        return None
    data, fmt = out
    t = typestore().types
    return t[COMPRESSED_IMAGE](
        header=msg.header, format=fmt, data=np.frombuffer(data, dtype=np.uint8)
    )
