"""Speed of a robustness campaign as a user runs it, as a ratio against a bare computed-torque loop.

Run: ``python benchmarks/bench_campaign.py [--runs 2000] [--scenario paper] [--controllers ppf-ftsmc]
[--workers 2] [--repeats 1]``. For each repeat it times, from process start to exit,

    exosmc campaign --runs R --controllers C --scenario S --workers W --out <temporary> --no-progress

(sampling, plants, the runs side by side in lanes, metrics, SQLite commits, then the export:
runs.csv, figures, summary, report), and the bare Pinocchio computed-torque RK4 loop of one 8-s run
at 1 kHz (``bench_control.bare_loop``) three times before and three after it, in this process. It
prints the core-seconds per (run, controller) (wall time x workers / rows) as a ratio to the bare
loop's median, and the rows a minute.

Targets (the lanes issue): ``paper``, PPF-FTSMC, 2000 runs on 2 workers at most 0.12x (goal 0.08x);
``device`` at most 0.2x; ``--controllers all`` at most 0.15x a (run, controller).
The compiled-code cache is filled by a small campaign first, so no repeat pays for compiling.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_control import bare_loop  # noqa: E402

import exosmc  # noqa: E402
from exosmc.control import registry  # noqa: E402


def campaign(runs: int, controllers: str, scenario: str, workers: int) -> float:
    """Wall seconds of one ``exosmc campaign`` process, start to exit (it must succeed)."""
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())", "campaign",
                   "--runs", str(runs), "--controllers", controllers, "--scenario", scenario, "--workers",
                   str(workers), "--out", str(Path(tmp) / "campaign"), "--no-progress"]
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
        wall = time.perf_counter() - start
        if done.returncode != 0:
            raise SystemExit(f"the campaign failed ({done.returncode}): {done.stderr.strip()[-500:]}")
        return wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--controllers", default="ppf-ftsmc")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    count = len(registry.builtin_names()) if args.controllers == "all" else len(args.controllers.split(","))

    robot = exosmc.load_robot()
    task = exosmc.RectangleTask(robot)
    t = exosmc.sim.loop.sample_times(exosmc.SimOptions(), task, robot.n)
    q_d, dq_d, ddq_d = task.reference(t)

    def time_bare() -> list[float]:
        out = []
        for _ in range(3):
            start = time.perf_counter()
            bare_loop(robot.model, q_d, dq_d, ddq_d, 1e-3)
            out.append(time.perf_counter() - start)
        return out

    campaign(2 * args.workers, args.controllers, args.scenario, args.workers)  # fills the compiled-code cache
    print(f"exosmc campaign --runs {args.runs} --controllers {args.controllers} --scenario {args.scenario} "
          f"--workers {args.workers}: {args.runs * count} rows, start to exit, export included")
    ratios = []
    for repeat in range(args.repeats):
        bare = time_bare()
        wall = campaign(args.runs, args.controllers, args.scenario, args.workers)
        bare += time_bare()
        bare_s = statistics.median(bare)
        core = wall * args.workers / (args.runs * count)
        ratios.append(core / bare_s)
        print(f"  repeat {repeat + 1}: {wall:.1f} s wall, {60 * args.runs * count / wall:.0f} rows a minute; "
              f"{core:.4f} core-s a row = {core / bare_s:.3f}x the bare loop ({bare_s:.3f} s, median of 6)")
    if len(ratios) > 1:
        print(f"  ratios: {', '.join(f'{r:.3f}' for r in ratios)} (median {statistics.median(ratios):.3f})")
    target = target_of(args.scenario, args.controllers)
    if target is not None:
        met = sum(r <= target for r in ratios)
        print(f"  target {target}x: met in {met} of {len(ratios)} ({'met' if 2 * met > len(ratios) else 'not met'})")
    return 0


def target_of(scenario: str, controllers: str) -> float | None:
    """The lanes issue's target for this benchmark (None: it sets none)."""
    if controllers == "all" and scenario == "paper":
        return 0.15
    if controllers == "ppf-ftsmc":
        return {"paper": 0.12, "device": 0.2}.get(scenario)
    return None


if __name__ == "__main__":
    sys.exit(main())
