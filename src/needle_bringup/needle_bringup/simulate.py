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
from needle_controller.base import (
    Controller,
    ControllerInput,
    JointCommand,
    JointReading,
    TipEstimate,
)
from needle_plant.plant import NeedlePlant
from needle_tracker.chain import ImagerCore, TrackerCore, TrackOutput
from needle_tracker.consistency import ConsistencyStats
from needle_tracker.imaging import ImagerParams
from needle_tracker.kalman import lag_autocorrelation, nees
from needle_tracker.ukf import orientation_error_rad

__all__ = ['InsertionResult', 'LoopConfig', 'TickRecords', 'desired_at', 'run_insertion']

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
    # tracker parameters of the realism preset (needle_tracker.params: EM clock, latency,
    # static error, filter tuning); {} = ideal
    tracker_params: dict[str, Any] = field(default_factory=dict)
    em_field_seed: int | None = None  # the EM's static error field (one per set-up)
    # after the law says done: keep the plant, the sensing and the filter running with the
    # last (stopping) command until the stages are still, at least settle_min_s and at most
    # settle_s [s] (Rucker's errors are read once the robot has stopped); 0 = end at done
    settle_s: float = 0.0
    settle_min_s: float = 0.2


@dataclass
class TickRecords:
    """Per-tick records of one insertion (SI) and its metrics: what an in-process run
    (:class:`InsertionResult`) and a recorded run (analysis.BagAnalysis) both hold, so that
    they compare array by array.

    Attributes:
        t_s: tick times (n,) [s].
        tip_m: true tip positions (n, 3) [m].
        desired_m: desired point per tick (n, 3) [m] (target when the run had one).
        estimate_m: tracker estimate per tick (n, 3) [m] (NaN where there was none).
        rotation_rad: base angle from the encoders (n,) [rad].
        modes: controller 'mode' per tick (NaN when the law has none).
        states: the law's state per tick (JointCommand.state items).
        target_m: final target (3,) [m] or None.
        metrics: insertion_metrics of these arrays.
        end_reason: why the record ends ('controller done', 'depth reached', 'time limit', ...).
    """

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


@dataclass
class InsertionResult(TickRecords):
    """Per-tick records of one in-process insertion (SI), its metrics and sensing statistics."""

    sensing: dict[str, Any] = field(default_factory=dict)
    debug_overlays: list[Any] = field(default_factory=list)
    desired_measured_m: NDArray[np.float64] | None = None  # desired at the estimated depth
    estimate_cov_m2: NDArray[np.float64] | None = None  # (n, 3, 3) position covariance
    tip_rest_m: NDArray[np.float64] | None = None  # tip once the stages stopped (settle)
    estimate_rest_m: NDArray[np.float64] | None = None  # the estimate then
    rest_s: float = 0.0  # how long the settle took [s]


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
    """How the controller learns where the tip is: one estimate per control tick.

    The chains are needle_tracker.chain.TrackerCore (and ImagerCore for ultrasound), the
    same objects the tracker and imager nodes run; these classes only feed them the plant's
    readings and keep the truth-based statistics for the study reports.
    """

    core: TrackerCore

    def __init__(
        self,
        cfg: LoopConfig,
        plant: NeedlePlant,
        rng: np.random.Generator,
        *,
        frame_period_s: float | None = None,
    ) -> None:
        tracker_params = _tracker_params(cfg, frame_period_s)
        self._start_sensors(cfg, tracker_params, rng)
        self.core = TrackerCore(
            tracker_params,
            rng=rng,
            initial_rotation=plant.R,
            kf_params=cfg.kf_params,
            ukf_passenger=cfg.ukf_passenger,
            em_field_seed=cfg.em_field_seed,
        )
        self.coil_offset_m = float(self.core.params['em_coil_offset_m'])

    def _start_sensors(
        self, cfg: LoopConfig, tracker_params: dict[str, Any], rng: np.random.Generator
    ) -> None:
        """Build what feeds the chain from outside it (the ultrasound imager), before the
        tracker: it draws from `rng` first, as the imager node starts before the tracker."""

    def estimate(
        self, plant: NeedlePlant, t: float, dt: float, *, first: bool, frame_tick: bool = True
    ) -> TipEstimate:
        """This tick's estimate; the sensors measure only when frame_tick."""
        coil_p = coil_R = None
        if self.coil_offset_m > 0.0:
            coil_p, coil_R = plant.coil_pose(self.coil_offset_m)
        out = self.core.step(
            t,
            _joints(plant),
            frame_tick=frame_tick,
            truth_p=plant.p,
            truth_R=plant.R,
            truth_coil_p=coil_p,
            truth_coil_R=coil_R,
        )
        self.last_output = out
        return _tip_estimate(out, t)

    def stats(self) -> dict[str, Any]:
        """Counters for reports (detections, rejections, ...)."""
        return {}


