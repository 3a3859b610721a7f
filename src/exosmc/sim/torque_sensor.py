"""What a law that asks for the previous torque (:class:`~exosmc.control.contract.NeedsAppliedTorque`,
such as STA-TDE's time-delay estimate) is given: the command it sent, or a joint torque sensor's
reading of the torque the plant got.

A device controller knows its own command; the torque the drive really delivered over the sample
(after its delay, rate limit, torque loop, jitter and faults, averaged over the sample) is known
only through a joint torque sensor. Without one (the default, ``[sensors] torque_sensor = false``)
the law gets the command of the previous sample, as sent to the drive. With one, it gets

    x_k = tau_k + sigma w_k                      (tau_k: the torque applied over sample k, N m)
    y_k = y_{k-1} + a (x_k - y_{k-1}),  a = 1 - exp(-2 pi f_c dt),  y_0 = x_0

w_k standard normal draws from the run's Generator, sigma ``torque_noise_std`` N m, f_c
``torque_cutoff`` Hz (0: no filter, y_k = x_k), the reading of a strain-gauge sensor through its
first-order bandwidth. One kernel, :func:`sense_torque_kernel`, is this component in both loops.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc.jit import compile_kernel, ready
from exosmc.packing import pack, table
from exosmc.sim.slots import FEEDBACK_SIGNATURE

#: Rows of the torque-sensor table.
TABLE_ROWS = ("on", "noise_std", "cutoff")


def sense_torque_kernel(table, noise, k, dt, command, tau, state, out):
    """The previous torque a law is given after sample k, written into ``out`` (n,) N m.

    table : (3, n): 1.0 where a torque sensor measures the joint (0.0: the command), its noise
    standard deviation N m, its cut-off Hz (0: none). noise : (m, n) standard normal draws (row k
    is this sample's; a single row of zeros when the noise is off). command, tau : (n,) N m, the
    command of sample k and the torque applied over it. state : (n + 1,) the filtered reading and
    1.0 once a sample has been read. dt : the sampling period, s.
    """
    n = command.shape[0]
    started = state[n] > 0.0
    row = k if noise.shape[0] > 1 else 0
    for i in range(n):
        if table[0, i] > 0.0:
            value = tau[i] + table[1, i] * noise[row, i]
            cutoff = table[2, i]
            if cutoff > 0.0 and started:
                a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
                value = state[i] + a * (value - state[i])
            state[i] = value
            out[i] = value
        else:
            out[i] = command[i]
    state[n] = 1.0


sense_torque_kernel = compile_kernel(sense_torque_kernel)


def feedback_slot(params, state, k, dt, command, tau, out):
    """The feedback-slot kernel (:data:`~exosmc.sim.slots.FEEDBACK_SIGNATURE`):
    :func:`sense_torque_kernel` with ``params`` the packed (table, noise)."""
    sense_torque_kernel(table(params, 0), table(params, 1), k, dt, command, tau, state, out)


feedback_slot = compile_kernel(feedback_slot, FEEDBACK_SIGNATURE)


def torque_table(n: int) -> np.ndarray:
    """The (3, n) table of no torque sensor: the law is given its own command."""
    return np.zeros((len(TABLE_ROWS), n))


def feedback_slot_of(torque: np.ndarray, noise: np.ndarray, n: int) -> tuple:
    """(kernel, params, state) of the feedback slot for a torque table (3, n) and noise (m or 1, n)."""
    return ready(feedback_slot), pack(torque, noise), np.zeros(n + 1)


__all__ = ["TABLE_ROWS", "feedback_slot", "feedback_slot_of", "sense_torque_kernel", "torque_table"]
