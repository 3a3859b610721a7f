"""Speed of the controllers and the closed loop, as ratios against bare Pinocchio baselines.

Run: ``python benchmarks/bench_control.py [--batch 64]``. Prints, side by side in one process:

1. the median time of one ``torque`` call of each built-in controller against one bare ``crba`` +
   ``nonLinearEffects`` call (the dynamics any model-based controller needs): target ratio <= 8;
2. one 8-s run at 1 kHz on the ``paper`` plant with ``exosmc.simulate`` (the compiled loop, and
   the reference loop for comparison) against a bare computed-torque loop written here on
   Pinocchio with the same RK4: target 0.3 for the PPF-FTSMC (goal 0.2);
3. ``exosmc.simulate_batch`` of 64 ``paper`` plants (64 seeds), wall time per run against the
   same bare loop, on one thread per core (the default) and on one thread (the core time of a run):
   target 0.15 (goal 0.1);
4. the first call's compilation: a fresh process with an empty compilation cache, against the
   same with the cache filled.

Timings are medians of repeats, so the ratios are stable on a shared machine even when the absolute
numbers are not.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin

import exosmc
from exosmc.control import registry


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


COLD_START = """
import time
start = time.perf_counter()
import exosmc
robot = exosmc.load_robot()
task = exosmc.RectangleTask(robot)
plant = exosmc.make_plant(robot, "paper")
ready = time.perf_counter()
for name in exosmc.control.builtin_names():
    exosmc.simulate(plant, exosmc.make_controller(name, robot), task, duration=0.01)
print(ready - start, time.perf_counter() - ready)
"""


def first_call(cache_dir: str) -> tuple[float, float]:
    """(import + robot + task, first short run of each built-in controller) s in a new process."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    done = subprocess.run([sys.executable, "-c", COLD_START], capture_output=True, text=True, env=env, check=True)
    setup, runs = done.stdout.split()
    return float(setup), float(runs)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64, help="plants in the batch (default 64)")
    args = parser.parse_args()
    robot = exosmc.load_robot()
    rng = np.random.default_rng(0)
    lower, upper = robot.joint_limits
    q = rng.uniform(lower, upper)
    dq = rng.normal(0, 0.5, robot.n)
    q_d = q + 1e-3 * rng.normal(size=robot.n)
    dq_d, ddq_d = dq + 1e-3, np.zeros(robot.n)
    model, data = robot.model, robot.model.createData()
    classes = [registry.controller_class(name) for name in registry.builtin_names()]

    t_dyn = median_us(lambda: (pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, dq)))
    t_torque = {}
    for cls in classes:
        controller = cls(robot)
        t_torque[cls.name] = median_us(lambda: controller.torque(1.0, q, dq, q_d, dq_d, ddq_d))

    task = exosmc.RectangleTask(robot)
    plant = exosmc.make_plant(robot, "paper")
    dt = 1e-3
    t_grid = np.arange(int(round(task.duration / dt)) + 1) * dt
    refs = task.reference(t_grid)

    def timed(fn, repeats=5):
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - start)
        return statistics.median(samples)

    for cls in classes:  # compile (or load) every kernel before timing
        exosmc.simulate(plant, cls(robot), task, duration=0.01)
    t_bare = timed(lambda: bare_loop(plant.robot.model, *refs, dt))
    t_run = {cls.name: timed(lambda: exosmc.simulate(plant, cls(robot), task, dt=dt)) for cls in classes}
    t_reference = timed(lambda: exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, dt=dt, loop="reference"),
                        repeats=3)
    plants = [exosmc.make_plant(robot, "paper", rng=seed) for seed in range(args.batch)]
    t_batch = {cls.name: timed(lambda: exosmc.simulate_batch(plants, cls(robot), task, dt=dt), repeats=1)
               / len(plants) for cls in classes}
    t_serial = {cls.name: timed(lambda: exosmc.simulate_batch(plants, cls(robot), task, dt=dt, workers=1), repeats=1)
                / len(plants) for cls in classes}
    cores = min(os.cpu_count() or 1, len(plants))
    with tempfile.TemporaryDirectory() as cache:
        cold = first_call(cache)
        warm = first_call(cache)

    print(f"{'measurement':<52} {'time':>12} {'ratio':>8} {'target':>8}")
    print(f"{'bare crba + nonLinearEffects (one call)':<52} {t_dyn:9.2f} us {1.0:8.2f}")
    for name, t in t_torque.items():
        print(f"{name + '.torque (one call, arguments checked)':<52} {t:9.2f} us {t / t_dyn:8.2f} {'<= 8':>8}")
    print(f"{'bare computed-torque loop, 8 s at 1 kHz, RK4':<52} {t_bare:10.3f} s {1.0:8.2f}")
    targets = {"ppf-ftsmc": "<= 0.3", "conventional-smc": "<= 0.3", "computed-torque": "<= 0.3"}
    for name, t in t_run.items():
        print(f"{'simulate ' + name + ', paper, compiled loop':<52} {t:10.3f} s {t / t_bare:8.2f} "
              f"{targets.get(name, ''):>8}")
    print(f"{'simulate ppf-ftsmc, paper, reference loop':<52} {t_reference:10.3f} s {t_reference / t_bare:8.2f}")
    for name, t in t_batch.items():
        print(f"{f'simulate_batch {name}, {len(plants)} plants, {cores} threads, per run':<52} {t:10.3f} s "
              f"{t / t_bare:8.2f} {'<= 0.15':>8}")
    for name, t in t_serial.items():
        print(f"{f'  the same on one thread (core time per run)':<52} {t:10.3f} s {t / t_bare:8.2f}   {name}")
    print(f"first call, empty compilation cache: import + robot + task {cold[0]:.1f} s, "
          f"first run of each controller {cold[1]:.1f} s")
    print(f"first call, filled cache:            import + robot + task {warm[0]:.1f} s, "
          f"first run of each controller {warm[1]:.2f} s")
    print(f"real-time factor of the PPF-FTSMC loop: {task.duration / t_run['ppf-ftsmc']:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
