"""A finished search's results, read back from its studies and stores: ``trials.csv`` (every
trial, its values, objectives and success interval), ``pareto.csv`` (each controller's
non-dominated trials on the searched objectives), ``validation.csv`` (trial 0 and the Pareto trials
on the held-out runs, beside their search figures), ``best.toml`` (the recommended point of each
controller, by :data:`RULE`: on the held-out runs when there are any, else on the search's) and
``summary.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from exosmc.experiments.campaign.store import DATABASE, DEFINED, CampaignStore, inspect
from exosmc.experiments.compare import csv_table
from exosmc.experiments.toml_writer import dumps
from exosmc.experiments.tune.definition import Tune
from exosmc.experiments.tune.objectives import OBJECTIVES, SEARCHED, objectives
from exosmc.experiments.tune.report import importance, write_report_files
from exosmc.experiments.tune.storage import JUDGED, MAX_VALIDATED, VALIDATION, open_storage, optuna_module
from exosmc.files import write_text

#: The columns of trials.csv and pareto.csv before the controller's parameters.
COLUMNS = ("controller", "trial", "state", *OBJECTIVES, "runs", "finished", "success_low", "success_high", "refused")
#: What validation.csv has of the held-out runs (``held_out_<key>``), beside the search's columns.
VALIDATED = (*OBJECTIVES, "runs", "finished", "success_low", "success_high")
#: The rule that picks the recommended point, in words (summary.json and the report say it).
RULE = ("the highest Wilson lower bound of the success rate (95 %), then the lowest 90 % workspace MSE, then the "
        "lowest 90 % chattering index, then the earliest trial")


def trial_rows(tune: Tune, storage_url: str) -> dict:
    """{controller name: [row]}: every complete trial of each study, in trial order; each row the
    trial's :data:`COLUMNS` and its parameters by name."""
    optuna = optuna_module()
    out = {}
    storage = open_storage(storage_url)
    for name in tune.names:
        study = optuna.load_study(study_name=name, storage=storage)
        rows = []
        for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
            found = trial.user_attrs[JUDGED]
            rows.append({"controller": name, "trial": trial.number, "state": "complete",
                         **{k: found.get(k) for k in COLUMNS[3:]}, **trial.params})
        out[name] = rows
    return out


def pareto(rows: list[dict]) -> list[dict]:
    """The rows no other row dominates on :data:`~exosmc.experiments.tune.objectives.SEARCHED`
    (no worse on each, better on one), in trial order."""
    def dominates(a, b):
        return all(a[k] <= b[k] for k in SEARCHED) and any(a[k] < b[k] for k in SEARCHED)

    return [r for r in rows if not any(dominates(o, r) for o in rows if o is not r)]


def _rule(row: dict) -> tuple:
    return -row["success_low"], row["mse90"], row["chattering90"], row["trial"]


def _held_out_rule(row: dict) -> tuple:
    """:data:`RULE` on a validated row's held-out figures (a refused point's missing ones last)."""
    worst = float("inf")
    return _rule({"success_low": row["held_out_success_low"], "trial": row["trial"],
                  "mse90": worst if row["held_out_mse90"] is None else row["held_out_mse90"],
                  "chattering90": worst if row["held_out_chattering90"] is None else row["held_out_chattering90"]})


def recommended(rows: list[dict]) -> dict:
    """The row :data:`RULE` picks."""
    return min(rows, key=_rule)


def candidates(rows: list[dict]) -> list[dict]:
    """Of one controller's trial rows (:func:`trial_rows`), those validated on the held-out runs:
    trial 0, then the Pareto trials in :data:`RULE`'s order, at most
    :data:`~exosmc.experiments.tune.storage.MAX_VALIDATED` of them."""
    front = sorted((r for r in pareto(rows) if r["trial"] != 0), key=_rule)[:MAX_VALIDATED]
    return [r for r in rows if r["trial"] == 0] + front


