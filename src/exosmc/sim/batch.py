"""Many runs per call: the same controller and task on a list of plants (parameters, seeds)."""

from __future__ import annotations

from typing import Callable, Sequence

from exosmc.sim.loop import resolve_options, sample_times, simulate
from exosmc.sim.result import Result


def simulate_batch(plants: Sequence, controller, task, *, rngs: Sequence | None = None,
                   progress: Callable[[int, int], None] | None = None, **options) -> list[Result]:
    """``[simulate(p, controller, task, **options) for p in plants]``, the task's reference
    computed once; each run on the compiled loop when its components allow.

    Parameters
    ----------
    plants : sequence of Plant
        True plants (they may differ in every part and seed; all with the controller's n joints).
    controller : Controller
        Reset before each run; after the call it holds the last run's state.
    task : RectangleTask
    rngs : sequence of numpy.random.Generator or None
        One per plant, for the stages (``simulate``'s ``rng``).
    progress : callable or None
        progress(done, total) after each run.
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
    stage_keys = ("sensor", "actuator", "monitors")
    stages = {k: options.pop(k) for k in stage_keys if k in options}
    opts = resolve_options(options.pop("options", None), **options)
    n = plants[0].n
    if any(p.n != n for p in plants):
        raise ValueError("simulate_batch: every plant must have the same number of joints")
    reference = task.reference(sample_times(opts, task, n))  # shared by the runs, which only read it
    results = []
    for i, (plant, rng) in enumerate(zip(plants, rngs)):
        results.append(simulate(plant, controller, task, options=opts, rng=rng, reference=reference, **stages))
        if progress is not None:
            progress(i + 1, len(plants))
    return results


__all__ = ["simulate_batch"]
