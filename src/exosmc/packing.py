"""A component's parameters as one read-only float64 array: the tables it needs, packed.

Every slot kernel of the closed loop takes its parameters as one flat array (so that each slot
kind has one signature whatever the component needs); :func:`pack` lays the tables out and
:func:`table` gives table i back as a 2-D view inside a kernel:

    params = [count, rows_0, cols_0, ..., rows_c-1, cols_c-1, table_0 (row-major), table_1, ...]
"""

from __future__ import annotations

import numpy as np

from exosmc.jit import compile_kernel


def pack(*tables) -> np.ndarray:
    """The tables (each 0-, 1- or 2-D; a vector is one row, a number one cell) as one read-only
    contiguous float64 array."""
    shaped = [np.atleast_2d(np.asarray(t, dtype=float)) for t in tables]
    for t in shaped:
        if t.ndim != 2:
            raise ValueError(f"pack: a table must have at most 2 dimensions, not {t.ndim}")
    header = [float(len(shaped))] + [float(d) for t in shaped for d in t.shape]
    flat = np.concatenate([np.asarray(header)] + [t.reshape(-1) for t in shaped])
    flat = np.ascontiguousarray(flat)
    flat.setflags(write=False)
    return flat


def table(params, i):
    """Table i of ``params`` (made by :func:`pack`) as a (rows, cols) view."""
    count = int(params[0])
    start = 1 + 2 * count
    for j in range(i):
        start += int(params[1 + 2 * j]) * int(params[2 + 2 * j])
    rows, cols = int(params[1 + 2 * i]), int(params[2 + 2 * i])
    return params[start:start + rows * cols].reshape((rows, cols))


table = compile_kernel(table, inline="always")


def unpack(params: np.ndarray) -> list[np.ndarray]:
    """Every table of ``params``, in order (for tests and descriptions)."""
    return [np.asarray(table(params, i)) for i in range(int(params[0]))]


__all__ = ["pack", "table", "unpack"]
