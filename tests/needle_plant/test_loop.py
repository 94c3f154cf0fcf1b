"""needle_plant.loop.PlantLoop: the plant node's pacing rules without ROS."""

from __future__ import annotations

import math

from needle_plant.errors import CommandError
from needle_plant.loop import PlantLoop
from needle_plant.params import validate

DT = 10_000_000
GO = (math.nan, 0.002, math.nan, 0.0)  # insert at 2 mm/s, no rotation


def loop(**params) -> PlantLoop:
    p = validate({'ideal_robot': True, 'curvature_per_m': 2.0, 'inhomogeneity': 0.0, **params})
    out = PlantLoop(p)
    out.start(p)
    return out


def test_lockstep_steps_on_the_current_ticks_valid_command_only() -> None:
    plant = loop()
    assert plant.command(DT, GO).rejected[1].startswith('stamp ahead')  # a later tick
    bad = plant.command(0, CommandError('joint names are wrong'))
    assert bad.rejected == (0, 'joint names are wrong') and not bad.stepped  # waits
    assert plant.sim.t_ns == 0
    assert plant.command(0, GO).stepped and plant.sim.t_ns == DT
    assert not plant.command(0, GO).stepped  # a duplicate of a stepped tick: ignored
    assert plant.rejected == 2


def test_realtime_holds_the_robot_without_fresh_commands() -> None:
    plant = loop(pacing='realtime', command_timeout_s=0.05)
    assert not plant.command(0, GO).stepped  # realtime: commands are held, a timer steps
    for _ in range(6):  # up to t = 50 ms: the command is 50 ms old, not older
        assert plant.timer_tick().stepped and not plant.watchdog_active
    step = plant.timer_tick()  # t = 60 ms
    assert step.stepped and plant.watchdog_active
    assert 'command watchdog' in step.log[0][1]
    resumed = plant.command(plant.sim.t_ns, GO)
    assert not plant.watchdog_active and 'resumed' in resumed.log[0][1]
    assert not plant.command(0, GO).log  # older than the command in use: ignored


def test_the_run_ends_at_its_end_depth() -> None:
    plant = loop(depth_end_m=0.0001)
    steps = 0
    while plant.command(plant.sim.t_ns, GO).stepped:
        steps += 1
    assert plant.finished and 5 <= steps <= 6  # 0.1 mm at 0.02 mm per tick
    assert not plant.command(plant.sim.t_ns, GO).stepped


def test_rejected_commands_are_warned_about_throttled_by_count() -> None:
    plant = loop()
    warned = [plant.command(0, CommandError('joint names are wrong')).log for _ in range(200)]
    texts = [text for log in warned for level, text in log if level == 'warning']
    assert len(texts) == 3 + 2  # the first three, then every 100th
    assert texts[0] == (
        'rejected joint command 1 (stamp 0 ns): joint names are wrong; '
        'waiting for a valid command for this tick'
    )
    assert texts[-1].startswith('rejected joint command 200 ')


def test_preroll_every_period_and_lockstep_resend_only_when_asked() -> None:
    plant = PlantLoop(validate({'ideal_robot': True}))
    assert plant.preroll_due(0, 0.5)
    assert not plant.preroll_due(499_999_999, 0.5)
    assert plant.preroll_due(500_000_000, 0.5)
    assert plant.resend_due(10.0) is None  # not started
    plant.start(plant.sim.params)
    assert plant.resend_due(10.0) is None  # lockstep_resend_s = 0: off
    resending = loop(lockstep_resend_s=0.5)
    assert resending.resend_due(0.4) is None
    assert 'no joint command for t = 0 ns within 0.60 s' in resending.resend_due(0.6)


def test_parameter_changes_before_and_while_running() -> None:
    values = validate({'ideal_robot': True, 'pacing': 'realtime'})
    plant = PlantLoop(values)
    assert plant.change_parameters(values, {}) is None
    assert plant.change_parameters(values, {'seed': 7}) is None  # anything before the start
    assert 'realtime_factor' in (plant.change_parameters(values, {'realtime_factor': -1.0}) or '')
    plant.start(values)
    why = plant.change_parameters(values, {'seed': 7, 'tissue': values['tissue']})
    assert why == 'seed, tissue: read-only while running (tunable: realtime_factor)'
    assert plant.change_parameters(values, {'realtime_factor': 4.0}) is None
    assert plant.sim.params['realtime_factor'] == 4.0  # applied at once
