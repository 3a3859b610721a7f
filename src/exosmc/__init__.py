"""exosmc: robust control of the ETS-MARSE upper-limb rehabilitation exoskeleton."""

from exosmc.model import Robot, RobotFileError, RobotParameters, load_robot

__version__ = "0.1.0"

__all__ = ["Robot", "RobotFileError", "RobotParameters", "load_robot", "__version__"]
