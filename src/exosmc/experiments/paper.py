"""``exosmc paper``: the paper's experiment (Section IV) reproduced, with Table II, Figures 2-5,
a summary and a self-contained report."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from exosmc.control import registry, stability_condition
from exosmc.experiments.paper_reference import (AXES, PAPER_CONTROLLERS, PAPER_TABLE_II, paper_levels, ratios,
                                                table2_csv, table2_markdown)
from exosmc.experiments.animate import write_report_page
from exosmc.experiments.paper_report import write_paper_report
from exosmc.experiments.runs import run_controller
from exosmc.files import ResultDirectory, write_text
from exosmc.experiments.toml_writer import dumps
from exosmc.experiments.summary import run_facts, write_summary
from exosmc.plots import fig2_workspace, fig3_joints, fig4_errors, fig5_torques
from exosmc.plots.parallel import draw_figures
from exosmc.sim.result import DIVERGED, ERROR, PROTECTIVE_STOP

__all__ = ["AXES", "PAPER_CONTROLLERS", "PAPER_TABLE_II", "measured_uncertainty", "paper_controllers", "run_paper"]


def measured_uncertainty(setup, result) -> np.ndarray:
    """The lumped uncertainty N (spec eq. 2) the controller met along ``result``, (m, n) rad/s^2."""
    plant, robot = setup.plant, setup.robot
    return np.array([plant.lumped_uncertainty(robot, t, q, dq, tau)
                     for t, q, dq, tau in zip(result.t, result.q, result.dq, result.tau)])


def paper_controllers(extra=()) -> list[str]:
    """The paper's two controllers, then each of ``extra`` (names or ``file.py:Class``) not among them."""
    return list(dict.fromkeys([*PAPER_CONTROLLERS, *extra]))


def run_paper(setup, out_dir, progress=None, controllers=()) -> dict:
    """Run the paper's controllers (and ``controllers``) on ``setup`` and write every output.

    Parameters
    ----------
    setup : exosmc.experiments.config.Setup
    out_dir : path
    progress : callable or None
        ``progress(label, done, total)`` while simulating.
    controllers : sequence of str
        Controllers run besides the paper's two (names or ``file.py:Class``); they appear in the
        figures and the claims table, Table II keeps the paper's two rows.

    Returns
    -------
    dict
        The summary (also written as ``summary.json``), with ``files`` listing what was written.

    Notes
    -----
    ``out_dir`` is claimed for the run (:class:`exosmc.files.ResultDirectory`): everything is
    written to a fresh staging directory that replaces ``out_dir`` only when complete, with
    ``COMPLETE.json`` last. An interrupted run keeps its finished runs in ``<out_dir>.incomplete``.
    """
    with ResultDirectory(out_dir, kind="paper", seed=setup.seed) as staging:
        return _write_paper(setup, staging, progress, controllers)


def _write_paper(setup, out: Path, progress, controllers) -> dict:
    started = time.perf_counter()
    results = {}
    for ref in paper_controllers(controllers):
        name = registry.controller_class(ref).name
        callback = None if progress is None else (lambda done, total, name=name: progress(name, done, total))
        results[name] = run_controller(setup, ref, progress=callback)
    metrics = {name: result.metrics() for name, result in results.items()}
    sim_wall = time.perf_counter() - started

    write_text(out / "table2.csv", table2_csv(metrics))
    write_text(out / "table2.md", table2_markdown(metrics))
    figures = {  # in an order that halves the drawing between two processes alike (fig 4 is the dearest)
        "fig4_errors.png": fig4_errors,
        "fig3_joints.png": fig3_joints,
        "fig2_workspace.png": fig2_workspace,
        "fig5_torques.png": fig5_torques,
    }
    say = progress if progress is not None else (lambda label, done, total: None)
    ppf = results[PAPER_CONTROLLERS[0]]

    def alongside():  # while the second process draws: the 3-D page, the uncertainty met
        say("3-D viewer", 0, 1)
        write_report_page(setup, results, out, title="exosmc paper: the runs in 3-D")
        say("3-D viewer", 1, 1)
        return measured_uncertainty(setup, ppf)

    # the runs' files (about 0.15 s a run, most of it timeseries.csv) are written beside the figures
    jobs = [*((name, lambda make=make, name=name: make(results, out / name)) for name, make in figures.items()),
            *((f"runs/{name}", lambda r=r, name=name: r.save(out / "runs" / name)) for name, r in results.items())]
    say("figures and run files", 0, len(jobs))
    N = draw_figures(jobs, alongside=alongside)
    say("figures and run files", len(jobs), len(jobs))

    n_bar = np.abs(N).max(axis=0)
    beta_4 = np.asarray(ppf.info.gains["beta_4"])
    condition = stability_condition(ppf.t, ppf.signals["r"], ppf.signals["phi"], n_bar, beta_4)
    stability = {
        "n_bar_measured": n_bar.tolist(),
        "beta_4": ppf.info.gains["beta_4"],
        "required_beta_4": condition["required_beta_4"].tolist(),
        "fraction_of_samples_held": condition["fraction_held"].tolist(),
        "max_n_bar_covered": condition["max_n_bar_covered"].tolist(),
    }
    write_text(out / "config.toml", dumps(setup.merged))
    summary = {
        "controllers": {name: {"metrics": metrics[name], "status": r.status,
                               "diverged": r.message if r.status == DIVERGED else None,
                               "protective_stop": r.message if r.status == PROTECTIVE_STOP else None,
                               "error": r.message if r.status == ERROR else None}
                        for name, r in results.items()},
        "paper_table_ii": paper_levels(),
        "ratio_conventional_over_proposed": ratios(metrics)["ours"],
        "stability_condition_26": stability,
        **run_facts(setup, results, setup.merged, sim_wall),
    }
    say("report", 0, 1)
    write_paper_report(out / "report.html", setup, summary, metrics, out)
    say("report", 1, 1)
    return write_summary(out, summary, started)
