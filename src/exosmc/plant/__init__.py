"""The true plant: nominal model plus uncertainty, the wearer's arm, friction and perturbation."""

from exosmc.plant.friction import JointFriction
from exosmc.plant.perturbation import ExternalPerturbation
from exosmc.plant.plant import Plant
from exosmc.plant.scenarios import DEFAULT_SEED, SCENARIOS, make_plant, scenario_defaults
from exosmc.plant.uncertainty import ParameterUncertainty
from exosmc.plant.wearer import WearerArm

__all__ = [
    "DEFAULT_SEED", "SCENARIOS", "ExternalPerturbation", "JointFriction", "ParameterUncertainty", "Plant",
    "WearerArm", "make_plant", "scenario_defaults",
]
