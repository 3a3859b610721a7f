"""Speed of a gain search end to end, and the share of its time spent outside the simulations.

Run: ``python benchmarks/bench_tune.py [--trials 50] [--runs 64] [--controller ppf-ftsmc]
[--scenario paper] [--workers 2]``. In one process it runs :func:`exosmc.experiments.tune.run_tune`
into a temporary directory (NSGA-II, seed 2023) and prints:

- the wall time of the whole search, start (the task's inverse kinematics, the workers) to the
  results (trials.csv ... report.html);
- the export (the results and figures) and the start (everything before the first trial);
- the time the driver spends running the trials' shares (``run_missing``: sending them to the
  workers, waiting, committing their rows), and the rest of the search (the sampler, Optuna's
  storage, each trial's campaign store and setup) as a share of the search's wall time beyond
  start and export. The gain-search issue's target: at most 5 %.

The compiled-code cache is filled by a small search first, so nothing here pays for compiling.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from exosmc.experiments.tune import Tune, run_tune
from exosmc.experiments.tune import run as tune_run


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--controller", default="ppf-ftsmc")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    tune = Tune.create(controllers=[args.controller], seed=2023, runs=args.runs, scenario=args.scenario)
    with tempfile.TemporaryDirectory() as tmp:
        run_tune(Tune.create(controllers=[args.controller], seed=1, runs=2, scenario=args.scenario),
                 Path(tmp) / "warm", trials=2, workers=args.workers)  # compiled, or from the cache

    spent = {"runs": 0.0, "export": 0.0, "first_trial": None}
    real_missing, real_results = tune_run.run_missing, tune_run.write_results

    def timed_missing(*a, **k):
        if spent["first_trial"] is None:
            spent["first_trial"] = time.perf_counter()
        start = time.perf_counter()
        try:
            return real_missing(*a, **k)
        finally:
            spent["runs"] += time.perf_counter() - start

    def timed_results(*a, **k):
        start = time.perf_counter()
        try:
            return real_results(*a, **k)
        finally:
            spent["export"] += time.perf_counter() - start

    tune_run.run_missing, tune_run.write_results = timed_missing, timed_results
    try:
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            run_tune(tune, Path(tmp) / "tune", trials=args.trials, workers=args.workers)
            wall = time.perf_counter() - start
    finally:
        tune_run.run_missing, tune_run.write_results = real_missing, real_results
    begun = spent["first_trial"] - start
    search = wall - begun - spent["export"]
    outside = search - spent["runs"]
    print(f"exosmc tune --controller {args.controller} --scenario {args.scenario} --trials {args.trials} --runs "
          f"{args.runs} --workers {args.workers}: {args.trials * args.runs} runs")
    print(f"  wall {wall:.1f} s: start {begun:.1f} s, search {search:.1f} s, export {spent['export']:.1f} s; "
          f"{60 * args.trials * args.runs / wall:.0f} runs a minute")
    print(f"  in the search: running the trials' shares {spent['runs']:.1f} s, the rest (sampler, storage, stores, "
          f"setups) {outside:.1f} s = {100 * outside / search:.1f} % (target: at most 5 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
