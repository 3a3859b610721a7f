"""The options of one closed-loop run, checked once: :func:`exosmc.simulate`, the configuration's
``[sim]`` table and the command line all use this one frozen dataclass and its defaults."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.schema import check_length, option, validate_options

ON_DIVERGENCE = ("raise", "return")
LOOPS = ("auto", "compiled", "reference")


@dataclass(frozen=True)
class SimOptions:
    """Options of :func:`exosmc.simulate`.

    Attributes
    ----------
    dt : float
        Controller sampling period, s, in (0, 0.05].
    substeps : int
        RK4 steps per sample (the torque is held across them), in [1, 100].
    torque_limit : "none", "robot", float or (n,) list
        Actuator saturation, N m, each in (0, 1e4]; "robot": the robot file's efforts.
    initial_error : float or (n,) list
        q(0) - q_d(0), rad; must lie inside the controller's funnel if it has one.
    duration : float or None
        Length of the run, s, in (0, 600]; None: the task's duration.
    max_speed : float
        rad/s; a joint faster than this is taken as divergence.
    on_divergence : {"raise", "return"}
        Raise :class:`SimulationDiverged` (with the partial result), or return the partial result
        with ``status == "diverged"``.
    loop : {"auto", "compiled", "reference"}
        "auto": the compiled loop when every component has a kernel, else the reference loop (one
        warning line says which component forced it); "compiled": refuse a run it cannot take;
        "reference": the Python loop (same kernels, same numbers, slower).
    """

    dt: float = option(1e-3, "number", low=0.0, high=0.05, low_open=True, unit="s",
                       doc="controller sampling period")
    substeps: int = option(1, "int", low=1, high=100, doc="RK4 steps per sample")
    torque_limit: object = option("none", "limit", low=0.0, high=1e4, low_open=True, unit="N m",
                                  doc='actuator saturation: "none", "robot" (the robot file\'s efforts) or N m')
    initial_error: object = option(0.0, "numbers", low=-np.pi, high=np.pi, unit="rad", doc="q(0) - q_d(0)")
    duration: float | None = option(None, "number", low=0.0, high=600.0, low_open=True, unit="s",
                                    doc="length of the run (default: the task's)")
    max_speed: float = option(100.0, "number", low=0.0, high=1e4, low_open=True, unit="rad/s",
                              doc="a joint faster than this counts as divergence")
    on_divergence: str = option("raise", "string", choices=ON_DIVERGENCE,
                                doc="raise SimulationDiverged, or return the partial result")
    loop: str = option("auto", "string", choices=LOOPS,
                       doc="the compiled loop when every component has a kernel, or the reference loop")

    def __post_init__(self):
        if self.torque_limit is None:
            object.__setattr__(self, "torque_limit", "none")
        for name in ("torque_limit", "initial_error"):
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                object.__setattr__(self, name, value.tolist())
            elif isinstance(value, tuple):
                object.__setattr__(self, name, list(value))
        validate_options(self, "sim")

    def check_joints(self, n: int) -> None:
        """Per-joint options must have n entries."""
        for name in ("torque_limit", "initial_error"):
            value = getattr(self, name)
            if not isinstance(value, str):
                check_length(f"sim.{name}", value, n)

    def torque_limits(self, effort: np.ndarray) -> np.ndarray | None:
        """The saturation as an (n,) array in N m (None for none), given the robot's efforts."""
        if isinstance(self.torque_limit, str):
            return None if self.torque_limit == "none" else np.asarray(effort, dtype=float)
        return np.broadcast_to(np.asarray(self.torque_limit, dtype=float), np.shape(effort)).copy()