def _tracker_params(cfg: LoopConfig, frame_period_s: float | None) -> dict[str, Any]:
    sigma = tuple(float(v) for v in np.broadcast_to(cfg.sensor_sigma_m, (3,)))
    return {
        'control_period_s': cfg.control_period_s,
        'frame_period_s': cfg.control_period_s if frame_period_s is None else frame_period_s,
        'feedback': cfg.feedback,
        'orientation': cfg.orientation and cfg.feedback == 'ultrasound',
        'curvature_estimate_per_m': cfg.curvature_estimate_per_m,
        'sensor_sigma_m': sigma,
        'probe_lag_m': float(cfg.imager_params.get('probe_lag_m', ImagerParams.probe_lag_m)),
        'debug_image': cfg.debug_frames > 0,
        **cfg.tracker_params,
    }


def _joints(plant: NeedlePlant) -> tuple[float, float, float, float]:
    enc = plant.joint_reading()
    return (
        float(enc.insertion_m),
        float(enc.rotation_rad),
        float(enc.insertion_velocity_mps),
        float(enc.rotation_velocity_radps),
    )


def _tip_estimate(out: TrackOutput, t: float) -> TipEstimate:
    rotation = None if out.rotation is None else out.rotation.copy()
    return TipEstimate(out.position.copy(), out.velocity.copy(), rotation, t)


class GroundTruthSensing(Sensing):
    """Exact pose; velocity from the last control period (an ideal tracker)."""


class PositionKFSensing(Sensing):
    """Noisy position fixes on frame ticks into the constant-velocity KF (Fallahi §4.2)."""

    def stats(self) -> dict[str, Any]:
        kf = self.core.kf
        assert kf is not None  # feedback 'kf' runs the KF
        return {'rejected': kf.rejected, 'accepted': kf.accepted}


class EMSensing(Sensing):
    """Rucker's chain: a 5-DOF EM tracker (position + tangent) into the UKF with known inputs."""

    def stats(self) -> dict[str, Any]:
        ukf = self.core.ukf
        assert ukf is not None  # feedback 'em' runs the UKF
        return {'accepted': ukf.accepted, 'rejected': ukf.rejected}


