"""Run a campaign: split the (run, controller) pairs still missing into shares, send them to an
executor, and commit each share's rows as it comes back.

A campaign directory holds ``campaign.sqlite`` (the definition and the rows) and, once every row
is in, the export (``runs.csv``, figures, ``report.html``) and ``COMPLETE.json``. An interrupted or
killed campaign keeps every share committed; ``resume=True`` runs what is missing, and nothing twice.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import time
import warnings
from pathlib import Path
from typing import Iterable, Iterator

from exosmc.experiments.campaign.definition import MAX_RUNS, Campaign
from exosmc.experiments.campaign.executors import open_executor
from exosmc.experiments.campaign.export import export_campaign
from exosmc.experiments.campaign.sources import changes, digests
from exosmc.experiments.campaign.store import DATABASE, DEFINED, CampaignStore, discard, inspect
from exosmc.experiments.campaign.worker import prepared, results_alone, run_share
from exosmc.sim.batch import DEFAULT_LANES
from exosmc.experiments.versions import versions
from exosmc.interrupts import wait_any
from exosmc.files import INCOMPLETE, OutputRefused, claim, clear_marker, release, write_text

#: Most runs in one share: a share's runs of one controller go side by side in one call (lanes).
MAX_BATCH = DEFAULT_LANES


class CampaignError(RuntimeError):
    """A campaign cannot start or go on as asked; the message says why and what to do."""


@contextlib.contextmanager
def claimed(out: Path):
    """Hold ``out`` for this process (:func:`exosmc.files.claim`; the workers it forks do not
    inherit the lock): one campaign writes a directory at a time (OutputBusy with the holder's pid
    otherwise)."""
    fd = claim(out)
    try:
        yield
    finally:
        release(fd)


def _check_directory(out: Path) -> None:
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / DATABASE).exists())):
        raise OutputRefused(f"{out}: exists and is not a campaign directory; choose another --out")


def open_campaign(out: Path, campaign: Campaign | None, runs: int | None, resume: bool,
                  accept_changes: bool = False) -> tuple:
    """Open ``out``'s store and settle the campaign and its number of runs: a new one is stored
    with the digests of what it is computed from (:mod:`~exosmc.experiments.campaign.sources`); a
    resumed one is read back (and, if ``campaign`` is given, must be the same campaign; ``runs``
    may grow it), its files unchanged unless ``accept_changes`` (the change is then recorded).
    Returns (store, campaign, runs)."""
    if runs is not None and not 1 <= runs <= MAX_RUNS:
        raise CampaignError(f"--runs: {runs} is out of range; allowed: [1, {MAX_RUNS}]")
    exists = inspect(out / DATABASE) == DEFINED  # StoreError for a file that is not ours, left untouched
    if resume and not exists:
        raise CampaignError(f"--resume: {out} holds no campaign ({_none(out)}); start it with --runs, without "
                            "--resume")
    if not resume and exists:
        raise CampaignError(f"--out {out}: holds a campaign already; continue it with --resume, export it with "
                            "--export, or choose another --out")
    if not exists:  # an empty store left by a kill before its definition was written: start anew
        discard(out / DATABASE)
    out.mkdir(parents=True, exist_ok=True)
    store = CampaignStore(out / DATABASE)
    try:
        if not resume:
            if campaign is None or runs is None:
                raise CampaignError("a new campaign needs --runs")
            store.define(campaign.record(), runs)
            store.set_meta("versions", versions())
            store.set_meta("sources", digests(campaign.record()))
            return store, campaign, runs
        _check_sources(store, accept_changes)
        stored = Campaign.from_record(store.meta("campaign"))
        _warn_versions(store.meta("versions") or {}, versions())
        if campaign is not None and campaign.identity() != stored.identity():
            raise CampaignError(f"--resume: {out} holds another campaign ({_difference(stored, campaign)}); "
                                "resume without those options, or choose another --out")
        stored_runs = store.meta("runs")
        if runs is not None and runs < stored_runs:
            raise CampaignError(f"--runs: {runs} is fewer than the campaign's {stored_runs}; allowed: >= {stored_runs}")
        if runs is not None and runs > stored_runs:
            store.define(stored.record(), runs)
        return store, stored, max(stored_runs, runs or 0)
    except BaseException:
        store.close()
        raise


def _check_sources(store: CampaignStore, accept: bool) -> None:
    """Refuse to resume on files other than the campaign's first rows were computed from (or, if
    ``accept``, record the change in the store's ``accepted_changes`` and go on)."""
    record = store.meta("campaign")
    stored, now = store.meta("sources"), digests(record)
    if stored is None:  # a store of an earlier exosmc: nothing to compare with; from now on, these
        warnings.warn("this campaign was started before exosmc recorded what it is computed from: its files cannot "
                      "be checked; their digests are recorded now", stacklevel=3)
        store.set_meta("sources", now)
        return
    changed = changes(stored, now)
    if not changed:
        return
    if not accept:
        raise CampaignError(f"--resume: {'; '.join(changed)} since the campaign started (SHA-256): its new rows would "
                            "mix versions with the stored ones; restore it, start a new campaign, or resume with "
                            "--accept-changes (the change is recorded in the store)")
    accepted = store.meta("accepted_changes") or []
    store.set_meta("accepted_changes", [*accepted, {"at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "rows_before":
                                                    store.counts()[0], "changes": changed, "sources": now}])
    store.set_meta("sources", now)
    warnings.warn(f"resuming although {'; '.join(changed)} (--accept-changes: recorded in the store)", stacklevel=3)