def validation_rows(out: Path, by_controller: dict) -> dict:
    """{controller name: [row]}: each validated trial's search row (of ``by_controller``, as
    :func:`trial_rows` gives) with its held-out objectives beside (``held_out_<objective>``), read
    from its store."""
    found = {}
    for name, trials in by_controller.items():
        rows = []
        for row in candidates(trials):
            path = out / VALIDATION / name / f"{row['trial']:05d}" / DATABASE
            if inspect(path) == DEFINED:
                with CampaignStore(path) as store:
                    judged = {**objectives(store.rows()), "refused": None}
            else:  # the law refused the point on the held-out population: every run failed
                judged = {**{k: None for k in VALIDATED}, "failure_rate": 1.0, "success_low": 0.0,
                          "refused": row["refused"] or "refused"}
            rows.append({**row, **{f"held_out_{k}": judged.get(k) for k in VALIDATED}})
        found[name] = rows
    return found


def best_document(tune: Tune, picks: dict) -> dict:
    """``best.toml``'s content: ``[controller.NAME]`` with each recommended point's gains (every
    gain of the law, the searched ones as found); a searched device key (``[sensors]``) only when
    one controller was searched, as it applies to every controller."""
    document: dict = {}
    for ref, name in zip(tune.campaign.controllers, tune.names):
        space = tune.space(ref)
        point = {p.name: picks[name][p.name] for p in space.parameters}
        laid = space.document(tune.campaign.document, point)
        document.setdefault("controller", {})[name] = laid["controller"][name]
        if len(tune.names) == 1:
            for p in space.parameters:
                if p.joints is None:
                    table, field = p.key.split(".")
                    document.setdefault(table, {})[field] = laid[table][field]
    return document


def write_results(out: Path, tune: Tune, storage_url: str, held_out: int = 0) -> list[Path]:
    """Write trials.csv, pareto.csv, validation.csv (with held-out runs), best.toml and
    summary.json into ``out``; returns their paths."""
    by_controller = trial_rows(tune, storage_url)
    names = [p.name for ref in tune.campaign.controllers for p in tune.space(ref).parameters]
    columns = (*COLUMNS, *dict.fromkeys(names))
    every = [{**{k: None for k in columns}, **r} for rows in by_controller.values() for r in rows]
    fronts = {name: pareto(rows) for name, rows in by_controller.items()}
    front = [{**{k: None for k in columns}, **r} for rows in fronts.values() for r in rows]
    validated = validation_rows(out, by_controller) if held_out else {}
    if held_out:  # the rule on the held-out runs' figures
        picks = {name: min(rows, key=_held_out_rule) for name, rows in validated.items()}
    else:
        picks = {name: recommended(rows) for name, rows in by_controller.items()}
    best = best_document(tune, picks)
    judged = f"{held_out} held-out runs" if held_out else f"the search's {tune.runs} runs"
    header = (f"# exosmc tune: the recommended gains ({RULE}, on {judged}) of the '{tune.campaign.scenario}' "
              f"population, seed {tune.campaign.seed}\n# load with --config in simulate, compare, paper or campaign\n")
    summary = {"seed": tune.campaign.seed, "scenario": tune.campaign.scenario, "runs": tune.runs,
               "held_out_runs": held_out, "sampler": tune.sampler, "rule": RULE, "recommended_on": judged,
               "objectives": list(OBJECTIVES), "searched": list(SEARCHED),
               "controllers": {name: {"space": tune.space(ref).describe(), "trials": len(by_controller[name]),
                                      "defaults": next((r for r in by_controller[name] if r["trial"] == 0), None),
                                      "recommended": picks[name],
                                      "pareto": [r["trial"] for r in fronts[name]],
                                      "validated": [r["trial"] for r in validated.get(name, [])],
                                      "importance": importance(by_controller[name],
                                                               [p.name for p in tune.space(ref).parameters])}
                               for ref, name in zip(tune.campaign.controllers, tune.names)}}
    files = [write_text(out / "trials.csv", csv_table(every, columns)),
             write_text(out / "pareto.csv", csv_table(front, columns))]
    if held_out:
        held = (*COLUMNS, *(f"held_out_{k}" for k in VALIDATED), *dict.fromkeys(names))
        rows = [{**{k: None for k in held}, **r} for rs in validated.values() for r in rs]
        files.append(write_text(out / "validation.csv", csv_table(rows, held)))
    files += [write_text(out / "best.toml", header + dumps(best).lstrip("\n")),
              write_text(out / "summary.json", json.dumps(summary, indent=1, default=float) + "\n")]
    return files + write_report_files(out, tune, by_controller, fronts, validated, picks, RULE, held_out)
