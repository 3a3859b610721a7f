"""``exosmc sweep``: each controller's workspace MSE against the uncertainty scale and the sampling
time, to show where each holds and where it fails (funnel exits, divergence)."""

from __future__ import annotations

import csv
import io
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from exosmc.control import registry
from exosmc.experiments.config import Config, build
from exosmc.experiments.paper_reference import PAPER_CONTROLLERS, paper_levels
from exosmc.experiments.runs import run_batch, run_controller
from exosmc.experiments.toml_writer import dumps
from exosmc.files import ResultDirectory, write_text
from exosmc.interrupts import stop_pool, wait_any, worker_started
from exosmc.sim.result import DIVERGED

DEFAULT_SCALES = (0.0, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0)
DEFAULT_DTS = (0.25e-3, 0.5e-3, 1e-3, 2e-3, 4e-3, 8e-3, 16e-3)  # beyond 4 ms: where it breaks
CONTROLLERS = PAPER_CONTROLLERS
COLUMNS = ("controller", "scale", "dt", "mse_x", "mse_y", "mse_z", "joint_max", "funnel_exits", "diverged",
           "diverged_at", "wall_s", "status", "stop_time")

_SETUPS: dict = {}  # per process: setups by (config, scale), so each task's IK runs once


def _setup(config: Config, scale: float, controllers):
    key = (repr(config), scale)
    if key not in _SETUPS:
        _SETUPS[key] = build(config.replace(scale=scale), controllers=controllers)
    return _SETUPS[key]


def _row(job: dict, scale: float, dt: float, result, wall: float) -> dict:
    """A point's row: a run that diverged or that the safety monitor stopped has no MSE (its first
    part's, or the hold's after the stop, would mislead); ``status`` says which, ``stop_time`` when."""
    stopped = result.status != "ok"
    diverged = result.status == DIVERGED
    m = result.metrics() if len(result.t) > 1 else {"mse_x": np.nan, "mse_y": np.nan, "mse_z": np.nan,
                                                     "joint_max": [np.nan], "funnel_exits": 0}
    return {
        "controller": registry.controller_class(job["controller"]).name, "scale": scale, "dt": dt,
        **{f"mse_{a}": np.nan if stopped else m[f"mse_{a}"] for a in "xyz"},
        "joint_max": float(np.max(m["joint_max"])), "funnel_exits": m["funnel_exits"],
        "diverged": diverged,
        "diverged_at": result.stop_time if diverged else None,
        "wall_s": wall,
        "status": result.status,
        "stop_time": result.stop_time if stopped else None,
    }


def _overrides(job: dict) -> dict:
    overrides = {"dt": job["dt"]}
    if job["duration"] is not None:
        overrides["duration"] = job["duration"]
    return overrides


def run_point(job: dict) -> list[dict]:
    """One sweep point: ``job`` has config, scale, dt, controller, controllers, duration."""
    started = time.perf_counter()
    for ref in job["controllers"]:  # a worker process loads controllers named by reference itself
        registry.controller_class(ref)
    setup = _setup(job["config"], job["scale"], job["controllers"])
    result = run_controller(setup, job["controller"], **_overrides(job))
    return [_row(job, job["scale"], job["dt"], result, time.perf_counter() - started)]


def run_scales(job: dict) -> list[dict]:
    """One controller at every scale of ``job["scales"]`` in one :func:`exosmc.simulate_batch`
    (the plants differ in size only; the task and the controller are shared); ``wall_s`` of a row is
    the batch's time per run."""
    started = time.perf_counter()
    for ref in job["controllers"]:
        registry.controller_class(ref)
    setup = _setup(job["config"], 1.0, job["controllers"])
    plants = [setup.plant if scale == 1.0 else setup.plant_at(scale) for scale in job["scales"]]
    # one thread: the sweep's processes already use the cores
    results = run_batch(setup, job["controller"], plants, workers=1, **_overrides(job))
    wall = (time.perf_counter() - started) / len(plants)
    return [_row(job, scale, job["dt"], result, wall) for scale, result in zip(job["scales"], results)]


def _write_csv(path: Path, rows: list[dict]) -> None:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row[k] is None else row[k]) for k in COLUMNS})
    write_text(path, text.getvalue())


