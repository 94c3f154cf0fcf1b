"""Robot: an insertion stage and a rotation stage, each a servo-controlled motor axis.

Each :class:`MotorAxis` is a rigid double integrator driven by an acceleration
demand from its controller, with acceleration and speed limits, position
limits and a quantising encoder, integrated with a fixed servo period (the
low-level loop of a motion controller such as the Galil unit of Rucker
Sec. IX-A). Two command modes:

- position set-point (optionally with a velocity feed-forward, as in a
  trajectory point): PID on position, derivative on the measured velocity so a
  set-point step gives no derivative kick, conditional integration against
  wind-up;
- velocity set-point: an internal reference ramps to the demanded velocity at
  the acceleration limit (its acceleration is fed forward), P+I on the
  velocity error (the integral of the velocity error is the reference position
  minus the position).

NaN in both position and velocity means "hold": stop as fast as the limits
allow and stay there. Displacements of every substep are reported so the
plant can use the exact piecewise-constant average velocity dx / dt.

The per-substep code uses plain Python floats: numpy call overhead on scalars
would dominate the plant's cost.

Units: an axis works in metres (insertion) or radians (rotation); the
docstrings write "u" for that unit.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from needle_plant.errors import RobotError
from needle_plant.torsion import LumpedTorsion, TorsionConfig

__all__ = [
    'Axis',
    'AxisConfig',
    'AxisMode',
    'IdealRobot',
    'MotorAxis',
    'Robot',
    'RobotConfig',
    'default_insertion_axis',
    'default_rotation_axis',
]

DEFAULT_SERVO_PERIOD_S = 0.002


class AxisMode:
    """Command modes of a :class:`MotorAxis` (plain strings keep the hot loop cheap)."""

    HOLD = 'hold'
    POSITION = 'position'
    VELOCITY = 'velocity'


def _real(name: str, value: float, *, nan_unused: bool = False) -> float:
    """`value` as a float, NaN refused; with `nan_unused` (a command: NaN = unused) NaN is kept
    and an infinity refused instead."""
    try:
        value = float(value)
    except (TypeError, ValueError) as err:
        what = 'a real number or NaN' if nan_unused else 'a real number'
        raise RobotError(f'{name} must be {what}, got {value!r}') from err
    if nan_unused and math.isinf(value):
        raise RobotError(f'{name} must be finite or NaN (unused), got {value}')
    if not nan_unused and math.isnan(value):
        raise RobotError(f'{name} must not be NaN, got {value}')
    return value


def _finite_nonneg(name: str, value: float, *, positive: bool = False) -> float:
    value = _real(name, value)
    if not math.isfinite(value):
        raise RobotError(f'{name} must be finite, got {value}')
    if positive and value <= 0:
        raise RobotError(f'{name} must be > 0, got {value}')
    if value < 0:
        raise RobotError(f'{name} must be >= 0, got {value}')
    return value


@dataclass(frozen=True)
class AxisConfig:
    """Parameters of one motor axis ("u" = m for insertion, rad for rotation).

    Attributes:
        name: axis name used in messages.
        speed_limit: maximum |velocity| [u/s].
        accel_limit: maximum |acceleration| [u/s^2].
        position_min: lower position limit [u] (-inf: none).
        position_max: upper position limit [u] (inf: none).
        position_kp: position-mode proportional gain [1/s^2].
        position_ki: position-mode integral gain [1/s^3].
        position_kd: position-mode derivative gain (on velocity error) [1/s].
        velocity_kp: velocity-mode proportional gain [1/s].
        velocity_ki: velocity-mode integral gain [1/s^2].
        encoder_resolution: encoder count size [u].
        velocity_window_s: encoder velocity = count difference over this window [s].
    """

    name: str
    speed_limit: float
    accel_limit: float
    position_min: float = -math.inf
    position_max: float = math.inf
    position_kp: float = 2500.0
    position_ki: float = 0.0
    position_kd: float = 150.0
    velocity_kp: float = 100.0
    velocity_ki: float = 2500.0
    encoder_resolution: float = 1e-7
    velocity_window_s: float = 0.02

    def __post_init__(self) -> None:
        _finite_nonneg(f'{self.name}.speed_limit', self.speed_limit, positive=True)
        _finite_nonneg(f'{self.name}.accel_limit', self.accel_limit, positive=True)
        for gain in ('position_kp', 'position_ki', 'position_kd', 'velocity_kp', 'velocity_ki'):
            _finite_nonneg(f'{self.name}.{gain}', getattr(self, gain))
        _finite_nonneg(f'{self.name}.encoder_resolution', self.encoder_resolution, positive=True)
        _finite_nonneg(f'{self.name}.velocity_window_s', self.velocity_window_s, positive=True)
        lo = _real(f'{self.name}.position_min', self.position_min)
        hi = _real(f'{self.name}.position_max', self.position_max)
        if not lo < hi:
            raise RobotError(f'{self.name}.position_min must be < position_max, got {lo} >= {hi}')


def default_insertion_axis(max_depth_m: float = 0.25) -> AxisConfig:
    """Insertion stage: 20 mm/s, 0.2 m/s^2, travel 0..max_depth_m.

    omega_n = 50 rad/s, zeta = 1.5 (kp = omega_n^2, kd = 2 zeta omega_n): the
    extra damping over zeta = 1 makes up for the speed and acceleration
    saturation, so moves of any length land without overshoot. The integral
    gain is 0 because the ideal stage has no friction or load to remove and
    an integrator only adds overshoot; set it when a disturbance is modelled.
    """
    return AxisConfig(
        name='insertion',
        speed_limit=0.02,
        accel_limit=0.2,
        position_min=0.0,
        position_max=max_depth_m,
        position_kp=2500.0,
        position_ki=0.0,
        position_kd=150.0,
        velocity_kp=100.0,
        velocity_ki=2500.0,
        encoder_resolution=1e-7,
    )


def default_rotation_axis() -> AxisConfig:
    """Rotation stage: 4 pi rad/s, 200 rad/s^2, unlimited travel.

    omega_n = 80 rad/s, zeta = 1.5: a 90 degree move (time-optimal 0.19 s
    under these limits) settles to 1 % in 0.22 s without overshoot. Integral
    gain 0 for the reason given in :func:`default_insertion_axis`. Encoder:
    65536 counts per turn.
    """
    return AxisConfig(
        name='rotation',
        speed_limit=4.0 * math.pi,
        accel_limit=200.0,
        position_kp=6400.0,
        position_ki=0.0,
        position_kd=240.0,
        velocity_kp=160.0,
        velocity_ki=6400.0,
        encoder_resolution=2.0 * math.pi / 65536,
    )


class Axis(Protocol):
    """What the robot needs of a stage: :class:`MotorAxis` or the ideal axis of IdealRobot."""

    x: float  # position [u]
    v: float  # velocity [u/s]

    def command(self, position: float = math.nan, velocity: float = math.nan) -> None: ...

    def substep(self, dt: float) -> float: ...

    def encoder_position(self) -> float: ...

    def encoder_velocity(self) -> float: ...


class MotorAxis:
    """One servo axis: state (position, velocity), controller, limits, encoder.

    Args:
        config: the axis parameters.
        servo_period_s: nominal substep [s]; sizes the encoder velocity window.
        position: initial position [u], inside the limits.
    """

    def __init__(
        self,
        config: AxisConfig,
        *,
        servo_period_s: float = DEFAULT_SERVO_PERIOD_S,
        position: float = 0.0,
    ) -> None:
        self.config = config
        self.servo_period_s = _finite_nonneg('servo_period_s', servo_period_s, positive=True)
        x0 = _real(f'{config.name} initial position', position)
        if not config.position_min <= x0 <= config.position_max:
            raise RobotError(
                f'{config.name} initial position must be in [{config.position_min}, '
                f'{config.position_max}], got {x0}'
            )
        c = config
        # Copies of the config as plain floats: attribute lookups in the hot loop.
        self._vmax = float(c.speed_limit)
        self._amax = float(c.accel_limit)
        self._xmin = float(c.position_min)
        self._xmax = float(c.position_max)
        self._kp = float(c.position_kp)
        self._ki = float(c.position_ki)
        self._kd = float(c.position_kd)
        self._kvp, self._kvi = float(c.velocity_kp), float(c.velocity_ki)
        self._res = float(c.encoder_resolution)
        self.x = x0
        self.v = 0.0
        self.t_s = 0.0
        self.mode = AxisMode.HOLD
        self._sp = x0  # position set-point (position / hold modes)
        self._vff = 0.0  # velocity feed-forward of a position set-point [u/s]
        self._vcmd = 0.0  # velocity set-point (velocity mode)
        self._xref = x0  # velocity-mode reference position
        self._vref = 0.0  # velocity-mode reference velocity
        self._integral = 0.0
        n = max(1, round(c.velocity_window_s / self.servo_period_s))
        self._samples: deque[tuple[float, float]] = deque([(0.0, x0)], maxlen=n + 1)

    # ------------------------------------------------------------------ commands

    def command(self, position: float = math.nan, velocity: float = math.nan) -> None:
        """Set the command; NaN marks a field unused (ROS JointState semantics).

        Args:
            position: position set-point [u]; clamped to the position limits.
            velocity: with a position: feed-forward velocity [u/s] (the set-point
                moves on at this rate); alone: velocity set-point [u/s].
                Clamped to the speed limit. Both NaN: hold.

        Raises:
            RobotError: infinite or non-numeric values.
        """
        name = self.config.name
        pos = _real(f'{name} position command', position, nan_unused=True)
        vel = _real(f'{name} velocity command', velocity, nan_unused=True)
        vel_c = math.nan if math.isnan(vel) else max(-self._vmax, min(self._vmax, vel))
        if not math.isnan(pos):
            if self.mode != AxisMode.POSITION:
                self._integral = 0.0
            self.mode = AxisMode.POSITION
            self._sp = max(self._xmin, min(self._xmax, pos))
            self._vff = 0.0 if math.isnan(vel_c) else vel_c
        elif not math.isnan(vel_c):
            if self.mode != AxisMode.VELOCITY:
                self._integral = 0.0
                self._xref = self.x
                self._vref = self.v
            self.mode = AxisMode.VELOCITY
            self._vcmd = vel_c
        elif self.mode != AxisMode.HOLD:
            self.hold()

    def hold(self) -> None:
        """Stop as fast as the acceleration limit allows, then hold that position."""
        self.mode = AxisMode.HOLD
        self._integral = 0.0
        self._vff = 0.0
        # Braking distance at the acceleration limit: v |v| / (2 a_max).
        stop = self.x + self.v * abs(self.v) / (2.0 * self._amax)
        self._sp = max(self._xmin, min(self._xmax, stop))

    # ------------------------------------------------------------------ dynamics

    def substep(self, dt: float) -> float:
        """Advance by dt [s] (one servo period or less); return the displacement [u].

        The acceleration is constant over the substep, so the displacement is
        exactly dt times the average of the start and end velocities.
        """
        x, v = self.x, self.v
        amax, vmax = self._amax, self._vmax
        if self.mode == AxisMode.VELOCITY:
            # Soft limits: choose the end-of-substep reference speed v' so that after
            # this substep (covering (v + v') dt / 2) braking at a_max in substeps of
            # dt, which covers v'^2 / (2 a) + v' dt / 2, stops within the distance d
            # left: v' <= a (sqrt(dt^2 + 2 (d - v dt / 2) / a) - dt).
            vref = self._vref
            d_hi = max(self._xmax - self._xref - 0.5 * vref * dt, 0.0)
            d_lo = max(self._xref - self._xmin + 0.5 * vref * dt, 0.0)
            v_hi = amax * (math.sqrt(dt * dt + 2.0 * d_hi / amax) - dt)
            v_lo = -amax * (math.sqrt(dt * dt + 2.0 * d_lo / amax) - dt)
            vt = max(v_lo, min(v_hi, self._vcmd))
            a_ff = max(-amax, min(amax, (vt - vref) / dt))
            vref_new = vref + a_ff * dt
            xref_new = self._xref + 0.5 * (vref + vref_new) * dt
            a = a_ff + self._kvp * (vref - v) + self._kvi * (self._xref - x)
            self._vref, self._xref = vref_new, xref_new
        else:
            e = self._sp - x
            a_pd = self._kp * e + self._kd * (self._vff - v)
            a = a_pd + self._ki * self._integral
            # Conditional integration: no wind-up while the drive is saturated.
            if -amax < a < amax and -vmax < v < vmax:
                self._integral += e * dt
            if self._vff != 0.0:
                self._sp = max(self._xmin, min(self._xmax, self._sp + self._vff * dt))
        a = max(-amax, min(amax, a))
        v_new = max(-vmax, min(vmax, v + a * dt))
        x_new = x + 0.5 * (v + v_new) * dt
        # Hard end stops behind the soft limits.
        if x_new > self._xmax:
            x_new, v_new = self._xmax, min(v_new, 0.0)
        elif x_new < self._xmin:
            x_new, v_new = self._xmin, max(v_new, 0.0)
        self.x, self.v = x_new, v_new
        self.t_s += dt
        self._samples.append((self.t_s, x_new))
        return x_new - x

    # ------------------------------------------------------------------ encoder

    def _quantise(self, x: float) -> float:
        return math.floor(x / self._res + 0.5) * self._res

    def encoder_position(self) -> float:
        """Position as the encoder reads it (rounded to a count) [u]."""
        return self._quantise(self.x)

    def encoder_velocity(self) -> float:
        """Velocity from the encoder count difference over the velocity window [u/s]."""
        t0, x0 = self._samples[0]
        t1, x1 = self._samples[-1]
        if t1 <= t0:
            return 0.0
        return (self._quantise(x1) - self._quantise(x0)) / (t1 - t0)


@dataclass(frozen=True)
class RobotConfig:
    """Parameters of the two-axis needle robot and of the drive train to the tip.

    Attributes:
        insertion: insertion stage [m].
        rotation: rotation stage [rad].
        servo_period_s: servo substep [s].
        torsion: the needle shaft's torsion with tissue friction between the needle base and
            the tip (needle_plant.torsion); None = torsionally rigid (the papers' assumption).
        rotation_backlash_rad: dead band (full width) between the rotation stage and the
            needle base [rad] (belt, pulley, set screws); 0 = none.
        insertion_slip_fraction: fraction of the insertion stage's motion lost in the grip
            before it reaches the needle, in [0, 0.5); 0 = none.
    """

    insertion: AxisConfig = field(default_factory=default_insertion_axis)
    rotation: AxisConfig = field(default_factory=default_rotation_axis)
    servo_period_s: float = DEFAULT_SERVO_PERIOD_S
    torsion: TorsionConfig | None = None
    rotation_backlash_rad: float = 0.0
    insertion_slip_fraction: float = 0.0

    def __post_init__(self) -> None:
        _finite_nonneg('servo_period_s', self.servo_period_s, positive=True)
        _finite_nonneg('rotation_backlash_rad', self.rotation_backlash_rad)
        slip = _finite_nonneg('insertion_slip_fraction', self.insertion_slip_fraction)
        if slip >= 0.5:
            raise RobotError(f'insertion_slip_fraction must be < 0.5, got {slip}')
        for name in ('insertion', 'rotation'):
            if not isinstance(getattr(self, name), AxisConfig):
                raise RobotError(
                    f'{name} must be an AxisConfig, got {type(getattr(self, name)).__name__}'
                )
        if self.torsion is not None and not isinstance(self.torsion, TorsionConfig):
            raise RobotError(
                f'torsion must be a TorsionConfig or None, got {type(self.torsion).__name__}'
            )


class Robot:
    """Insertion and rotation stages, and the drive train from them to the needle tip.

    The rotation stage turns the needle base through the backlash of the drive; the shaft's
    torsion (if modelled) lets the tip roll lag the base; the insertion reaches the needle less
    the grip's slip. With the defaults the tip rolls and advances exactly with the stages.

    Args:
        config: robot parameters; defaults sized for the papers' set-ups.
    """

    def __init__(self, config: RobotConfig | None = None) -> None:
        self.config = config if config is not None else RobotConfig()
        h = self.config.servo_period_s
        self.servo_period_s = h
        self.insertion: Axis = MotorAxis(self.config.insertion, servo_period_s=h)
        self.rotation: Axis = MotorAxis(self.config.rotation, servo_period_s=h)
        self._half_play = 0.5 * float(self.config.rotation_backlash_rad)
        self._keep = 1.0 - float(self.config.insertion_slip_fraction)
        self.base_angle_rad = self.rotation.x  # needle base (after the backlash)
        self.torsion = (
            LumpedTorsion(self.config.torsion, self.base_angle_rad)
            if self.config.torsion is not None
            else None
        )
        self.inserted_m = 0.0  # needle length past the grip since the start
        self.tip_angle_rad = self.rotation.x  # roll transmitted to the tip

    def command(
        self,
        *,
        insertion_position_m: float = math.nan,
        insertion_velocity_mps: float = math.nan,
        rotation_position_rad: float = math.nan,
        rotation_velocity_radps: float = math.nan,
    ) -> None:
        """Per-joint command; NaN = unused field, both NaN = hold that joint."""
        self.insertion.command(insertion_position_m, insertion_velocity_mps)
        self.rotation.command(rotation_position_rad, rotation_velocity_radps)

    def substep(self, dt: float) -> tuple[float, float]:
        """Advance both axes by dt [s]; return (needle insertion [m], tip roll [rad]) increments."""
        d_ins = self.insertion.substep(dt) * self._keep
        d_base = self.rotation.substep(dt)
        if self._half_play > 0.0:
            # play operator: the base follows the stage only outside the dead band
            stage = self.rotation.x
            base = min(max(self.base_angle_rad, stage - self._half_play), stage + self._half_play)
            d_base = base - self.base_angle_rad
        self.base_angle_rad += d_base
        self.inserted_m += d_ins
        if self.torsion is None:
            self.tip_angle_rad += d_base
            return d_ins, d_base
        self.torsion.set_inserted(self.inserted_m)
        d_tip = self.torsion.rotate_base(d_base)
        self.tip_angle_rad += d_tip
        return d_ins, d_tip


class _IdealAxis:
    """An axis that does exactly what it is told: no dynamics, no limits, no quantisation."""

    def __init__(self) -> None:
        self.x = 0.0
        self.v = 0.0
        self._target = math.nan

    def command(self, position: float = math.nan, velocity: float = math.nan) -> None:
        position = _real('position', position, nan_unused=True)
        velocity = _real('velocity', velocity, nan_unused=True)
        self._target = position
        self.v = 0.0 if math.isnan(velocity) else velocity

    def substep(self, dt: float) -> float:
        if not math.isnan(self._target):
            # A position set-point is reached within the substep (and feed-forward added).
            d = self._target - self.x + self.v * dt
            self._target = math.nan
        else:
            d = self.v * dt
        self.x += d
        return d

    def encoder_position(self) -> float:
        return self.x

    def encoder_velocity(self) -> float:
        return self.v


class IdealRobot(Robot):
    """Kinematic robot: joint velocities applied exactly, set-points reached at once.

    What a purely kinematic simulation assumes (Rucker §VI and Fig. 3 drive the
    model with the control inputs themselves). Torsion is not modelled.
    """

    def __init__(self, servo_period_s: float = DEFAULT_SERVO_PERIOD_S) -> None:
        _finite_nonneg('servo_period_s', servo_period_s, positive=True)
        self.config = RobotConfig(servo_period_s=servo_period_s)
        self.servo_period_s = float(servo_period_s)
        self.insertion = _IdealAxis()
        self.rotation = _IdealAxis()
        self._half_play = 0.0
        self._keep = 1.0
        self.base_angle_rad = 0.0
        self.torsion = None
        self.inserted_m = 0.0
        self.tip_angle_rad = 0.0
