"""The needle plant: robot stages + tissue + exact unicycle kinematics + shaft history.

Every servo substep of length h the robot axes integrate; the needle inputs
are held constant over the substep at the axes' average velocities,
u1 = (insertion displacement) / h and u2 = (tip roll displacement) / h, with
the curvature k of the tissue at the tip depth at the start of the substep,
and the tip pose advances by the closed-form solution of Rucker eq. (1)
(Rucker eq. (7)-(9)). So the pose is exact for the piecewise-constant inputs
the robot produced, whatever the control period.

Commands follow ROS ``sensor_msgs/JointState`` semantics: per joint a
position set-point or a velocity set-point, NaN marking an unused field, and
both NaN meaning hold. A command lasts for one :meth:`NeedlePlant.step`; pass
it again on the next step.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_plant.displacement import DisplacementField
from needle_plant.errors import KinematicsError, RobotError
from needle_plant.history import ShaftHistory
from needle_plant.kinematics import pose_arrays, unicycle_increment
from needle_plant.realism import PlantRealism
from needle_plant.robot import Robot, RobotConfig
from needle_plant.tissue import Tissue

__all__ = ['JointEncoders', 'NeedlePlant']

# Curvature passes stop once k changes by less than this (relative) between
# passes; one pass moves the tip depths by ~k^2 (u1 h)^3 / 6, so two suffice.
_K_REL_TOL = 1e-14
_MAX_K_PASSES = 5


@dataclass(frozen=True)
class JointEncoders:
    """Encoder readings of the robot joints.

    Attributes:
        insertion_m: insertion stage position [m].
        rotation_rad: rotation stage (base) angle [rad].
        insertion_velocity_mps: insertion speed from encoder counts [m/s].
        rotation_velocity_radps: base angular speed from encoder counts [rad/s].
    """

    insertion_m: float
    rotation_rad: float
    insertion_velocity_mps: float
    rotation_velocity_radps: float


class NeedlePlant:
    """Simulated robot-driven bevel-tip needle in tissue.

    Args:
        tissue: curvature vs depth and target motion.
        robot: a :class:`Robot`, a :class:`RobotConfig`, or None for the defaults.
        R0: initial tip orientation in the tissue frame, shape (3, 3); identity if None.
        p0: initial tip position in the tissue frame [m], shape (3,); origin if None.
        roll_offset_rad: initial tip roll minus base angle [rad] (reported by
            :attr:`tip_roll_rad`; R0 already holds the tip's actual orientation).
        servo_period_s: servo substep [s]; None uses the robot's. With a Robot
            instance it must match the robot's period.
    """

    def __init__(
        self,
        tissue: Tissue,
        robot: Robot | RobotConfig | None = None,
        *,
        R0: ArrayLike | None = None,
        p0: ArrayLike | None = None,
        roll_offset_rad: float = 0.0,
        servo_period_s: float | None = None,
        realism: PlantRealism | None = None,
        rng: np.random.Generator | None = None,
        field_rng: np.random.Generator | None = None,
        t0_s: float = 0.0,
    ) -> None:
        if not isinstance(tissue, Tissue):
            raise KinematicsError(f'tissue must be a Tissue, got {type(tissue).__name__}')
        self.tissue = tissue
        if isinstance(robot, Robot):
            if servo_period_s is not None and servo_period_s != robot.servo_period_s:
                raise RobotError(
                    f'servo_period_s = {servo_period_s} s differs from the robot servo period '
                    f'{robot.servo_period_s} s'
                )
            self.robot = robot
        else:
            config = robot if robot is not None else RobotConfig()
            if not isinstance(config, RobotConfig):
                raise RobotError(
                    f'robot must be a Robot, RobotConfig or None, got {type(robot).__name__}'
                )
            if servo_period_s is not None:
                config = RobotConfig(
                    insertion=config.insertion,
                    rotation=config.rotation,
                    servo_period_s=servo_period_s,
                    torsion=config.torsion,
                    rotation_backlash_rad=config.rotation_backlash_rad,
                    insertion_slip_fraction=config.insertion_slip_fraction,
                )
            if realism is not None and not realism.is_ideal:
                config = RobotConfig(
                    insertion=config.insertion,
                    rotation=config.rotation,
                    servo_period_s=config.servo_period_s,
                    torsion=realism.torsion,
                    rotation_backlash_rad=realism.rotation_backlash_rad,
                    insertion_slip_fraction=realism.insertion_slip_fraction,
                )
            self.robot = Robot(config)
        self.servo_period_s = self.robot.servo_period_s
        R, p = pose_arrays(R0, p0, error=KinematicsError, names=('R0', 'p0'))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise KinematicsError(f'R0 must be a rotation matrix, got {R.tolist()}')
        roll = float(roll_offset_rad)
        if not math.isfinite(roll):
            raise RobotError(f'roll_offset_rad must be finite, got {roll}')
        self._roll_offset_rad = roll
        self._R = R
        self._p = p
        self._t_s = float(t0_s)
        self._s_m = 0.0  # arc length inserted since the start
        self.history = ShaftHistory()  # material (tissue at rest) poses along the shaft
        self.history.append(0.0, self._t_s, p, R)
        self._init_realism(realism, rng, field_rng)

    # ------------------------------------------------------------------ state

    @property
    def t_s(self) -> float:
        """Simulated time [s]."""
        return self._t_s

    @property
    def R(self) -> NDArray[np.float64]:  # noqa: N802 (the papers' symbol R)
        """Tip orientation in the tissue frame, shape (3, 3) (a copy; spatial: with the
        tissue displacement's local rotation)."""
        if self._field.active:
            return self._field.spatial_pose(self._p, self._R, self._t_s)[1]
        return self._R.copy()

    @property
    def p(self) -> NDArray[np.float64]:
        """Tip position in the tissue frame [m], shape (3,) (a copy; spatial: displaced with
        the tissue)."""
        if self._field.active:
            return self._p + self._field.displacement(self._p, self._t_s)
        return self._p.copy()

    @property
    def material_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(p, R) of the tip in the tissue at rest (what the unicycle integrates), copies."""
        return self._p.copy(), self._R.copy()

    @property
    def displacement_field(self) -> DisplacementField:
        """The tissue displacement field D(p_m, t) this plant applies."""
        return self._field

    def coil_pose(self, offset_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Spatial pose (p (3,), R (3, 3)) of the shaft point offset_m [m] behind the tip.

        Follow-the-leader: the shaft at arc length s - offset is where the tip was when that
        much had been inserted (material record), carried by the tissue displacement now.
        Before offset_m is inserted the point is on the straight needle outside, along the
        initial tangent.
        """
        s = self._s_m - float(offset_m)
        if s >= 0.0:
            p_m, R_m = self.history.pose_at_arc_length(s)
        else:
            p0, R0 = self.history.pose_at_arc_length(0.0)
            p_m, R_m = p0 + s * R0[:, 2], R0
        return self._field.spatial_pose(p_m, R_m, self._t_s)

    @property
    def arc_length_m(self) -> float:
        """Needle length inserted since the start [m]."""
        return self._s_m

    @property
    def tip_roll_rad(self) -> float:
        """Tip roll (integral of u2) plus the initial roll offset [rad]."""
        return self.robot.tip_angle_rad + self._roll_offset_rad

    def joint_reading(self) -> JointEncoders:
        """Encoder-quantised joint positions and velocities."""
        ins, rot = self.robot.insertion, self.robot.rotation
        return JointEncoders(
            insertion_m=ins.encoder_position(),
            rotation_rad=rot.encoder_position(),
            insertion_velocity_mps=ins.encoder_velocity(),
            rotation_velocity_radps=rot.encoder_velocity(),
        )

    def target_displacement(self, t_s: ArrayLike | None = None) -> NDArray[np.float64]:
        """Target displacement [m], shape (3,) (or t_s.shape + (3,)), at t_s (default: now)."""
        return self.tissue.target_displacement(self._t_s if t_s is None else t_s)

    # ------------------------------------------------------------------ stepping

    def _substeps(self, dt_s: float) -> list[float]:
        h = self.servo_period_s
        n = math.floor(dt_s / h + 1e-9)
        rem = dt_s - n * h
        # A remainder below 1e-9 of a period is rounding of a multiple of h.
        if rem > 1e-9 * h:
            return [h] * n + [rem]
        return [h] * n

    def step(
        self,
        dt_s: float,
        *,
        insertion_position_m: float = math.nan,
        insertion_velocity_mps: float = math.nan,
        rotation_position_rad: float = math.nan,
        rotation_velocity_radps: float = math.nan,
    ) -> None:
        """Advance the simulation by dt_s [s] under one joint command.

        Args:
            dt_s: duration [s], >= 0; whole servo periods plus one shorter
                substep for any remainder.
            insertion_position_m: insertion set-point [m] (NaN: unused).
            insertion_velocity_mps: insertion speed set-point, or feed-forward
                with a position [m/s] (NaN: unused).
            rotation_position_rad: base angle set-point [rad] (NaN: unused).
            rotation_velocity_radps: base angular speed set-point, or
                feed-forward with a position [rad/s] (NaN: unused).

        Raises:
            RobotError: bad dt_s or infinite commands.
        """
        dt_s = float(dt_s)
        if not math.isfinite(dt_s) or dt_s < 0:
            raise RobotError(f'dt_s must be finite and >= 0 s, got {dt_s}')
        cmd = {
            'insertion_position_m': insertion_position_m,
            'insertion_velocity_mps': insertion_velocity_mps,
            'rotation_position_rad': rotation_position_rad,
            'rotation_velocity_radps': rotation_velocity_radps,
        }
        if self._latency_s > 0.0:
            self._check_command(cmd)
            # actuation latency: the stages see this command latency_s from now
            self._pending.append((self._t_s + self._latency_s, cmd))
        else:
            self.robot.command(**cmd)
        durations = self._substeps(dt_s)
        n = len(durations)
        if n == 0:
            return
        robot_substep = self.robot.substep
        d_ins = [0.0] * n
        d_roll = [0.0] * n
        t_sub = self._t_s
        for i, h in enumerate(durations):
            if self._pending:
                self._apply_due(t_sub)
            d_ins[i], d_roll[i] = robot_substep(h)
            t_sub += h
        dt = np.array(durations)
        u1 = np.array(d_ins) / dt  # average velocities: exact piecewise-constant inputs
        u2 = np.array(d_roll) / dt
        s_end = self._s_m + np.cumsum(d_ins)
        t_end = self._t_s + np.cumsum(dt)
        bend = None if self._plain else self._bending(d_ins, d_roll)
        R_all, p_all = self._integrate(u1, u2, dt, d_ins, bend)
        self._R = R_all[-1].copy()
        self._p = p_all[-1].copy()
        self._s_m = float(s_end[-1])
        self._t_s += dt_s
        t_end[-1] = self._t_s
        self.history.extend(s_end, t_end, p_all, R_all)

    # ------------------------------------------------------------------ realism

    def _init_realism(
        self,
        realism: PlantRealism | None,
        rng: np.random.Generator | None,
        field_rng: np.random.Generator | None,
    ) -> None:
        r = realism if realism is not None else PlantRealism()
        self.realism = r
        self._latency_s = float(r.actuation_latency_s)
        self._pending: deque[tuple[float, dict[str, float]]] = deque()
        needs_rng = r.curvature_spread > 0.0 or r.curvature_noise_per_sqrt_m > 0.0
        if needs_rng and not isinstance(rng, np.random.Generator):
            raise KinematicsError(
                'curvature_spread / curvature_noise_per_sqrt_m > 0 need rng, a '
                f'numpy.random.Generator, got {type(rng).__name__}'
            )
        # per-needle curvature factor (drawn once, before any noise)
        self.curvature_factor = 1.0
        if r.curvature_spread > 0.0:
            assert rng is not None  # checked just above
            self.curvature_factor += r.curvature_spread * float(rng.uniform(-1.0, 1.0))
        self._noise_rng = rng
        if r.field.active:
            if not isinstance(field_rng, np.random.Generator):
                raise KinematicsError(
                    'a tissue displacement field needs field_rng, a numpy.random.Generator, '
                    f'got {type(field_rng).__name__}'
                )
            self._field = DisplacementField(r.field, field_rng)
        else:
            self._field = DisplacementField.none()
        # the bending direction, as a vector in the roll reference (a unit vector at the
        # tip roll when settled; shorter while it turns after a bevel rotation)
        g0 = self.tip_roll_rad
        self._bend_dir = [math.cos(g0), math.sin(g0)]
        # the plain unicycle (bit-identical to the model without realism) unless bending is
        # modified
        self._plain = (
            r.curvature_transient_m == 0.0
            and r.bevel_kick_rad == 0.0
            and r.curvature_noise_per_sqrt_m == 0.0
            and self.curvature_factor == 1.0
        )

    def _check_command(self, cmd: dict[str, float]) -> None:
        for name, value in cmd.items():
            v = float(value)
            if math.isinf(v):
                raise RobotError(f'{name} must be finite or NaN (unused), got {v}')

    def _apply_due(self, t_s: float) -> None:
        """Hand the stages every delayed command whose time has come (latency)."""
        cmd = None
        while self._pending and self._pending[0][0] <= t_s + 1e-12:
            cmd = self._pending.popleft()[1]
        if cmd is not None:
            self.robot.command(**cmd)

    def _bending(self, d_ins: list[float], d_roll: list[float]) -> tuple[NDArray, NDArray]:
        """Per substep, the body-frame curvature vector as (rel (n, 2), extra (n, 2)).

        The body angular velocity of Rucker eq. (1), (k u1, 0, u2), becomes
        (kx u1, ky u1, u2) with (kx, ky) = k(z) rel + extra: ``rel`` is the bevel's
        direction (1, 0) filtered over curvature_transient_m of insertion (turning the bevel
        moves the bend gradually) times the per-needle curvature factor; ``extra`` [1/m] is
        the surface kick along the bevel plus white bending-rate noise (Park et al. 2010).
        """
        r = self.realism
        n = len(d_ins)
        rel = np.empty((n, 2))
        extra = np.zeros((n, 2))
        ell = r.curvature_transient_m
        c0, c1 = self._bend_dir
        roll = self.tip_roll_rad - sum(d_roll)  # roll at the start of this step
        s = self._s_m
        depth = r.bevel_kick_depth_m
        kick_k = r.bevel_kick_rad / depth
        noise = r.curvature_noise_per_sqrt_m
        xi: NDArray | None = None
        if noise > 0.0:
            assert self._noise_rng is not None  # _init_realism refuses noise without rng
            xi = self._noise_rng.standard_normal((n, 2))
        f = self.curvature_factor
        for i in range(n):
            ds = d_ins[i]
            g_mid = roll + 0.5 * d_roll[i]
            if ell > 0.0:
                # exact first-order relaxation over |ds| toward the bevel direction
                a = math.exp(-abs(ds) / ell)
                b0, b1 = math.cos(g_mid), math.sin(g_mid)
                m0 = c0 * a + b0 * (1.0 - a)
                m1 = c1 * a + b1 * (1.0 - a)
                e0, e1 = 0.5 * (c0 + m0), 0.5 * (c1 + m1)  # the mean over this substep
                c0, c1 = m0, m1
                cg, sg = math.cos(g_mid), math.sin(g_mid)  # into the tip frame: rotate by -roll
                rel[i, 0] = f * (cg * e0 + sg * e1)
                rel[i, 1] = f * (-sg * e0 + cg * e1)
            else:
                rel[i, 0], rel[i, 1] = f, 0.0
            if ds > 0.0:
                if kick_k > 0.0 and s < depth:
                    extra[i, 0] += kick_k * (min(s + ds, depth) - s) / ds
                if xi is not None:
                    q = noise / math.sqrt(ds)  # bend angle noise * sqrt(ds), as a curvature
                    extra[i, 0] += q * xi[i, 0]
                    extra[i, 1] += q * xi[i, 1]
            s += ds
            roll += d_roll[i]
        self._bend_dir = [c0, c1]
        return rel, extra

    def _integrate(
        self,
        u1: NDArray,
        u2: NDArray,
        dt: NDArray,
        d_ins: list[float],
        bend: tuple[NDArray, NDArray] | None = None,
    ) -> tuple[NDArray, NDArray]:
        """Poses at the end of each substep, with k at each substep's start depth."""
        tissue = self.tissue
        if tissue.is_uniform:
            k0 = tissue.curvature_per_m
            assert k0 is not None  # filled by Tissue.__post_init__
            return self._compose(*self._increments(u1, u2, k0, dt, bend))
        # k depends on the depths the substeps start at, which depend on k only
        # through the bending over a substep: predict them along the current
        # tangent, then iterate to a fixed point (two passes in practice).
        s_start = np.concatenate(([0.0], np.cumsum(d_ins)[:-1]))
        z = self._p[2] + self._R[2, 2] * s_start
        k: float | NDArray = tissue.curvature(z)
        for _ in range(_MAX_K_PASSES):
            R_all, p_all = self._compose(*self._increments(u1, u2, k, dt, bend))
            z = np.concatenate(([self._p[2]], p_all[:-1, 2]))
            k_new = tissue.curvature(z)
            if np.all(np.abs(k_new - k) <= _K_REL_TOL * np.maximum(np.abs(k), 1.0)):
                break
            k = k_new
        return R_all, p_all

    @staticmethod
    def _increments(u1, u2, k, dt, bend) -> tuple[NDArray, NDArray]:
        """(R*, p*) per substep; with a bent curvature vector, the roll-conjugated step.

        A body angular velocity (K cos d u1, K sin d u1, u2) is Rz(d) (K u1, 0, u2) Rz(-d) and
        the linear velocity (0, 0, u1) is invariant under Rz, so the step is
        Rz(d) g*(K) Rz(-d): Rucker eq. (7)-(9) with curvature K in a frame rolled by d.
        """
        if bend is None:
            return unicycle_increment(u1, u2, k, dt)
        rel, extra = bend
        kv = np.asarray(k, dtype=float)[..., None] * rel + extra
        K = np.hypot(kv[:, 0], kv[:, 1])
        d = np.arctan2(kv[:, 1], kv[:, 0])
        Rs, ps = unicycle_increment(u1, u2, K, dt)
        c, s = np.cos(d), np.sin(d)
        Rz = np.zeros((len(d), 3, 3))
        Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = c, -s, s, c, 1.0
        Rs = Rz @ Rs @ np.transpose(Rz, (0, 2, 1))
        ps = (Rz @ ps[:, :, None])[..., 0]
        return Rs, ps

    def _compose(self, Rs: NDArray, ps: NDArray) -> tuple[NDArray, NDArray]:
        """Poses g_i = g_0 g*_1 ... g*_i, shapes (n, 3, 3) and (n, 3).

        Each product is one Rucker eq. (7) step (R <- R R*, p <- R p* + p). The
        prefix products are formed by a log2(n)-level scan of batched products,
        about twice as fast as n small numpy products in a Python loop; the
        rounding differs from the sequential order only at the 1e-16 level.
        """
        R = Rs.copy()
        P = ps.copy()
        n = R.shape[0]
        off = 1
        while off < n:
            # Compose record i with record i - off: g[i] <- g[i - off] g[i].
            P_new = (R[:-off] @ P[off:, :, None])[..., 0] + P[:-off]
            R[off:] = R[:-off] @ R[off:]
            P[off:] = P_new
            off *= 2
        return self._R @ R, P @ self._R.T + self._p