def _in_order(pool, work, batch):
    """``map(work, batch)``, on ``pool`` when there is one, each wait a safe point for a flagged
    Ctrl-C (``pool.map`` would block until the point it waits for is done)."""
    if pool is None:
        yield from map(work, batch)  # each point's run has safe points of its own
        return
    futures = [pool.submit(work, item) for item in batch]
    for future in futures:
        wait_any([future])
        yield future.result()


def run_sweep(config: Config, out_dir, *, scales=DEFAULT_SCALES, dts=DEFAULT_DTS, duration: float | None = None,
              workers: int = 2, progress=None, controllers=CONTROLLERS) -> dict:
    """Run both sweeps and write ``sweep_scale.csv``, ``sweep_dt.csv``, ``fig_sweep_scale.png``,
    ``fig_sweep_dt.png``, ``config.toml`` (the configuration at scale 1) and ``sweep_settings.toml``
    into ``out_dir``.

    Parameters
    ----------
    config : Config
        The configuration at scale 1 (see :mod:`exosmc.experiments.config`).
    scales : sequence of float
        Multipliers of the scenario's uncertainty (parameter error, wearer, friction, tau_p), each in [0, 3].
    dts : sequence of float
        Sampling times, s, each in (0, 0.05]; run at scale 1.
    workers : int
        Processes (1: in this process).
    progress : callable or None
        ``progress(label, done, total)`` after each point.
    controllers : sequence of str
        Names or ``file.py:Class`` references (default: the paper's two).

    Returns
    -------
    dict
        ``{"scale": rows, "dt": rows}``.
    """
    controllers = list(controllers)
    base = build(config, controllers=controllers)
    dt0 = base.sim.dt
    common = {"config": config, "duration": duration, "controllers": controllers}
    if not len(scales) or not len(dts):
        raise ValueError("run_sweep needs at least one scale and one sampling time")
    # the scale sweep: one batch of plants per controller; the dt sweep: one run per point
    jobs = {
        "scale": (run_scales, [{**common, "scales": [float(k) for k in scales], "dt": dt0, "controller": c}
                               for c in controllers]),
        "dt": (run_point, [{**common, "scale": 1.0, "dt": float(dt), "controller": c}
                           for dt in dts for c in controllers]),
    }
    totals = {"scale": len(scales) * len(controllers), "dt": len(dts) * len(controllers)}
    rows: dict[str, list] = {kind: [] for kind in jobs}
    with ResultDirectory(out_dir, kind="sweep") as out:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=worker_started) if workers > 1 else None
        try:
            for kind, (work, batch) in jobs.items():
                for done_rows in _in_order(pool, work, batch):
                    rows[kind].extend(done_rows)
                    if progress is not None:
                        progress(f"sweep {kind}", len(rows[kind]), totals[kind])
        except BaseException:
            if pool is not None:
                stop_pool(pool)
                pool = None
            for kind in jobs:  # every finished point is kept (in <out>.incomplete)
                _write_csv(out / f"sweep_{kind}.csv", rows[kind])
            raise
        finally:
            if pool is not None:
                pool.shutdown()
        _write_outputs(out, rows, base, scales, dts, controllers, duration)
    return rows


def _write_outputs(out: Path, rows: dict, base, scales, dts, controllers, duration) -> None:
    from exosmc.plots import plot_sweep

    _write_csv(out / "sweep_scale.csv", rows["scale"])
    _write_csv(out / "sweep_dt.csv", rows["dt"])
    paper = paper_levels()
    plot_sweep(rows["scale"], out / "fig_sweep_scale.png", "scale", "uncertainty scale (-)",
               references=paper)
    dt_rows = [{**r, "dt_ms": r["dt"] * 1e3} for r in rows["dt"]]
    plot_sweep(dt_rows, out / "fig_sweep_dt.png", "dt_ms", "sampling time (ms)", references=paper)
    write_text(out / "config.toml", dumps(base.merged))
    write_text(out / "sweep_settings.toml", dumps({"sweep": {
        "scales": [float(k) for k in scales], "dts": [float(d) for d in dts],
        "controllers": [registry.controller_class(c).name for c in controllers],
        "duration": duration if duration is not None else base.task.duration}}))

