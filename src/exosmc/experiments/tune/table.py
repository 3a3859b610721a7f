"""The README's table of a finished search: each law's defaults (trial 0) against its recommended
point, on the held-out runs: ``python -m exosmc.experiments.tune.table DIR``.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path


def _rate(row: dict) -> str:
    finished, runs = int(row["held_out_finished"]), int(row["held_out_runs"])
    low, high = float(row["held_out_success_low"]), float(row["held_out_success_high"])
    return f"{100 * finished / runs:.0f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _number(text: str) -> str:
    return "-" if text in ("", None) else f"{float(text):.3g}"


def held_out_table(out: Path) -> str:
    """Markdown: per law, trial 0 and the recommended trial on the held-out runs (success with its
    95 % Wilson interval, 90 % MSE, 90 % chattering, the medians of the finished runs, peak torque),
    from ``validation.csv`` and ``summary.json``."""
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "validation.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    lines = [f"| law | point | trial | finished (95 % Wilson), {summary['held_out_runs']} held-out runs | 90 % MSE (m^2) "
             "| 90 % chattering (N m/s) | median MSE of the finished (m^2) | their median chattering (N m/s) "
             "| peak torque (N m) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, entry in summary["controllers"].items():
        mine = {int(r["trial"]): r for r in rows if r["controller"] == name}
        picked = entry["recommended"]["trial"]
        for label, trial in (("defaults", 0), ("tuned", picked)):
            r = mine[trial]
            lines.append(f"| {name} | {label} | {trial} | {_rate(r)} | {_number(r['held_out_mse90'])} | "
                         f"{_number(r['held_out_chattering90'])} | {_number(r['held_out_mse_finished'])} | "
                         f"{_number(r['held_out_chattering_finished'])} | {_number(r['held_out_torque_peak'])} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m exosmc.experiments.tune.table DIR (a finished search with --validate)")
    print(held_out_table(Path(sys.argv[1])), end="")
