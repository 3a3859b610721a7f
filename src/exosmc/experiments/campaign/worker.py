"""What a worker does with its share of a campaign: build each run's plant and components, run every
controller over the share's plants in one :func:`exosmc.simulate_batch`, and make the rows.

A worker keeps the campaign's robot and task (the inverse kinematics) once per process; only the
plant, the components and the initial error change from run to run. A run whose components have no
compiled kernels runs on the reference loop (``simulate_batch`` chooses per run).
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import time

import numpy as np

from exosmc.control import registry
from exosmc.experiments.campaign.definition import Campaign, run_seed
from exosmc.experiments.compare import compare_row
from exosmc.experiments.config import Config, Setup, build, build_plant
from exosmc.sim import simulate, simulate_batch
from exosmc.metrics import INTERACTION_COLUMNS, interaction_metrics, tracking_metrics
from exosmc.sim.loop import outcome, positions
from exosmc.sim.result import ERROR  # a run that raised: the message is its stop reason

#: Columns of a row, in order, before the sampled parameters (``params``).
ROW_COLUMNS = ("run", "controller", "seed", "status", "mse_x", "mse_y", "mse_z", "joint_rms_max", "joint_max",
               "torque_rms", "torque_peak", "chattering", "time_in_band", "funnel_exits", "stop_time",
               "stop_reason", *INTERACTION_COLUMNS)

_CACHE: dict = {}  # per process: the campaign and its base setup
_TASKS: dict = {}  # per process: the task of each robot and [task] table, so that its IK runs once


def prepared(record: dict) -> tuple[Campaign, Setup]:
    """The campaign of ``record`` and its base :class:`~exosmc.experiments.config.Setup` (robot,
    task, gains), built once per process; campaigns that differ in anything but their robot and
    task (the gains of a gain search's trials, say) share the task."""
    key = json.dumps(record, sort_keys=True)
    if key not in _CACHE:
        for ref in record["controllers"]:  # a worker loads controllers named by reference itself
            registry.controller_class(ref)
        campaign = Campaign.from_record(record)
        same_task = [setup for c, setup in _CACHE.values() if c.document == campaign.document
                     and c.controllers == campaign.controllers]
        if len(_CACHE) >= 4:
            _CACHE.clear()
        if same_task:
            _CACHE[key] = campaign, same_task[0]
        else:
            task_key = json.dumps([campaign.document.get("robot"), campaign.document.get("task")], sort_keys=True)
            setup = build(Config.from_dict(campaign.document), controllers=campaign.controllers,
                          task=_TASKS.get(task_key))
            _TASKS.setdefault(task_key, setup.task)
            if len(_TASKS) > 4:
                _TASKS.pop(next(iter(_TASKS)))
            _CACHE[key] = campaign, setup
    return _CACHE[key]


@dataclasses.dataclass
class Run:
    """Run ``run`` of a campaign as a worker needs it: its seed, draws, setup and components."""

    run: int
    seed: int
    draws: dict
    setup: Setup

    @classmethod
    def build(cls, campaign: Campaign, run: int, base: Setup) -> "Run":
        draws = campaign.draws(run)
        config = Config.from_dict(campaign.run_document(run, draws))
        plant = build_plant(config, base.robot)
        setup = Setup(config=config, robot=base.robot, plant=plant, task=base.task, sim=config.sim)
        return cls(run, run_seed(campaign.seed, run), draws, setup)

    def keywords(self) -> dict:
        """``simulate``'s component keywords and options for this run (a fresh sensor Generator each call)."""
        components = self.setup.components()
        rng = components.pop("rng", None)
        components["options"] = dataclasses.replace(self.setup.sim, on_divergence="return")
        return {"rng": rng, "components": components}


def row(run: Run, name: str, result=None, error: BaseException | None = None) -> dict:
    """The row of ``run`` under controller ``name`` from its whole Result (or the error it raised):
    its seed, status, stop reason, metrics (:func:`exosmc.experiments.compare.compare_row`: no MSE
    for a run that did not go to its end) and draws."""
    if error is not None:
        return _row(run, name, ERROR, f"{type(error).__name__}: {error}", 0, None)
    return _row(run, name, result.status, result.message, len(result.t), result.metrics)


def lane_row(run: Run, name: str, prepared_run, lane) -> dict:
    """The same row as :func:`row` gives from the Result, made from the run's lane (its record and
    final states) without a Result: only the arrays the row's metrics read
    (:func:`exosmc.metrics.tracking_metrics`, the same function Result.metrics calls), the
    end-effector path and the desired one (once per batch) among them."""
    end, _ = outcome(prepared_run, lane)

    def metrics() -> dict:
        upto = end.samples
        q, tau = lane.record[0][:upto], lane.record[5][:upto]
        x = prepared_run.plant.robot.end_effector_path(q)
        found = tracking_metrics(prepared_run.times[:upto], q - lane.reference[1][:upto], tau, x,
                                 positions(prepared_run)[:upto])
        session = lane.assembly.plant_session
        records = session.interaction() if callable(getattr(session, "interaction", None)) else {}
        return {**found, "controller": name, "status": end.status, "events": end.events, "stop_time": end.stop_time,
                "has_funnel": prepared_run.funnel is not None,
                "funnel_exits": int(end.counters.get("funnel_exits", 0) or 0),
                **interaction_metrics({k: v[:upto] for k, v in records.items()})}

    return _row(run, name, end.status, end.message, end.samples, metrics)


def _row(run: Run, name: str, status: str, message: str, samples: int, metrics) -> dict:
    head = {"run": run.run, "controller": name, "seed": run.seed}
    if status == ERROR or samples < 2:
        cells = {k: None for k in ROW_COLUMNS[3:]}
        if status == ERROR:  # where it raised is in the message, if anywhere
            cells.update(status=ERROR, stop_reason=message.splitlines()[0])
        else:
            cells.update(status=status, stop_time=0.0, stop_reason=f"{status} at t = 0: {message}".splitlines()[0])
        return {**head, **cells, "params": run.draws}
    cells = compare_row(metrics())
    if cells["status"] != "ok" and cells["stop_reason"] is None:
        cells["stop_reason"] = message.splitlines()[0] if message else cells["status"]
    return {**head, **{k: cells[k] for k in ROW_COLUMNS[3:]}, "params": run.draws}


def _run_all(runs: list[Run], ref: str) -> list[dict]:
    """Controller ``ref`` on every run, in one batch; if the batch raises, run by run, so that the
    run that raises is a row with its error and the others are kept."""
    name = registry.controller_class(ref).name
    base = runs[0].setup
    controller = base.controller(ref)
    keywords = [r.keywords() for r in runs]

    def lean(i, prepared_run, lane):  # the row as soon as the run's lanes end, without a Result
        return row(runs[i], name, lane) if prepared_run is None else lane_row(runs[i], name, prepared_run, lane)

    try:
        return simulate_batch([r.setup.plant for r in runs], controller, base.task, workers=1,
                              rngs=[k["rng"] for k in keywords], per_run=[k["components"] for k in keywords],
                              options=keywords[0]["components"]["options"], finish_run=lean, lean_record=True)
    except Exception:
        pass
    rows = []
    for r in runs:
        k = r.keywords()
        try:
            result = simulate(r.setup.plant, base.controller(ref), base.task, rng=k["rng"], **k["components"])
            rows.append(row(r, name, result))
        except Exception as error:  # noqa: BLE001 - the campaign goes on; the row says what happened
            rows.append(row(r, name, error=error))
    return rows


def rows_alone(campaign_record: dict, run: int) -> list[dict]:
    """Run ``run`` of a campaign by :func:`exosmc.simulate`, one controller at a time, each row made
    from the whole :class:`~exosmc.sim.Result` (``--only``: the check of the rows a campaign makes
    in lanes, without a Result)."""
    return results_alone(campaign_record, run)[0]


def results_alone(campaign_record: dict, run: int) -> tuple[list[dict], dict, Setup | None]:
    """:func:`rows_alone`'s rows, with each controller's Result by name and the run's setup (None,
    and no Results, when its plant cannot be built)."""
    campaign, base = prepared(campaign_record)
    try:
        built = Run.build(campaign, run, base)
    except Exception as error:  # noqa: BLE001 - a plant that cannot be built is a row per controller
        broken = Run(run, run_seed(campaign.seed, run), campaign.draws(run), None)
        return [row(broken, registry.controller_class(ref).name, error=error) for ref in campaign.controllers], {}, None
    rows, results = [], {}
    for ref in campaign.controllers:
        k = built.keywords()
        name = registry.controller_class(ref).name
        try:
            result = simulate(built.setup.plant, base.controller(ref), base.task, rng=k["rng"], **k["components"])
            rows.append(row(built, name, result))
            results[name] = result
        except Exception as error:  # noqa: BLE001 - the row says what happened
            rows.append(row(built, name, error=error))
    for r in rows:
        for key, value in r.items():
            if isinstance(value, (np.floating, np.integer)):
                r[key] = value.item()
    return rows, results, built.setup


def run_share(campaign_record: dict, share: list) -> dict:
    """Run a worker's share of a campaign.

    Parameters
    ----------
    campaign_record : dict
        :meth:`Campaign.record` (plain data, so that any executor can send it).
    share : list of (int, list of str)
        Each run and the controllers (references) still to run on it.

    Returns
    -------
    dict
        ``rows`` (one per (run, controller), see :data:`ROW_COLUMNS`), ``worker`` (host:pid) and
        ``wall`` (s).
    """
    started = time.perf_counter()
    campaign, base = prepared(campaign_record)
    runs, rows = {}, []
    for run, refs in share:
        try:
            runs[run] = Run.build(campaign, run, base)
        except Exception as error:  # noqa: BLE001 - a plant that cannot be built is a row per controller
            broken = Run(run, run_seed(campaign.seed, run), campaign.draws(run), None)
            rows += [row(broken, registry.controller_class(ref).name, error=error) for ref in refs]
    for ref in campaign.controllers:
        mine = [runs[run] for run, refs in share if ref in refs and run in runs]
        if mine:
            rows += _run_all(mine, ref)
    order = {ref: i for i, ref in enumerate(campaign.names)}
    rows.sort(key=lambda r: (r["run"], order[r["controller"]]))
    for r in rows:
        for key, value in r.items():
            if isinstance(value, (np.floating, np.integer)):
                r[key] = value.item()
    return {"rows": rows, "worker": f"{socket.gethostname()}:{os.getpid()}", "wall": time.perf_counter() - started}
