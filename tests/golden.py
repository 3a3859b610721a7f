"""The golden runs: every built-in controller on the ``nominal``, ``paper`` and ``device``
scenarios (seed 2023, 8 s), kept small: the joint trajectory every :data:`EVERY` samples, the status,
the stop time and the metrics.

``python tests/golden.py`` writes ``tests/data/golden_runs.npz`` and ``golden_metrics.json`` from
the code in force; ``test_golden.py`` holds every run to them. They were written by the closed loop
as it stood before the one-loop-body redesign (commit 6012afb), the oracle of that change.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data"
ARRAYS, METRICS = DATA / "golden_runs.npz", DATA / "golden_metrics.json"
SCENARIOS = ("nominal", "paper", "device")
#: Samples between two stored points of a trajectory (8001 samples: 201 points).
EVERY = 40


def golden_runs():
    """{(scenario, controller): Result} of every built-in controller on every scenario."""
    from exosmc.control import registry
    from exosmc.experiments.config import Config, build
    from exosmc.experiments.runs import run_controller

    runs = {}
    for scenario in SCENARIOS:
        setup = build(Config().replace(scenario=scenario, seed=2023), controllers=registry.builtin_names())
        for name in registry.builtin_names():
            runs[scenario, name] = run_controller(setup, name)
    return runs


def summarise(result) -> tuple[dict, dict]:
    """(arrays, facts) of one run: the sampled trajectories; status, stop time, metrics."""
    arrays = {"q": result.q[::EVERY]}
    metrics = {k: v for k, v in result.metrics().items() if isinstance(v, (int, float)) or v is None}
    facts = {"status": result.status, "stop_time": result.stop_time, "samples": int(len(result.t)),
             "metrics": metrics}
    return arrays, facts


def write() -> None:
    arrays, facts = {}, {}
    for (scenario, name), result in golden_runs().items():
        sampled, facts[f"{scenario}/{name}"] = summarise(result)
        arrays |= {f"{scenario}/{name}/{key}": value for key, value in sampled.items()}
    DATA.mkdir(exist_ok=True)
    np.savez_compressed(ARRAYS, **arrays)
    METRICS.write_text(json.dumps(facts, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    write()
    sys.exit(0)
