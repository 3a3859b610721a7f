"""Run one controller of a :class:`~exosmc.experiments.config.Setup`, keeping divergence as data."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.experiments.config import ConfigError
from exosmc.sim import Result, SimulationDiverged, simulate


@dataclass
class Run:
    """A finished (or diverged) run.

    Attributes
    ----------
    name : str
        Controller name.
    result : Result
        The whole run, or the part before divergence.
    diverged : str or None
        The divergence message, if it diverged.
    """

    name: str
    result: Result
    diverged: str | None = None


def run_controller(setup, name: str, progress=None, **sim_overrides) -> Run:
    """Simulate controller ``name`` on the setup's plant and task.

    ``progress(done, total)`` is passed to :func:`exosmc.simulate`; ``sim_overrides`` replace the
    setup's simulation options (e.g. ``dt``).
    """
    options = {**setup.sim, **sim_overrides}
    controller = check_initial_error(setup, name, options.get("initial_error"))
    try:
        return Run(name, simulate(setup.plant, controller, setup.task, progress=progress, **options))
    except SimulationDiverged as error:
        return Run(name, error.partial, str(error))


_FROM_SETUP = object()


def check_initial_error(setup, name: str, initial_error=_FROM_SETUP):
    """A fresh controller ``name`` of the setup, after checking that the initial error (default: the
    setup's) lies inside its funnel, if it has one.

    Raises
    ------
    ConfigError
        Naming ``sim.initial_error`` and the allowed bound.
    """
    controller = setup.controller(name)
    e0 = setup.sim.get("initial_error") if initial_error is _FROM_SETUP else initial_error
    if e0 is not None and hasattr(controller, "funnel_bound"):
        bound = controller.funnel_bound(0.0)
        if np.any(np.abs(np.broadcast_to(np.asarray(e0, dtype=float), bound.shape)) >= bound):
            raise ConfigError(f"sim.initial_error = {e0!r} is outside the {name} funnel; allowed: "
                              f"|e(0)| < delta phi_0 = {float(np.min(bound)):g} rad")
    return controller
