"""Runs side by side: the cost of a run at each lane width, and where a lane's microseconds go.

Run: ``python benchmarks/bench_lanes.py [--runs 64] [--widths 1,2,4,8,16,32] [--scenario paper]``.
In one process, on one thread, it times:

1. the bare Pinocchio computed-torque RK4 loop of one 8-s run at 1 kHz (``bench_control.bare_loop``),
   median of 3 before and 3 after;
2. ``exosmc.simulate_batch`` of ``--runs`` PPF-FTSMC runs on plants of the scenario (seeds 0..)
   with its sensors, drives, safety monitor and sampling (``device``: 4 plant steps a sample), as
   a campaign runs them, ``workers=1``, at every lane width: core time per run, as a ratio to the
   bare loop;
3. the per-step budget at the default width: one sample of a lane split into the plant step (the
   rigid body over lanes, the torque parts, tau_p, RK4), the law, and the rest of the loop body
   (sensor, safety, monitors, actuator, record), each timed alone over the same lanes.

The lane width with the lowest cost, over repeats on a quiet machine, is the one to use as
``exosmc.sim.batch.DEFAULT_LANES``; one run's "fastest width" on a shared machine is within its noise.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
import warnings
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_control import bare_loop  # noqa: E402

import exosmc  # noqa: E402
from exosmc.experiments.config import Config, build  # noqa: E402
from exosmc.sim.assembly import Lanes  # noqa: E402
from exosmc.sim.batch import DEFAULT_LANES  # noqa: E402
from exosmc.sim.loop import prepare, sample_times  # noqa: E402
from exosmc.simd import WIDTH  # noqa: E402


@numba.njit(_nrt=False)
def _plant_steps(step, models, parts, used, part_params, part_states, tau_p, state, times, q, dq, stage_tau, live,
                 work, samples):
    for k in range(samples):
        step(models, parts, used, part_params, part_states, tau_p, state, k, times, q, dq, stage_tau, live, work)


@numba.njit(_nrt=False)
def _laws(law, nominal, gains, times, q, dq, q_d, dq_d, ddq_d, applied, state, signals, command, work, samples):
    for k in range(samples):
        for l in range(q.shape[0]):
            law(nominal, times[k], q[l], dq[l], q_d[k], dq_d[k], ddq_d[k], applied[l], gains, state[l], signals[l],
                command[l], work[l])


def scenario_runs(task, scenario: str, runs: int) -> dict:
    """Plants of ``scenario`` (seeds 0 .. runs - 1), each with its components and their Generator,
    and the scenario's options, as :func:`exosmc.simulate_batch` takes them."""
    plants, rngs, per_run = [], [], []
    for seed in range(runs):
        setup = build(Config.from_dict({"plant": {"scenario": scenario, "seed": seed}}), task=task)
        components = setup.components()
        rngs.append(components.pop("rng", None))
        plants.append(setup.plant)
        per_run.append(components)
    # as a campaign runs them: a run that diverges ends as a row, it does not raise
    return {"plants": plants, "rngs": rngs, "per_run": per_run,
            "options": dataclasses.replace(setup.sim, on_divergence="return")}


def budget(robot, task, scenario: str, lanes: int, samples: int = 4000) -> dict:
    """Microseconds per lane and sample of the plant step and of the law, and the whole body's."""
    warnings.simplefilter("ignore")
    runs = scenario_runs(task, scenario, lanes)
    options = runs["options"]
    reference = task.reference(sample_times(options, task, robot.n))
    controller = exosmc.make_controller("ppf-ftsmc", robot)
    shared: dict = {}
    prepared = [prepare(plant, controller, task, options=options, components=own, rng=rng, reference=reference,
                        own_law_arrays=False, shared=shared)
                for plant, rng, own in zip(runs["plants"], runs["rngs"], runs["per_run"])]
    batch = Lanes([p.assembly for p in prepared])
    slots, params, states, grid = batch.slots, batch.params, batch.states, batch.grid
    q, dq, _, _, command, stage_tau, _ = (b.copy() for b in batch.buffers)
    stage_tau[:] = 1.0
    plant_args = (slots[5], params[6], slots[6], params[10][0], params[7], states[10], params[8], states[9],
                  grid[0], q, dq, stage_tau, batch.live, states[11])
    _plant_steps(*plant_args, 2)
    start = time.perf_counter()
    _plant_steps(*plant_args, samples)
    plant_us = (time.perf_counter() - start) / samples / lanes * 1e6
    law_args = (slots[0], params[0], params[1], grid[0], q, dq, grid[1], grid[2], grid[3], states[2], states[0],
                states[1], command, states[3])
    _laws(*law_args, 2)
    start = time.perf_counter()
    _laws(*law_args, samples)
    law_us = (time.perf_counter() - start) / samples / lanes * 1e6
    exosmc.simulate_batch(controller=controller, task=task, lanes=lanes, workers=1, **scenario_runs(task, scenario, lanes))
    runs = scenario_runs(task, scenario, lanes)  # fresh Generators: the same draws again
    start = time.perf_counter()
    results = exosmc.simulate_batch(controller=controller, task=task, lanes=lanes, workers=1, **runs)
    lane_samples = sum(len(r.t) for r in results)  # a run that stopped early costs its samples only
    whole_us = (time.perf_counter() - start) / lane_samples * 1e6
    return {"plant step": plant_us, "law": law_us, "whole run (all of it, Python included)": whole_us}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--widths", default="1,2,4,8,16,32")
    parser.add_argument("--scenario", default="paper")
    args = parser.parse_args()
    widths = [int(w) for w in args.widths.split(",")]

    robot = exosmc.load_robot()
    task = exosmc.RectangleTask(robot)
    t = sample_times(exosmc.SimOptions(), task, robot.n)
    q_d, dq_d, ddq_d = task.reference(t)
    controller = exosmc.make_controller("ppf-ftsmc", robot)
    exosmc.simulate_batch(controller=controller, task=task, lanes=2, workers=1,
                          **scenario_runs(task, args.scenario, 2))  # compiled, or from the cache
    bare = []

    def time_bare():
        for _ in range(3):
            start = time.perf_counter()
            bare_loop(robot.model, q_d, dq_d, ddq_d, 1e-3)
            bare.append(time.perf_counter() - start)

    time_bare()
    costs = {}
    for width in widths:
        runs = scenario_runs(task, args.scenario, args.runs)
        start = time.perf_counter()
        exosmc.simulate_batch(controller=controller, task=task, lanes=width, workers=1, **runs)
        costs[width] = (time.perf_counter() - start) / args.runs
    time_bare()
    bare_s = statistics.median(bare)
    print(f"bare computed-torque RK4 loop, one 8-s run: {bare_s:.3f} s (median of {len(bare)})")
    print(f"simulate_batch, {args.runs} PPF-FTSMC runs on '{args.scenario}' with its components, one thread:")
    for width, cost in costs.items():
        print(f"  lanes {width:3d}: {1e3 * cost:6.1f} ms a run = {cost / bare_s:.3f}x the bare loop")
    best = min(costs, key=costs.get)
    print(f"fastest width: {best} (DEFAULT_LANES is {DEFAULT_LANES})")
    split = budget(robot, task, args.scenario, DEFAULT_LANES)
    print(f"per lane and sample at {DEFAULT_LANES} lanes (vectors of {WIDTH}), microseconds:")
    for part, us in split.items():
        print(f"  {part}: {us:.2f}")
    rest = split["whole run (all of it, Python included)"] - split["plant step"] - split["law"]
    print(f"  rest (sensor, safety, monitors, actuator, record, Python per run): {rest:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
