"""``exosmc paper``: the paper's experiment (Section IV) reproduced, with Table II, Figures 2-5,
a summary and a self-contained report."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from exosmc.control import stability_condition
from exosmc.experiments.runs import run_controller
from exosmc.experiments.toml_writer import dumps
from exosmc.experiments.versions import versions
from exosmc.plots import display_name
from exosmc.report import format_number

#: Table II of the paper, workspace MSE in m^2 (Abdallah et al., IEEE PEDS 2023, Table II).
PAPER_TABLE_II = {
    "ppf-ftsmc": (2.7e-6, 3.7e-6, 5.1e-6),
    "conventional-smc": (8.3e-5, 8.03e-4, 4.2e-4),
}
CONTROLLERS = ("ppf-ftsmc", "conventional-smc")
AXES = ("x", "y", "z")


def measured_uncertainty(setup, result) -> np.ndarray:
    """The lumped uncertainty N (spec eq. 2) the controller met along ``result``, (m, n) rad/s^2."""
    plant, robot = setup.plant, setup.robot
    return np.array([plant.lumped_uncertainty(robot, t, q, dq, tau)
                     for t, q, dq, tau in zip(result.t, result.q, result.dq, result.tau)])


def write_table2(out: Path, metrics: dict) -> list[list]:
    """table2.csv (controller, mse_x, mse_y, mse_z); returns the rows."""
    rows = [[name, metrics[name]["mse_x"], metrics[name]["mse_y"], metrics[name]["mse_z"]] for name in CONTROLLERS]
    with open(out / "table2.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["controller", "mse_x", "mse_y", "mse_z"])
        for row in rows:
            writer.writerow([row[0]] + [repr(float(v)) for v in row[1:]])
    return rows


def claims_rows(metrics: dict) -> list[list[str]]:
    """The paper's other claims, measured: one row per controller."""
    rows = []
    for name in CONTROLLERS:
        m = metrics[name]
        rows.append([
            display_name(name),
            format_number(m["chattering_total"]),
            format_number(float(np.sqrt(np.mean(np.square(m["torque_rms"]))))),
            format_number(max(m["torque_peak"])),
            format_number(max(m["steady_joint_rms"])),
            format_number(max(m["steady_joint_max"])),
            format_number(m["time_in_band_all"]) if m["time_in_band_all"] is not None else "never",
            str(m["funnel_exits"]) if name == "ppf-ftsmc" else "-",
        ])
    return rows


CLAIMS_HEADER = ["controller", "chattering index (N m/s, sum of joints)", "torque RMS (N m, joint mean)",
                 "torque peak (N m)", "steady joint RMS error (rad, worst joint)",
                 "steady joint max error (rad, worst joint)", "time to enter and stay in |e| <= phi_f (s)",
                 "funnel exits"]


def table2_markdown(metrics: dict) -> str:
    """table2.md: our Table II beside the paper's, the ratios, then the other claims measured."""
    lines = ["# Table II: workspace MSE (m^2)", "",
             "| controller | MSE X (ours) | MSE Y (ours) | MSE Z (ours) | MSE X (paper) | MSE Y (paper) | MSE Z (paper) |",
             "|---|---|---|---|---|---|---|"]
    for name in CONTROLLERS:
        ours = [metrics[name][f"mse_{a}"] for a in AXES]
        lines.append(f"| {display_name(name)} | " + " | ".join(format_number(v) for v in ours) + " | "
                     + " | ".join(format_number(v) for v in PAPER_TABLE_II[name]) + " |")
    ratio_ours = [metrics["conventional-smc"][f"mse_{a}"] / metrics["ppf-ftsmc"][f"mse_{a}"] for a in AXES]
    ratio_paper = [c / p for c, p in zip(PAPER_TABLE_II["conventional-smc"], PAPER_TABLE_II["ppf-ftsmc"])]
    lines.append("| ratio conventional / proposed | " + " | ".join(format_number(v) for v in ratio_ours) + " | "
                 + " | ".join(format_number(v) for v in ratio_paper) + " |")
    lines += ["", "# The paper's other claims, measured", "",
              "| " + " | ".join(CLAIMS_HEADER) + " |", "|" + "---|" * len(CLAIMS_HEADER)]
    for row in claims_rows(metrics):
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", f"Steady = after t >= {metrics['ppf-ftsmc']['transient']:g} s; phi_f band = "
              f"{metrics['ppf-ftsmc']['band']:g} rad for every controller."]
    return "\n".join(lines) + "\n"


def run_paper(setup, out_dir, progress=None) -> dict:
    """Run both controllers of the paper on ``setup`` and write every output into ``out_dir``.

    Parameters
    ----------
    setup : exosmc.experiments.config.Setup
    out_dir : path
    progress : callable or None
        ``progress(label, done, total)`` while simulating.

    Returns
    -------
    dict
        The summary (also written as ``summary.json``), with ``files`` listing what was written.
    """
    from exosmc.experiments.paper_report import write_paper_report
    from exosmc.plots import fig2_workspace, fig3_joints, fig4_errors, fig5_torques

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    runs = {}
    for name in CONTROLLERS:
        callback = None if progress is None else (lambda done, total, name=name: progress(name, done, total))
        runs[name] = run_controller(setup, name, progress=callback)
        runs[name].result.save(out / "runs" / name)
    results = {name: run.result for name, run in runs.items()}
    metrics = {name: result.metrics() for name, result in results.items()}
    sim_wall = time.perf_counter() - started

    write_table2(out, metrics)
    (out / "table2.md").write_text(table2_markdown(metrics))
    figures = {
        "fig2_workspace.png": fig2_workspace,
        "fig3_joints.png": fig3_joints,
        "fig4_errors.png": fig4_errors,
        "fig5_torques.png": fig5_torques,
    }
    for filename, make in figures.items():
        make(results, out / filename)

    ppf = results["ppf-ftsmc"]
    N = measured_uncertainty(setup, ppf)
    n_bar = np.abs(N).max(axis=0)
    condition = stability_condition(ppf.t, ppf.diagnostics["r"], ppf.diagnostics["phi"], n_bar,
                                    np.asarray(ppf.info["gains"]["beta_4"]))
    stability = {
        "n_bar_measured": n_bar.tolist(),
        "beta_4": ppf.info["gains"]["beta_4"],
        "required_beta_4": condition["required_beta_4"].tolist(),
        "fraction_of_samples_held": condition["fraction_held"].tolist(),
        "max_n_bar_covered": condition["max_n_bar_covered"].tolist(),
    }
    (out / "config.toml").write_text(dumps(setup.merged))
    summary = {
        "controllers": {name: {"metrics": metrics[name], "diverged": runs[name].diverged} for name in CONTROLLERS},
        "paper_table_ii": {name: dict(zip(("mse_x", "mse_y", "mse_z"), v)) for name, v in PAPER_TABLE_II.items()},
        "ratio_conventional_over_proposed": {
            f"mse_{a}": metrics["conventional-smc"][f"mse_{a}"] / metrics["ppf-ftsmc"][f"mse_{a}"] for a in AXES},
        "stability_condition_26": stability,
        "scenario": setup.plant.describe(),
        "gains": {name: results[name].info["gains"] for name in CONTROLLERS},
        "sim": {k: v for k, v in setup.merged["sim"].items()},
        "task": setup.merged["task"],
        "seed": setup.seed,
        "versions": versions(),
        "wall_time_s": {"simulation": sim_wall},
    }
    write_paper_report(out / "report.html", setup, summary, metrics, out)
    summary["wall_time_s"]["total"] = time.perf_counter() - started
    summary["files"] = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) + ["summary.json"]
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    return summary


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")
