"""What the paper reports, typed once, and the tables that set our numbers beside it: Table II,
the ratio of the two controllers, and the paper's other claims measured. Used by the experiment
(:mod:`exosmc.experiments.paper`) and its report (:mod:`exosmc.experiments.paper_report`)."""

from __future__ import annotations

import csv
import io

import numpy as np

from exosmc.control import registry
from exosmc.report import format_number

#: Table II of the paper, workspace MSE in m^2 (Abdallah et al., IEEE PEDS 2023, Table II).
PAPER_TABLE_II = {
    "ppf-ftsmc": (2.7e-6, 3.7e-6, 5.1e-6),
    "conventional-smc": (8.3e-5, 8.03e-4, 4.2e-4),
}
#: The controllers the paper compares, in its order.
PAPER_CONTROLLERS = tuple(PAPER_TABLE_II)
#: The paper's joint error of the conventional SMC on joints 1-2 ("almost 0.1 rad", Section IV), rad.
PAPER_SMC_JOINT_ERROR = 0.1
AXES = ("x", "y", "z")

CLAIMS_HEADER = ["controller", "chattering index (N m/s, sum of joints)", "torque RMS (N m, joint mean)",
                 "torque peak (N m)", "steady joint RMS error (rad, worst joint)",
                 "steady joint max error (rad, worst joint)", "time to enter and stay in |e| <= phi_f (s)",
                 "funnel exits"]


def paper_levels() -> dict:
    """Table II as ``{controller: {"mse_x": ., "mse_y": ., "mse_z": .}}``."""
    return {name: dict(zip(("mse_x", "mse_y", "mse_z"), v)) for name, v in PAPER_TABLE_II.items()}


def stopped(m: dict) -> str | None:
    """``"diverged at t = 0.150 s"`` for a run that did not go to its end (its numbers are partial),
    else None."""
    if m.get("status", "ok") == "ok":
        return None
    return f"{m['status']} at t = {m['stop_time']:.3f} s"


def ratios(metrics: dict) -> dict:
    """Conventional over proposed MSE per axis, ours and the paper's: ``{"ours": {...}, "paper": {...}}``.
    Ours is None on every axis when either run stopped early (a partial MSE is no measure)."""
    a, b = PAPER_CONTROLLERS[1], PAPER_CONTROLLERS[0]
    whole = stopped(metrics[a]) is None and stopped(metrics[b]) is None
    return {
        "ours": {f"mse_{x}": metrics[a][f"mse_{x}"] / metrics[b][f"mse_{x}"] if whole else None for x in AXES},
        "paper": {f"mse_{x}": PAPER_TABLE_II[a][i] / PAPER_TABLE_II[b][i] for i, x in enumerate(AXES)},
    }


def _mse_cells(m: dict) -> list[str]:
    """Our MSE per axis, or the stop of a run that did not finish in every cell."""
    return [stopped(m) or format_number(m[f"mse_{a}"]) for a in AXES]


def table2_rows(metrics: dict) -> list[list[str]]:
    """Rows of Table II: each paper controller's MSE (ours, then the paper's), then the ratio. A run
    that stopped early shows where it stopped instead of a partial MSE."""
    rows = [[registry.display_name(name)] + _mse_cells(metrics[name])
            + [format_number(v) for v in PAPER_TABLE_II[name]] for name in PAPER_CONTROLLERS]
    ratio = ratios(metrics)
    rows.append(["ratio conventional / proposed"]
                + ["-" if v is None else format_number(v) for v in ratio["ours"].values()]
                + [format_number(v) for v in ratio["paper"].values()])
    return rows


TABLE2_HEADER = ["controller", "X (ours)", "Y (ours)", "Z (ours)", "X (paper)", "Y (paper)", "Z (paper)"]
TABLE2_COLUMNS = ["controller", "mse_x", "mse_y", "mse_z", "status", "stop_time"]


def table2_csv(metrics: dict) -> str:
    """table2.csv for the paper's controllers: ``controller, mse_x, mse_y, mse_z, status, stop_time``;
    the MSE cells of a run that stopped early are empty (its stop time says where)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(TABLE2_COLUMNS)
    for name in PAPER_CONTROLLERS:
        m = metrics[name]
        whole = stopped(m) is None
        writer.writerow([name] + [repr(float(m[f"mse_{a}"])) if whole else "" for a in AXES]
                        + [m.get("status", "ok"), "" if whole else repr(float(m["stop_time"]))])
    return text.getvalue()


def claims_rows(metrics: dict) -> list[list[str]]:
    """The paper's other claims, measured: one row per controller run."""
    rows = []
    for name, m in metrics.items():
        rows.append([
            registry.display_name(name) + (f" ({stopped(m)}: partial run)" if stopped(m) else ""),
            format_number(m["chattering_total"]),
            format_number(float(np.sqrt(np.mean(np.square(m["torque_rms"]))))),
            format_number(max(m["torque_peak"])),
            format_number(max(m["steady_joint_rms"])),
            format_number(max(m["steady_joint_max"])),
            format_number(m["time_in_band_all"]) if m["time_in_band_all"] is not None else "never",
            str(m["funnel_exits"]) if m.get("has_funnel") else "-",
        ])
    return rows


def table2_markdown(metrics: dict) -> str:
    """table2.md: our Table II beside the paper's, the ratios, then the other claims measured."""
    header = ["controller"] + [f"MSE {a.upper()} (ours)" for a in AXES] + [f"MSE {a.upper()} (paper)" for a in AXES]
    lines = ["# Table II: workspace MSE (m^2)", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in table2_rows(metrics)]
    lines += ["", "# The paper's other claims, measured", "",
              "| " + " | ".join(CLAIMS_HEADER) + " |", "|" + "---|" * len(CLAIMS_HEADER)]
    lines += ["| " + " | ".join(row) + " |" for row in claims_rows(metrics)]
    first = metrics[PAPER_CONTROLLERS[0]]
    lines += ["", f"Steady = after t >= {first['transient']:g} s; phi_f band = "
              f"{first['band']:g} rad for every controller.",
              "", "More controllers side by side: `exosmc paper --controllers LIST` adds them to the figures "
              "and the claims table."]
    return "\n".join(lines) + "\n"
