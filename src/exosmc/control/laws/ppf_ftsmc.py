"""Prescribed-performance fast terminal sliding mode control (PPF-FTSMC), paper eqs. (6)-(23).

Per joint i (all gains diagonal, so everything is element-wise):

    e      = q - q_d                                   tracking error, rad
    phi(t) = phi_f - (phi_f - phi_0) exp(-alpha t)     funnel, rad      (7)
    eps    = atanh(e / (delta phi))                    transformed error (10)
    r      = delta / (delta^2 phi^2 - e^2)
    deps   = r (phi de - dphi e)                                        (11)
    s      = deps + k eps + lambda |eps|^gamma sign(eps)                 (12)
    gamma  = 1 + gamma_u if |eps| > 1 else 1 - gamma_l                   (13)
    tau0   = dr (phi de - dphi e) - r ddphi e + k deps + lambda gamma sat(|eps|^(gamma-1) deps, mu)  (20)
    w      = 1 / (phi r)
    tau    = D0 (ddq_d - w (tau0 + beta_1 s + beta_2 sig^nu_1(s) + beta_3 sig^nu_2(s)
                            + beta_4 sign(s))) + F                       (19), (22), (23)

Numerical points the paper leaves open (spec, points 1-3):

1. eps = 0: |eps|^(gamma-1) is infinite; its saturated product has the limit mu sign(deps) (0 when
   deps = 0 too), which is what we use. No inf or NaN is formed.
2. |e| >= delta phi (the error leaves the funnel): eps is undefined. We evaluate the whole law at
   the error clipped to +-(1 - funnel_margin) delta phi, the de term unchanged, so the controller
   keeps pushing the error back with a large but finite torque. Every exit (a joint going from
   inside to outside) is counted, with the time of the first, in :attr:`PPFTSMC.diagnostics`.
   Inside the clipped band the law is exactly the paper's.
3. The initial error must satisfy |e(0)| < delta phi_0; the closed loop checks it.

The torque is D0 a + F with a = ddq_d - w (tau0 + reaching), computed as one recursive Newton-Euler
pass, rnea(q, dq, a), which is the same quantity without forming D0. The law is one function,
:func:`ppf_ftsmc_law`, written per joint with scalar math: compiled with Numba when it is installed
(for ``torque`` and for the compiled closed loop alike), run as Python otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc import libm
from exosmc.checks import finite_time
from exosmc.control.contract import register
from exosmc.control.gains import SLOPE, GainError, gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.jit import compile_kernel
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot

_REACHING = ("a reaching gain of (22), from a tenth of the paper's 1 to a hundred times it, where the reaching law "
             "alone saturates the drives")

#: The gains, defaults from paper eq. (27); the kernel's table rows follow ppf_kernel.GAIN_ORDER. The exponents,
#: mu, delta and the margin are not searched: they shape the law's structure, and (26)'s proof holds for them as set.
GAINS = (
    gain("k", 150.0, unit="1/s", doc="linear term of the sliding surface (12)",
         search=search(5.0, 1000.0, SLOPE)),
    gain("lambda", 100.0, unit="1/s", doc="terminal term of the sliding surface (12)",
         search=search(5.0, 1000.0, SLOPE)),
    gain("phi_f", 0.01, unit="rad", doc="final funnel half-width, times delta (7)",
         search=search(0.002, 0.05, "from 2 mrad, a few encoder steps and the noise of the device's sensors, to 0.05 rad, the bottom of phi_0's range (phi_0 > phi_f always)")),
    gain("phi_0", 0.1, unit="rad", doc="initial funnel half-width, times delta (7)",
         search=search(0.05, 0.5, "from 0.05 rad, the top of phi_f's range, to 0.5 rad, beyond which the funnel no longer bounds a start error of a few degrees")),
    gain("delta", 1.0, high=1.0, high_open=False, doc="funnel scale (10)"),
    gain("alpha", 2.0, unit="1/s", doc="funnel convergence rate (7)",
         search=search(0.2, 20.0, "the funnel's time constant from 5 s (most of the lap) down to 50 ms (faster than the drives' bandwidth lets the error follow)")),
    gain("mu", 0.3, doc="saturation level of the terminal term's derivative (20)"),
    gain("gamma_u", 0.2, doc="exponent above 1 for |eps| > 1 (13)"),
    gain("gamma_l", 0.4, high=0.5, doc="exponent below 1 for |eps| <= 1 (13)"),
    gain("nu_1", 1.7, low=1.0, doc="exponent of the fast reaching term (22)"),
    gain("nu_2", 0.7, low=0.5, high=1.0, doc="exponent of the finite-time reaching term (22)"),
    gain("beta_1", 1.0, low_open=False, unit="1/s", doc="linear reaching gain (22)",
         search=search(0.1, 100.0, _REACHING)),
    gain("beta_2", 1.0, low_open=False, doc="fast reaching gain (22)",
         search=search(0.1, 100.0, _REACHING)),
    gain("beta_3", 1.0, low_open=False, doc="finite-time reaching gain (22)",
         search=search(0.1, 100.0, _REACHING)),
    gain("beta_4", 0.3, doc="switching gain, stability condition (26)",
         search=search(0.01, 10.0, "from 0.01, a tenth of what the stability condition (26) asks on the paper's bounds, to 10, where its chattering saturates the drives")),
    # Not in the paper: outside the funnel the transform is evaluated at the error clipped to
    # (1 - funnel_margin) delta phi, so torques stay finite (spec point 2).
    gain("funnel_margin", 0.001, high=0.5, doc="clipping margin outside the funnel (not in the paper)"),
)


def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


_sign = compile_kernel(_sign, inline="always")

#: Rows of the signals table.
SIGNALS = ("eps", "s", "phi", "r")


def ppf_ftsmc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """The law of eqs. (6)-(23) per joint (see the module docstring), as a compiled law kernel
    (:mod:`exosmc.control.kernel`). Gain rows follow :data:`GAINS`.

    state (3n + 1,): [0, n) joints outside the funnel at the last call (1.0 or 0.0), [n, 2n) funnel
    exits per joint, [2n] time of the first exit (NaN: none yet), [2n + 1, 3n + 1) the unsaturated
    |eps|^(gamma-1) deps. Returns the number of joints outside the funnel now.
    """
    n = q.shape[0]
    a = work[:n]
    outside_count = 0
    for i in range(n):
        k, lam, phi_f, phi_0, delta, alpha = g[0, i], g[1, i], g[2, i], g[3, i], g[4, i], g[5, i]
        mu, gamma_u, gamma_l, nu_1, nu_2 = g[6, i], g[7, i], g[8, i], g[9, i], g[10, i]
        beta_1, beta_2, beta_3, beta_4, margin = g[11, i], g[12, i], g[13, i], g[14, i], g[15, i]

        decay = math.exp(-alpha * t)
        spread = phi_0 - phi_f
        phi = phi_f + spread * decay  # (7)
        dphi = -alpha * spread * decay
        ddphi = alpha**2 * spread * decay
        bound = delta * phi

        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        outside = abs(e) >= bound
        if outside:  # point 2: count an exit, then evaluate at the clipped edge
            outside_count += 1
            if state[i] == 0.0:
                state[n + i] += 1.0
                if state[2 * n] != state[2 * n]:  # NaN: the first exit of the run
                    state[2 * n] = t
        state[i] = 1.0 if outside else 0.0
        limit = (1.0 - margin) * bound
        if e > limit:
            e = limit
        elif e < -limit:
            e = -limit

        gap = bound * bound - e * e  # delta^2 phi^2 - e^2 > 0
        r = delta / gap
        eps = math.atanh(e / bound)  # (10)
        v = phi * de - dphi * e
        deps = r * v  # (11)
        dr = 2.0 * delta * (e * de - delta * delta * phi * dphi) / (gap * gap)

        abs_eps = abs(eps)
        sign_eps = _sign(eps)
        gamma = 1.0 + gamma_u if abs_eps > 1.0 else 1.0 - gamma_l  # (13)
        s = deps + k * eps + lam * abs_eps**gamma * sign_eps  # (12)

        # sat(|eps|^(gamma-1) deps, mu); at eps = 0 its limit is mu sign(deps) (point 1).
        star = abs_eps ** (gamma - 1.0) * deps if abs_eps > 0.0 else mu * _sign(deps)
        sat = min(max(star, -mu), mu)

        tau0 = dr * v - r * ddphi * e + k * deps + lam * gamma * sat  # (20)
        abs_s = abs(s)
        sign_s = _sign(s)
        reaching = beta_1 * s + beta_2 * abs_s**nu_1 * sign_s + beta_3 * abs_s**nu_2 * sign_s + beta_4 * sign_s
        w = 1.0 / (phi * r)

        a[i] = ddq_d[i] - w * (tau0 + reaching)  # (19), (22), (23)
        signals[0, i] = eps
        signals[1, i] = s
        signals[2, i] = phi
        signals[3, i] = r
        state[2 * n + 1 + i] = star
    # D0 a + C0 dq + G0 in one recursive Newton-Euler pass, without forming D0
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return outside_count


ppf_ftsmc_law = compile_law(ppf_ftsmc_law)


@register
class PPFTSMC(CompiledLaw):
    """The paper's PPF-FTSMC on the nominal robot model.

    Parameters
    ----------
    robot : Robot
        Nominal model (D0, C0, G0). The true plant is never seen.
    **gains
        Any of ``k, lambda (or lambda_), phi_f, phi_0, delta, alpha, mu, gamma_u, gamma_l, nu_1, nu_2,
        beta_1, beta_2, beta_3, beta_4, funnel_margin``, each a number or (n,) array; defaults are
        paper eq. (27) (:data:`GAINS`). Ranges: delta in (0, 1],
        0 < phi_f < phi_0, alpha, k, lambda, mu, gamma_u, beta_4 > 0, gamma_l in (0, 0.5),
        nu_1 > 1, nu_2 in (0.5, 1), beta_1..beta_3 >= 0, funnel_margin in (0, 0.5).

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range.
    """

    name = "ppf-ftsmc"
    display_name = "PPF-FTSMC (proposed)"
    color = "#0072b2"  # blue
    rank = 0
    declared_gains = GAINS
    law = ppf_ftsmc_law
    signal_names = SIGNALS

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        if np.any(self.gains["phi_f"] >= self.gains["phi_0"]):
            raise GainError(f"{self.name}.phi_f must be < phi_0 (allowed: 0 < phi_f < phi_0)")
        self._init_kernel()

    def initial_state(self, n: int) -> np.ndarray:
        """Inside the funnel, no exits, no first exit time, star NaN (see :func:`ppf_ftsmc_law`)."""
        state = np.zeros(3 * n + 1)
        state[2 * n:] = np.nan
        return state

    # -- funnel ------------------------------------------------------------------------------------
    def funnel(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi, dphi, ddphi) at time t s, each (n,) rad, rad/s, rad/s^2 (eq. 7 and derivatives)."""
        g = self.gains
        decay = libm.exp(-g["alpha"] * finite_time("t", t))
        gap = g["phi_0"] - g["phi_f"]
        return g["phi_f"] + gap * decay, -g["alpha"] * gap * decay, g["alpha"] ** 2 * gap * decay

    def funnel_bound(self, t) -> np.ndarray:
        """delta phi(t): the prescribed error bound, rad; (n,) for scalar t, (len(t), n) for arrays."""
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("t: not finite (NaN or inf)")
        g = self.gains
        phi = g["phi_f"] + (g["phi_0"] - g["phi_f"]) * libm.exp(-np.multiply.outer(t, g["alpha"]))
        return g["delta"] * phi

    # -- bookkeeping -------------------------------------------------------------------------------
    def counters(self) -> dict:
        """Funnel exits in all and per joint, and the time of the first (s, or None)."""
        return self.counters_of(self.law_kernel.state)

    def counters_of(self, state: np.ndarray) -> dict:
        """:meth:`counters` of a run whose final law state is ``state``."""
        n = self.robot.n
        exits = state[n:2 * n].astype(int)
        first = float(state[2 * n])
        return {
            "funnel_exits": int(exits.sum()),
            "funnel_exits_per_joint": exits.tolist(),
            "first_exit_time": None if first != first else first,
        }

    @property
    def diagnostics(self) -> dict:
        """Last eps, s, phi, r; funnel exits per joint and in all; first exit time s; which joints
        are outside now; which joints' sat() term is saturated."""
        n, state = self.robot.n, self.law_kernel.state
        return {
            **{name: value.copy() for name, value in self.signals().items()},
            **self.counters(),
            "funnel_exits_per_joint": state[n:2 * n].astype(int),
            "outside_funnel": state[:n] > 0.5,
            "saturated": np.abs(state[2 * n + 1:]) >= self.gains["mu"],
        }
