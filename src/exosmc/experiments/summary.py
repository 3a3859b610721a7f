"""What every experiment's ``summary.json`` holds besides its own numbers, and how it is written."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from exosmc.experiments.device_report import run_events, device_facts
from exosmc.experiments.versions import versions
from exosmc.files import COMPLETE, write_text


def run_facts(setup, results: dict, merged: dict, sim_wall: float) -> dict:
    """The scenario, the components, every run's gains and events, the sim and task options, the seed,
    the versions and the simulation wall time (s) of an experiment's runs (``results``: name -> Result)."""
    return {
        "scenario": setup.plant.describe(),
        "device": device_facts(results),
        "events": run_events(results),
        "gains": {name: result.info.gains for name, result in results.items()},
        "sim": dict(merged["sim"]),
        "task": merged["task"],
        "seed": setup.seed,
        "versions": versions(),
        "wall_time_s": {"simulation": sim_wall},
    }


def write_summary(out: Path, summary: dict, started: float) -> dict:
    """Add the total wall time (since ``started``, ``time.perf_counter``) and the list of files in
    ``out`` to ``summary`` and write it as ``out/summary.json``; returns it."""
    summary["wall_time_s"]["total"] = time.perf_counter() - started
    summary["files"] = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) + ["summary.json",
                                                                                                  COMPLETE]
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=_json_default) + "\n")
    return summary


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")
