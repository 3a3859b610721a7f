"""Controllers: each sees only the nominal robot model."""

from exosmc.control.base import Controller
from exosmc.control.gains import DEFAULT_GAINS, GainError
from exosmc.control.ppf_ftsmc import PPFTSMC
from exosmc.control.smc import ComputedTorquePD, ConventionalSMC
from exosmc.control.stability import lyapunov_v2, stability_condition

CONTROLLERS = {cls.name: cls for cls in (PPFTSMC, ConventionalSMC, ComputedTorquePD)}


def make_controller(name: str, robot, **gains) -> Controller:
    """A controller by its command-line name (``ppf-ftsmc``, ``conventional-smc``, ``computed-torque``)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise GainError(f"controller {name!r} is unknown; allowed: {', '.join(CONTROLLERS)}") from None
    return cls(robot, **gains)


__all__ = [
    "CONTROLLERS", "DEFAULT_GAINS", "ComputedTorquePD", "Controller", "ConventionalSMC", "GainError", "PPFTSMC",
    "lyapunov_v2", "make_controller", "stability_condition",
]
