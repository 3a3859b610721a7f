"""Sliding mode control with an exponential reaching law (Fallaha et al., IEEE TIE 2011; used on
ETS-MARSE by Rahman et al., IJCAS 2013): law 1 of ``controllers.md``.

Per joint i (all gains diagonal, so everything is element-wise):

    e    = q - q_d,  de = dq - dq_d                  rad, rad/s
    s    = de + Lambda e                             sliding variable, rad/s
    N(s) = delta_0 + (1 - delta_0) exp(-alpha |s|^p) reaching-law denominator, in [delta_0, 1]
    tau  = D0 (ddq_d - Lambda de - (K / N(s)) sign(s)) + F,     F = C0(q, dq) dq + G0(q)

with sign(0) = 0. The reaching gain K / N(s) (rad/s^2) is K on the surface and grows to K / delta_0
far from it: fast reaching without a large gain, hence little chattering, near s = 0. Ranges:
Lambda > 0 (1/s), K >= 0 (rad/s^2), 0 < delta_0 < 1, alpha > 0 ((s/rad)^p), p > 0.

No source gives gains for ETS-MARSE: Lambda and K are set by the tuning rule of
:mod:`exosmc.experiments.tuning` (see README); delta_0, alpha and p are fixed at the values below
(N(s) halves the gain far from the surface, over |s| of about 0.05 rad/s). Each default is one
literal, in its ``gain(...)`` below.

Finite everywhere: N(s) >= delta_0 > 0, and |s|^p is 0 at s = 0 (p > 0), so s = 0, e = 0 and
de = 0 need no special case. The torque D0 a + F is one recursive Newton-Euler pass,
rnea(q, dq, a), without forming D0; the law is one scalar per-joint kernel,
:func:`exponential_smc_law`, compiled with Numba when it is installed.
"""

from __future__ import annotations

import math

from exosmc.control.contract import register
from exosmc.control.gains import REACHING, SLOPE, gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot

_TUNED = "default set by the tuning rule of exosmc.experiments.tuning (see README)"
_FIXED = "fixed, not searched by the tuning rule (see exosmc.experiments.tuning)"

#: The gains; the kernel's table rows follow this order.
GAINS = (
    gain("Lambda", 100.0, unit="1/s", doc=f"sliding-surface slope, s = de + Lambda e; {_TUNED}",
         search=search(5.0, 1000.0, SLOPE)),
    gain("K", 0.3, low_open=False, unit="rad/s^2",
         doc=f"reaching gain on the surface (K / delta_0 far from it); {_TUNED}",
         search=search(0.0, 10.0, REACHING, log=False)),
    gain("delta_0", 0.5, high=1.0, doc=f"N(s) far from the surface, 0 < delta_0 < 1; {_FIXED}"),
    gain("alpha", 20.0, unit="(s/rad)^p",
         doc=f"rate of N(s) = delta_0 + (1 - delta_0) exp(-alpha |s|^p); {_FIXED}"),
    gain("p", 1.0, doc=f"exponent of |s| in N(s); {_FIXED}"),
)


def exponential_smc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = rnea(q, dq, a), a = ddq_d - Lambda de - (K / N(s)) sign(s) (rad/s^2), s = de + Lambda e,
    N(s) = delta_0 + (1 - delta_0) exp(-alpha |s|^p), as a compiled law kernel
    (:mod:`exosmc.control.kernel`). Gain rows follow :data:`GAINS`; signals row 0: s (rad/s)."""
    n = q.shape[0]
    a = work[:n]
    for i in range(n):
        lam, K, delta_0, alpha, p = g[0, i], g[1, i], g[2, i], g[3, i], g[4, i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        s = de + lam * e
        reach = delta_0 + (1.0 - delta_0) * math.exp(-alpha * abs(s) ** p)  # N(s) in [delta_0, 1]
        gain_s = K / reach
        switch = gain_s if s > 0.0 else (-gain_s if s < 0.0 else 0.0)  # (K / N(s)) sign(s)
        a[i] = ddq_d[i] - lam * de - switch
        signals[0, i] = s
    # D0 a + C0 dq + G0 in one recursive Newton-Euler pass, without forming D0
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return 0


exponential_smc_law = compile_law(exponential_smc_law)


@register
class ExponentialSMC(CompiledLaw):
    """tau = D0 (ddq_d - Lambda de - (K / N(s)) sign(s)) + F, s = de + Lambda e,
    N(s) = delta_0 + (1 - delta_0) exp(-alpha |s|^p)   (controllers.md, law 1).

    Parameters
    ----------
    robot : Robot
        Nominal model (D0, C0, G0).
    **gains
        Any of ``Lambda`` (1/s, > 0), ``K`` (rad/s^2, >= 0), ``delta_0`` (in (0, 1)), ``alpha`` (> 0),
        ``p`` (> 0), each a number or (n,) array; defaults in :data:`GAINS` (set by the tuning rule
        of :mod:`exosmc.experiments.tuning`).

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range.
    """

    name = "exponential-smc"
    display_name = "Exponential-reaching SMC"
    color = "#e69f00"  # orange
    rank = 3
    declared_gains = GAINS
    law = exponential_smc_law
    signal_names = ("s",)

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()