class UltrasoundSensing(Sensing):
    """Fallahi's chain: a transverse B-mode frame at the probe plane on each frame tick, the
    needle detected in it (gated by the filter's prediction), fixes into the constant-velocity
    KF; with `orientation` also the UKF for the full pose (TrackerCore, 'ultrasound').

    The frames come from an ImagerCore fed the tip pose each tick, as the imager node is.
    The truth is used here only for the report statistics; the chain never sees it.
    """

    def _start_sensors(
        self, cfg: LoopConfig, tracker_params: dict[str, Any], rng: np.random.Generator
    ) -> None:
        self.imager = ImagerCore(
            {
                'control_period_s': tracker_params['control_period_s'],
                'frame_period_s': tracker_params['frame_period_s'],
                **cfg.imager_params,
            },
            rng=rng,
        )
        self.geometry = self.imager.geometry
        self.debug_frames_left = cfg.debug_frames
        self.debug_overlays: list[NDArray[np.uint8]] = []
        self.det_err_m: list[float] = []
        self.det_err_xy_m: list[NDArray[np.float64]] = []  # signed lateral errors (x, y)
        self.det_frame: list[int] = []  # their frame numbers
        self.frame_period_s = tracker_params['frame_period_s']
        # Evaluation against the simulation's truth (reports only; the loop never sees it).
        self.kf_err_m: list[float] = []
        self.ori_err_rad: list[float] = []
        self.consistency = {'kf': ConsistencyStats(), 'ukf': ConsistencyStats()}
        self.render_s: list[float] = []
        self.detect_s: list[float] = []

    def estimate(
        self, plant: NeedlePlant, t: float, dt: float, *, first: bool, frame_tick: bool = True
    ) -> TipEstimate:
        core = self.core
        self.imager.observe(t, plant.p, plant.R)
        frame = None
        if frame_tick:
            t0 = time.perf_counter()  # wall clock for the timing report only
            frame = self.imager.render(t)
            self.render_s.append(time.perf_counter() - t0)
        out = core.step(
            t,
            _joints(plant),
            frame_tick=frame_tick,
            image=None if frame is None else frame.image,
            probe_depth_m=None if frame is None else frame.probe_depth_m,
        )
        self.last_output = out  # the covariance the runner records (as the base class)
        kf, ukf = core.kf, core.ukf
        assert kf is not None  # feedback 'ultrasound' always runs the KF
        if frame is not None:
            self.detect_s.append(core.last_detect_wall_s)
            if self.debug_frames_left > 0 and core.frames % 20 == 1:
                self.debug_frames_left -= 1
                self.debug_overlays.append(core.render_debug(truth_rc=frame.truth_rc))
            fix = core.last_fix
            if fix is not None and frame.truth_p_m is not None:
                self.det_err_m.append(float(np.hypot(*(fix[:2] - frame.truth_p_m[:2]))))
                self.det_err_xy_m.append(fix[:2] - frame.truth_p_m[:2])
                self.det_frame.append(core.frames)
            if core.kf_updated:
                self.consistency['kf'].add_nis(kf.nis, 3)
            if frame.truth_p_m is not None and kf.accepted:
                e = kf.position - frame.truth_p_m
                self.kf_err_m.append(float(np.hypot(e[0], e[1])))
                pos_p = kf.position_covariance[:2, :2]
                self.consistency['kf'].add_nees(
                    nees(kf.position[:2], pos_p, frame.truth_p_m[:2]), 2
                )
        if ukf is not None:
            if core.ukf_updated:
                self.consistency['ukf'].add_nis(ukf.nis, 3)
            self.ori_err_rad.append(orientation_error_rad(ukf.rotation, plant.R))
            self.consistency['ukf'].add_nees(nees(ukf.position, ukf.P[:3, :3], plant.p), 3)
        return _tip_estimate(out, t)

    def stats(self) -> dict[str, Any]:
        def rms_mm(values: list[float]) -> float:
            a = np.asarray(values)
            return float(np.sqrt(np.mean(a * a)) * 1e3) if a.size else math.nan

        core = self.core
        kf = core.kf
        assert kf is not None  # feedback 'ultrasound' always runs the KF
        out: dict[str, Any] = {
            'frames': core.frames,
            'detections': core.detections,
            'missed': core.missed,
            'detection_rate': core.detections / core.frames if core.frames else math.nan,
            'detection_rms_mm': rms_mm(self.det_err_m),
            # the detection error's autocorrelation 0.5 s apart (lateral, both axes pooled)
            'detection_error_autocorr_0p5s': lag_autocorrelation(
                np.reshape(self.det_err_xy_m, (-1, 2)),
                self.det_frame,
                max(1, round(0.5 / self.frame_period_s)),
            ),
            'kf_rms_mm': rms_mm(self.kf_err_m),
            'kf_rejected': kf.rejected,
            'kf_mean_nis': self.consistency['kf'].mean_nis,
            'kf_mean_nees': self.consistency['kf'].mean_nees,
            'render_ms_median': float(np.median(self.render_s) * 1e3) if self.render_s else 0.0,
            'detect_ms_median': float(np.median(self.detect_s) * 1e3) if self.detect_s else 0.0,
        }
        if core.ukf is not None:
            ori = np.degrees(np.asarray(self.ori_err_rad))
            out['ukf_orientation_rms_deg'] = float(np.sqrt(np.mean(ori**2))) if ori.size else 0.0
            out['ukf_orientation_final_deg'] = float(ori[-1]) if ori.size else 0.0
            out['ukf_mean_nis'] = self.consistency['ukf'].mean_nis
            out['ukf_mean_nees'] = self.consistency['ukf'].mean_nees
        return out


