"""In-process closed loop: plant -> sensing -> controller -> plant, on the control-tick grid.

This is what the node graph does over topics, without the middleware: the same
core objects (needle_plant.NeedlePlant, needle_tracker sensors and filters,
needle_planner paths, needle_controller laws) are called in the same order at
each control tick, so a study and a `needle run` of the same scenario differ
only in transport. Time is simulated; nothing here reads the wall clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from needle_bringup.errors import NeedleBringupError
from needle_bringup.metrics import InsertionMetrics, insertion_metrics
from needle_controller.base import Controller, ControllerInput, JointReading, TipEstimate
from needle_plant.plant import NeedlePlant
from needle_tracker.consistency import ConsistencyStats
from needle_tracker.detector import DEFAULT_NEEDLE_DIAMETER_PX, detect_needle
from needle_tracker.em import EMSensor
from needle_tracker.geometry import ImageGeometry
from needle_tracker.imaging import ImagerParams, UltrasoundImager
from needle_tracker.kalman import DeflectionKF, nees
from needle_tracker.overlay import render_debug
from needle_tracker.sensors import PositionSensor
from needle_tracker.ukf import NeedleUKF, orientation_error_rad

__all__ = ['InsertionResult', 'LoopConfig', 'desired_at', 'run_insertion']

Feedback = Literal['kf', 'ground_truth', 'ultrasound', 'em']
FEEDBACKS = ('kf', 'ground_truth', 'ultrasound', 'em')


class SimulationError(NeedleBringupError, ValueError):
    """A loop configuration that cannot run (e.g. non-positive periods)."""


@dataclass
class LoopConfig:
    """How the loop is closed.

    Attributes:
        control_period_s: controller update period (Fallahi: 0.05 s feedback).
        duration_s: hard time limit of the insertion.
        feedback: 'kf' (noisy position fixes + constant-velocity KF), 'ultrasound'
            (B-mode frames generated at the probe plane, needle detection, KF; with
            `orientation` also the UKF for the full pose), 'em' (5-DOF EM tracker + UKF,
            Rucker's sensing) or 'ground_truth' (exact pose and velocity).
        sensor_sigma_m: per-axis position noise of the sensor (kf feedback).
        depth_end_m: stop when the true tip depth reaches this (None: controller decides).
    """

    control_period_s: float = 0.05
    duration_s: float = 90.0
    feedback: Feedback = 'kf'
    sensor_sigma_m: tuple[float, float, float] = (2e-4, 2e-4, 2e-4)
    depth_end_m: float | None = None
    kf_params: dict[str, Any] = field(default_factory=dict)
    imager_params: dict[str, Any] = field(default_factory=dict)
    orientation: bool = False  # ultrasound: also run the UKF for the full pose (Rucker's law)
    ukf_passenger: bool = False  # ultrasound: run the UKF for the report, control from the KF
    debug_frames: int = 0  # ultrasound: keep this many overlay frames (one every 20 ticks)
    curvature_estimate_per_m: float = 2.5  # k_hat of the UKF process model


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
    debug_overlays: list[Any] = field(default_factory=list)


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
    if cfg.feedback not in FEEDBACKS:
        raise SimulationError(
            f'feedback must be one of {", ".join(FEEDBACKS)}, got {cfg.feedback!r}'
        )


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


class _Inputs:
    """Insertion and rotation inputs over the last control period, from the encoders."""

    def __init__(self, plant: NeedlePlant) -> None:
        enc = plant.joint_reading()
        self._prev = (enc.insertion_m, enc.rotation_rad)

    def since_last(self, plant: NeedlePlant, dt: float) -> tuple[float, float]:
        enc = plant.joint_reading()
        ins, rot = enc.insertion_m, enc.rotation_rad
        u1 = (ins - self._prev[0]) / dt if dt > 0 else 0.0
        u2 = (rot - self._prev[1]) / dt if dt > 0 else 0.0
        self._prev = (ins, rot)
        return u1, u2


# KF tuning for detector fixes (checked with `needle study tracking`: mean lateral NEES 1.7 for
# 2 expected, NIS 2.0 with the exact probe depth). Fix noise per axis 0.135 mm: the detector's
# 0.19 mm radial RMS over two axes; the probe depth comes from the stage encoder (20 um); a
# white-acceleration density 10x the position-sensor default lets the filter follow the
# deflection the PWM-switched bevel produces without lagging behind it.
ULTRASOUND_KF_PARAMS: dict[str, Any] = {
    'accel_psd_m2ps3': (2e-10, 2e-10, 1e-9),
    'measurement_sigma_m': (1.35e-4, 1.35e-4, 2e-5),
}


class UltrasoundSensing(Sensing):
    """Fallahi's chain: a transverse B-mode frame at the probe plane each tick, the needle
    detected in it (gated by the filter's prediction), fixes into the constant-velocity KF.

    The probe follows the tip with a lag, so the fix is the shaft point at the probe depth,
    as in the lab. With `orientation`, the same fixes also drive the UKF on the needle
    kinematics (known inputs from the encoders), which gives the full tip pose; the shaft
    point is moved to the tip along the estimated tangent (lag << 1/k).
    """

    def __init__(self, cfg: LoopConfig, plant: NeedlePlant, rng: np.random.Generator) -> None:
        self.geometry = ImageGeometry()
        self.imager = UltrasoundImager(self.geometry, ImagerParams(**cfg.imager_params), rng=rng)
        lag = self.imager.params.probe_lag_m
        kf_params = {**ULTRASOUND_KF_PARAMS, **cfg.kf_params}
        self.kf = DeflectionKF(initial_position_m=plant.p - np.array([0.0, 0.0, lag]), **kf_params)
        self.ukf = None
        self.ukf_for_control = cfg.orientation
        self.debug_frames_left = cfg.debug_frames
        self.debug_overlays: list[NDArray[np.uint8]] = []
        if cfg.orientation or cfg.ukf_passenger:
            self.ukf = NeedleUKF(
                curvature_per_m=cfg.curvature_estimate_per_m,
                initial_position_m=plant.p,
                initial_rotation=plant.R,
            )
            self._inputs = _Inputs(plant)
        self.frames = self.detections = self.missed = 0
        self.det_err_m: list[float] = []
        # Evaluation against the simulation's truth (reports only; the loop never sees it).
        self.kf_err_m: list[float] = []
        self.ori_err_rad: list[float] = []
        self.consistency = {'kf': ConsistencyStats(), 'ukf': ConsistencyStats()}
        self.render_s: list[float] = []
        self.detect_s: list[float] = []

    def estimate(self, plant: NeedlePlant, t: float, dt: float, *, first: bool) -> TipEstimate:
        kf = self.kf
        kf.predict(0.0 if first else dt)
        if self.ukf is not None and not first:
            self.ukf.predict(dt, *self._inputs.since_last(plant, dt))
        t0 = time.perf_counter()  # wall clock for the timing report only
        frame = self.imager.render(plant.history, plant.p)
        self.render_s.append(time.perf_counter() - t0)
        fix = None
        if frame.truth_rc is not None or frame.dropped:
            self.frames += 1
            prior = None
            if kf.accepted:
                prior = self.geometry.tissue_to_pixel(kf.position[0], kf.position[1])
            t0 = time.perf_counter()
            det = detect_needle(frame.image, prior_rc=prior)
            self.detect_s.append(time.perf_counter() - t0)
            if self.debug_frames_left > 0 and self.frames % 20 == 1:
                self.debug_frames_left -= 1
                self.debug_overlays.append(
                    render_debug(
                        frame.image,
                        detection_rc=None if det is None else (det.row, det.col),
                        prediction_rc=prior,
                        gate=None if prior is None else (prior, 4.0 * DEFAULT_NEEDLE_DIAMETER_PX),
                        truth_rc=frame.truth_rc,
                    )
                )
            if det is None:
                self.missed += 1
            else:
                self.detections += 1
                x, y = self.geometry.pixel_to_tissue(det.row, det.col)
                fix = np.array([float(x), float(y), frame.probe_depth_m])
                if frame.truth_p_m is not None:
                    self.det_err_m.append(float(np.hypot(*(fix[:2] - frame.truth_p_m[:2]))))
        if kf.update(fix):
            self.consistency['kf'].add_nis(kf.nis, 3)
        if frame.truth_p_m is not None and kf.accepted:
            e = kf.position - frame.truth_p_m
            self.kf_err_m.append(float(np.hypot(e[0], e[1])))
            pos_p = kf.position_covariance[:2, :2]
            self.consistency['kf'].add_nees(nees(kf.position[:2], pos_p, frame.truth_p_m[:2]), 2)
        if self.ukf is not None:
            if fix is not None:
                lag = plant.p[2] - frame.probe_depth_m
                if self.ukf.update_position(fix + lag * self.ukf.tangent):
                    self.consistency['ukf'].add_nis(self.ukf.nis, 3)
            self.ori_err_rad.append(orientation_error_rad(self.ukf.rotation, plant.R))
            self.consistency['ukf'].add_nees(
                nees(self.ukf.position, self.ukf.P[:3, :3], plant.p), 3
            )
            if self.ukf_for_control:
                u1 = plant.joint_reading().insertion_velocity_mps
                return TipEstimate(
                    self.ukf.position.copy(), self.ukf.tangent * u1, self.ukf.rotation.copy(), t
                )
        return TipEstimate(kf.position.copy(), kf.velocity.copy(), None, t)

    def stats(self) -> dict[str, Any]:
        def rms_mm(values: list[float]) -> float:
            a = np.asarray(values)
            return float(np.sqrt(np.mean(a * a)) * 1e3) if a.size else math.nan

        out: dict[str, Any] = {
            'frames': self.frames,
            'detections': self.detections,
            'missed': self.missed,
            'detection_rate': self.detections / self.frames if self.frames else math.nan,
            'detection_rms_mm': rms_mm(self.det_err_m),
            'kf_rms_mm': rms_mm(self.kf_err_m),
            'kf_rejected': self.kf.rejected,
            'kf_mean_nis': self.consistency['kf'].mean_nis,
            'kf_mean_nees': self.consistency['kf'].mean_nees,
            'render_ms_median': float(np.median(self.render_s) * 1e3) if self.render_s else 0.0,
            'detect_ms_median': float(np.median(self.detect_s) * 1e3) if self.detect_s else 0.0,
        }
        if self.ukf is not None:
            ori = np.degrees(np.asarray(self.ori_err_rad))
            out['ukf_orientation_rms_deg'] = float(np.sqrt(np.mean(ori**2))) if ori.size else 0.0
            out['ukf_orientation_final_deg'] = float(ori[-1]) if ori.size else 0.0
            out['ukf_mean_nis'] = self.consistency['ukf'].mean_nis
            out['ukf_mean_nees'] = self.consistency['ukf'].mean_nees
        return out


class EMSensing(Sensing):
    """Rucker's chain: a 5-DOF EM tracker (position + tangent) into the UKF with known inputs."""

    def __init__(self, cfg: LoopConfig, plant: NeedlePlant, rng: np.random.Generator) -> None:
        self.sensor = EMSensor(rate_hz=1.0 / cfg.control_period_s, rng=rng)
        self.ukf = NeedleUKF(
            curvature_per_m=cfg.curvature_estimate_per_m,
            initial_position_m=plant.p,
            initial_rotation=plant.R,
        )
        self._inputs = _Inputs(plant)

    def estimate(self, plant: NeedlePlant, t: float, dt: float, *, first: bool) -> TipEstimate:
        if not first:
            self.ukf.predict(dt, *self._inputs.since_last(plant, dt))
        self.ukf.update_em(self.sensor.measure(plant.R, plant.p, stamp_s=t))
        u1 = plant.joint_reading().insertion_velocity_mps
        return TipEstimate(
            self.ukf.position.copy(), self.ukf.tangent * u1, self.ukf.rotation.copy(), t
        )

    def stats(self) -> dict[str, Any]:
        return {'accepted': self.ukf.accepted, 'rejected': self.ukf.rejected}


def make_sensing(cfg: LoopConfig, plant: NeedlePlant, rng: np.random.Generator) -> Sensing:
    """The sensing chain named by cfg.feedback."""
    if cfg.feedback == 'kf':
        return PositionKFSensing(cfg, plant, rng)
    if cfg.feedback == 'ultrasound':
        return UltrasoundSensing(cfg, plant, rng)
    if cfg.feedback == 'em':
        return EMSensing(cfg, plant, rng)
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
        debug_overlays=getattr(sensing, 'debug_overlays', []),
    )


def _joint_fields(enc) -> dict[str, float]:
    return {
        'insertion_m': float(enc.insertion_m),
        'rotation_rad': float(enc.rotation_rad),
        'insertion_velocity_mps': float(enc.insertion_velocity_mps),
        'rotation_velocity_radps': float(enc.rotation_velocity_radps),
    }
