"""Run one controller of a :class:`~exosmc.experiments.config.Setup`, keeping divergence as data."""

from __future__ import annotations

from dataclasses import dataclass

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
    try:
        return Run(name, simulate(setup.plant, setup.controller(name), setup.task, progress=progress, **options))
    except SimulationDiverged as error:
        return Run(name, error.partial, str(error))
