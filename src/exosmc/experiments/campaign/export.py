"""A campaign's export, from its database: ``runs.csv`` (and ``runs.parquet`` where pyarrow is
installed), the figures, ``summary.json``, ``config.toml`` and ``report.html``; then
``COMPLETE.json`` if every (run, controller) is in, else ``INCOMPLETE.json`` with the counts.

Every file is written whole or not at all; exporting again rewrites them from the rows.
"""

from __future__ import annotations

import contextlib
import json
import re
import time
from pathlib import Path

import numpy as np

from exosmc.control import registry
from exosmc.experiments.campaign.definition import Campaign, key_spec
from exosmc.experiments.campaign.store import DATABASE, CampaignStore
from exosmc.experiments.campaign.worker import ROW_COLUMNS
from exosmc.experiments.compare import csv_columns
from exosmc.experiments.config import Config
from exosmc.experiments.toml_writer import dumps
from exosmc.experiments.versions import versions
from exosmc.files import INCOMPLETE, atomic_path, clear_marker, mark_complete, write_text
from exosmc.metrics import CampaignColumns, campaign_rates
from exosmc.plots import plot_mse_ecdf, plot_rates
from exosmc.plots.campaign import MseAgainst
from exosmc.plots.parallel import draw_figures, phase as _phase
from exosmc.report import BulletList, Figure, Heading, Paragraph, Preformatted, Table, format_number, write_report

AXES = ("x", "y", "z")
#: The quantiles of MSE over a controller's finished runs in the summary and the report.
QUANTILES = (0.5, 0.9, 0.99)


def parameter_columns(campaign: Campaign, n: int) -> list[tuple[str, str, int | None]]:
    """(column, key, joint index or None) of each sampled parameter, in key order; a per-joint (or
    per-component) draw is one column per joint (component), ``key[j]`` with j from 1."""
    out = []
    for dist in sorted(campaign.distributions, key=lambda d: d.key):
        width = dist.width(n)
        if width is not None:
            out += [(f"{dist.key}[{j + 1}]", dist.key, j) for j in range(width)]
        else:
            out.append((dist.key, dist.key, None))
    return out


def table_columns(campaign: Campaign, n: int) -> list[str]:
    """Columns of runs.csv: :data:`ROW_COLUMNS`, then the sampled parameters."""
    return [*ROW_COLUMNS, *(c for c, _, _ in parameter_columns(campaign, n))]


def flat(row: dict, params: list) -> dict:
    """A row with its draws as columns (see :func:`parameter_columns`)."""
    out = {k: row[k] for k in ROW_COLUMNS}
    for column, key, j in params:
        value = row["params"].get(key)
        out[column] = value if j is None or value is None else value[j]
    return out


def flat_columns(stored: dict[str, list], params: list) -> dict[str, list]:
    """The columns of runs.csv (:func:`table_columns`) from the store's columns
    (:meth:`CampaignStore.columns`): each row's :func:`flat`, by column."""
    out = {k: stored[k] for k in ROW_COLUMNS}
    draws: dict = {}
    for column, key, j in params:
        if key not in draws:
            draws[key] = [p.get(key) for p in stored["params"]]
        out[column] = draws[key] if j is None else [None if v is None else v[j] for v in draws[key]]
    return out


