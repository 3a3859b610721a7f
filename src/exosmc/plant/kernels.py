"""The true plant as compiled kernels over plain arrays: its acceleration and one Runge-Kutta step.

A plant whose parts all have kernels (the parameter parts, which only change the rigid body;
:class:`~exosmc.plant.parts.friction.JointFriction`;
:class:`~exosmc.plant.parts.hard_stops.JointHardStops`;
:class:`~exosmc.plant.parts.perturbation.ExternalPerturbation`) is described by a
:class:`PlantKernel`: the packed true rigid body, the friction and end-stop tables and the tau_p tables. The
plant's :class:`~exosmc.plant.stepper.KernelStepper` (the reference loop) and the compiled closed
loop both step it with :func:`rk4_plant_step`, fed by the same tau_p blocks
(:func:`~exosmc.plant.parts.perturbation.perturbation_block`): the two loops perform the same
operations in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.model import rbd_kernels
from exosmc.plant.integrators import rk4_combine, rk4_stage
from exosmc.plant.parts.friction import friction_torque
from exosmc.plant.parts.hard_stops import hard_stop_torque

#: n-vectors of scratch :func:`rk4_plant_step` uses before the dynamics' own.
STEP_VECTORS = 11


def workspace_size(n: int) -> int:
    """Floats of scratch :func:`rk4_plant_step` needs for n joints."""
    return STEP_VECTORS * n + rbd_kernels.workspace_size(n)


def plant_acceleration(model, friction, stops, q, dq, u, ddq_out, work):
    """ddq of D(q) ddq + C(q, dq) dq + G(q) = u - tau_f(dq) + tau_stop(q, dq), (n,) rad/s^2,
    written into ``ddq_out``.

    model : (n + 1, 26) the true rigid body, packed; friction : (3, n) table; stops : (4, n) table
    of the end stops (stiffness 0: none); q, dq (n,) rad, rad/s; u (n,) N m, the actuator torque
    plus tau_p; work: scratch of 2 n + the dynamics' size.
    """
    n = q.shape[0]
    drive, stop = work[:n], work[n:2 * n]
    friction_torque(friction, dq, drive)
    hard_stop_torque(stops, q, dq, stop)
    for i in range(n):
        drive[i] = u[i] - drive[i]
        if stop[i] != 0.0:  # in contact (adding 0.0 elsewhere would change nothing but a -0.0)
            drive[i] += stop[i]
    rbd_kernels.forward_dynamics(model, q, dq, drive, ddq_out, work[2 * n:])


plant_acceleration = compile_kernel(plant_acceleration, inline="always")


def rk4_plant_step(model, friction, stops, q, dq, tau, tau_p, h, work):
    """One Runge-Kutta step of the plant, in place on q, dq.

    tau : (3, n) N m, the actuator torque at the step's start, middle and end (one row thrice when
    it is held); tau_p : (3, n) N m, the time-only torques at the same times (a row block of
    :func:`~exosmc.plant.parts.perturbation.perturbation_block`); friction, stops: the tables of
    :func:`plant_acceleration`; h s; work: :func:`workspace_size`.
    """
    n = q.shape[0]
    u, x = work[0:n], work[n:2 * n]
    v2, v3, v4 = work[2 * n:3 * n], work[3 * n:4 * n], work[4 * n:5 * n]
    a1, a2, a3, a4 = work[5 * n:6 * n], work[6 * n:7 * n], work[7 * n:8 * n], work[8 * n:9 * n]
    rest = work[9 * n:]
    half = 0.5 * h
    for i in range(n):
        u[i] = tau[0, i] + tau_p[0, i]
    plant_acceleration(model, friction, stops, q, dq, u, a1, rest)
    rk4_stage(q, dq, dq, a1, half, x, v2)
    for i in range(n):
        u[i] = tau[1, i] + tau_p[1, i]
    plant_acceleration(model, friction, stops, x, v2, u, a2, rest)
    rk4_stage(q, dq, v2, a2, half, x, v3)
    plant_acceleration(model, friction, stops, x, v3, u, a3, rest)
    rk4_stage(q, dq, v3, a3, h, x, v4)
    for i in range(n):
        u[i] = tau[2, i] + tau_p[2, i]
    plant_acceleration(model, friction, stops, x, v4, u, a4, rest)
    rk4_combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h, q, dq)


rk4_plant_step = compile_kernel(rk4_plant_step)


@dataclass(frozen=True)
class PlantKernel:
    """The arrays a compiled step of a plant takes.

    Attributes
    ----------
    model : (n + 1, 26) ndarray
        The true rigid body, packed.
    friction : (3, n) ndarray
        :meth:`~exosmc.plant.parts.friction.JointFriction.table` (zero friction when it is off).
    stops : (4, n) ndarray
        :meth:`~exosmc.plant.parts.hard_stops.JointHardStops.table` (no stops when it is off).
    perturbation : tuple
        :meth:`~exosmc.plant.parts.perturbation.ExternalPerturbation.tables` (no term when off).
    """

    model: np.ndarray
    friction: np.ndarray
    stops: np.ndarray
    perturbation: tuple


def no_perturbation(n: int) -> tuple:
    """The tau_p tables of a plant without external torques."""
    empty = np.zeros((0, n))
    return empty, empty, empty, np.zeros(0), np.zeros((0, n)), 0.0
