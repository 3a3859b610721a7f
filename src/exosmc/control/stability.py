"""The paper's stability argument, evaluated along a run: condition (26) and V2 = 1/2 s's (24)."""

from __future__ import annotations

import numpy as np

from exosmc.checks import held_from


def stability_condition(t: np.ndarray, r: np.ndarray, phi: np.ndarray, n_bar, beta_4) -> dict:
    """Check beta_4,i >= N_bar,i |r_i phi_i| (eq. 26) at every sample.

    Parameters
    ----------
    t : (m,) s
    r, phi : (m, n)
        The PPF-FTSMC's r (1/rad) and phi (rad) along the run (``Result.diagnostics``).
    n_bar : float or (n,)
        Assumed bound on the lumped uncertainty |N_i|, rad/s^2.
    beta_4 : float or (n,)
        The switching gain in use.

    Returns
    -------
    dict
        ``holds`` (m, n) bool; ``fraction_held`` (n,) share of samples where it held;
        ``always_held`` (n,) bool; ``held_from`` (n,) first time from which it held to the end
        (NaN if it never settled); ``required_beta_4`` (n,) the smallest beta_4 that would satisfy
        it along the whole run; ``max_n_bar_covered`` (n,) the largest N_bar beta_4 covers
        throughout.
    """
    t = np.asarray(t)
    r_phi = np.abs(np.asarray(r) * np.asarray(phi))
    n_bar = np.broadcast_to(np.asarray(n_bar, dtype=float), r_phi.shape[1:])
    beta_4 = np.broadcast_to(np.asarray(beta_4, dtype=float), r_phi.shape[1:])
    holds = beta_4 >= n_bar * r_phi
    peak = r_phi.max(axis=0)
    return {
        "holds": holds,
        "fraction_held": holds.mean(axis=0),
        "always_held": holds.all(axis=0),
        "held_from": held_from(t, holds),
        "required_beta_4": n_bar * peak,
        "max_n_bar_covered": beta_4 / peak,
    }


def lyapunov_v2(t: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """V2 = 1/2 s's along the run and its numerical time derivative (eq. 24).

    Parameters
    ----------
    t : (m,) s
    s : (m, n) sliding variables.

    Returns
    -------
    V2 : (m,)
    dV2 : (m,) by second-order central differences (one-sided at the ends).
    """
    s = np.asarray(s)
    v2 = 0.5 * np.einsum("ij,ij->i", s, s)
    return v2, np.gradient(v2, np.asarray(t))
