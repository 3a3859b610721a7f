"""Speed of a robustness campaign, end to end, as a ratio against a bare computed-torque loop.

Run: ``python benchmarks/bench_campaign.py [--runs 1000] [--workers 2]``. In one process it times:

1. the bare Pinocchio computed-torque RK4 loop of one 8-s run at 1 kHz (``bench_control.bare_loop``),
   median of 6, three before and three after the campaigns;
2. a campaign of the PPF-FTSMC on the ``paper`` scenario with the default distributions, on
   ``--workers`` local processes, end to end: sampling, plants, simulation, metrics and SQLite
   commits (no export), from a cold start of the workers;
3. the same campaign with a few runs only, to separate the workers' start (task, compiled-code
   cache) from the cost of a run.

It prints core-seconds per run (wall time x workers) and the CPU seconds the workers and this
process used, each as a ratio to the bare loop. Target: <= 0.25 end to end, goal 0.15.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_control import bare_loop  # noqa: E402

import exosmc  # noqa: E402
from exosmc.experiments.campaign import Campaign, run_campaign  # noqa: E402


def cpu_seconds() -> float:
    """CPU time of this process and of its finished children, s."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def timed_campaign(runs: int, workers: int) -> tuple[float, float]:
    """(wall s, CPU s) of a campaign of ``runs`` runs of the PPF-FTSMC on ``paper``."""
    campaign = Campaign.create(seed=2023, controllers=["ppf-ftsmc"], scenario="paper")
    with tempfile.TemporaryDirectory() as tmp:
        cpu, start = cpu_seconds(), time.perf_counter()
        run_campaign(campaign, Path(tmp) / "campaign", runs=runs, workers=workers, export=False)
        return time.perf_counter() - start, cpu_seconds() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    robot = exosmc.load_robot()
    task = exosmc.RectangleTask(robot)
    t = exosmc.sim.loop.sample_times(exosmc.SimOptions(), task, robot.n)
    q_d, dq_d, ddq_d = task.reference(t)
    bare = []

    def time_bare():
        for _ in range(3):
            start = time.perf_counter()
            bare_loop(robot.model, q_d, dq_d, ddq_d, 1e-3)
            bare.append(time.perf_counter() - start)

    small = 2 * args.workers
    timed_campaign(small, args.workers)  # fills the compiled-code cache, if it is empty
    time_bare()  # before and after the campaigns: the machine's load changes over a minute
    small_wall, small_cpu = timed_campaign(small, args.workers)
    wall, cpu = timed_campaign(args.runs, args.workers)
    time_bare()
    bare_s = statistics.median(bare)
    print(f"bare computed-torque RK4 loop, one 8-s run: {bare_s:.3f} s (median of {len(bare)}, "
          f"{min(bare):.3f}-{max(bare):.3f} s)")
    core = wall * args.workers / args.runs
    marginal = (wall - small_wall) * args.workers / (args.runs - small)
    print(f"campaign of {args.runs} runs on {args.workers} processes: {wall:.2f} s wall, {cpu:.2f} s CPU, "
          f"{60 * args.runs / wall:.0f} runs/min")
    print(f"  end to end: {core:.4f} core-s per run = {core / bare_s:.3f}x the bare loop "
          f"(CPU: {cpu / args.runs:.4f} s per run = {cpu / args.runs / bare_s:.3f}x)")
    print(f"  start of the workers: {small_wall:.2f} s wall for {small} runs; a run beyond it: "
          f"{marginal:.4f} core-s = {marginal / bare_s:.3f}x the bare loop")
    print("target: <= 0.25x end to end (goal 0.15x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
