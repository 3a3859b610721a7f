"""The true plant: nominal model plus a list of parts (uncertainty, the wearer's arm, friction,
perturbation), each one module in :mod:`exosmc.plant.parts`."""

from exosmc.plant.contract import (DEFAULT_SEED, SCENARIOS, ParameterPart, TimeTorquePart, TorquePart,
                                   register_part)
from exosmc.plant.parts.friction import JointFriction
from exosmc.plant.parts.perturbation import ExternalPerturbation
from exosmc.plant.parts.uncertainty import ParameterUncertainty
from exosmc.plant.parts.wearer import WearerArm
from exosmc.plant.plant import Plant
from exosmc.plant.registry import part_types
from exosmc.plant.scenarios import make_plant, scenario_defaults

__all__ = [
    "DEFAULT_SEED", "SCENARIOS", "ExternalPerturbation", "JointFriction", "ParameterPart", "ParameterUncertainty",
    "Plant", "TimeTorquePart", "TorquePart", "WearerArm", "make_plant", "part_types",
    "register_part", "scenario_defaults",
]