def _none(out: Path) -> str:
    if (out / DATABASE).exists():
        return f"{DATABASE} has no definition: it was stopped before writing it"
    return f"{DATABASE} is missing"


def _warn_versions(stored: dict, now: dict) -> None:
    """Warn when a campaign is resumed on other versions than it started on (its rows could differ
    in their last bits from what the first version would have given)."""
    changed = [f"{name} {stored[name]} -> {now.get(name)}" for name in sorted(stored) if stored[name] != now.get(name)]
    if changed:
        warnings.warn(f"resuming a campaign started on other versions ({', '.join(changed)}): the new rows may "
                      "differ in their last digits from what the first versions would give", stacklevel=3)


def _difference(stored: Campaign, asked: Campaign) -> str:
    a, b = stored.record(), asked.record()
    differ = [k for k in ("seed", "controllers", "document", "distributions") if a[k] != b[k]]
    words = {"seed": "--seed", "controllers": "--controllers", "document": "--config or --scenario",
             "distributions": "[campaign.distributions]"}
    return "different " + ", ".join(words[k] for k in differ)


#: Runs looked up in the store at a time while the missing ones are listed.
BLOCK = 4096


def missing(store: CampaignStore, campaign: Campaign, runs: int) -> Iterator[tuple[int, list[str]]]:
    """Each run with a controller not yet stored, and those controllers (references), in run
    order, as a stream: the store is read :data:`BLOCK` runs at a time, so that a campaign of
    millions of runs starts without listing them all (the driver's memory does not grow with
    ``--runs``)."""
    refs = list(zip(campaign.controllers, campaign.names))
    for start in range(0, runs, BLOCK):
        done = store.done(start, min(start + BLOCK, runs))
        for run in range(start, min(start + BLOCK, runs)):
            todo = [ref for ref, name in refs if (run, name) not in done]
            if todo:
                yield run, todo


def shares(todo: Iterable, batch: int | None, workers: int, count: int | None = None) -> Iterator[list]:
    """``todo`` cut into shares of ``batch`` runs, as a stream (None: enough shares to keep every
    worker busy, at most :data:`MAX_BATCH` runs each; ``count``: how many runs ``todo`` holds, if it
    is a stream)."""
    if batch is None:
        count = len(todo) if count is None else count
        batch = max(1, min(MAX_BATCH, math.ceil(count / (4 * max(workers, 1)))))
    items = iter(todo)
    while share := list(itertools.islice(items, batch)):
        yield share


