"""Modified (Craig) Denavit-Hartenberg transforms."""

from __future__ import annotations

import numpy as np


def mdh_transform(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """Homogeneous transform of frame i in frame i-1: Rx(alpha) Tx(a) Tz(d) Rz(theta) (Tz, Rz commute).

    Parameters
    ----------
    alpha, a, d, theta : float
        alpha(i-1) rad, a(i-1) m, d(i) m, theta(i) rad.

    Returns
    -------
    (4, 4) ndarray
    """
    ca, sa = np.cos(alpha), np.sin(alpha)
    ct, st = np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