def write_parquet(path: Path, table, columns: list[str]) -> bool:
    """``runs.parquet`` (the same table as runs.csv: ``table[c]``, the value of column c in every
    row) if pyarrow is installed; returns whether it was written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    text = {"controller", "status", "stop_reason"}
    ints = {"run", "seed", "funnel_exits"}
    arrays = {}
    for c in columns:
        kind = pa.string() if c in text else pa.int64() if c in ints else pa.float64()
        if c == "seed":
            kind = pa.uint64()
        arrays[c] = pa.array(table[c], type=kind)
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(arrays), tmp)
    return True


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", key).strip("_")


def controller_summary(rows) -> list[dict]:
    """Per controller: the rates (:func:`exosmc.metrics.campaign_rates`) and the quantiles of each
    axis's MSE over its finished runs (``rows``: a list of row dicts or :class:`CampaignColumns`)."""
    table = CampaignColumns.of(rows)
    out = []
    for entry, (_, index) in zip(campaign_rates(table), table.groups):
        finished = index[table.ok[index]]
        for a in AXES:
            column = f"mse_{a}"
            values = table.floats(column)[finished[~table.missing(column)[finished]]]
            entry[column] = {f"q{round(q * 100)}": (float(np.quantile(values, q)) if values.size else None)
                             for q in QUANTILES}
        out.append(entry)
    return out


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks of ``x`` from 1, ties given their average (exact: halves), as scipy's ``rankdata``."""
    order = np.argsort(x)  # the order among ties does not matter: they share their average
    ordered = x[order]
    first = np.concatenate(([True], ordered[1:] != ordered[:-1]))
    starts = np.flatnonzero(first)
    ends = np.append(starts[1:], x.size)
    ranks = np.empty(x.size)
    ranks[order] = ((starts + 1 + ends) / 2.0)[np.cumsum(first) - 1]
    return ranks


def spearman_rho(x_ranks: np.ndarray, y_ranks: np.ndarray) -> float:
    """Spearman's rho from the ranks of x and y, computed as ``scipy.stats.spearmanr`` does (the
    correlation of the ranks), so that it gives the same float."""
    return float(np.corrcoef(np.column_stack((x_ranks, y_ranks)), rowvar=False)[1, 0])


def sensitivity(rows, params: list) -> list[dict]:
    """Per controller and axis, over its finished runs: the sampled parameter (a column of
    :func:`parameter_columns`) whose draws rank-correlate most with the MSE (Spearman's rho), and
    rho; None where fewer than 10 runs finished or nothing varies (``rows``: a list of row dicts
    or :class:`CampaignColumns`)."""
    table = CampaignColumns.of(rows)
    columns = {}
    for column, key, j in params:  # each row's flat(...)[column], as floats
        values = table.draw_array(key)
        if values is not None and values.ndim == (1 if j is None else 2):
            columns[column] = values if j is None else values[:, j]
        else:
            draws = table.draws(key)
            columns[column] = np.array(draws if j is None else [None if v is None else v[j] for v in draws],
                                       dtype=float)
    out = []
    for name, index in table.groups:
        mine = index[table.ok[index]]
        entry = {"controller": name, **{f"mse_{a}": None for a in AXES}}
        if len(mine) >= 10:
            x = {column: columns[column][mine] for column, _, _ in params}
            varying = [column for column, _, _ in params if np.ptp(x[column]) > 0]
            x_ranks: dict = {}  # each column ranked once, for the three axes
            for a in AXES:
                y = table.floats(f"mse_{a}")[mine]
                if not np.ptp(y) > 0:  # constant, or NaN in it
                    continue
                y_ranks, best = _ranks(y), None
                for column in varying:
                    if column not in x_ranks:
                        x_ranks[column] = _ranks(x[column])
                    rho = spearman_rho(x_ranks[column], y_ranks)
                    if np.isfinite(rho) and (best is None or abs(rho) > abs(best[1])):
                        best = (column, rho)
                entry[f"mse_{a}"] = None if best is None else {"parameter": best[0], "rho": best[1]}
        out.append(entry)
    return out


def failure_reasons(rows) -> list[tuple[str, str, int]]:
    """(controller, status and reason, count) of every run that did not go to its end, most frequent
    first (``rows``: a list of row dicts or :class:`CampaignColumns`)."""
    columns = CampaignColumns.of(rows).columns
    counts: dict = {}
    for controller, status, why in zip(columns["controller"], columns["status"], columns["stop_reason"]):
        if status != "ok":
            reason = re.sub(r"t = [0-9.]+ s", "t = ... s", why or "")
            key = (controller, f"{status}: {reason}" if reason else status)
            counts[key] = counts.get(key, 0) + 1
    return sorted(((c, why, k) for (c, why), k in counts.items()), key=lambda e: (-e[2], e[0], e[1]))