def make_sensing(
    cfg: LoopConfig,
    plant: NeedlePlant,
    rng: np.random.Generator,
    *,
    frame_period_s: float | None = None,
) -> Sensing:
    """The sensing chain named by cfg.feedback (sensors measure every frame_period_s; default:
    every control tick)."""
    kinds = {
        'kf': PositionKFSensing,
        'ultrasound': UltrasoundSensing,
        'em': EMSensing,
        'ground_truth': GroundTruthSensing,
    }
    return kinds[cfg.feedback](cfg, plant, rng, frame_period_s=frame_period_s)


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
    ts: list[float] = []
    tips, des, des_meas, ests, rots, modes, states = [], [], [], [], [], [], []
    covs = []
    end_reason = 'time limit'
    last_cmd = None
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
        est_p = np.asarray(est.position_m, dtype=float).copy()
        ts.append(t)
        tips.append(p_true)
        if target_now is not None:
            des.append(target_now)
            des_meas.append(target_now)
        else:
            des.append(desired_at(path, t, p_true[2]))
            # what the paper measured: the estimate against the path at the estimated depth
            des_meas.append(desired_at(path, t, est_p[2]))
        ests.append(est_p)
        covs.append(sensing.last_output.position_cov)
        rots.append(enc.rotation_rad)
        modes.append(cmd.state.get('mode', math.nan))
        states.append(dict(cmd.state))
        last_cmd = cmd
        if cmd.done:
            end_reason = 'controller done'
            break
        if cfg.depth_end_m is not None and p_true[2] >= cfg.depth_end_m:
            end_reason = 'depth reached'
            break
        _step_under(plant, cmd, dt)
    tip = np.asarray(tips)
    desired = np.asarray(des)
    estimate = np.asarray(ests)
    tip_rest = est_rest = None
    rest_s = 0.0
    if cfg.settle_s > 0.0 and end_reason == 'controller done' and last_cmd is not None:
        tip_rest, est_rest, rest_s = _settle(plant, sensing, last_cmd, cfg, dt)
    metrics = insertion_metrics(
        tip,
        desired,
        target_m=desired[-1] if target_m is not None else None,
        rotation_rad=np.asarray(rots),
        modes=np.asarray(modes),
        estimate_m=estimate,
        desired_measured_m=np.asarray(des_meas),
        final_tip_m=tip_rest,
        final_estimate_m=est_rest,
    )
    return InsertionResult(
        t_s=np.asarray(ts),
        tip_m=tip,
        desired_m=desired,
        estimate_m=estimate,
        rotation_rad=np.asarray(rots),
        modes=np.asarray(modes, dtype=float),
        states=states,
        target_m=None if target_m is None else desired[-1],
        metrics=metrics,
        end_reason=end_reason,
        sensing=sensing.stats(),
        debug_overlays=getattr(sensing, 'debug_overlays', []),
        desired_measured_m=np.asarray(des_meas),
        estimate_cov_m2=np.asarray(covs),
        tip_rest_m=tip_rest,
        estimate_rest_m=est_rest,
        rest_s=rest_s,
    )


def _step_under(plant: NeedlePlant, cmd: JointCommand, dt: float) -> None:
    """Advance the plant by dt [s] under the law's joint command (position and velocity
    set-points; NaN in the field of each joint the law does not use)."""
    plant.step(
        dt,
        insertion_position_m=cmd.insertion_position_m,
        insertion_velocity_mps=cmd.insertion_velocity_mps,
        rotation_position_rad=cmd.rotation_position_rad,
        rotation_velocity_radps=cmd.rotation_velocity_radps,
    )


#: the stages count as still below these encoder speeds [m/s], [rad/s]
_STILL_MPS = 1e-6
_STILL_RADPS = 1e-3


def _settle(plant: NeedlePlant, sensing: Sensing, cmd, cfg: LoopConfig, dt: float):
    """Hold the law's last (stopping) command until the stages are still; the sensing and
    its filter run on. Returns (tip (3,), estimate (3,), seconds settled)."""
    t0 = plant.t_s
    est = None
    n_max = max(1, math.ceil(cfg.settle_s / dt))
    n_min = math.ceil(cfg.settle_min_s / dt)
    for i in range(n_max):
        _step_under(plant, cmd, dt)
        est = sensing.estimate(plant, plant.t_s, dt, first=False)
        enc = plant.joint_reading()
        still = (
            abs(enc.insertion_velocity_mps) < _STILL_MPS
            and abs(enc.rotation_velocity_radps) < _STILL_RADPS
        )
        if still and i + 1 >= n_min:
            break
    assert est is not None  # n_max >= 1: the loop ran
    return plant.p.copy(), np.asarray(est.position_m, dtype=float).copy(), plant.t_s - t0


def _joint_fields(enc) -> dict[str, float]:
    return {
        'insertion_m': float(enc.insertion_m),
        'rotation_rad': float(enc.rotation_rad),
        'insertion_velocity_mps': float(enc.insertion_velocity_mps),
        'rotation_velocity_radps': float(enc.rotation_velocity_radps),
    }
