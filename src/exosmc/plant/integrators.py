"""Fixed-step integration of the plant with the torque held (zero-order hold): the classical
Runge-Kutta method, its tableau written once, as two kernels over plain arrays.

:func:`rk4_stage` forms a stage's state and :func:`rk4_combine` the step's result. The compiled
plant step (:func:`exosmc.plant.kernels.rk4_plant_step`) and :func:`rk4_step` /
:func:`rk4_step_staged` (for plants seen only as Python callables) both call them, so every path
performs the same floating-point operations in the same order.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.simd import get, put

Acceleration = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def rk4_stage(q, dq, v_prev, a_prev, c, x_out, v_out):
    """A stage's state: x = q + c v_prev, v = dq + c a_prev, each (n,), written in place; or each
    a lane array (n, W) of W runs (:mod:`exosmc.simd`), every lane the same arithmetic."""
    for i in range(q.shape[0]):
        put(x_out, i, get(q, i) + c * get(v_prev, i))
        put(v_out, i, get(dq, i) + c * get(a_prev, i))


def rk4_combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h, q_out, dq_out):
    """The step's result from its stages: q + h/6 (dq + 2 (v2 + v3) + v4), dq + h/6 (a1 + 2 (a2 +
    a3) + a4), written in place (``q_out`` may be ``q``); (n,) arrays or lane arrays (n, W)."""
    sixth = h / 6.0
    for i in range(q.shape[0]):
        q_next = get(q, i) + sixth * (get(dq, i) + 2.0 * (get(v2, i) + get(v3, i)) + get(v4, i))
        put(dq_out, i, get(dq, i) + sixth * (get(a1, i) + 2.0 * (get(a2, i) + get(a3, i)) + get(a4, i)))
        put(q_out, i, q_next)


rk4_stage = compile_kernel(rk4_stage, inline="always")
rk4_combine = compile_kernel(rk4_combine, inline="always")


def _rk4(accelerations, q: np.ndarray, dq: np.ndarray, h: float):
    """One step with ``accelerations`` = (f_start, f_mid, f_end), each (q, dq) -> ddq (n,)."""
    f_start, f_mid, f_end = accelerations
    q, dq = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(dq, dtype=float)  # what kernels take
    half = 0.5 * h
    x, v2, v3, v4 = (np.empty_like(q) for _ in range(4))
    a1 = np.ascontiguousarray(f_start(q, dq), dtype=float)
    rk4_stage(q, dq, dq, a1, half, x, v2)
    a2 = np.ascontiguousarray(f_mid(x, v2), dtype=float)
    x = np.empty_like(q)  # a stage's x may be kept by the callable: never reuse it
    rk4_stage(q, dq, v2, a2, half, x, v3)
    a3 = np.ascontiguousarray(f_mid(x, v3), dtype=float)
    x = np.empty_like(q)
    rk4_stage(q, dq, v3, a3, h, x, v4)
    a4 = np.ascontiguousarray(f_end(x, v4), dtype=float)
    q_next, dq_next = np.empty_like(q), np.empty_like(q)
    rk4_combine(q, dq, v2, v3, v4, a1, a2, a3, a4, h, q_next, dq_next)
    return q_next, dq_next


def rk4_step(acceleration: Acceleration, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, h: float):
    """One classical Runge-Kutta step of q'' = acceleration(t, q, dq, tau), tau constant.

    Parameters
    ----------
    acceleration : callable
        (t s, q (n,) rad, dq (n,) rad/s, tau (n,) N m) -> ddq (n,) rad/s^2.
    t : float
        Time at the start of the step, s.
    q, dq : (n,) float64
        State at t.
    tau : (n,)
        Held torque, N m.
    h : float
        Step, s.

    Returns
    -------
    q, dq : (n,) at t + h.
    """
    half = 0.5 * h
    return _rk4((lambda x, v: acceleration(t, x, v, tau), lambda x, v: acceleration(t + half, x, v, tau),
                 lambda x, v: acceleration(t + h, x, v, tau)), q, dq, h)


def rk4_step_staged(acceleration: Acceleration, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                    h: float):
    """:func:`rk4_step` with the torque given at the step's start, middle and end: ``tau`` (3, n)
    N m (an actuator whose torque moves within the step); the same arithmetic."""
    half = 0.5 * h
    return _rk4((lambda x, v: acceleration(t, x, v, tau[0]), lambda x, v: acceleration(t + half, x, v, tau[1]),
                 lambda x, v: acceleration(t + h, x, v, tau[2])), q, dq, h)
