"""The closed loop and its record."""

from exosmc.sim.integrators import rk4_step
from exosmc.sim.loop import SimulationDiverged, simulate
from exosmc.sim.result import Result

__all__ = ["Result", "SimulationDiverged", "rk4_step", "simulate"]
