"""The findings and the HTML report of ``exosmc compare``: the table, the figures, the scenario and
the gains of every controller, and one paragraph per finding worked out from the numbers (which
controller is best at what is never written in advance)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exosmc.control import registry
from exosmc.plant import part_types
from exosmc.experiments.animate import viewer_sections
from exosmc.experiments.device_report import device_sections
from exosmc.report import BulletList, Figure, Heading, Paragraph, Table, format_number, write_report

AXES = ("x", "y", "z")

#: Header of compare.md and of the report's table (the order of ``exosmc.experiments.compare.COLUMNS``).
HEADER = ("controller", "status", "MSE X (m^2)", "MSE Y (m^2)", "MSE Z (m^2)", "joint RMS error, worst joint (rad)",
          "joint max error (rad)", "torque RMS, worst joint (N m)", "torque peak (N m)", "chattering (N m/s)",
          "time in band (s)", "funnel exits", "stop time (s)", "stop reason")

#: What the columns mean ({band}: the error band, rad).
TABLE_NOTES = ("Every controller on the same plant, task and seed. MSE: workspace mean square error of x - x_d "
               "per axis. Worst joint: the largest of the joints' values. Chattering: total variation "
               "of the torques per second, summed over the joints. Time in band: the time from which every "
               "|e_i| <= {band:g} rad until the end of the run (never: it did not). Funnel exits: – for a "
               "controller without a funnel. A run that diverged, or that the safety monitor stopped (status "
               "protective-stop, the reason its first violated condition), has no MSE and no time in band (a "
               "partial run's would mislead, and after a protective stop the hold drives the arm, not the "
               "controller); its other numbers cover the whole recording.")

#: Caption of each figure, by file name (the same files as ``exosmc.experiments.compare.FIGURES``).
FIGURE_CAPTIONS = {
    "fig_mse.png": "Workspace mean square error per axis (X, Y, Z) of each controller.",
    "fig_joint_max.png": "Largest joint tracking error |e_i| over the run and the joints.",
    "fig_torque_peak.png": "Largest |torque| over the run and the joints.",
    "fig_chattering.png": "Chattering: total variation of the torques per second, summed over the joints.",
    "fig_time_in_band.png": "Time from which every joint error stays within the band until the end of the run.",
    "fig_errors.png": "Norm of the joint tracking error |e(t)| over time, logarithmic axis.",
    **{f"fig_cuff_{c}.png": f"The {c.replace('_', '-')} cuff's peak force on the patient (the strapped wearer; a "
                            "stopped run has no bar)." for c in ("upper_arm", "forearm", "hand")},
}


def _name(name: str) -> str:
    return registry.display_name(name)


def _names(names) -> str:
    names = [_name(n) for n in names]
    if len(names) <= 1:
        return "".join(names)
    return ", ".join(names[:-1]) + " and " + names[-1]


def _finished(rows):
    return [r for r in rows if r["status"] == "ok"]


def _mse_finding(rows) -> str:
    ok = _finished(rows)
    if not ok:
        return "No run went to its end: there is no workspace MSE to compare."
    if len(ok) == 1:
        r = ok[0]
        return (f"Only {_name(r['controller'])} went to its end: workspace MSE "
                + ", ".join(format_number(r[f"mse_{a}"]) for a in AXES) + " m^2 on X, Y and Z.")
    best = {a: min(ok, key=lambda r: r[f"mse_{a}"]) for a in AXES}
    worst = {a: max(ok, key=lambda r: r[f"mse_{a}"]) for a in AXES}
    winners = {best[a]["controller"] for a in AXES}
    if len(winners) == 1:
        (winner,) = winners
        w = best["x"]
        ratios = []
        for a in AXES:
            runner_up = min((r[f"mse_{a}"] for r in ok if r["controller"] != winner))
            ratios.append(runner_up / w[f"mse_{a}"] if w[f"mse_{a}"] > 0 else np.inf)
        text = (f"Lowest workspace MSE: {_name(winner)} on every axis, "
                + ", ".join(format_number(w[f"mse_{a}"]) for a in AXES) + " m^2 on X, Y and Z, "
                f"at least {format_number(min(ratios))} times below any other controller on each axis.")
    else:
        groups: dict[str, list[str]] = {}
        for a in AXES:
            groups.setdefault(best[a]["controller"], []).append(a)
        text = "Lowest workspace MSE: " + "; ".join(
            f"{_name(name)} on {' and '.join(a.upper() for a in axes)} ("
            + " and ".join(format_number(best[a][f"mse_{a}"]) for a in axes) + " m^2)"
            for name, axes in groups.items()) + "."
    top = max(AXES, key=lambda a: worst[a][f"mse_{a}"])
    text += (f" The largest MSE of a finished run is {_name(worst[top]['controller'])}'s on {top.upper()}: "
             f"{format_number(worst[top][f'mse_{top}'])} m^2.")
    return text


def _extremes_finding(rows, key: str, what: str, unit: str) -> str | None:
    ok = [r for r in _finished(rows) if r[key] is not None]
    if len(ok) < 2:
        return None
    low, high = min(ok, key=lambda r: r[key]), max(ok, key=lambda r: r[key])
    ratio = high[key] / low[key] if low[key] > 0 else None
    return (f"{what[0].upper()}{what[1:]}: lowest {_name(low['controller'])}, {format_number(low[key])} {unit}; "
            f"highest {_name(high['controller'])}, {format_number(high[key])} {unit}"
            + (f" ({format_number(ratio)} times as much)." if ratio is not None else "."))


def _band_finding(rows, band: float) -> str | None:
    ok = _finished(rows)
    if not ok:
        return None
    inside = sorted((r for r in ok if r["time_in_band"] is not None), key=lambda r: r["time_in_band"])
    never = [r["controller"] for r in ok if r["time_in_band"] is None]
    closest = min(ok, key=lambda r: r["joint_max"])
    if not inside:
        return (f"No finished run entered and stayed within |e_i| <= {band:g} rad on every joint; the "
                f"smallest largest joint error is {_name(closest['controller'])}'s, {format_number(closest['joint_max'])} rad.")
    text = (f"Entered and stayed within |e_i| <= {band:g} rad on every joint: "
            + ", ".join(f"{_name(r['controller'])} " + ("from the start" if r["time_in_band"] == 0 else
                                                       f"from t = {format_number(r['time_in_band'])} s")
                        for r in inside) + ".")
    if never:
        text += f" Never (to the end of the run): {_names(never)}."
    text += (f" Smallest largest joint error: {_name(closest['controller'])}, "
             f"{format_number(closest['joint_max'])} rad.")
    return text


def _diverged_finding(rows) -> str:
    stopped = [r for r in rows if r["status"] != "ok"]
    if not stopped:
        return f"Every run went to its end: none of the {len(rows)} controllers diverged or was stopped."
    held = [r for r in stopped if r.get("stop_reason")]
    lost = [r for r in stopped if not r.get("stop_reason")]
    text = []
    if held:
        text.append("Stopped by the safety monitor (a protective stop, then the hold): " + "; ".join(
            f"{_name(r['controller'])} at t = {format_number(r['stop_time'])} s ({r['stop_reason']})" for r in held) + ".")
    if lost:
        text.append("Did not go to the end: " + "; ".join(
            f"{_name(r['controller'])}, {r['status']} at t = {format_number(r['stop_time'])} s" for r in lost) + ".")
    return " ".join(text) + (f" {'Its' if len(stopped) == 1 else 'Their'} MSE cells are empty (a partial run's MSE "
                             "would mislead).")


def _funnel_finding(rows) -> str:
    funnel = [r for r in rows if r["funnel_exits"] is not None]
    if not funnel:
        return "No controller compared here has a prescribed error funnel."
    left = [r for r in funnel if r["funnel_exits"] > 0]
    if not left:
        return f"No funnel exits: {_names(r['controller'] for r in funnel)} stayed inside the prescribed funnel."
    text = "Funnel exits: " + ", ".join(f"{_name(r['controller'])} left its funnel {r['funnel_exits']} time(s)"
                                        + (" before diverging" if r["status"] != "ok" else "") for r in left) + "."
    kept = [r["controller"] for r in funnel if r["funnel_exits"] == 0]
    if kept:
        text += f" {_names(kept)} stayed inside {'its' if len(kept) == 1 else 'their'} funnel."
    return text


def findings(rows: list[dict], band: float = 0.01) -> list[str]:
    """One sentence or short paragraph per finding, worked out from the table ``rows`` (keys of
    ``exosmc.experiments.compare.COLUMNS``): the lowest MSE, chattering and torque peak, the time in
    band, any run that diverged, any funnel exit."""
    found = [_mse_finding(rows),
             _extremes_finding(rows, "chattering", "chattering (finished runs)", "N m/s"),
             _extremes_finding(rows, "torque_peak", "torque peak (finished runs)", "N m"),
             _band_finding(rows, band),
             _diverged_finding(rows),
             _funnel_finding(rows)]
    return [text for text in found if text]


def _scenario_rows(describe: dict) -> list[list[str]]:
    rows = []
    if "true_total_mass_kg" in describe:
        rows.append(["true total mass (robot + wearer's arm)", f"{describe['true_total_mass_kg']:.3g} kg"])
    for part in part_types():
        value = describe.get(part)
        rows.append([part, "off" if value is None else "; ".join(f"{k} = {v}" for k, v in value.items())])
    return rows


def _gain_text(value) -> str:
    values = np.asarray(value, dtype=object).ravel() if isinstance(value, (list, tuple, np.ndarray)) else None
    if values is not None and values.size > 1 and all(v == values[0] for v in values):
        return f"{format_number(values[0])} (every joint)"
    return format_number(value)


def _gain_tables(summary: dict) -> list:
    sections = []
    for name, gains in summary["gains"].items():
        entry = summary["controllers"][name]
        caption = f"{_name(name)} ({name}" + (f", loaded from {entry['reference']}" if entry["reference"] != name
                                              else "") + ")"
        if gains:
            sections.append(Table(caption, ["gain", "value"], [[k, _gain_text(v)] for k, v in gains.items()]))
        else:
            sections.append(Paragraph(f"{caption}: reports no gains."))
    return sections


def write_compare_report(path: Path, setup, summary: dict, table: list[list[str]], out: Path, header=None) -> Path:
    """Write ``report.html`` for one ``exosmc compare`` run.

    Parameters
    ----------
    path : Path
    setup : exosmc.experiments.config.Setup
    summary : dict
        What :func:`exosmc.experiments.run_compare` writes as ``summary.json`` (rows, findings,
        scenario, gains, sim, versions...).
    table : list of list of str
        The table's cells as ``compare.md`` shows them.
    out : Path
        The directory holding the figures.
    """
    sim = summary["sim"]
    names = list(summary["controllers"])
    duration = sim.get("duration") or summary["task"].get("duration")
    sections = [
        Paragraph(
            f"Each of {len(names)} controllers ({_names(names)}) takes the ETS-MARSE exoskeleton and the "
            f"wearer's arm along the same rectangle task, on the same true plant (scenario "
            f"\"{summary['scenario'].get('scenario')}\", seed {summary['seed']}) with the same perturbation, "
            f"for {format_number(float(duration))} s. The controllers run at {1.0 / sim['dt']:g} Hz with the "
            f"torque held between samples; the plant is integrated by fixed-step RK4 with {sim['substeps']} "
            "step(s) per sample. Every controller sees only the nominal model."
        ),
        Heading("The comparison"),
        Table("One row per controller, in registry order.", list(header or HEADER), table,
              notes=TABLE_NOTES.format(band=summary["band"])),
        Heading("Findings"),
        *[Paragraph(text) for text in summary["findings"]],
        Heading("Figures"),
    ]
    for filename, caption in FIGURE_CAPTIONS.items():
        if (out / filename).is_file():
            sections.append(Figure(caption, out / filename))
    sections += viewer_sections(out)
    sections += [
        Heading("The scenario"),
        Table("The true plant (the controllers see only the nominal model).", ["part", "values"],
              _scenario_rows(summary["scenario"])),
        Table("The run (a run that diverges is kept as data, with its stop time).", ["setting", "value"],
              [[f"sim.{k}", format_number(v)] for k, v in sim.items() if k != "on_divergence"]
              + [[f"task.{k}", format_number(v)] for k, v in summary["task"].items()]),
        *device_sections(summary),
        Heading("Gains of every controller"),
        *_gain_tables(summary),
        Heading("Files"),
        BulletList([
            "compare.csv: the table, exact numbers (empty cell: none); compare.md: the table as shown here",
            "runs/<name>/: each run's timeseries.csv, arrays.npz, metrics.json and run.json",
            "config.toml: the merged configuration (rerun with exosmc compare --config config.toml)",
            "summary.json: the rows, the findings, the scenario, the gains and the versions",
            "fig_*.png: the figures above",
            "animation.html: the runs in 3-D (an offline viewer)",
        ]),
        Heading("Versions and wall time"),
        Table("", ["item", "value"],
              [[k, v] for k, v in summary["versions"].items()]
              + [["simulation wall time", f"{summary['wall_time_s']['simulation']:.2f} s"]]),
    ]
    return write_report(path, title="exosmc: every controller on one plant", sections=sections)
