"""The PPF-FTSMC law compiled with Numba: the same equations as :meth:`PPFTSMC._law_numpy`, written
per joint with scalar math, for real-time use. Optional: install the ``fast`` extra (``numba``).

The kernel does not check its arguments: :meth:`exosmc.PPFTSMC.torque` checks every array (shape,
dtype, finiteness) before it calls it, and nothing else may.

Agreement with the NumPy reference is tested to 1e-12 relative; the two are not bit-identical,
because NumPy and LLVM evaluate exp, atanh and pow with different (correctly rounded to within an
ulp) routines.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc.jit import AVAILABLE, compile_kernel

#: Row order of the gain table passed to the kernel.
GAIN_ORDER = ("k", "lambda", "phi_f", "phi_0", "delta", "alpha", "mu", "gamma_u", "gamma_l", "nu_1", "nu_2",
              "beta_1", "beta_2", "beta_3", "beta_4", "funnel_margin")
#: Row order of the kernel's output table.
OUT_ROWS = ("a", "eps", "s", "phi", "r", "star", "outside")


def gain_table(gains: dict) -> np.ndarray:
    """(len(GAIN_ORDER), n) contiguous table of per-joint gains."""
    return np.ascontiguousarray(np.array([gains[name] for name in GAIN_ORDER], dtype=float))


def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def _law(t, e_all, de_all, ddq_d, g, out):  # pragma: no cover - compiled; tested against NumPy
    n = e_all.shape[0]
    outside_count = 0
    for i in range(n):
        k, lam, phi_f, phi_0, delta, alpha = g[0, i], g[1, i], g[2, i], g[3, i], g[4, i], g[5, i]
        mu, gamma_u, gamma_l, nu_1, nu_2 = g[6, i], g[7, i], g[8, i], g[9, i], g[10, i]
        beta_1, beta_2, beta_3, beta_4, margin = g[11, i], g[12, i], g[13, i], g[14, i], g[15, i]

        decay = math.exp(-alpha * t)
        spread = phi_0 - phi_f
        phi = phi_f + spread * decay
        dphi = -alpha * spread * decay
        ddphi = alpha**2 * spread * decay
        bound = delta * phi

        e = e_all[i]
        de = de_all[i]
        outside = abs(e) >= bound
        if outside:
            outside_count += 1
        limit = (1.0 - margin) * bound
        if e > limit:
            e = limit
        elif e < -limit:
            e = -limit

        gap = bound * bound - e * e
        r = delta / gap
        eps = math.atanh(e / bound)
        v = phi * de - dphi * e
        deps = r * v
        dr = 2.0 * delta * (e * de - delta * delta * phi * dphi) / (gap * gap)

        abs_eps = abs(eps)
        sign_eps = _sign(eps)
        gamma = 1.0 + gamma_u if abs_eps > 1.0 else 1.0 - gamma_l
        s = deps + k * eps + lam * abs_eps**gamma * sign_eps

        star = abs_eps ** (gamma - 1.0) * deps if abs_eps > 0.0 else mu * _sign(deps)
        sat = min(max(star, -mu), mu)

        tau0 = dr * v - r * ddphi * e + k * deps + lam * gamma * sat
        abs_s = abs(s)
        sign_s = _sign(s)
        reaching = beta_1 * s + beta_2 * abs_s**nu_1 * sign_s + beta_3 * abs_s**nu_2 * sign_s + beta_4 * sign_s
        w = 1.0 / (phi * r)

        out[0, i] = ddq_d[i] - w * (tau0 + reaching)
        out[1, i] = eps
        out[2, i] = s
        out[3, i] = phi
        out[4, i] = r
        out[5, i] = star
        out[6, i] = 1.0 if outside else 0.0
    return outside_count


if AVAILABLE:
    _sign = compile_kernel(_sign, inline="always")
    ppf_ftsmc_law = compile_kernel(_law)
else:  # pragma: no cover
    ppf_ftsmc_law = None