def repeat_run(campaign: Campaign, run: int, with_results: bool = False):
    """Run ``run`` of ``campaign`` alone, in this process, for every controller: the same rows as
    the campaign stores for it (the run's numbers come from its seed alone), here made by
    :func:`exosmc.simulate` and each run's whole Result, where the campaign made them in lanes.
    With ``with_results``: (rows, {controller: Result}, the run's Setup or None)."""
    if not 0 <= run < MAX_RUNS:
        raise CampaignError(f"--only: {run} is out of range; allowed: [0, {MAX_RUNS - 1}]")
    rows, results, setup = results_alone(campaign.record(), run)
    return (rows, results, setup) if with_results else rows


def export_stored(out, progress=None) -> list[str]:
    """Write the export of the campaign in ``out`` (claimed meanwhile: not while it is running);
    ``progress(label, done, total)`` follows its phases."""
    out = Path(out).absolute()
    stored_campaign(out)
    with claimed(out):
        return export_campaign(out, progress=progress)


def stored_campaign(out) -> tuple[Campaign, int]:
    """The campaign stored in ``out`` and its number of runs (CampaignError if there is none)."""
    out = Path(out).absolute()
    if inspect(out / DATABASE) != DEFINED:
        raise CampaignError(f"--out {out}: holds no campaign ({_none(out)})")
    with CampaignStore(out / DATABASE) as store:
        return Campaign.from_record(store.meta("campaign")), store.meta("runs")


def stored_rows(out, run: int) -> list[dict]:
    """The rows stored in ``out`` for ``run`` (none if the directory holds no campaign)."""
    out = Path(out).absolute()
    if inspect(out / DATABASE) != DEFINED:
        return []
    with CampaignStore(out / DATABASE) as store:
        return store.rows(run=run)


def run_campaign(campaign: Campaign | None, out, *, runs: int | None = None, resume: bool = False,
                 workers: int = 1, scheduler: str | None = None, cluster: str | None = None,
                 host: str = "127.0.0.1", progress=None, export: bool | None = True,
                 accept_changes: bool = False) -> dict:
    """Run (or resume) a campaign into ``out``.

    Parameters
    ----------
    campaign : Campaign or None
        The campaign; None with ``resume``: the one stored in ``out``.
    out : path
        The campaign directory.
    runs : int or None
        Number of runs (None with ``resume``: the stored number; more grows the campaign).
    workers, scheduler, cluster, host
        Where the shares run (:func:`exosmc.experiments.campaign.executors.open_executor`).
    progress : callable or None
        ``progress(label, done, total, note)``: rows done and to do in this call, and a note with
        the campaign's totals, failures and rate.
    export : bool or None
        Write the export (:func:`exosmc.experiments.campaign.export.export_campaign`) at the end; None:
        only if there was something to run (a finished campaign resumed is left as it is, its
        export and its marker untouched).
    accept_changes : bool
        Resume although a file the campaign names, or exosmc's source, changed since it started
        (recorded in the store); otherwise that is a CampaignError naming the file.

    Returns
    -------
    dict
        ``runs``, ``rows`` (stored), ``failed`` (rows whose status is not ok), ``new`` (rows run
        now), ``wall_s``, ``executor``, ``files`` (exported).
    """
    out = Path(out).absolute()
    _check_directory(out)
    if campaign is not None:
        check_configuration(campaign)
    started = time.perf_counter()
    with claimed(out):
        store, campaign, runs = open_campaign(out, campaign, runs, resume, accept_changes)
        if export is None and runs * len(campaign.controllers) == store.counts(below=runs)[0]:
            # a finished campaign resumed: nothing to run, and its export stands as it is
            stored, failed = store.counts()
            store.close()
            return {"runs": runs, "rows": stored, "failed": failed, "new": 0,
                    "wall_s": time.perf_counter() - started, "executor": "nothing to run", "files": []}
        try:
            clear_marker(out)  # a directory being added to never passes for complete, even if killed
            write_text(out / INCOMPLETE, json.dumps({
                "complete": False, "reason": f"running (process {os.getpid()}), or stopped before its end",
                "continue": f"exosmc campaign --resume --out {out}"}, indent=2) + "\n")
            total = runs * len(campaign.controllers) - store.counts(below=runs)[0]  # rows to run now
            described = "nothing to run"
            if total:
                with open_executor(workers, scheduler=scheduler, cluster=cluster, host=host) as (executor, described,
                                                                                                  slots):
                    run_missing(executor, slots, store, campaign, runs, progress)
            stored, failed = store.counts()
        finally:
            store.close()
        files = []
        if export is not False:
            try:
                files = export_campaign(out, progress=progress)
            except OSError as error:  # a full disk, say: the rows are safe in the store
                where = f"{error.filename}: " if error.filename else ""
                raise CampaignError(f"the export failed ({where}{error.strerror or error}); every row is stored in "
                                    f"{out / DATABASE}: once it can be written, finish it with exosmc campaign "
                                    f"--export --out {out}") from None
    return {"runs": runs, "rows": stored, "failed": failed, "new": total, "wall_s": time.perf_counter() - started,
            "executor": described, "files": files}


