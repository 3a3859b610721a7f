"""``exosmc compare``: every registered controller (or a chosen list) on the same plant, task and
seed, side by side: one table (``compare.csv``, ``compare.md``), one figure per quantity, each
run's files, a summary and a self-contained report.

A comparison looks for where controllers fail: a run that diverges, or that the safety monitor
stops, is a finding, kept as data (status "diverged" or "protective-stop", its stop time and
reason, no MSE), not an error.
"""

from __future__ import annotations

import csv
import io
import time
from pathlib import Path

import numpy as np

from exosmc.control import registry
from exosmc.experiments.animate import write_report_page
from exosmc.experiments.compare_report import HEADER, TABLE_NOTES, findings, write_compare_report
from exosmc.experiments.runs import check_initial_error, run_controller
from exosmc.experiments.toml_writer import dumps
from exosmc.experiments.summary import run_facts, write_summary
from exosmc.files import ResultDirectory, write_text
from exosmc.metrics import INTERACTION_COLUMNS
from exosmc.plots import plot_compare_bars, plot_compare_mse, plot_error_norms
from exosmc.plots.parallel import draw_figures
from exosmc.report import format_number
from exosmc.sim.faults import EVENT_PREFIX
from exosmc.sim.result import ERROR, PROTECTIVE_STOP

__all__ = ["COLUMNS", "FIGURES", "compare_controllers", "compare_hint", "compare_row", "compare_table",
           "run_compare", "stop_reason"]

#: Columns of compare.csv, in order (units in :data:`UNITS`); with the strapped wearer,
#: :data:`~exosmc.metrics.INTERACTION_COLUMNS` follow (:func:`shown_columns`).
COLUMNS = ("controller", "status", "mse_x", "mse_y", "mse_z", "joint_rms_max", "joint_max", "torque_rms",
           "torque_peak", "chattering", "time_in_band", "funnel_exits", "stop_time", "stop_reason")
#: Unit of each numeric column.
UNITS = {"mse_x": "m^2", "mse_y": "m^2", "mse_z": "m^2", "joint_rms_max": "rad", "joint_max": "rad",
         "torque_rms": "N m", "torque_peak": "N m", "chattering": "N m/s", "time_in_band": "s",
         "funnel_exits": "", "stop_time": "s",
         **{c: "N" if "_force_" in c else "N m" for c in INTERACTION_COLUMNS}}
#: The figures, by file name: the quantity each shows (``"mse"``: the three MSE columns; ``"errors"``:
#: the joint-error norm over time).
FIGURES = {
    "fig_mse.png": "mse",
    "fig_joint_max.png": "joint_max",
    "fig_torque_peak.png": "torque_peak",
    "fig_chattering.png": "chattering",
    "fig_time_in_band.png": "time_in_band",
    "fig_errors.png": "errors",
}
#: The figures of a comparison with the strapped wearer, besides :data:`FIGURES`: each cuff's peak force.
STRAPPED_FIGURES = {f"fig_cuff_{c}.png": f"cuff_{c}_force_peak" for c in ("upper_arm", "forearm", "hand")}
#: Where ``exosmc compare`` writes by default.
DEFAULT_OUT = "results/compare"


def compare_hint(options: str = "", out=DEFAULT_OUT) -> str:
    """The line that points ``exosmc paper``'s readers to the comparison (``options``: command-line
    options to repeat, e.g. ``" --scenario nominal"``; ``out``: where it is to write, beside the
    paper's own output)."""
    import shlex

    return f"Every registered controller on this plant: exosmc compare{options} --out {shlex.quote(str(out))}"


def compare_controllers(controllers=None) -> list[str]:
    """The references to compare: None (or ``"all"`` among them) means every registered controller
    (:func:`exosmc.control.registry.names`), in registry order; the others (names or
    ``file.py:Class``) follow in the order given, each once.

    Raises
    ------
    ValueError
        For an empty list.
    """
    if controllers is None:
        return list(registry.names())
    if isinstance(controllers, str):
        controllers = [controllers]
    controllers = list(controllers)
    if not controllers:
        raise ValueError("compare needs at least one controller")
    refs = []
    for ref in controllers:
        refs += list(registry.names()) if ref == "all" else [ref]
    return list(dict.fromkeys(refs))


