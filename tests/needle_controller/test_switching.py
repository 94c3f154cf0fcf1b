"""ControllerCore: law switching (bumpless rule), lockstep equivalence with a bare law, watchdog."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_controller import ControllerConfigError, JointReading, TipEstimate, make_controller
from needle_controller.base import ControllerInput
from needle_controller.params import law_params, validate
from needle_controller.switching import ControllerCore
from needle_planner.paths import StraightLine
from needle_plant.build import make_plant, make_tissue
from needle_plant.robot import RobotConfig

DT = 0.01
LIMITS = RobotConfig()
A_INS, A_ROT = LIMITS.insertion.accel_limit, LIMITS.rotation.accel_limit
V_INS, V_ROT = LIMITS.insertion.speed_limit, LIMITS.rotation.speed_limit


class Loop:
    """Plant + ground-truth estimate + core, stepped like needle_bringup.simulate.run_insertion."""

    def __init__(self, core: ControllerCore, path=None, target=None) -> None:
        rng = np.random.default_rng([0, 1])
        self.plant = make_plant(make_tissue('fallahi_tissue1', rng, curvature_per_m=2.5))
        self.core = core
        self.path = StraightLine(0.14) if path is None else path
        self.target = target
        self.p_prev = self.plant.p.copy()
        self.log: list[tuple[float, JointReading, object]] = []

    def joints(self) -> JointReading:
        enc = self.plant.joint_reading()
        return JointReading(
            float(enc.insertion_m),
            float(enc.rotation_rad),
            float(enc.insertion_velocity_mps),
            float(enc.rotation_velocity_radps),
        )

    def estimate(self) -> TipEstimate:
        p = self.plant.p.copy()
        v = (p - self.p_prev) / DT
        return TipEstimate(p, v, self.plant.R.copy(), self.plant.t_s)

    def tick(self):
        t = self.plant.t_s
        joints = self.joints()
        cmd = self.core.update(t, self.estimate(), joints, self.path, self.target)
        self.log.append((t, joints, cmd))
        self.p_prev = self.plant.p.copy()
        self.plant.step(
            DT,
            insertion_position_m=cmd.insertion_position_m,
            insertion_velocity_mps=cmd.insertion_velocity_mps,
            rotation_position_rad=cmd.rotation_position_rad,
            rotation_velocity_radps=cmd.rotation_velocity_radps,
        )
        return cmd

    def run(self, n: int) -> None:
        for _ in range(n):
            self.tick()


def same_command(a, b) -> bool:
    """Equal commands (NaN fields equal NaN), state included."""
    fields = (
        'insertion_velocity_mps',
        'rotation_position_rad',
        'rotation_velocity_radps',
        'insertion_position_m',
    )
    for f in fields:
        x, y = getattr(a, f), getattr(b, f)
        if not (x == y or (math.isnan(x) and math.isnan(y))):
            return False
    return a.done == b.done and a.state == b.state


def assert_within_limits(log, start: int) -> None:
    """Rule 3 of needle_controller.switching: velocity steps <= a_max dt, |v| <= v_max."""
    for i in range(start, len(log)):
        _, joints, cmd = log[i]
        prev = log[i - 1][2]
        for v, p, measured, a, vmax in (
            (
                cmd.insertion_velocity_mps,
                prev.insertion_velocity_mps,
                joints.insertion_velocity_mps,
                A_INS,
                V_INS,
            ),
            (
                cmd.rotation_velocity_radps,
                prev.rotation_velocity_radps,
                joints.rotation_velocity_radps,
                A_ROT,
                V_ROT,
            ),
        ):
            if math.isnan(v):
                continue
            ref = measured if math.isnan(p) else p
            assert abs(v - ref) <= a * DT * (1 + 1e-12), (i, v, ref)
            assert abs(v) <= vmax


def test_without_a_switch_the_core_gives_the_bare_law_commands_bit_for_bit() -> None:
    loop = Loop(ControllerCore({}))
    bare = make_controller('fallahi_pwm_smc', **law_params(validate({}), 'fallahi_pwm_smc'))
    bare.reset(loop.plant.t_s, loop.joints())  # as needle_bringup.simulate.run_insertion
    for k in range(250):
        want = bare.update(
            ControllerInput(loop.plant.t_s, loop.estimate(), loop.joints(), loop.path, None)
        )
        got = loop.tick()
        assert same_command(got, want), k
    assert loop.core.switches == 0
    modes = {c.state['mode'] for _, _, c in loop.log}
    assert len(modes) > 1  # the law went through several modes: the comparison is not trivial


def test_switch_mid_run_fallahi_to_rucker_is_bumpless_then_the_law_takes_over() -> None:
    loop = Loop(ControllerCore({}))
    loop.run(150)
    before = loop.log[-1][2]
    assert loop.core.law_name == 'fallahi_pwm_smc'
    assert math.isnan(before.rotation_velocity_radps)  # fallahi commands base angles
    loop.core.request_switch('rucker_smc')
    assert loop.core.law_name == 'fallahi_pwm_smc'  # takes effect at the next tick
    t_switch = loop.plant.t_s
    first = loop.tick()
    assert loop.core.law_name == 'rucker_smc'
    assert loop.core.switches == 1
    assert loop.core.last_switch == ('fallahi_pwm_smc', 'rucker_smc', t_switch)
    assert loop.core.state(first)['switches'] == 1.0
    # the bare law wants 5 mm/s and +-2 pi rad/s at once; the robot allows a_max dt per tick
    _, joints, _ = loop.log[-1]
    assert abs(first.rotation_velocity_radps - joints.rotation_velocity_radps) == pytest.approx(
        A_ROT * DT
    )
    assert first.insertion_velocity_mps == pytest.approx(before.insertion_velocity_mps + A_INS * DT)
    loop.run(40)
    assert_within_limits(loop.log, 151)
    # after the ramp the law's own commands pass unchanged (rule 3 disengaged)
    lam2 = validate({})['rucker_smc.lambda2_radps']
    last = loop.log[-1][2]
    assert abs(last.rotation_velocity_radps) == pytest.approx(lam2)
    assert last.insertion_velocity_mps == pytest.approx(validate({})['rucker_smc.lambda1_mps'])
    assert loop.core._limiting is False


def test_switch_to_an_absolute_bevel_angle_does_not_unwind_the_turns() -> None:
    params = {'controller_type': 'duty_cycle_spinning', 'duty_cycle_spinning.bevel_angle_rad': 0.0}
    loop = Loop(ControllerCore(params))
    loop.run(450)  # one whole turn per 2 s period: the base has turned more than twice
    loop.core.request_switch('open_loop')
    loop.run(50)  # hold wherever the spin was
    rot = loop.joints().rotation_rad
    assert abs(rot) > 4 * math.pi
    loop.core.request_switch('duty_cycle_spinning')  # its bevel angle 0.0 is absolute
    first = loop.tick()
    assert loop.core.switches == 2
    enc = loop.log[-1][1].rotation_rad
    sp = first.rotation_position_rad
    assert abs(sp - enc) <= math.pi  # nearest equivalent: within half a turn of the encoder
    assert math.remainder(sp, math.tau) == pytest.approx(0.0, abs=1e-9)  # the same bevel angle
    loop.run(100)
    sps = np.array([c.rotation_position_rad for _, _, c in loop.log[-101:]])
    # a continuous ramp (2 pi rad/s spin -> 0.063 rad per tick), never a jump back by turns
    assert np.abs(np.diff(sps)).max() < 0.1
    assert abs(loop.joints().rotation_rad) > 4 * math.pi
    assert_within_limits(loop.log, len(loop.log) - 100)


def test_unknown_switch_is_refused_and_the_old_law_keeps_running() -> None:
    loop = Loop(ControllerCore({}))
    loop.run(5)
    with pytest.raises(ControllerConfigError, match="unknown controller_type 'pid'; valid names"):
        loop.core.request_switch('pid')
    assert loop.core.pending is None
    loop.run(5)
    assert loop.core.law_name == 'fallahi_pwm_smc'
    assert loop.core.switches == 0


def test_switching_to_the_running_law_is_no_switch() -> None:
    core = ControllerCore({})
    core.request_switch('fallahi_pwm_smc')
    assert core.pending is None


def test_inputs_each_law_needs() -> None:
    core = ControllerCore({})
    path = StraightLine(0.1)
    assert not core.ready(None, None)
    assert core.ready(path, None)
    assert 'needs the desired path' in core.missing_inputs('open_loop', None, np.ones(3))
    assert core.missing_inputs('rucker_smc', None, np.ones(3)) is None
    assert 'needs a target or a path' in core.missing_inputs('rucker_smc', None, None)
    est = TipEstimate(np.zeros(3), np.zeros(3), None)
    assert 'orientation' in core.missing_inputs('rucker_smc', path, None, est)


def test_watchdog_holds_then_rearms_and_restarts_within_the_acceleration_limit() -> None:
    core = ControllerCore({'watchdog_timeout_s': 0.05})
    loop = Loop(core)
    loop.run(100)
    assert not core.watchdog(loop.plant.t_s, loop.plant.t_s - DT)
    last_est_t = loop.plant.t_s - DT
    held = []
    for _ in range(20):  # the tracker is gone: no estimates
        t = loop.plant.t_s
        joints = loop.joints()
        tripped = core.watchdog(t, last_est_t)
        if not tripped:
            cmd = loop.tick()
            continue
        cmd = core.hold_command(joints)
        held.append((joints, cmd))
        assert core.state(cmd)['watchdog'] == 1.0
        loop.plant.step(
            DT, insertion_velocity_mps=0.0, rotation_position_rad=cmd.rotation_position_rad
        )
    # 0.05 s timeout: ticks with age 0.01..0.05 run the law, then the robot is held
    assert len(held) == 15
    first_joints = held[0][0]
    for _, cmd in held:
        assert cmd.insertion_velocity_mps == 0.0
        assert cmd.rotation_position_rad == first_joints.rotation_rad  # held, not chased
    assert loop.joints().insertion_velocity_mps == pytest.approx(0.0, abs=1e-6)
    # estimates are back
    t = loop.plant.t_s
    assert not core.watchdog(t, t)
    assert not core.tripped
    n = len(loop.log)
    loop.run(5)
    first = loop.log[n][2]
    assert first.insertion_velocity_mps == pytest.approx(A_INS * DT)  # from 0, one step
    assert core.state(first)['watchdog'] == 0.0


def test_watchdog_without_any_estimate_counts_from_the_first_joint_reading() -> None:
    core = ControllerCore({'watchdog_timeout_s': 0.1})
    assert not core.watchdog(1.0, None)
    assert not core.watchdog(1.1, None)
    assert core.watchdog(1.11, None)


def test_state_has_the_law_state_and_the_node_keys() -> None:
    loop = Loop(ControllerCore({}))
    cmd = loop.tick()
    state = loop.core.state(cmd)
    for key in cmd.state:
        assert state[key] == float(cmd.state[key])
    assert {'done', 'watchdog', 'switches'} <= set(state)
    assert state['done'] == 0.0
