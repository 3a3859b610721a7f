"""The closed loop (plant -> sensor -> controller -> actuator -> plant) and its record."""

from exosmc.plant.integrators import rk4_step
from exosmc.sim.actuators import DeviceActuator
from exosmc.sim.batch import simulate_batch
from exosmc.sim.faults import Fault
from exosmc.sim.loop import ReferenceLoopWarning, SimulationDiverged, simulate
from exosmc.sim.monitors import DivergenceMonitor, Monitor, Stop
from exosmc.sim.options import SimOptions
from exosmc.sim.result import Result, RunInfo
from exosmc.sim.sensors import EncoderSensor
from exosmc.sim.components import Actuator, IdealActuator, IdealSensor, Sensor

__all__ = [
    "Actuator", "DeviceActuator", "DivergenceMonitor", "EncoderSensor", "Fault", "IdealActuator", "IdealSensor", "Monitor",
    "ReferenceLoopWarning", "Result", "RunInfo", "Sensor", "SimOptions", "SimulationDiverged", "Stop", "rk4_step",
    "simulate", "simulate_batch",
]
