"""Levant's robust exact differentiator of arbitrary order, discretised for sampled data.

The differentiator of order r (Levant 2003, "Higher-order sliding modes, differentiation and
output-feedback control", Int. J. Control 76(9-10)) in its non-recursive form, for a signal f whose
(r + 1)-th derivative is bounded by L, per joint::

    sigma   = z_0 - f
    dz_j/dt = -lambda_{r-j} L^{(j+1)/(r+1)} |sigma|^{(r-j)/(r+1)} sign(sigma) + z_{j+1},   j = 0 .. r-1
    dz_r/dt = -lambda_0 L sign(sigma)

z_j estimates f^(j): z_1 is the velocity, z_2 (r >= 2) the acceleration. The parameters
lambda_0 .. lambda_r are the ones listed for this form by Levant and Livne (European Journal of
Control, 2020, "Robust exact filtering differentiators"), :data:`LAMBDA`.

Sampled data (period T, the measurement f_k = the encoder's q_m at t_k): Livne and Levant's
discretisation (Automatica 50(8), 2014, "Proper discretization of homogeneous differentiators"),
explicit, with the Taylor terms that keep the continuous form's accuracy asymptotics::

    z_j,k+1 = z_j,k - T lambda_{r-j} L^{(j+1)/(r+1)} |sigma_k|^{(r-j)/(r+1)} sign(sigma_k)
              + sum_{s=1}^{r-j} T^s / s! z_{j+s},k,                     sigma_k = z_0,k - f_k

(j = r: the sum is empty and the power is 0). Its published accuracy: without noise
|z_j - f^(j)| <= mu_j L T^{r+1-j}; with noise bounded by eps (and T small enough)
|z_j - f^(j)| <= mu_j L^{j/(r+1)} eps^{(r+1-j)/(r+1)}: the velocity error of the second order
grows as eps^(2/3), the first order's as eps^(1/2).

Points the literature leaves to the implementation
--------------------------------------------------
1. Timing: z_k is a function of f_0 .. f_{k-1} (the form above); at sample k the controller gets
   z_1,k, then f_k updates the state to z_k+1.
2. Start: z_0,0 = f_0, the other z_j,0 = 0 (the arm starts at rest); the velocity of sample 0 is 0.
3. The Lipschitz constant (the rule), held per joint: L_i = ``levant_margin`` x max_j max_t
   |q_d,j^(r+1)(t)|, the largest (r+1)-th derivative of the task's reference over its joints, on
   the sample grid (:func:`~exosmc.sim.estimators.bounds.derivative_bound`), the same for every
   joint, and at least :data:`L_FLOOR`. The tracked arm's own (r+1)-th derivative exceeds the
   reference's by what the laws' switching and the plant's perturbation add, hence the margin
   (default 10^4, a campaign or a search may draw it); and it does so at every joint, the ones the
   reference barely moves too: with each joint's own reference bound (10^3 times smaller at the
   wrist than at the elbow here) the wrist's estimate was too slow and the runs stopped at its
   speed limit. A bound from the plant's own limits (the drives' torque rate through the smallest
   inertia) is 10^5-10^6 rad/s^3 here, and with it the estimate is noise, not velocity (the error
   grows as L^(1/3)).
"""

from __future__ import annotations

import numpy as np

from exosmc import libm
from exosmc.jit import compile_kernel
from exosmc.packing import table
from exosmc.sim.encoder import encoder_stage
from exosmc.sim.estimators.bounds import derivative_bound
from exosmc.sim.slots import SENSOR_SIGNATURE

#: lambda_0 .. lambda_r of the non-recursive form, by order r.
LAMBDA = {1: (1.1, 1.5), 2: (1.1, 2.12, 2.0), 3: (1.1, 3.06, 4.16, 3.0), 4: (1.1, 4.57, 9.30, 10.03, 5.0)}
ORDERS = tuple(LAMBDA)
#: The smallest Lipschitz constant the rule gives, rad/s^(r+1) (a reference at rest has none).
L_FLOOR = 1.0


def coefficients(order: int, lipschitz: np.ndarray) -> np.ndarray:
    """The (order + 1, n) table of lambda_{r-j} L_i^{(j+1)/(r+1)} the kernel takes (row j)."""
    lipschitz = np.asarray(lipschitz, dtype=float)
    lam = LAMBDA[order]
    return np.array([lam[order - j] * libm.power(lipschitz, (j + 1) / (order + 1)) for j in range(order + 1)])


def levant_kernel(c, state, dt, y, dq_out):
    """One sample of the differentiator per joint: ``dq_out`` (n,) rad/s gets z_1,k, then the
    measured position ``y`` (n,) rad updates the state (the module docstring's form).

    c : (r + 1, n) :func:`coefficients`. state : (n (r + 1) + 1,): z_0 .. z_r of joint i at
    [i (r + 1), (i + 1)(r + 1)), then 1.0 once a sample has been seen. dt : T, s."""
    width = c.shape[0]
    order = width - 1
    n = y.shape[0]
    started = state[n * width] > 0.0
    for i in range(n):
        base = i * width
        if not started:
            state[base] = y[i]
            for j in range(1, width):
                state[base + j] = 0.0
        dq_out[i] = state[base + 1]
        sigma = state[base] - y[i]
        magnitude = abs(sigma)
        sign = 1.0 if sigma > 0.0 else (-1.0 if sigma < 0.0 else 0.0)
        for j in range(width):  # ascending: z_{j+s} are still sample k's when z_j is updated
            taylor = 0.0
            factor = 1.0
            for s in range(1, order - j + 1):
                factor *= dt / s
                taylor += factor * state[base + j + s]
            power = magnitude ** ((order - j) / (order + 1.0)) if j < order else 1.0
            state[base + j] = state[base + j] - dt * c[j, i] * power * sign + taylor
    state[n * width] = 1.0


levant_kernel = compile_kernel(levant_kernel)


def levant_slot(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The sensor slot: the encoders (:func:`~exosmc.sim.encoder.measure_kernel`, params' tables
    0-2, state [0, 2n + 1)) for the position, then :func:`levant_kernel` (table 3, the rest of the
    state) for the velocity; the encoders' own velocity output is overwritten."""
    rest = encoder_stage(params, state, k, t, dt, q, dq, q_out, dq_out)
    levant_kernel(table(params, 3), rest, dt, q_out, dq_out)


levant_slot = compile_kernel(levant_slot, SENSOR_SIGNATURE)


def design(sensor, run) -> tuple[np.ndarray, int]:
    """(table, state size) of the differentiator for ``run`` (:class:`~exosmc.sim.slots.RunFacts`),
    by the rule of the module docstring (point 3)."""
    order = sensor.levant_order
    largest = derivative_bound(run.reference, run.dt, order + 1).max()
    lipschitz = np.full(run.n, max(sensor.levant_margin * largest, L_FLOOR))
    return coefficients(order, lipschitz), run.n * (order + 1) + 1