def _stopped(result_status: str) -> bool:
    return result_status != "ok"


def stop_reason(metrics: dict) -> str | None:
    """``"joint 2 error"``: the condition of a run's protective stop; for a run whose component
    failed (status ``"error"``), the first line of its message; None for any other run."""
    if metrics.get("status") == ERROR:
        return (metrics.get("message") or "").splitlines()[0] if metrics.get("message") else ERROR
    stops = [e for e in metrics.get("events", []) if not str(e.get("kind", "")).startswith(EVENT_PREFIX)]
    if metrics.get("status") != PROTECTIVE_STOP or not stops:
        return None
    return f"joint {stops[-1]['joint']} {stops[-1]['kind']}"


def compare_row(metrics: dict) -> dict:
    """One row of the table from a run's :func:`exosmc.metrics.compute_metrics`, keys :data:`COLUMNS`
    and :data:`~exosmc.metrics.INTERACTION_COLUMNS` (None without the strapped wearer).

    Empty cells are None: the MSE and the time in band of a run that did not go to its end (a
    partial MSE would mislead; it never stayed in the band to the end of the run), the time in band
    of a run that never entered and stayed in it, the funnel exits of a controller without a funnel,
    and the stop time of a run that went to its end. The other numbers of a stopped run cover what
    was run. A protective stop (the safety monitor's) counts as stopped: from it on, the hold, not
    the controller, drives the arm; ``stop_reason`` names its joint and condition.
    """
    status = metrics.get("status", "ok")
    stopped = _stopped(status)

    def largest(key):
        values = metrics.get(key)
        return None if not values else float(np.max(values))

    return {
        "controller": metrics["controller"],
        "status": status,
        **{f"mse_{a}": None if stopped else float(metrics[f"mse_{a}"]) for a in "xyz"},
        "joint_rms_max": largest("joint_rms"),
        "joint_max": largest("joint_max"),
        "torque_rms": largest("torque_rms"),
        "torque_peak": largest("torque_peak"),
        "chattering": None if metrics.get("chattering_total") is None else float(metrics["chattering_total"]),
        "time_in_band": None if stopped or metrics.get("time_in_band_all") is None
        else float(metrics["time_in_band_all"]),
        "funnel_exits": int(metrics["funnel_exits"]) if metrics.get("has_funnel") else None,
        "stop_time": float(metrics["stop_time"]) if stopped and metrics.get("stop_time") is not None else None,
        "stop_reason": stop_reason(metrics),
        # the cuffs' and the patient's loads over what was run (None without the strapped wearer)
        **{c: metrics.get(c) for c in INTERACTION_COLUMNS},
    }


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool) or isinstance(value, str):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))  # exact: reads back to the same float as metrics.json


def _csv_cells(values) -> list[str]:
    """The cells of one column, :func:`_csv_cell` of each value, quoted as the csv module quotes a
    field; a value that is the very object of the row before (a run's draw in each of its
    controllers' rows) is formatted once."""
    kinds = set(map(type, values))
    if kinds <= {float, int, str, type(None)} and len(kinds - {type(None)}) <= 1:
        text = repr if float in kinds else str
        cells, last, cell = [], None, ""
        for value in values:
            if value is not last:
                last, cell = value, "" if value is None else text(value)
            cells.append(cell)
    else:
        cells = [_csv_cell(v) for v in values]
    return cells if kinds <= {float, int, type(None)} else _quoted(cells)  # a number needs no quotes


def _quoted(cells: list[str]) -> list[str]:
    """``cells`` as the csv module writes each in a row of several fields."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    seen = {"": ""}  # empty: nothing (it is quoted only as the single field of a row)
    for cell in cells:
        if cell not in seen:
            writer.writerow([cell])
            seen[cell] = text.getvalue()[:-1]
            text.seek(0)
            text.truncate()
    return [seen[cell] for cell in cells]


def csv_columns(table, columns) -> str:
    """CSV text of a table given by columns (``table[k]``: the value of column k in every row) under
    ``columns``: what :func:`csv_table` writes for the same rows."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    if len(columns) < 2:  # a row of one empty field is written as ""
        writer.writerows([_csv_cell(v)] for k in columns for v in table[k])
        return text.getvalue()
    lines = list(map(",".join, zip(*(_csv_cells(table[k]) for k in columns))))
    if lines:
        text.write("\n".join(lines))
        text.write("\n")
    return text.getvalue()


