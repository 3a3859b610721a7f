"""A search's figures (``fig_pareto.png``, ``fig_history.png``, ``fig_importance.png``) and its
self-contained ``report.html``: per controller, the defaults against the recommended point (on the
held-out runs when there are any), the Pareto trials, and which parameters go with each objective.

Importance is Spearman's rank correlation between a parameter and an objective over the trials:
model-free and monotone-invariant (a log-scaled gain has the same rho as its log), it says which
knobs move an objective, not by how much or with what interactions.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from exosmc.experiments.tune.objectives import SEARCHED
from exosmc.plots.tune import history_figure, importance_figure, pareto_figure
from exosmc.report import Figure, Heading, Paragraph, Table, write_report


def importance(rows: list[dict], parameters: list[str]) -> dict:
    """{parameter: {objective: Spearman rho over the trials, or None where either is constant}}."""
    table = {}
    for name in parameters:
        values = np.array([r[name] for r in rows], dtype=float)
        table[name] = {}
        for objective in SEARCHED:
            target = np.array([r[objective] for r in rows], dtype=float)
            rho = None
            if len(rows) > 2 and np.ptp(values) > 0 and np.ptp(target) > 0:
                rho = float(spearmanr(values, target).statistic)
                rho = rho if math.isfinite(rho) else None
            table[name][objective] = rho
    return table


def _percent(value) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


def _line(label: str, row: dict, prefix: str = "") -> list:
    return [label, row["trial"], _percent(1 - row[prefix + "failure_rate"]),
            f"[{_percent(row[prefix + 'success_low'])}, {_percent(row[prefix + 'success_high'])}]",
            row[prefix + "mse90"], row[prefix + "chattering90"], row[prefix + "torque_peak"]]


def write_report_files(out: Path, tune, by_controller: dict, fronts: dict, validated: dict, picks: dict,
                       rule: str, held_out: int) -> list[Path]:
    """The three figures and report.html in ``out``; returns their paths."""
    spaces = {name: [p.name for p in tune.space(ref).parameters] for ref, name in zip(tune.campaign.controllers,
                                                                                       tune.names)}
    importances = {name: importance(rows, spaces[name]) for name, rows in by_controller.items()}  # as in summary.json
    figures = [out / "fig_pareto.png", out / "fig_history.png", out / "fig_importance.png"]
    pareto_figure(by_controller, fronts, figures[0])
    history_figure(by_controller, figures[1])
    importance_figure(importances, figures[2])
    judged = f"{held_out} held-out runs (seeds the search never saw)" if held_out else f"the search's {tune.runs} runs"
    sections = [Paragraph(
        f"{len(next(iter(by_controller.values())))} trials a controller, each judged on the same {tune.runs} runs of "
        f"the '{tune.campaign.scenario}' population (campaign seed {tune.campaign.seed}; common random numbers), "
        f"sampler {tune.sampler}. Objectives, all minimised: the failure rate (diverged, stopped by the scenario's "
        "safety monitor, funnel exits included, or a component that raised), the 90 % workspace MSE and the 90 % "
        "chattering index, a run that did not finish counting as its penalty. The recommended point: "
        f"{rule}, on {judged}.")]
    header = ["", "trial", "finished", "95 % Wilson", "90 % MSE (m^2)", "90 % chattering (N m/s)", "peak (N m)"]
    for name, rows in by_controller.items():
        sections.append(Heading(name))
        lines = []
        defaults = next((r for r in rows if r["trial"] == 0), None)
        prefix = "held_out_" if held_out else ""
        source = {r["trial"]: r for r in validated.get(name, rows)}
        if defaults is not None:
            lines.append(_line("defaults", source.get(0, defaults), prefix if 0 in source and held_out else ""))
        lines.append(_line("recommended", picks[name], prefix))
        sections.append(Table(f"{name}: the defaults and the recommended point on {judged}", header, lines))
        front = [_line("Pareto", r) for r in fronts[name]]
        sections.append(Table(f"{name}: the Pareto trials on the search's runs", header, front))
    sections += [Figure("Failure rate against 90 % MSE, every trial (ringed: Pareto; star: the defaults)", figures[0]),
                 Figure("The objectives trial by trial, and the best so far", figures[1]),
                 Figure("Which parameters go with each objective (|Spearman rho| over the trials)", figures[2])]
    page = write_report(out / "report.html", title="Gain search", sections=sections,
                        subtitle=f"{', '.join(tune.names)} on the '{tune.campaign.scenario}' population")
    return [*figures, page]
