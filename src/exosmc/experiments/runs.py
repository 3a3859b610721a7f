"""Run one controller of a :class:`~exosmc.experiments.config.Setup`, keeping divergence as data."""

from __future__ import annotations

import dataclasses

import numpy as np

from exosmc.experiments.config import SENSOR_STREAM, ConfigError
from exosmc.sim import Result, simulate, simulate_batch
from exosmc.sim.loop import funnel_violation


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


def check_initial_error(setup, ref: str, initial_error=None):
    """A fresh controller ``ref`` of the setup, after checking that the initial error (default: the
    setup's) lies inside its funnel, if it has one.

    Raises
    ------
    ConfigError
        Naming ``sim.initial_error`` and the allowed bound.
    """
    controller = setup.controller(ref)
    e0 = setup.sim.initial_error if initial_error is None else initial_error
    outside = funnel_violation(controller, np.broadcast_to(np.asarray(e0, dtype=float), (setup.robot.n,)))
    if outside is not None:
        raise ConfigError(f"sim.initial_error = {e0!r} is outside the {controller.name} funnel: {outside}")
    return controller