def csv_table(rows: list[dict], columns) -> str:
    """CSV text of ``rows`` under ``columns``: empty cells for None; floats exact (``repr``)."""
    return csv_columns({k: [row[k] for row in rows] for k in columns}, columns)


def compare_csv(rows: list[dict]) -> str:
    """compare.csv: :func:`shown_columns`, one row per controller; empty cells for None; floats exact."""
    return csv_table(rows, shown_columns(rows))


def _cell(row: dict, key: str) -> str:
    value = row[key]
    stopped = _stopped(row["status"])
    if key == "controller":
        return registry.display_name(value)
    if isinstance(value, str):
        return value
    if value is None:
        if key == "time_in_band" and not stopped:
            return "never"
        return "–"
    return format_number(value)


def shown_columns(rows: list[dict]) -> list[str]:
    """The columns a table of ``rows`` shows: :data:`COLUMNS`, then the interaction ones when a row
    has them (a strapped wearer's run)."""
    return list(COLUMNS) + (list(INTERACTION_COLUMNS) if _strapped(rows) else [])


def _strapped(rows: list[dict]) -> bool:
    """Whether a row has the strapped wearer's interaction columns."""
    return any(row.get(c) is not None for row in rows for c in INTERACTION_COLUMNS)


def header_of(column: str) -> str:
    """The display name of a table column: :data:`HEADER`'s, or an interaction column's
    (``cuff_forearm_force_peak``: "forearm cuff force peak (N)")."""
    base = dict(zip(COLUMNS, HEADER))
    if column in base:
        return base[column]
    name, part, stat = column.rsplit("_", 2)
    where = f"{name[len('cuff_'):].replace('_', ' ')} cuff" if name.startswith("cuff_") else name
    return f"{where} {part} {'peak' if stat == 'peak' else 'RMS'} ({'N' if part == 'force' else 'N m'})"


def compare_table(rows: list[dict]) -> list[list[str]]:
    """The table as text cells (display names, numbers to 3 significant digits), in the order of
    :func:`shown_columns`: what compare.md, the report and standard output show."""
    columns = shown_columns(rows)
    return [[_cell(row, key) for key in columns] for row in rows]


def compare_markdown(rows: list[dict], band: float, found: list[str]) -> str:
    """compare.md: the table, what the columns mean, and the findings."""
    header = [header_of(c) for c in shown_columns(rows)]
    lines = ["# Every controller on one plant", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cells) + " |" for cells in compare_table(rows)]
    lines += ["", TABLE_NOTES.format(band=band), "", "## Findings", ""]
    lines += [f"- {text}" for text in found]
    return "\n".join(lines) + "\n"


def text_table(rows: list[dict]) -> str:
    """The table as aligned plain text (for standard output)."""
    header = ["controller", "status", "mse_x", "mse_y", "mse_z", "joint_rms", "joint_max", "torque_rms",
              "torque_peak", "chattering", "in_band", "exits", "stop", "reason"]
    header += [c.replace("cuff_", "").replace("_force", "_F").replace("_moment", "_M")
               for c in shown_columns(rows) if c in INTERACTION_COLUMNS]
    cells = [[row["controller"]] + c[1:] for row, c in zip(rows, compare_table(rows))]
    widths = [max(len(str(r[j])) for r in [header, *cells]) for j in range(len(header))]
    return "\n".join("  ".join(str(v).ljust(w) if j < 2 else str(v).rjust(w)
                               for j, (v, w) in enumerate(zip(r, widths))).rstrip()
                     for r in [header, *cells])


