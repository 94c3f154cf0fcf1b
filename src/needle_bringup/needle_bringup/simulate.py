"""In-process closed loop: plant -> sensing -> controller -> plant, on the control-tick grid.

This is what the node graph does over topics, without the middleware: the same
core objects (needle_plant.NeedlePlant, needle_tracker sensors and filters,
needle_planner paths, needle_controller laws) are called in the same order at
each control tick, so a study and a `needle run` of the same scenario differ
only in transport. Time is simulated; nothing here reads the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from needle_bringup.errors import NeedleBringupError
from needle_bringup.metrics import InsertionMetrics, insertion_metrics
from needle_controller.base import Controller, ControllerInput, JointReading, TipEstimate
from needle_plant.plant import NeedlePlant
from needle_tracker.kalman import DeflectionKF
from needle_tracker.sensors import PositionSensor

__all__ = ['InsertionResult', 'LoopConfig', 'desired_at', 'run_insertion']

Feedback = Literal['kf', 'ground_truth']


class SimulationError(NeedleBringupError, ValueError):
    """A loop configuration that cannot run (e.g. non-positive periods)."""


@dataclass
class LoopConfig:
    """How the loop is closed.

    Attributes:
        control_period_s: controller update period (Fallahi: 0.05 s feedback).
        duration_s: hard time limit of the insertion.
        feedback: 'kf' (noisy position sensor + constant-velocity KF, as Fallahi's
            ultrasound chain) or 'ground_truth' (exact pose and velocity, as an ideal
            EM tracker).
        sensor_sigma_m: per-axis position noise of the sensor (kf feedback).
        depth_end_m: stop when the true tip depth reaches this (None: controller decides).
    """

    control_period_s: float = 0.05
    duration_s: float = 90.0
    feedback: Feedback = 'kf'
    sensor_sigma_m: tuple[float, float, float] = (2e-4, 2e-4, 2e-4)
    depth_end_m: float | None = None
    kf_params: dict[str, Any] = field(default_factory=dict)


@dataclass
class InsertionResult:
    """Per-tick records of one insertion (SI), and its metrics."""

    t_s: NDArray[np.float64]
    tip_m: NDArray[np.float64]
    desired_m: NDArray[np.float64]
    estimate_m: NDArray[np.float64]
    rotation_rad: NDArray[np.float64]
    modes: NDArray[np.float64]
    states: list[dict[str, float]]
    target_m: NDArray[np.float64] | None
    metrics: InsertionMetrics
    end_reason: str
    sensing: dict[str, Any] = field(default_factory=dict)


def desired_at(path, t_s: float, depth_m: float) -> NDArray[np.float64]:
    """The desired point a tip at (t, depth) is compared with."""
    if path is None:
        return np.array([0.0, 0.0, depth_m])
    if path.time_parametrized:
        s0, s1 = path.s_range
        return np.asarray(path.position(min(max(t_s, s0), s1)), dtype=float)
    s0, s1 = path.s_range
    return np.asarray(path.position(min(max(depth_m, s0), s1)), dtype=float)


def _validate(cfg: LoopConfig) -> None:
    if not (cfg.control_period_s > 0 and math.isfinite(cfg.control_period_s)):
        raise SimulationError(f'control_period_s must be > 0, got {cfg.control_period_s}')
    if not (cfg.duration_s > 0 and math.isfinite(cfg.duration_s)):
        raise SimulationError(f'duration_s must be > 0, got {cfg.duration_s}')
    if cfg.feedback not in ('kf', 'ground_truth'):
        raise SimulationError(f"feedback must be 'kf' or 'ground_truth', got {cfg.feedback!r}")


class Sensing:
    """How the controller learns where the tip is: one estimate per control tick."""

    def estimate(self, plant: NeedlePlant, t: float, dt: float, *, first: bool) -> TipEstimate:
        raise NotImplementedError

    def stats(self) -> dict[str, Any]:
        """Counters for reports (detections, rejections, ...)."""
        return {}


class GroundTruthSensing(Sensing):
    """Exact pose; velocity from the last control period (an ideal tracker)."""

    def __init__(self, plant: NeedlePlant) -> None:
        self._prev = plant.p.copy()

    def estimate(self, plant: NeedlePlant, t: float, dt: float, *, first: bool) -> TipEstimate:
        p = plant.p.copy()
        vel = np.zeros(3) if first else (p - self._prev) / dt
        self._prev = p
        return TipEstimate(p, vel, plant.R.copy(), t)


class PositionKFSensing(Sensing):
    """Noisy position fixes at the control rate into the constant-velocity KF (Fallahi §4.2)."""

    def __init__(self, cfg: LoopConfig, plant: NeedlePlant, rng: np.random.Generator) -> None:
        dt = cfg.control_period_s
        self.sensor = PositionSensor(sigma_m=cfg.sensor_sigma_m, rate_hz=1.0 / dt, rng=rng)
        self.kf = DeflectionKF(
            initial_position_m=self.sensor.measure(plant.p),
            measurement_sigma_m=cfg.sensor_sigma_m,
            **cfg.kf_params,
        )

    def estimate(self, plant: NeedlePlant, t: float, dt: float, *, first: bool) -> TipEstimate:
        self.kf.step(0.0 if first else dt, self.sensor.measure(plant.p))
        return TipEstimate(self.kf.position.copy(), self.kf.velocity.copy(), None, t)

    def stats(self) -> dict[str, Any]:
        return {'rejected': self.kf.rejected, 'accepted': self.kf.accepted}


def make_sensing(cfg: LoopConfig, plant: NeedlePlant, rng: np.random.Generator) -> Sensing:
    """The sensing chain named by cfg.feedback."""
    if cfg.feedback == 'kf':
        return PositionKFSensing(cfg, plant, rng)
    return GroundTruthSensing(plant)


def run_insertion(
    plant: NeedlePlant,
    controller: Controller,
    cfg: LoopConfig,
    rng: np.random.Generator,
    *,
    path=None,
    target_m: NDArray[np.float64] | None = None,
) -> InsertionResult:
    """Close the loop until the law says done, the depth is reached or time runs out."""
    _validate(cfg)
    dt = cfg.control_period_s
    n_max = math.ceil(cfg.duration_s / dt)
    sensing = make_sensing(cfg, plant, rng)
    enc = plant.joint_reading()
    controller.reset(plant.t_s, JointReading(**_joint_fields(enc)))
    ts, tips, des, ests, rots, modes, states = [], [], [], [], [], [], []
    end_reason = 'time limit'
    for _ in range(n_max):
        t = plant.t_s
        p_true = plant.p.copy()
        target_now = None
        if target_m is not None:
            target_now = np.asarray(target_m, dtype=float) + plant.target_displacement(t)
        est = sensing.estimate(plant, t, dt, first=not ts)
        enc = plant.joint_reading()
        cmd = controller.update(
            ControllerInput(t, est, JointReading(**_joint_fields(enc)), path, target_now)
        )
        ts.append(t)
        tips.append(p_true)
        des.append(target_now if target_now is not None else desired_at(path, t, p_true[2]))
        ests.append(np.asarray(est.position_m, dtype=float).copy())
        rots.append(enc.rotation_rad)
        modes.append(cmd.state.get('mode', math.nan))
        states.append(dict(cmd.state))
        if cmd.done:
            end_reason = 'controller done'
            break
        if cfg.depth_end_m is not None and p_true[2] >= cfg.depth_end_m:
            end_reason = 'depth reached'
            break
        plant.step(
            dt,
            insertion_position_m=cmd.insertion_position_m,
            insertion_velocity_mps=cmd.insertion_velocity_mps,
            rotation_position_rad=cmd.rotation_position_rad,
            rotation_velocity_radps=cmd.rotation_velocity_radps,
        )
    tip = np.asarray(tips)
    desired = np.asarray(des)
    metrics = insertion_metrics(
        tip,
        desired,
        target_m=desired[-1] if target_m is not None else None,
        rotation_rad=np.asarray(rots),
        modes=np.asarray(modes),
    )
    return InsertionResult(
        t_s=np.asarray(ts),
        tip_m=tip,
        desired_m=desired,
        estimate_m=np.asarray(ests),
        rotation_rad=np.asarray(rots),
        modes=np.asarray(modes, dtype=float),
        states=states,
        target_m=None if target_m is None else desired[-1],
        metrics=metrics,
        end_reason=end_reason,
        sensing=sensing.stats(),
    )


def _joint_fields(enc) -> dict[str, float]:
    return {
        'insertion_m': float(enc.insertion_m),
        'rotation_rad': float(enc.rotation_rad),
        'insertion_velocity_mps': float(enc.insertion_velocity_mps),
        'rotation_velocity_radps': float(enc.rotation_velocity_radps),
    }
