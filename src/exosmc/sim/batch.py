"""Many runs per call: the same controller and task on a list of plants (parameters, seeds)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence

from exosmc.interrupts import wait_any
from exosmc.sim.assembly import why_not_compiled
from exosmc.sim.loop import resolve_options, sample_times, simulate
from exosmc.sim.result import Result
from exosmc.sim.components import IdealActuator, IdealSensor


#: Keywords of :func:`exosmc.simulate` that may differ from run to run of a batch (``per_run``).
PER_RUN_KEYS = ("options", "sensor", "actuator", "monitors", "safety", "faults")


def simulate_batch(plants: Sequence, controller, task, *, rngs: Sequence | None = None,
                   progress: Callable[[int, int], None] | None = None, workers: int | None = None,
                   per_run: Sequence[dict] | None = None, **options) -> list[Result]:
    """``[simulate(p, controller, task, **options) for p in plants]``, the task's reference
    computed once; each run on the compiled loop when its components allow, ``workers`` of them at
    once (threads: the compiled loop releases the GIL).

    Parameters
    ----------
    plants : sequence of Plant
        True plants (they may differ in every part and seed; all with the controller's n joints).
    controller : Controller
        Reset before each run. With one worker it holds the last run's state after the call; with
        more, the runs share it, each on fresh arrays for every slot (the components hold no
        per-run state).
    task : RectangleTask
    rngs : sequence of numpy.random.Generator or None
        One per plant, for the components (``simulate``'s ``rng``).
    progress : callable or None
        progress(done, total) after each run.
    workers : int or None
        Runs at once, in [1, 64]; None: one per core. More than one needs every run on the
        compiled loop; otherwise the runs go one by one.
    per_run : sequence of dict or None
        One per plant: keywords of :data:`PER_RUN_KEYS` that replace the shared ones for that run
        (its own sensor, actuator, safety monitor, faults or ``options=``; a run's ``options`` must
        keep the shared sample grid, ``dt`` and ``duration``, since the reference is shared).
    **options
        Any keyword of :func:`exosmc.simulate` (``dt``, ``options=``, ``sensor``, ...) but ``rng``
        and ``progress``.

    Returns
    -------
    list of Result
        In the order of ``plants``; equal to the runs one by one (tested).
    """
    plants = list(plants)
    if "rng" in options or "reference" in options:
        raise TypeError("simulate_batch: pass rngs= (one Generator per plant), not rng= or reference=")
    rngs = [None] * len(plants) if rngs is None else list(rngs)
    if len(rngs) != len(plants):
        raise ValueError(f"simulate_batch: {len(rngs)} generators for {len(plants)} plants")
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
    if workers > 1 and _parallel(runs, controller):
        return _in_threads(runs, controller, task, reference, workers, progress)
    results = []
    for i, (plant, rng, run_opts, own) in enumerate(runs):
        results.append(simulate(plant, controller, task, options=run_opts, rng=rng, reference=reference, **own))
        if progress is not None:
            progress(i + 1, len(plants))
    return results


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


def _parallel(runs, controller) -> bool:
    """Whether every run takes the compiled body (so runs can share the controller, each on arrays
    of its own, on several threads)."""
    for plant, _, opts, components in runs:
        sensor, actuator = components.get("sensor") or IdealSensor(), components.get("actuator") or IdealActuator()
        if opts.loop == "reference" or why_not_compiled(plant, controller, {
                "sensor": sensor, "actuator": actuator, "monitors": components.get("monitors", ())}) is not None:
            return False
    return True


def _in_threads(runs, controller, task, reference, workers, progress) -> list[Result]:
    def one(plant, rng, opts, components):
        # the components hold no per-run state: each run packs fresh arrays for its slots
        return simulate(plant, controller, task, options=opts, rng=rng, reference=reference, own_law_arrays=False,
                        **components)

    results: list = [None] * len(runs)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(one, *run): i for i, run in enumerate(runs)}
        waiting, done = set(futures), 0
        try:
            while waiting:
                finished, waiting = wait_any(waiting)  # a safe point for a flagged Ctrl-C
                for future in finished:
                    results[futures[future]] = future.result()
                    done += 1
                    if progress is not None:
                        progress(done, len(runs))
        except BaseException:
            for future in waiting:
                future.cancel()  # the runs already in a thread finish (a compiled call cannot be stopped)
            raise
    return results


__all__ = ["PER_RUN_KEYS", "simulate_batch"]
