"""Run one controller of a :class:`~exosmc.experiments.config.Setup`, keeping divergence as data."""

from __future__ import annotations

import dataclasses

import numpy as np

from exosmc.experiments.config import SENSOR_STREAM, check_initial_error
from exosmc.sim import Result, simulate, simulate_batch


def run_controller(setup, ref: str, progress=None, **sim_overrides) -> Result:
    """Simulate controller ``ref`` (a name or ``file.py:Class``) on the setup's plant and task.

    A diverged run is returned with ``status == "diverged"`` and its message. ``progress(done,
    total)`` is called with (0, 1) as the run starts, then passed to :func:`exosmc.simulate`;
    ``sim_overrides`` replace fields of the setup's :class:`~exosmc.sim.SimOptions` (e.g. ``dt``).
    """
    options = dataclasses.replace(setup.sim, on_divergence="return", **sim_overrides)
    controller = check_initial_error(setup, ref, options.initial_error)
    if progress is not None:
        progress(0, 1)  # the run starts now (the compiled loop reports only its end)
    return simulate(setup.plant, controller, setup.task, options=options, progress=progress, **setup.components())


def run_batch(setup, ref: str, plants, progress=None, workers: int | None = None, **sim_overrides) -> list[Result]:
    """Controller ``ref`` of the setup on each of ``plants`` along the setup's task, in one
    :func:`exosmc.simulate_batch` (``workers`` threads); diverged runs are kept as data, as in
    :func:`run_controller`."""
    options = dataclasses.replace(setup.sim, on_divergence="return", **sim_overrides)
    controller = check_initial_error(setup, ref, options.initial_error)
    components = setup.components()
    rng = components.pop("rng", None)
    rngs = None if rng is None else [np.random.default_rng([setup.seed, SENSOR_STREAM]) for _ in plants]
    return simulate_batch(plants, controller, setup.task, options=options, progress=progress, rngs=rngs,
                          workers=workers, **components)