def _tell(progress, label: str, done: int) -> None:
    """A phase of the export on the screen: ``progress(label, done, 1)``, 0 at its start and 1 at
    its end (nothing without ``progress``)."""
    if progress is not None:
        progress(label, done, 1)


@contextlib.contextmanager
def _said(progress, label: str):
    """:func:`_tell` before and after the block."""
    _tell(progress, label, 0)
    yield
    _tell(progress, label, 1)


def export_campaign(out, *, timings: dict | None = None, progress=None) -> list[str]:
    """Write the export of the campaign in ``out`` (see the module docstring); returns the files written.

    ``timings``, if given, receives the wall time (s) of each phase of the export, by name (the
    rows read, each file written, the summary): for the export's benchmark. ``progress``, if given,
    is called as ``progress(label, done, total)`` at the start and the end of each phase (the
    rows, the tables, the figures, the summary and the report).
    """
    out = Path(out).absolute()
    started = time.perf_counter()
    _tell(progress, "export: reading the rows", 0)
    with _phase(timings, "read rows"), CampaignStore(out / DATABASE) as store:
        record, runs = store.meta("campaign"), store.meta("runs")
        campaign = Campaign.from_record(record)
        stored = store.columns(campaign.names)
        shares = store.shares()
    clear_marker(out)
    base = Config.from_dict(campaign.document)
    n = campaign.n
    params = parameter_columns(campaign, n)
    columns = table_columns(campaign, n)
    with _phase(timings, "table"):
        table = flat_columns(stored, params)
        rows = CampaignColumns({**table, "params": stored["params"]})
    _tell(progress, "export: reading the rows", 1)
    with _said(progress, "export: runs.csv and runs.parquet"):
        with _phase(timings, "runs.csv"):
            files = [write_text(out / "runs.csv", csv_columns(table, columns))]
        with _phase(timings, "runs.parquet"):
            if write_parquet(out / "runs.parquet", table, columns):
                files.append(out / "runs.parquet")
    figures = {"fig_mse_ecdf.png": "Empirical CDF of the workspace MSE per axis over the runs of each controller "
                                   "(a curve that stops below 1: runs that did not go to their end).",
               "fig_rates.png": "Success rate (runs that went to their end) and funnel-exit rate of each "
                                "controller, with 95 % Wilson intervals."}
    if rows:
        jobs = [("fig_mse_ecdf.png", lambda: plot_mse_ecdf(rows, out / "fig_mse_ecdf.png")),
                ("fig_rates.png", lambda: plot_rates(rows, out / "fig_rates.png"))]
        against = MseAgainst(rows)  # one figure, drawn against each parameter in turn
        for dist in campaign.distributions:
            name = f"fig_mse_vs_{_slug(dist.key)}.png"
            unit = key_spec(dist.key).unit
            label = dist.key + (" (factor)" if dist.apply == "scale" else f" ({unit})" if unit else "") + (
                ", largest |.| over joints" if dist.joints else ", largest |.| over components" if dist.components
                else "")
            jobs.append((name, lambda key=dist.key, name=name, label=label: against.plot(key, out / name, label=label)))
            figures[name] = f"Workspace MSE against {label}; ticks at the bottom: runs that did not go to their end."
        with _said(progress, f"export: {len(jobs)} figures"):
            draw_figures(jobs, timings)
    else:
        figures = {}
    files += [out / f for f in figures]
    expected = runs * len(campaign.controllers)
    _tell(progress, "export: summary and report", 0)
    with _phase(timings, "summary: controllers"):
        per_controller = controller_summary(rows)
    with _phase(timings, "summary: failures"):
        failures = failure_reasons(rows)
    with _phase(timings, "summary: sensitivity"):
        drivers = sensitivity(rows, params)
    with _phase(timings, "summary.json"):
        summary = {
            "campaign": record, "runs": runs, "rows": len(rows), "expected_rows": expected,
            "complete": len(rows) == expected, "controllers": per_controller,
            "failures": [{"controller": c, "reason": why, "count": k} for c, why, k in failures],
            "sensitivity": drivers,
            "findings": [],
            "workers": _workers(shares), "versions": versions(),
            "columns": columns, "wall_time_s": {"export": time.perf_counter() - started},
        }
        summary["findings"] = findings(summary)
        files.append(write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n"))
    with _phase(timings, "config.toml"):
        merged = base.merged(n, campaign.names)
        merged["campaign"] = {"distributions": {d.key: d.to_table() for d in campaign.distributions},
                              **({"batch": campaign.batch} if campaign.batch is not None else {})}
        files.append(write_text(out / "config.toml", dumps(merged)))
    with _phase(timings, "report.html"):
        files.append(write_report(out / "report.html", title="Robustness campaign",
                                  subtitle=f"{len(rows)} of {expected} rows: {runs} sampled plants × "
                                           f"{len(campaign.controllers)} controllers, seed {campaign.seed}, "
                                           f"scenario {campaign.scenario}",
                                  sections=_sections(campaign, rows, summary, figures, out)))
    _tell(progress, "export: summary and report", 1)
    with _phase(timings, "marker"):
        if summary["complete"]:
            with contextlib.suppress(FileNotFoundError):
                (out / INCOMPLETE).unlink()
            mark_complete(out, kind="campaign", runs=runs, rows=len(rows))
        else:
            write_text(out / INCOMPLETE, json.dumps({"complete": False, "rows": len(rows), "expected_rows": expected,
                                                     "reason": "rows missing; continue with exosmc campaign --resume"},
                                                    indent=2) + "\n")
    return [str(Path(f).relative_to(out)) for f in files]


def findings(summary: dict) -> list[str]:
    """What the campaign's numbers say, worked out from them (nothing written in advance)."""
    entries, name = summary["controllers"], registry.display_name
    if not entries:
        return []
    out = []
    whole = [e for e in entries if e["ok"] == e["runs"]]
    worst = min(entries, key=lambda e: e["success_rate"])
    lo, hi = worst["success_interval"]
    if len(whole) == len(entries):
        out.append(f"Every run of every controller went to its end ({entries[0]['runs']} runs each).")
    else:
        out.append(f"Lowest success: {name(worst['controller'])}, {worst['ok']} of {worst['runs']} runs "
                   f"({100 * worst['success_rate']:.1f} %, 95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)"
                   + (f"; every run went to its end for {', '.join(name(e['controller']) for e in whole)}."
                      if whole else "."))
    for e in entries:
        if e["exit_rate"]:
            lo, hi = e["exit_interval"]
            out.append(f"{name(e['controller'])} left its funnel in {e['exits']} of {e['funnel_runs']} runs "
                       f"({100 * e['exit_rate']:.1f} %, {100 * lo:.1f}-{100 * hi:.1f} %).")
    for a in AXES:
        ranked = [e for e in entries if e[f"mse_{a}"]["q50"] is not None]
        if len(ranked) >= 2:
            ranked.sort(key=lambda e: e[f"mse_{a}"]["q50"])
            first, second = ranked[0], ranked[1]
            ratio = format_number(second[f"mse_{a}"]["q50"] / first[f"mse_{a}"]["q50"])
            survivors = (f" (over its {first['ok']} finished runs of {first['runs']}: the stopped ones are not in "
                         "it)" if first["ok"] < first["runs"] else "")
            out.append(f"Lowest median MSE {a.upper()}: {name(first['controller'])}, "
                       f"{format_number(first[f'mse_{a}']['q50'])} m^2, {ratio} times below the next "
                       f"({name(second['controller'])}){survivors}.")
    for e in summary["sensitivity"]:
        drivers: dict = {}
        for a in AXES:
            found = e[f"mse_{a}"]
            if found and abs(found["rho"]) >= 0.5:
                drivers.setdefault(found["parameter"], []).append(f"{a.upper()} {found['rho']:+.2f}")
        if drivers:
            out.append(f"{name(e['controller'])}'s error follows " + "; ".join(
                f"{p} (Spearman rho: {', '.join(axes)})" for p, axes in drivers.items()) + ".")
    return out


def _workers(shares: list[dict]) -> list[dict]:
    by: dict = {}
    for s in shares:
        entry = by.setdefault(s["worker"], {"worker": s["worker"], "shares": 0, "rows": 0, "wall_s": 0.0})
        entry["shares"] += 1
        entry["rows"] += s["rows"]
        entry["wall_s"] += s["wall"]
    return list(by.values())


def _interval(entry: dict, key: str) -> str:
    rate, (lo, hi) = entry[f"{key}_rate"], entry[f"{key}_interval"]
    return f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _sections(campaign: Campaign, rows: CampaignColumns, summary: dict, figures: dict, out: Path) -> list:
    sections = [Heading("What was run"), Paragraph(
        f"Each run draws a plant (and its sensors, drives and initial error) from the distributions below, "
        f"with its own seed from numpy.random.SeedSequence({campaign.seed}).spawn; every controller of a run "
        f"sees the same plant, noise and disturbance, with the gains of the configuration (config.toml), "
        f"never retuned. Success: the run went to its end (it neither diverged nor was stopped by the safety "
        f"monitor). Intervals are 95 % Wilson score intervals.")]
    sections.append(Table(caption="Sampled parameters", header=["key", "distribution", "parameters", "applied"],
                          rows=[[d.key, d.name, ", ".join(f"{k} {format_number(v)}" for k, v in d.to_table().items()
                                                            if k not in ("distribution", "apply", "joints",
                                                                         "components")),
                                 ("× the configured value" if d.apply == "scale" else "set")
                                 + (", one draw per joint" if d.joints else ", one draw per component"
                                    if d.components else "")] for d in campaign.distributions]))
    if rows:
        sections += [Heading("Findings"), BulletList(findings(summary)), Heading("Results per controller")]
        sections.append(Table(
            caption="Success and funnel exits over the runs; MSE quantiles over the runs that went to their end",
            header=["controller", "runs", "success", "funnel exits", *[f"MSE {a.upper()} median / 90 % (m^2)"
                                                                         for a in AXES]],
            rows=[[registry.display_name(e["controller"]), e["runs"], _interval(e, "success"),
                   "–" if e["exit_rate"] is None else _interval(e, "exit"),
                   *[" / ".join(format_number(e[f"mse_{a}"][q]) if e[f"mse_{a}"][q] is not None else "–"
                                for q in ("q50", "q90")) for a in AXES]] for e in summary["controllers"]]))
        if any(e[f"mse_{a}"] for e in summary["sensitivity"] for a in AXES):
            sections.append(Table(
                caption="What drives each controller's error: the sampled parameter whose draws rank-correlate "
                        "most with its MSE (Spearman's rho, over its finished runs)",
                header=["controller", *[f"MSE {a.upper()}" for a in AXES]],
                rows=[[registry.display_name(e["controller"]),
                       *["–" if e[f"mse_{a}"] is None else f"{e[f'mse_{a}']['parameter']} ({e[f'mse_{a}']['rho']:+.2f})"
                         for a in AXES]] for e in summary["sensitivity"]]))
        if summary["failures"]:
            sections.append(Table(caption="Runs that did not go to their end", header=["controller", "why", "runs"],
                                  rows=[[registry.display_name(f["controller"]), f["reason"], f["count"]]
                                        for f in summary["failures"]]))
        sections.append(Heading("Figures"))
        sections += [Figure(caption, out / name) for name, caption in figures.items()]
    sections += [Heading("Repeat a run"), Paragraph(
        "Every row of runs.csv can be run again alone, with the same numbers:"),
        Preformatted(f"exosmc campaign --only RUN --out {out.name}")]
    if not summary["complete"]:
        sections.insert(0, Paragraph(f"This campaign is not finished: {summary['rows']} of "
                                     f"{summary['expected_rows']} rows. Continue it with exosmc campaign --resume "
                                     f"--out {out.name}."))
    return sections
