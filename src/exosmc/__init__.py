"""exosmc: robust control of the ETS-MARSE upper-limb rehabilitation exoskeleton.

Layers, data flowing one way: robots (data) -> model -> plant -> control -> task -> sim ->
metrics, plots, report -> experiments -> cli.
"""

# first: OpenBLAS's kernels are chosen before NumPy loads (exosmc.blas)
from exosmc.blas import PINNED as _BLAS_KERNELS
from exosmc.control import (ComputedTorquePD, ConventionalSMC, ControllerError, GainError, PPFTSMC,
                            make_controller)
from exosmc.failures import ComponentError
from exosmc.model import Robot, RobotFileError, RobotParameters, load_robot
from exosmc.plant import Plant, make_plant
from exosmc.sim import Result, SimOptions, SimulationDiverged, simulate, simulate_batch
from exosmc.task import RectangleTask

__version__ = "0.1.0"

__all__ = [
    "ComponentError", "ComputedTorquePD", "ConventionalSMC", "ControllerError", "GainError", "PPFTSMC", "Plant", "RectangleTask",
    "Result", "Robot", "RobotFileError", "RobotParameters", "SimOptions", "SimulationDiverged", "__version__",
    "load_robot", "make_controller", "make_plant", "simulate", "simulate_batch",
]
