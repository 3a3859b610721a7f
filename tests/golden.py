"""The golden runs: every built-in controller on the ``nominal``, ``paper`` and ``device``
scenarios (seed 2023, 8 s), kept small: the joint trajectory every :data:`EVERY` samples, the status,
the stop time and the metrics.

``python tests/golden.py`` writes ``tests/data/golden_runs.npz``, ``golden_metrics.json`` and
``golden_reference.npz`` from the code in force; ``test_golden.py`` holds every run to them. The
runs were written by the closed loop as it stood before the one-loop-body redesign (commit
6012afb), the oracle of that change.

The task's joint reference is pinned: ``golden_reference.npz`` holds the knots and coefficients of
the four quintic splines the runs followed, and :func:`golden_runs` follows those, not the splines
the task fits here. The fit (inverse kinematics, SciPy's banded solve) runs through OpenBLAS's
kernels, which pick by the CPU (Haswell or SkylakeX: AVX2 or AVX-512) unless ``exosmc.blas``
pinned them first (NumPy's own SIMD loops no longer enter, see ``exosmc.libm``); they move its
last bits (q_d by 3e-15 rad, ddq_d by 4e-10 rad/s^2), and a sliding-mode law, switching on the
sign of an error of that size, turns them into 2e-5 rad within a second. The loop itself is
compiled scalar code, the same bits on any x86-64 CPU; ``test_golden.py`` checks the fitted
reference against the pinned one to its rounding separately.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data"
ARRAYS, METRICS = DATA / "golden_runs.npz", DATA / "golden_metrics.json"
REFERENCE = DATA / "golden_reference.npz"
SCENARIOS = ("nominal", "paper", "device")
#: Samples between two stored points of a trajectory (8001 samples: 201 points).
EVERY = 40


def task_splines(task) -> dict:
    """{"knots/<side>", "coefficients/<side>"}: the task's joint splines as arrays."""
    arrays = {}
    for side, spline in enumerate(task._splines):  # a test's look inside: RectangleTask keeps its fit private
        arrays[f"knots/{side}"], arrays[f"coefficients/{side}"] = spline.t, spline.c
    return arrays


def pinned(task, arrays: dict):
    """A copy of ``task`` that follows the splines of ``arrays`` (:func:`task_splines`), quintic
    like the task's own."""
    from scipy.interpolate import BSpline

    sides = len(task._splines)
    if sorted(arrays) != sorted(f"{kind}/{side}" for kind in ("knots", "coefficients") for side in range(sides)):
        raise ValueError("the pinned reference does not have the task's sides")
    twin = copy.copy(task)
    twin._splines = [BSpline(arrays[f"knots/{side}"], arrays[f"coefficients/{side}"], 5) for side in range(sides)]
    twin._last_path = None
    return twin


def golden_runs(reference: dict | None = None):
    """{(scenario, controller): Result} of every built-in controller on every scenario, along the
    pinned reference (``reference``, default: the stored one; ``{}``: the task's own fit)."""
    from exosmc.control import registry
    from exosmc.experiments.config import Config, build
    from exosmc.experiments.runs import run_controller

    if reference is None:
        with np.load(REFERENCE) as stored:
            reference = dict(stored)
    runs = {}
    for scenario in SCENARIOS:
        setup = build(Config().replace(scenario=scenario, seed=2023), controllers=registry.builtin_names())
        if reference:
            setup = dataclasses.replace(setup, task=pinned(setup.task, reference))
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
    """The golden files from the code in force, along the task's own fit on this machine."""
    from exosmc.experiments.config import Config, build

    reference = task_splines(build(Config().replace(seed=2023)).task)
    arrays, facts = {}, {}
    for (scenario, name), result in golden_runs(reference).items():
        sampled, facts[f"{scenario}/{name}"] = summarise(result)
        arrays |= {f"{scenario}/{name}/{key}": value for key, value in sampled.items()}
    DATA.mkdir(exist_ok=True)
    np.savez_compressed(ARRAYS, **arrays)
    np.savez_compressed(REFERENCE, **reference)
    METRICS.write_text(json.dumps(facts, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    write()
    sys.exit(0)
