"""Fixed-step integration of the plant with the torque held (zero-order hold)."""

from __future__ import annotations

from typing import Callable

import numpy as np

Acceleration = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def rk4_step(acceleration: Acceleration, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, h: float):
    """One classical Runge-Kutta step of q'' = acceleration(t, q, dq, tau), tau constant.

    Parameters
    ----------
    acceleration : callable
        (t s, q (n,) rad, dq (n,) rad/s, tau (n,) N m) -> ddq (n,) rad/s^2.
    t : float
        Time at the start of the step, s.
    q, dq : (n,)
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
    a1 = acceleration(t, q, dq, tau)
    v2 = dq + half * a1
    a2 = acceleration(t + half, q + half * dq, v2, tau)
    v3 = dq + half * a2
    a3 = acceleration(t + half, q + half * v2, v3, tau)
    v4 = dq + h * a3
    a4 = acceleration(t + h, q + h * v3, v4, tau)
    sixth = h / 6.0
    return q + sixth * (dq + 2.0 * (v2 + v3) + v4), dq + sixth * (a1 + 2.0 * (a2 + a3) + a4)


def rk4_step_forced(forced_acceleration, q: np.ndarray, dq: np.ndarray, u_start: np.ndarray,
                    u_mid: np.ndarray, u_end: np.ndarray, h: float):
    """:func:`rk4_step` for a plant whose only explicit time dependence is a known input u(t).

    Parameters
    ----------
    forced_acceleration : callable
        (q, dq, u) -> ddq, with u the total joint torque (n,) N m.
    u_start, u_mid, u_end : (n,)
        u at the step's start, middle and end (the held torque plus tau_p at those times).

    Returns
    -------
    q, dq : (n,) after the step; the same arithmetic as :func:`rk4_step`.
    """
    half = 0.5 * h
    a1 = forced_acceleration(q, dq, u_start)
    v2 = dq + half * a1
    a2 = forced_acceleration(q + half * dq, v2, u_mid)
    v3 = dq + half * a2
    a3 = forced_acceleration(q + half * v2, v3, u_mid)
    v4 = dq + h * a3
    a4 = forced_acceleration(q + h * v3, v4, u_end)
    sixth = h / 6.0
    return q + sixth * (dq + 2.0 * (v2 + v3) + v4), dq + sixth * (a1 + 2.0 * (a2 + a3) + a4)
