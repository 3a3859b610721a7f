"""Run (or resume) a gain search: per controller, an Optuna study of trials, each judged on the
same campaign runs.

A search directory holds ``tune.json`` (the definition and the number of trials), ``study.sqlite``
(the Optuna studies, one per controller, in Optuna's RDB storage), ``trials/<controller>/<trial>/``
(each trial's rows, a campaign store: ``exosmc campaign --export`` and ``--only`` work on it), and,
once every trial is in, the results (:mod:`exosmc.experiments.tune.results`) and ``COMPLETE.json``.

Trial 0 of every controller is the configuration's own gains. The sampler that proposes trial t is
made afresh with the seed :func:`~exosmc.experiments.tune.definition.sampler_seed` of t, from the
study as stored: with one worker, a resumed search proposes the trials an uninterrupted one would.
A trial interrupted while its runs were going is finished on resume from its stored rows (none run
twice); one interrupted while its values were being drawn (a few milliseconds) is marked failed and
drawn again, and the trials after it then differ from an uninterrupted search's.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from pathlib import Path

from exosmc.experiments.campaign.executors import open_executor
from exosmc.experiments.campaign.run import claimed, open_campaign, run_missing
from exosmc.experiments.campaign.sources import changes, digests
from exosmc.experiments.campaign.store import DEFINED, inspect
from exosmc.experiments.campaign.store import DATABASE as TRIAL_DATABASE
from exosmc.experiments.campaign.worker import prepared
from exosmc.experiments.config import ConfigError
from exosmc.experiments.tune.definition import MAX_RUNS, MAX_TRIALS, Tune, sampler_seed
from exosmc.experiments.tune.objectives import CHATTERING_PENALTY, MSE_PENALTY, OBJECTIVES, SEARCHED, objectives
from exosmc.experiments.tune.results import candidates, trial_rows, write_results
from exosmc.experiments.tune.storage import (DEFINITION, JUDGED, STUDY, TRIALS, VALIDATION, TuneError, open_storage,
                                             optuna_module)
from exosmc.files import INCOMPLETE, OutputRefused, clear_marker, mark_complete, write_text
from exosmc.interrupts import checkpoint
from exosmc.metrics import wilson_interval




def directions(tune: Tune) -> list[str]:
    """What each study minimises: NSGA-II the three searched objectives; TPE the MSE and the
    chattering, the failure rate a constraint."""
    return ["minimize"] * (len(SEARCHED) if tune.sampler == "nsga2" else len(SEARCHED) - 1)


def values_of(found: dict, tune: Tune) -> list[float]:
    return [found[k] for k in (SEARCHED if tune.sampler == "nsga2" else SEARCHED[1:])]


def make_sampler(tune: Tune, name: str, trial: int, trials: int):
    """The sampler that proposes trial ``trial`` of ``name``'s study, seeded for it alone."""
    optuna = optuna_module()
    seed = sampler_seed(tune.campaign.seed, name, trial)
    if tune.sampler == "tpe":
        limit = tune.max_failure
        with warnings.catch_warnings():  # Optuna 5 deprecates it for Trial.set_constraint, which 4 lacks (both kept)
            warnings.filterwarnings("ignore", message=".*constraints_func.*", category=FutureWarning)
            return optuna.samplers.TPESampler(seed=seed, constraints_func=lambda t: [
                t.user_attrs[JUDGED]["failure_rate"] - limit])
    # a population of a tenth of the budget (4 .. 50): generations to learn from in a short search
    return optuna.samplers.NSGAIISampler(seed=seed, population_size=max(4, min(50, trials // 10)))


def _open(out: Path, tune: Tune | None, trials: int | None, held_out: int | None,
          resume: bool) -> tuple[Tune, int, int]:
    """The search of ``out`` as (definition, trials, held-out runs): a new one stored in
    ``tune.json``, or the stored one (which ``trials`` and ``held_out`` may grow, not change)."""
    path = out / DEFINITION
    if trials is not None and not 1 <= trials <= MAX_TRIALS:
        raise TuneError(f"--trials: {trials} is out of range; allowed: [1, {MAX_TRIALS}]")
    if held_out is not None and not 0 <= held_out <= MAX_RUNS:
        raise TuneError(f"--validate: {held_out} is out of range; allowed: [0, {MAX_RUNS}]")
    if not resume:
        if path.exists():
            raise TuneError(f"--out {out}: holds a search already; continue it with --resume, or choose another --out")
        if out.exists() and any(out.iterdir()):
            raise OutputRefused(f"{out}: exists and is not a tune directory; choose another --out")
        if tune is None or trials is None:
            raise TuneError("a new search needs --trials and --runs")
        stored = {"definition": tune.record(), "trials": trials, "validate": held_out or 0,
                  "sources": digests(tune.campaign.record())}
        out.mkdir(parents=True, exist_ok=True)
        write_text(path, json.dumps(stored, indent=1) + "\n")
        return tune, trials, held_out or 0
    if not path.exists():
        raise TuneError(f"--resume: {out} holds no search ({DEFINITION} is missing); start it without --resume")
    stored = json.loads(path.read_text())
    kept = Tune.from_record(stored["definition"])
    if tune is not None and tune.identity() != kept.identity():
        raise TuneError(f"--resume: {out} holds another search; resume without its options, or choose another --out")
    changed = changes(stored.get("sources", {}), digests(kept.campaign.record()))
    if changed:  # the trials to come would be judged by other code than the stored ones
        raise TuneError(f"--resume: {'; '.join(changed)} since the search started (SHA-256): its new trials would mix "
                        "versions with the stored ones; restore it, or start a new search")
    grown = dict(stored)
    for key, asked, flag in (("trials", trials, "--trials"), ("validate", held_out, "--validate")):
        if asked is not None and asked < stored[key]:
            raise TuneError(f"{flag}: {asked} is fewer than the search's {stored[key]}; allowed: >= {stored[key]}")
        grown[key] = max(stored[key], asked or 0)
    if grown != stored:
        write_text(path, json.dumps(grown, indent=1) + "\n")
    return kept, grown["trials"], grown["validate"]


def evaluate(tune: Tune, ref: str, point: dict, directory: Path, executor, slots: int, held_out: int = 0) -> dict:
    """``ref`` at ``point`` on the search's runs (or, ``held_out`` > 0, on that many runs of the
    held-out population): its runs (those not yet stored in ``directory``) and its objectives; a
    point the law refuses (a funnel the initial error leaves, say) fails every run, with the reason."""
    runs = held_out or tune.runs
    try:
        campaign = tune.trial_campaign(ref, point, held_out=bool(held_out))
    except ConfigError as error:
        return {"failure_rate": 1.0, "mse90": MSE_PENALTY, "chattering90": CHATTERING_PENALTY, "torque_peak": None,
                "mse_finished": None, "chattering_finished": None, "runs": runs, "finished": 0, "success_low": 0.0, "success_high": wilson_interval(0, runs)[1],
                "refused": str(error)}
    exists = inspect(directory / TRIAL_DATABASE) == DEFINED
    store, campaign, runs = open_campaign(directory, campaign, runs, resume=exists)
    try:
        run_missing(executor, slots, store, campaign, runs)
        rows = store.rows()
    finally:
        store.close()
    return {**objectives(rows), "refused": None}


def search(tune: Tune, ref: str, name: str, storage, trials: int, out: Path, executor, slots: int,
           progress=None) -> None:
    """``name``'s study up to ``trials`` complete trials (those stored already are kept)."""
    optuna = optuna_module()
    TrialState = optuna.trial.TrialState
    space = tune.space(ref)
    distributions = {p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log)
                     for p in space.parameters}
    study = optuna.create_study(storage=storage, study_name=name, directions=directions(tune), load_if_exists=True)
    started = time.perf_counter()
    judged = [(t.number, t.user_attrs[JUDGED]) for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]

    def judge(number: int, point: dict) -> tuple[list[float], dict]:
        found = evaluate(tune, ref, point, out / TRIALS / name / f"{number:05d}", executor, slots)
        return values_of(found, tune), found

    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):  # stopped by a kill
        if set(trial.params) != set(distributions):
            study.tell(trial.number, state=TrialState.FAIL)  # stopped while its values were drawn
            continue
        values, found = judge(trial.number, trial.params)
        storage.set_trial_user_attr(trial._trial_id, JUDGED, found)
        study.tell(trial.number, values)
        judged.append((trial.number, found))
    every = study.get_trials(deepcopy=False)
    waiting = [t.number for t in every if t.state == TrialState.WAITING]
    before = len(judged)  # the time left is estimated from the trials this process runs
    number = waiting[0] if waiting else len(every)  # the next trial's (this process is the study's one writer)
    while len(judged) < trials:
        checkpoint()
        if progress is not None:
            progress(f"tune {name}", len(judged), trials, _note(judged, started, len(judged) - before,
                                                                 trials - len(judged)))
        study.sampler = make_sampler(tune, name, number, trials)
        if number == 0 and not waiting:
            study.enqueue_trial(space.defaults())  # trial 0: the configuration's own gains
        trial = study.ask(distributions)
        number = trial.number + 1
        values, found = judge(trial.number, trial.params)
        trial.set_user_attr(JUDGED, found)
        study.tell(trial, values)
        judged.append((trial.number, found))
    if progress is not None:
        progress(f"tune {name}", trials, trials, _note(judged, started, 1, 0))


def validate_trials(tune: Tune, ref: str, name: str, storage_url: str, held_out: int, out: Path, executor,
                    slots: int, progress=None) -> None:
    """Judge trial 0 and the Pareto trials of ``name`` (at most :data:`MAX_VALIDATED`, in the
    recommendation rule's order) again on ``held_out`` runs whose seeds the search never saw;
    their rows go to ``validation/<name>/<trial>/``."""
    chosen = candidates(trial_rows(tune, storage_url)[name])
    for done, row in enumerate(chosen):
        checkpoint()
        if progress is not None:
            progress(f"validate {name}", done, len(chosen), f"trial {row['trial']} on {held_out} held-out runs")
        point = {p.name: row[p.name] for p in tune.space(ref).parameters}
        evaluate(tune, ref, point, out / VALIDATION / name / f"{row['trial']:05d}", executor, slots, held_out=held_out)
    if progress is not None:
        progress(f"validate {name}", len(chosen), len(chosen), "")


def _note(judged: list, started: float, done_here: int, to_do: int) -> str:
    """The progress line's note: the best trial so far by the recommendation rule, and the time
    left (from the ``done_here`` trials this process ran since ``started``)."""
    if not judged:
        return ""
    number, best = min(judged, key=lambda j: (-j[1]["success_low"], j[1]["mse90"], j[1]["chattering90"], j[0]))
    left = (time.perf_counter() - started) / max(done_here, 1) * to_do
    return (f"best so far: trial {number}, {100 * (1 - best['failure_rate']):.0f} % finish, 90 % MSE "
            f"{best['mse90']:.3g} m^2; {left:.0f} s left")


def run_tune(tune: Tune | None, out, *, trials: int | None = None, validate: int | None = None, resume: bool = False,
             workers: int = 1, scheduler: str | None = None, cluster: str | None = None, host: str = "127.0.0.1",
             progress=None) -> dict:
    """Run (or resume) the search ``tune`` into ``out``: per controller, ``trials`` trials on
    ``tune.runs`` runs each; with ``validate`` = V > 0, trial 0 and the Pareto trials again on V
    held-out runs; then its results (:func:`exosmc.experiments.tune.results.write_results`).

    Returns ``{"trials", "validate", "files", "wall_s", "executor"}``.
    """
    out = Path(out).absolute()
    optuna_module()  # a missing extra is refused before anything is written
    started = time.perf_counter()
    if out.exists() and not out.is_dir():
        raise OutputRefused(f"{out}: exists and is not a directory; choose another --out")
    with claimed(out):
        tune, trials, held_out = _open(out, tune, trials, validate, resume)
        clear_marker(out)
        write_text(out / INCOMPLETE, json.dumps({
            "complete": False, "reason": f"running (process {os.getpid()}), or stopped before its end",
            "continue": f"exosmc tune --resume --out {out}"}, indent=2) + "\n")
        url = f"sqlite:///{out / STUDY}"
        storage = open_storage(url)
        prepared(tune.campaign.record())  # the task solved once, before the workers fork
        with open_executor(workers, scheduler=scheduler, cluster=cluster, host=host) as (executor, described, slots):
            for ref, name in zip(tune.campaign.controllers, tune.names):
                search(tune, ref, name, storage, trials, out, executor, slots, progress)
            if held_out:
                for ref, name in zip(tune.campaign.controllers, tune.names):
                    validate_trials(tune, ref, name, url, held_out, out, executor, slots, progress)
        storage.remove_session()
        files = write_results(out, tune, storage_url=url, held_out=held_out)
        (out / INCOMPLETE).unlink(missing_ok=True)
        mark_complete(out, kind="tune", trials=trials, runs=tune.runs, validate=held_out)
    return {"trials": trials, "validate": held_out, "files": files, "wall_s": time.perf_counter() - started,
            "executor": described}


__all__ = ["DEFINITION", "OBJECTIVES", "STUDY", "TRIALS", "VALIDATION", "TuneError", "evaluate", "optuna_module",
           "run_tune", "validate_trials"]