def run_missing(executor, slots: int, store: CampaignStore, campaign: Campaign, runs: int, progress=None) -> int:
    """Run every (run, controller) of runs 0 .. ``runs`` - 1 not yet in ``store`` on ``executor``
    (``slots`` workers), committing each share as it returns; returns how many rows it ran."""
    total = runs * len(campaign.controllers) - store.counts(below=runs)[0]
    if total:
        todo = missing(store, campaign, runs)
        count = math.ceil(total / len(campaign.controllers))  # about the runs with rows missing
        _drive(executor, campaign.record(), shares(todo, campaign.batch, slots, count), store, slots, total,
               runs * len(campaign.controllers), progress)
    return total


def check_configuration(campaign: Campaign) -> None:
    """The whole base configuration checked once, before any run and before the directory is made,
    as ``exosmc simulate`` checks it (:func:`exosmc.experiments.config.build`: the robot, the
    options against its joints, the faults, the plant, the task and every controller's gains):
    ConfigError naming the key. A run whose own draws cannot make a plant is a row saying so, as
    before. The base setup built here is the one this process's workers use (kept per process;
    forked workers inherit it)."""
    prepared(campaign.record())


def _drive(executor, record: dict, batches: Iterable, store: CampaignStore, workers: int, total: int, whole: int,
           progress) -> None:
    """Keep a few shares per worker in flight, taken from the stream ``batches`` as they are sent;
    commit each as it returns."""
    window = 2 * max(workers, 1) + 1
    upcoming = iter(batches)
    pending = [share] if (share := next(upcoming, None)) is not None else []
    running: set = set()
    stored, failed = store.counts()
    done = 0
    started = time.perf_counter()

    def report():
        if progress is not None:
            rate = 60.0 * done / max(time.perf_counter() - started, 1e-9)
            progress("campaign", done, total, f"{stored}/{whole} rows, {failed} not ok, {rate:.0f}/min")

    report()
    try:
        while pending or running:
            while pending and len(running) < window:
                running.add(executor.submit(run_share, record, pending.pop()))
                if (share := next(upcoming, None)) is not None:
                    pending.append(share)
            finished, running = wait_any(running)  # a safe point for a flagged Ctrl-C
            for future in finished:
                try:
                    share = future.result()
                except Exception as error:
                    raise CampaignError(f"a worker failed ({type(error).__name__}: {error}); every share finished "
                                        "before is stored; continue with --resume") from error
                store.add(share["rows"], share["worker"], share["wall"])
                done += len(share["rows"])
                stored += len(share["rows"])
                failed += sum(r["status"] != "ok" for r in share["rows"])
                report()
    finally:
        for future in running:
            future.cancel()


__all__ = ["CampaignError", "check_configuration", "export_stored", "missing", "open_campaign", "repeat_run", "run_campaign",
           "run_missing", "shares", "stored_campaign", "stored_rows"]
