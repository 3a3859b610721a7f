"""Khalil's high-gain observer of the velocity, discretised exactly, its output saturated.

Per joint, for q'' = phi with phi unknown (taken as 0, the observer's nominal model), and the
measurement y = q_m (Khalil and Praly 2014, "High-gain observers in nonlinear feedback control",
Int. J. Robust Nonlinear Control 24(6); Khalil, "Nonlinear Systems", 3rd ed., section 14.5)::

    dx1/dt = x2 + (alpha_1 / eps) (y - x1)
    dx2/dt =      (alpha_2 / eps^2) (y - x1)

alpha_1 = 2, alpha_2 = 1: both observer poles at -1/eps (s^2 + alpha_1 s + alpha_2 = (s + 1)^2 in
the time scaled by eps). For a ramp of the position the velocity estimate lags by 2 eps (2 eps + T/2 sampled); noise
enters the velocity amplified by 1/eps.

Sampled data (period T, y held over the period): the exact zero-order-hold discretisation
x_k+1 = Phi x_k + Gamma y_k, Phi = exp(A T), Gamma = int_0^T exp(A s) ds B (one matrix
exponential of the augmented [[A, B], [0, 0]], SciPy's ``expm``), the same for every joint. It is
stable for any eps > 0 and T (Dabroom and Khalil 1999, "Discrete-time implementation of high-gain
observers for numerical differentiation", Int. J. Control 72(17), recommend a discretisation that
keeps the poles' places; the exact one does).

The controller gets sat(x2,k, M) (x_k from y_0 .. y_{k-1}), the saturation that keeps the
observer's peaking (its transient from a wrong start, of order 1/eps) out of the control:
M_i = ``high_gain_saturation`` rad/s, or, when 0 (the default), 2 max_t |dq_d,i(t)| + 1 rad/s from
the task's reference. Start: x_0 = (y_0, 0) (the arm at rest).
"""

from __future__ import annotations

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.packing import table
from exosmc.sim.encoder import encoder_stage
from exosmc.sim.estimators.bounds import derivative_bound
from exosmc.sim.slots import SENSOR_SIGNATURE

ALPHA = (2.0, 1.0)
#: Rows of the observer's table: Phi (row-major), Gamma, then the saturation M per joint.
TABLE_ROWS = ("phi_00", "phi_01", "phi_10", "phi_11", "gamma_0", "gamma_1", "saturation")


def discretised(eps: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi (2, 2), Gamma (2,)) of the observer with gain parameter ``eps`` s at period ``dt`` s."""
    from scipy.linalg import expm

    a1, a2 = ALPHA
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = [[-a1 / eps, 1.0], [-a2 / eps**2, 0.0]]
    augmented[:2, 2] = [a1 / eps, a2 / eps**2]
    block = expm(augmented * dt)
    return block[:2, :2], block[:2, 2]


def high_gain_kernel(tab, state, dt, y, dq_out):
    """One sample of the observer per joint: ``dq_out`` (n,) rad/s gets sat(x2,k, M), then the
    measured ``y`` (n,) rad updates the state to x_k+1.

    tab : (7, n) :data:`TABLE_ROWS`. state : (2n + 1,): (x1, x2) of joint i at [2i, 2i + 2), then
    1.0 once a sample has been seen."""
    n = y.shape[0]
    started = state[2 * n] > 0.0
    for i in range(n):
        b = 2 * i
        if not started:
            state[b] = y[i]
            state[b + 1] = 0.0
        limit = tab[6, i]
        dq_out[i] = min(max(state[b + 1], -limit), limit)
        x1, x2 = state[b], state[b + 1]
        state[b] = tab[0, i] * x1 + tab[1, i] * x2 + tab[4, i] * y[i]
        state[b + 1] = tab[2, i] * x1 + tab[3, i] * x2 + tab[5, i] * y[i]
    state[2 * n] = 1.0


high_gain_kernel = compile_kernel(high_gain_kernel)


def high_gain_slot(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The sensor slot: the encoders for the position (tables 0-2, state [0, 2n + 1)), then
    :func:`high_gain_kernel` (table 3, the rest of the state) for the velocity."""
    rest = encoder_stage(params, state, k, t, dt, q, dq, q_out, dq_out)
    high_gain_kernel(table(params, 3), rest, dt, q_out, dq_out)


high_gain_slot = compile_kernel(high_gain_slot, SENSOR_SIGNATURE)


def design(sensor, run) -> tuple[np.ndarray, int]:
    """(table (7, n), state size) for ``run``: the discretised observer and the saturation rule."""
    phi, gamma = discretised(sensor.high_gain_epsilon, run.dt)
    if sensor.high_gain_saturation > 0.0:
        limit = np.full(run.n, sensor.high_gain_saturation)
    else:
        limit = 2.0 * derivative_bound(run.reference, run.dt, 1) + 1.0
    tab = np.empty((len(TABLE_ROWS), run.n))
    tab[:4] = phi.reshape(4, 1)
    tab[4:6] = gamma.reshape(2, 1)
    tab[6] = limit
    return tab, 2 * run.n + 1
