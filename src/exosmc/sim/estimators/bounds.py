"""The bounds an estimator's design takes from the task's reference."""

from __future__ import annotations

import numpy as np


def derivative_bound(reference, dt: float, order: int) -> np.ndarray:
    """max over the samples of |d^order q_d / dt^order| per joint, (n,) rad/s^order.

    ``reference`` is the run's (q_d, dq_d, ddq_d), each (m, n) at the samples t_k = k dt; orders
    above 2 are backward differences of ddq_d (exact to O(dt) for the task's quintic splines, whose
    derivatives are continuous up to the fourth)."""
    if reference is None:
        raise ValueError("this velocity estimator is designed from the task's reference; the run has none")
    q_d, dq_d, ddq_d = (np.asarray(a, dtype=float) for a in reference)
    if order <= 2:
        values = (q_d, dq_d, ddq_d)[order]
    else:
        values = np.diff(ddq_d, order - 2, axis=0) / dt ** (order - 2)
    return np.abs(values).max(axis=0) if len(values) else np.zeros(q_d.shape[1])
