"""Speed of the controller and the closed loop, as ratios against bare Pinocchio baselines.

Run: ``python benchmarks/bench_control.py``. Prints, side by side in one process:

1. the median time of one ``PPFTSMC.torque`` call against one bare ``crba`` + ``nonLinearEffects``
   call (the dynamics any model-based controller needs): target ratio <= 8;
2. the 8-s closed loop at 1 kHz (``exosmc.simulate``, paper scenario) against a bare computed-torque
   loop written here on Pinocchio with the same RK4 and the same plant model: target ratio <= 1.5.

Timings are medians of repeats, so the ratios are stable on a shared machine even when the absolute
numbers are not.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import pinocchio as pin

import exosmc


def median_us(fn, repeats: int = 7, number: int = 2000) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls, microseconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - start) / number * 1e6)
    return statistics.median(samples)


def bare_loop(model: pin.Model, q_d, dq_d, ddq_d, dt: float, kp: float = 400.0, kd: float = 40.0):
    """Computed torque on the nominal model, RK4 with pin.aba, torque held: the least any loop does."""
    data = model.createData()
    q, dq = q_d[0].copy(), dq_d[0].copy()
    half, sixth = 0.5 * dt, dt / 6.0
    for k in range(len(q_d) - 1):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = M @ (ddq_d[k] - kp * (q - q_d[k]) - kd * (dq - dq_d[k])) + pin.nonLinearEffects(model, data, q, dq)
        a1 = pin.aba(model, data, q, dq, tau).copy()
        v2 = dq + half * a1
        a2 = pin.aba(model, data, q + half * dq, v2, tau).copy()
        v3 = dq + half * a2
        a3 = pin.aba(model, data, q + half * v2, v3, tau).copy()
        v4 = dq + dt * a3
        a4 = pin.aba(model, data, q + dt * v3, v4, tau).copy()
        q = q + sixth * (dq + 2.0 * (v2 + v3) + v4)
        dq = dq + sixth * (a1 + 2.0 * (a2 + a3) + a4)
    return q


def main() -> int:
    robot = exosmc.load_robot()
    rng = np.random.default_rng(0)
    lower, upper = robot.joint_limits
    q = rng.uniform(lower, upper)
    dq = rng.normal(0, 0.5, robot.n)
    q_d = q + 1e-3 * rng.normal(size=robot.n)
    dq_d, ddq_d = dq + 1e-3, np.zeros(robot.n)
    model, data = robot.model, robot.model.createData()

    controller = exosmc.PPFTSMC(robot)
    t_ctrl = median_us(lambda: controller.torque(1.0, q, dq, q_d, dq_d, ddq_d))
    plain = exosmc.PPFTSMC(robot, backend="numpy")
    t_plain = median_us(lambda: plain.torque(1.0, q, dq, q_d, dq_d, ddq_d))
    t_dyn = median_us(lambda: (pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, dq)))
    smc = exosmc.ConventionalSMC(robot)
    t_smc = median_us(lambda: smc.torque(1.0, q, dq, q_d, dq_d, ddq_d))

    task = exosmc.RectangleTask(robot)
    plant = exosmc.make_plant(robot, "paper")
    dt = 1e-3
    t_grid = np.arange(int(round(task.duration / dt)) + 1) * dt
    refs = task.reference(t_grid)

    def timed(fn, repeats=3):
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - start)
        return statistics.median(samples)

    t_bare = timed(lambda: bare_loop(plant.robot.model, *refs, dt))
    t_loop = timed(lambda: exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, dt=dt))
    t_loop_ct = timed(lambda: exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, dt=dt))
    nominal = exosmc.make_plant(robot, "nominal")
    t_bare_nominal = timed(lambda: bare_loop(nominal.robot.model, *refs, dt))
    t_loop_nominal = timed(lambda: exosmc.simulate(nominal, exosmc.PPFTSMC(robot), task, dt=dt))

    print(f"{'measurement':<46} {'time':>12} {'ratio':>8} {'target':>8}")
    print(f"{'bare crba + nonLinearEffects (one call)':<46} {t_dyn:9.2f} us {1.0:8.2f}")
    print(f"{'PPFTSMC.torque, ' + controller.backend + ' backend (one call)':<46} {t_ctrl:9.2f} us "
          f"{t_ctrl / t_dyn:8.2f} {'<= 8':>8}")
    print(f"{'PPFTSMC.torque, numpy backend (one call)':<46} {t_plain:9.2f} us {t_plain / t_dyn:8.2f}")
    print(f"{'ConventionalSMC.torque (one call)':<46} {t_smc:9.2f} us {t_smc / t_dyn:8.2f}")
    print(f"{'bare computed-torque loop, 8 s at 1 kHz, RK4':<46} {t_bare:10.3f} s {1.0:8.2f}")
    print(f"{'exosmc.simulate PPF-FTSMC, paper scenario':<46} {t_loop:10.3f} s {t_loop / t_bare:8.2f} {'<= 1.5':>8}")
    print(f"{'  (the bare loop has no friction, no tau_p, records nothing)':<46}")
    print(f"{'exosmc.simulate computed torque, paper':<46} {t_loop_ct:10.3f} s {t_loop_ct / t_bare:8.2f}")
    print(f"{'exosmc.simulate PPF-FTSMC, nominal plant':<46} {t_loop_nominal:10.3f} s "
          f"{t_loop_nominal / t_bare_nominal:8.2f} {'<= 1.5':>8}")
    print(f"real-time factor of the PPF-FTSMC loop: {task.duration / t_loop:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
