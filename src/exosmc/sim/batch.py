"""Many runs per call: the same controller and task on a list of plants (parameters, seeds), side
by side in lanes of one compiled call (:class:`~exosmc.sim.assembly.Lanes`).

Every run's operations are its own: a run gives the same bits alone (:func:`exosmc.simulate`), in
any lane, at any lane width and in any batch (tested).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence

from exosmc.interrupts import checkpoint, wait_any
from exosmc.sim.assembly import Lanes, batch_key, why_not_compiled
from exosmc.sim.assembly import run as run_lanes
from exosmc.sim.loop import finish, prepare, resolve_options, sample_times, simulate
from exosmc.sim.result import Result
from exosmc.sim.components import IdealActuator, IdealSensor

#: Keywords of :func:`exosmc.simulate` that may differ from run to run of a batch (``per_run``).
PER_RUN_KEYS = ("options", "sensor", "actuator", "monitors", "safety", "faults")
#: Runs side by side in one call by default (``lanes=``): the fastest width measured on a 2-core
#: machine (benchmarks/bench_lanes.py).
DEFAULT_LANES = 16
#: The widest batch allowed.
MAX_LANES = 256


def simulate_batch(plants: Sequence, controller, task, *, rngs: Sequence | None = None,
                   progress: Callable[[int, int], None] | None = None, workers: int | None = None,
                   per_run: Sequence[dict] | None = None, lanes: int | None = None,
                   finish_run: Callable | None = None, lean_record: bool = False, **options) -> list:
    """``[simulate(p, controller, task, **options) for p in plants]``, the task's reference
    computed once; the runs on the compiled loop go ``lanes`` at a time side by side in one call,
    ``workers`` such calls at once (threads: the compiled loop releases the GIL).

    Parameters
    ----------
    plants : sequence of Plant
        True plants (they may differ in every part and seed; all with the controller's n joints).
    controller : Controller
        Reset before each run. Runs on the compiled loop work on arrays of their own (the
        controller's are not touched); runs on the reference loop go one by one, and the controller
        then holds the last one's state.
    task : RectangleTask
    rngs : sequence of numpy.random.Generator or None
        One per plant, for the components (``simulate``'s ``rng``).
    progress : callable or None
        progress(done, total) as runs end.
    workers : int or None
        Batches at once, in [1, 64]; None: one per core.
    per_run : sequence of dict or None
        One per plant: keywords of :data:`PER_RUN_KEYS` that replace the shared ones for that run
        (its own sensor, actuator, safety monitor, faults or ``options=``; a run's ``options`` must
        keep the shared sample grid, ``dt`` and ``duration``, since the reference is shared).
    lanes : int or None
        Runs side by side in one call, in [1, 256]; None: :data:`DEFAULT_LANES`. Runs share a
        call only when they share every slot's kernel (the kinds of their components) and their
        ``dt``, ``substeps`` and ``max_speed``; the others go in calls of their own.
    finish_run : callable or None
        finish_run(i, prepared, lane) -> what to return for run i (its index in ``plants``) instead
        of its Result (a campaign's row, say), called as soon as its batch ends, with ``prepared``
        its :class:`~exosmc.sim.loop.PreparedRun` and ``lane`` its
        :class:`~exosmc.sim.assembly.LaneView`; None: the Result (:func:`exosmc.sim.loop.finish`).
        Runs on the reference loop give their Result to finish_run(i, None, result).
    lean_record : bool
        Record only q and tau for the runs in lanes (a campaign's row reads nothing else): the
        lane's other records have no samples, which ``finish_run`` must not read (ValueError
        without a ``finish_run``: a Result needs them all).
    **options
        Any keyword of :func:`exosmc.simulate` (``dt``, ``options=``, ``sensor``, ...) but ``rng``
        and ``progress``.

    Returns
    -------
    list
        In the order of ``plants``: each run's Result (or what ``finish_run`` made of it); equal
        to the runs one by one (tested).
    """
    plants = list(plants)
    if "rng" in options or "reference" in options:
        raise TypeError("simulate_batch: pass rngs= (one Generator per plant), not rng= or reference=")
    rngs = [None] * len(plants) if rngs is None else list(rngs)
    if len(rngs) != len(plants):
        raise ValueError(f"simulate_batch: {len(rngs)} generators for {len(plants)} plants")
    lanes = DEFAULT_LANES if lanes is None else lanes
    if isinstance(lanes, bool) or not isinstance(lanes, int) or not 1 <= lanes <= MAX_LANES:
        raise ValueError(f"simulate_batch: lanes = {lanes!r} is out of range; allowed: integers in [1, {MAX_LANES}]")
    if lean_record and finish_run is None:
        raise ValueError("simulate_batch: lean_record=True needs a finish_run (a Result reads every record)")
    if not plants:
        return []
    components = {k: options.pop(k) for k in PER_RUN_KEYS[1:] if k in options}
    opts = resolve_options(options.pop("options", None), **options)
    n = plants[0].n
    if any(p.n != n for p in plants):
        raise ValueError("simulate_batch: every plant must have the same number of joints")
    runs = _runs(plants, rngs, components, opts, per_run)
    reference = task.reference(sample_times(opts, task, n))  # shared by the runs, which only read it
    workers = min(os.cpu_count() or 1, len(plants)) if workers is None else workers
    if not 1 <= workers <= 64:
        raise ValueError(f"simulate_batch: workers = {workers!r} is out of range; allowed: [1, 64]")
    if finish_run is None:
        def finish_run(i, prepared, lane):
            return finish(prepared, lane) if prepared is not None else lane
    results: list = [None] * len(runs)
    counter = _Progress(progress, len(runs))
    compiled = [i for i, r in enumerate(runs) if _compiled(r, controller)]
    for i in sorted(set(range(len(runs))) - set(compiled)):  # Python components: one by one, as they hold state
        plant, rng, run_opts, own = runs[i]
        results[i] = finish_run(i, None, simulate(plant, controller, task, options=run_opts, rng=rng,
                                                  reference=reference, **own))
        counter.one()
    batches = [compiled[i:i + lanes] for i in range(0, len(compiled), lanes)]

    shared: dict = {}  # the funnel bound and the desired path, computed once for every run

    def one_batch(indices: list, on_end=None) -> list[tuple[int, object]]:
        prepared = [prepare(runs[i][0], controller, task, options=runs[i][2], rng=runs[i][1], reference=reference,
                            own_law_arrays=False, shared=shared, components=runs[i][3]) for i in indices]
        out = []
        for group in _groups(prepared):
            batch = Lanes([prepared[j].assembly for j in group], lean_record=lean_record)
            run_lanes(batch, on_end=on_end)
            out += [(indices[j], finish_run(indices[j], prepared[j], batch.lane(l))) for l, j in enumerate(group)]
        return out

    if workers == 1 or len(batches) == 1:  # in this thread: progress as each lane ends
        for indices in batches:
            for i, value in one_batch(indices, on_end=lambda l: counter.one()):
                results[i] = value
            checkpoint()
        return results
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(one_batch, indices) for indices in batches}
        waiting = set(futures)
        try:
            while waiting:
                finished, waiting = wait_any(waiting)  # a safe point for a flagged Ctrl-C
                for future in finished:
                    done = future.result()
                    for i, value in done:
                        results[i] = value
                    counter.add(len(done))
        except BaseException:
            for future in waiting:
                future.cancel()  # the batches already in a thread finish (a compiled call cannot be stopped)
            raise
    return results


class _Progress:
    def __init__(self, progress, total: int):
        self.progress, self.total, self.done = progress, total, 0

    def one(self) -> None:
        self.add(1)

    def add(self, count: int) -> None:
        self.done += count
        if self.progress is not None:
            self.progress(self.done, self.total)


def _groups(prepared: list) -> list[list[int]]:
    """The prepared runs' indices grouped by :func:`~exosmc.sim.assembly.batch_key`, in order."""
    groups: dict = {}
    for j, p in enumerate(prepared):
        groups.setdefault(batch_key(p.assembly), []).append(j)
    return list(groups.values())


def _runs(plants, rngs, components, opts, per_run) -> list[tuple]:
    """(plant, rng, options, components) of each run: the shared ones, with ``per_run``'s laid over."""
    if per_run is None:
        return [(plant, rng, opts, components) for plant, rng in zip(plants, rngs)]
    per_run = list(per_run)
    if len(per_run) != len(plants):
        raise ValueError(f"simulate_batch: {len(per_run)} per_run entries for {len(plants)} plants")
    runs = []
    for i, (plant, rng, own) in enumerate(zip(plants, rngs, per_run)):
        unknown = sorted(set(own) - set(PER_RUN_KEYS))
        if unknown:
            raise TypeError(f"simulate_batch: per_run[{i}] has {unknown[0]!r}; allowed: {', '.join(PER_RUN_KEYS)}")
        run_opts = own.get("options", opts)
        if (run_opts.dt, run_opts.duration) != (opts.dt, opts.duration):
            raise ValueError(f"simulate_batch: per_run[{i}] options change dt or duration; the batch shares "
                             "one sample grid (run it apart)")
        runs.append((plant, rng, run_opts, {**components, **{k: v for k, v in own.items() if k != "options"}}))
    return runs


def _compiled(run, controller) -> bool:
    """Whether the run takes the compiled body (so it can share a call with others)."""
    plant, _, opts, components = run
    sensor, actuator = components.get("sensor") or IdealSensor(), components.get("actuator") or IdealActuator()
    return opts.loop != "reference" and why_not_compiled(plant, controller, {
        "sensor": sensor, "actuator": actuator, "monitors": components.get("monitors", ())}) is None


__all__ = ["DEFAULT_LANES", "MAX_LANES", "PER_RUN_KEYS", "simulate_batch"]
