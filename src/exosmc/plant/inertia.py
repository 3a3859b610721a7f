"""Rigid-body inertia arithmetic: combining two bodies fixed to the same link."""

from __future__ import annotations

import numpy as np


def combine_bodies(
    mass_a: float, com_a: np.ndarray, inertia_a: np.ndarray, mass_b: float, com_b: np.ndarray, inertia_b: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about that centre of two bodies rigidly joined.

    Parameters
    ----------
    mass_a, mass_b : float
        kg.
    com_a, com_b : (3,) ndarray
        Centres of mass in a common frame, m.
    inertia_a, inertia_b : (3, 3) ndarray
        Inertia of each body about its own centre of mass, common-frame axes, kg m^2.

    Returns
    -------
    mass : float
    com : (3,) ndarray
    inertia : (3, 3) ndarray
        About the combined centre of mass (parallel-axis theorem).
    """
    mass = mass_a + mass_b
    com = (mass_a * np.asarray(com_a) + mass_b * np.asarray(com_b)) / mass
    inertia = np.zeros((3, 3))
    for m, c, I in ((mass_a, com_a, inertia_a), (mass_b, com_b, inertia_b)):
        r = np.asarray(c) - com
        inertia += np.asarray(I) + m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia
