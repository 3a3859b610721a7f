"""The encoders' kernel: quantisation, measurement noise, encoder faults and the velocity by
filtered backward difference (:func:`measure_kernel`), and the sensor slot of the encoders alone
(:func:`encoder_slot`). The velocity estimators (:mod:`exosmc.sim.estimators`) call the same kernel
for the position, then estimate the velocity from it.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.sim.faults import DROPOUT, STUCK, encoder_fault, no_faults
from exosmc.sim.slots import SENSOR_SIGNATURE

#: Rows of the sensor table.
TABLE_ROWS = ("step", "noise_std", "difference", "cutoff")


def measure_kernel(table, noise, faults, k, t, state, dt, q, dq, q_out, dq_out):
    """The measured (q, dq) at sample k, time t s, written into ``q_out``, ``dq_out`` (n,).

    table : (4, n): encoder step rad (0: exact), noise standard deviation rad, 1.0 for the
    velocity by difference (0.0: the true velocity), the difference's low-pass cut-off Hz (0: none).
    noise : (m, n) standard normal draws (row k is this sample's; a single row of zeros when the
    noise is off). faults : (F, 5) the encoder faults (:func:`exosmc.sim.faults.fault_table`).
    state : (2n + 1,) the last measured position, the filtered velocity, and 1.0 once a sample has
    been measured. dt : the sampling period, s.

    q_m = step round((q + std w_k + bias) / step), or the last q_m while stuck, or 0 in a dropout;
    the velocity by difference is (q_m,k - q_m,k-1) / dt through y_k = y_k-1 + a (x_k - y_k-1),
    a = 1 - exp(-2 pi f_c dt), and 0 at the first sample.
    """
    n = q.shape[0]
    started = state[2 * n] > 0.0
    row = k if noise.shape[0] > 1 else 0
    for i in range(n):
        value = q[i]
        std = table[1, i]
        if std > 0.0:
            value = value + std * noise[row, i]
        mode = 0
        if faults.shape[0] > 0:
            mode, bias = encoder_fault(faults, t, i)
            value = value + bias
        step = table[0, i]
        if step > 0.0:
            value = step * math.floor(value / step + 0.5)
        if mode == STUCK and started:
            value = state[i]
        elif mode == DROPOUT:
            value = 0.0
        q_out[i] = value
        if table[2, i] > 0.0:
            raw = (value - state[i]) / dt if started else 0.0
            cutoff = table[3, i]
            if cutoff > 0.0 and started:
                a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
                raw = state[n + i] + a * (raw - state[n + i])
            state[n + i] = raw
            dq_out[i] = raw
        else:
            dq_out[i] = dq[i]
        state[i] = value
    state[2 * n] = 1.0


measure_kernel = compile_kernel(measure_kernel)


def encoder_stage(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The encoders of an estimator's sensor slot: :func:`measure_kernel` on ``params``' tables 0-2
    and ``state[:2n + 1]``; returns the rest of ``state`` (the estimator's). ``dq_out`` gets the
    encoders' velocity output, for the estimator to overwrite."""
    n = q.shape[0]
    measure_kernel(table(params, 0), table(params, 1), table(params, 2), k, t, state[:2 * n + 1], dt, q, dq,
                   q_out, dq_out)
    return state[2 * n + 1:]


encoder_stage = compile_kernel(encoder_stage)


def encoder_slot(params, state, k, t, dt, q, dq, q_out, dq_out):
    """The sensor-slot kernel (:data:`~exosmc.sim.slots.SENSOR_SIGNATURE`) of the encoders:
    :func:`measure_kernel` with ``params`` the packed (table, noise, faults)."""
    measure_kernel(table(params, 0), table(params, 1), table(params, 2), k, t, state, dt, q, dq, q_out, dq_out)


encoder_slot = compile_kernel(encoder_slot, SENSOR_SIGNATURE)


def ideal_table(n: int) -> np.ndarray:
    """The sensor table of a sensor that measures the true state."""
    return np.zeros((len(TABLE_ROWS), n))


def ideal_slot(n: int) -> tuple:
    """The sensor slot of the ideal sensor: the true state (the encoder kernel with an exact table,
    no noise and no faults)."""
    return ready(encoder_slot), pack(ideal_table(n), np.zeros((1, n)), no_faults()), np.zeros(2 * n + 1)
