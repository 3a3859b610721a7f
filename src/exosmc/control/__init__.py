"""Controllers: each sees only the nominal robot model.

Built-in laws live one module each in :mod:`exosmc.control.laws`; :mod:`exosmc.control.registry`
finds them, pip-installed plugins and classes named as ``file.py:Class`` or ``module:Class``.
"""

from exosmc.control.contract import (Controller, HasCounters, HasFunnel, HasSignals, NeedsAppliedTorque,
                                     register)
from exosmc.control.gains import Gain, GainError, gain
from exosmc.control.laws.computed_torque import ComputedTorquePD
from exosmc.control.laws.conventional_smc import ConventionalSMC
from exosmc.control.laws.ppf_ftsmc import PPFTSMC
from exosmc.control.registry import (ControllerError, builtin_names, controller_class, declared_gains,
                                     default_gains, make_controller, names)
from exosmc.control.stability import lyapunov_v2, stability_condition

__all__ = [
    "ComputedTorquePD", "Controller", "ControllerError", "ConventionalSMC", "Gain", "GainError", "HasCounters",
    "HasFunnel", "HasSignals", "NeedsAppliedTorque", "PPFTSMC", "builtin_names", "controller_class",
    "declared_gains", "default_gains", "gain", "lyapunov_v2", "make_controller", "names", "register",
    "stability_condition",
]
