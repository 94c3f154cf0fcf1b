"""Cost of the core calls: one exact kinematics step, one controller update, one plant tick.

Prints microseconds per call (median of repeated timeit batches).
"""

from __future__ import annotations

import math
import timeit

import numpy as np

from needle_bringup import builders
from needle_controller.base import ControllerInput, JointReading, TipEstimate
from needle_controller.registry import make_controller
from needle_plant.kinematics import step_exact


def per_call_us(fn, number: int, repeat: int = 7) -> float:
    times = timeit.repeat(fn, number=number, repeat=repeat)
    return float(np.median(times) / number * 1e6)


def main() -> None:
    R, p = np.eye(3), np.zeros(3)
    us_step = per_call_us(lambda: step_exact(R, p, 2e-3, 1.0, 2.5, 2e-3), 5000)
    Rb, pb = np.broadcast_to(np.eye(3), (1000, 3, 3)), np.zeros((1000, 3))
    us_batch = per_call_us(lambda: step_exact(Rb, pb, 2e-3, 1.0, 2.5, 2e-3), 200)
    print(f'step_exact, one needle:            {us_step:8.1f} us/call')
    print(
        f'step_exact, batch of 1000 needles: {us_batch:8.1f} us/call '
        f'({us_batch / 1000:.3f} us per needle, {us_step * 1000 / us_batch:.0f}x less per needle)'
    )

    joints = JointReading(0.01, 0.0)
    est = TipEstimate(np.array([1e-4, -2e-4, 0.01]), np.array([0.0, 0.0, 2e-3]), None, 0.0)
    fallahi = make_controller('fallahi_pwm_smc')
    fallahi.reset(0.0, joints)
    t = [0.0]

    def fallahi_update():
        t[0] += 0.05
        fallahi.update(ControllerInput(t[0], est, joints))

    print(f'Fallahi PWM-SMC update:            {per_call_us(fallahi_update, 2000):8.1f} us/call')
    rucker = make_controller('rucker_smc', epsilon_rad=math.radians(10))
    rucker.reset(0.0, joints)
    est_r = TipEstimate(est.position_m, est.velocity_mps, np.eye(3), 0.0)
    target = np.array([0.01, -0.01, 0.085])

    def rucker_update():
        t[0] += 0.01
        rucker.update(ControllerInput(t[0], est_r, joints, None, target))

    print(f'Rucker SMC update:                 {per_call_us(rucker_update, 2000):8.1f} us/call')
    rng = np.random.default_rng(0)
    plant = builders.make_plant(builders.make_tissue('fallahi_tissue1', rng))

    def plant_tick():
        plant.step(0.05, insertion_velocity_mps=2e-3, rotation_position_rad=0.3)

    us_tick = per_call_us(plant_tick, 50, repeat=5)
    print(
        f'plant step over one 50 ms tick:    {us_tick:8.1f} us/call '
        f'({0.05e6 / us_tick:.0f}x faster than real time)'
    )


if __name__ == '__main__':
    main()