def run_compare(setup, out, controllers=None, progress=None) -> dict:
    """Run each controller on the setup's plant, task and seed and write every output into ``out``.

    Parameters
    ----------
    setup : exosmc.experiments.config.Setup
    out : path
        Claimed as a :class:`exosmc.files.ResultDirectory` (kind "compare"): written whole, with
        ``COMPLETE.json`` last, or kept in ``<out>.incomplete``.
    controllers : sequence of str or None
        Names or ``file.py:Class`` references; None (or ``"all"`` among them): every registered
        controller (:func:`exosmc.control.registry.names`), in registry order.
    progress : callable or None
        ``progress(label, done, total)`` while simulating.

    Returns
    -------
    dict
        The summary (also ``summary.json``): ``rows`` (one per controller, keys :data:`COLUMNS`,
        None for an empty cell), ``controllers`` (status, message, stop time of each run),
        ``findings``, ``scenario``, ``gains``, ``sim``, ``task``, ``seed``, ``versions``,
        ``wall_time_s`` and ``files``.

    Raises
    ------
    exosmc.experiments.ConfigError
        Before anything is written, for an initial error outside a controller's funnel or gains it
        refuses; :class:`exosmc.control.ControllerError` for an unknown controller.

    Notes
    -----
    Written: ``compare.csv``, ``compare.md``, ``runs/<name>/`` (:meth:`exosmc.sim.Result.save`),
    ``config.toml`` (the merged configuration), ``summary.json``, the figures of :data:`FIGURES`
    (and :data:`STRAPPED_FIGURES` with the strapped wearer) and ``report.html``.
    """
    refs = compare_controllers(controllers)
    by_name = {}
    for ref in refs:  # every controller is found and built, and its funnel checked, before any run
        name = check_initial_error(setup, ref).name
        by_name.setdefault(name, ref)
    with ResultDirectory(out, kind="compare", seed=setup.seed) as staging:
        return _write_compare(setup, staging, by_name, progress)


def _write_compare(setup, out: Path, by_name: dict, progress) -> dict:
    started = time.perf_counter()
    results = {}
    for name, ref in by_name.items():
        callback = None if progress is None else (lambda done, total, name=name: progress(name, done, total))
        results[name] = run_controller(setup, ref, progress=callback)
    sim_wall = time.perf_counter() - started
    metrics = {name: {**(r.metrics() if len(r.t) else {"controller": name, "status": r.status,
                                                          "stop_time": r.stop_time}), "message": r.message}
               for name, r in results.items()}
    rows = [compare_row(metrics[name]) for name in results]
    band = next((m["band"] for m in metrics.values() if "band" in m), 0.01)
    duration = float(setup.sim.duration if setup.sim.duration is not None else setup.task.duration)

    found = findings(rows, band=band)
    write_text(out / "compare.csv", compare_csv(rows))
    write_text(out / "compare.md", compare_markdown(rows, band, found))
    merged = setup.config.merged(setup.robot.n, list(results), task=setup.task)
    write_text(out / "config.toml", dumps(merged))

    say = progress if progress is not None else (lambda label, done, total: None)
    figures = {**FIGURES, **(STRAPPED_FIGURES if _strapped(rows) else {})}

    def draw(filename: str, quantity: str) -> None:
        if quantity == "mse":
            plot_compare_mse(rows, out / filename)
        elif quantity == "errors":
            plot_error_norms(results, out / filename)
        else:
            plot_compare_bars(rows, quantity, out / filename, band=band, duration=duration)

    def alongside():  # while the second process draws
        say("3-D viewer", 0, 1)
        write_report_page(setup, results, out, title="exosmc compare: the runs in 3-D")
        say("3-D viewer", 1, 1)

    # the runs' files (about 0.15 s a run, most of it timeseries.csv) are written beside the figures
    say("figures and run files", 0, len(figures) + len(results))
    draw_figures([*((name, lambda name=name, quantity=quantity: draw(name, quantity))
                    for name, quantity in figures.items()),
                  *((f"runs/{name}", lambda r=r, name=name: r.save(out / "runs" / name)) for name, r in results.items())],
                 alongside=alongside)

    summary = {
        "columns": shown_columns(rows),
        "rows": rows,
        "controllers": {name: {"display_name": registry.display_name(name), "status": r.status,
                               "message": r.message or None, "stop_time": r.stop_time,
                               "reference": by_name[name]}
                        for name, r in results.items()},
        "findings": found,
        "band": band,
        **run_facts(setup, results, merged, sim_wall),
    }
    say("figures and run files", len(figures) + len(results), len(figures) + len(results))
    say("report", 0, 1)
    write_compare_report(out / "report.html", setup, summary, compare_table(rows), out,
                         header=[header_of(c) for c in shown_columns(rows)])
    say("report", 1, 1)
    return write_summary(out, summary, started)
