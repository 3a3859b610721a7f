"""Nonsingular fast terminal sliding mode control (Yang and Yang, IJRNC 2011): law 4 of
``controllers.md``.

Per joint i (gains diagonal), with sig^a(x) = |x|^a sign(x) and sign(0) = 0:

    e   = q - q_d,  de = dq - dq_d                                    rad, rad/s
    s   = e + k1 sig^lambda_1(e) + k2 sig^lambda_2(de)                sliding variable, rad
    a   = ddq_d - (1 / (k2 lambda_2)) (1 + k1 lambda_1 |e|^(lambda_1 - 1)) sig^(2 - lambda_2)(de)
              - K1 s - K2 sig^rho(s)                                  rad/s^2
    tau = D0 a + F,     F = C0(q, dq) dq + G0(q)                       N m

    1 < lambda_2 < 2,  lambda_1 > lambda_2,  0 < rho < 1

With de' = a - ddq_d this gives s' = -k2 lambda_2 |de|^(lambda_2 - 1) (K1 s + K2 sig^rho(s)). No
negative exponent appears (lambda_1 - 1 > 0, 2 - lambda_2 > 0, rho > 0), so the law is
nonsingular and finite at e = 0, de = 0 and s = 0 with no special case. Units: k1 rad^(1 -
lambda_1), k2 rad^(1 - lambda_2) s^lambda_2, K1 1/s^2 (with the rad/s^2 of a), K2
rad^(1 - rho)/s^2.

No source gives gains for ETS-MARSE: K1 and K2 are set by the tuning rule of
:mod:`exosmc.experiments.tuning` (see README); the surface (k1, k2, lambda_1, lambda_2) and rho are
fixed at the values below. Each default is one literal, in its ``gain(...)`` below.

The torque D0 a + F is one recursive Newton-Euler pass, rnea(q, dq, a), without forming D0; the law
is one scalar per-joint kernel, :func:`nftsmc_law`, compiled with Numba when it is installed.
"""

from __future__ import annotations

import numpy as np

from exosmc.control.contract import register
from exosmc.control.gains import GainError, gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot

_TUNED = "default set by the tuning rule of exosmc.experiments.tuning (see README)"
_FIXED = "fixed, not searched by the tuning rule (see exosmc.experiments.tuning)"

#: The gains; the kernel's table rows follow this order.
GAINS = (
    gain("k1", 1.0, unit="rad^(1-lambda_1)", doc=f"weight of sig^lambda_1(e) in s; {_FIXED}"),
    gain("k2", 0.05, unit="rad^(1-lambda_2) s^lambda_2", doc=f"weight of sig^lambda_2(de) in s; {_FIXED}"),
    gain("lambda_1", 2.0, low=1.0, doc=f"exponent of e in s, > lambda_2; {_FIXED}"),
    gain("lambda_2", 1.5, low=1.0, high=2.0, doc=f"exponent of de in s, 1 < lambda_2 < 2; {_FIXED}"),
    gain("K1", 100.0, unit="1/s^2", doc=f"linear reaching gain; {_TUNED}",
         search=search(1.0, 1000.0, "a reaching gain from 1 to 1000, a tenth to ten times the tuning rule's 100, where the reaching term alone saturates the drives")),
    gain("K2", 100.0, unit="rad^(1-rho)/s^2", doc=f"terminal reaching gain; {_TUNED}",
         search=search(1.0, 1000.0, "a reaching gain from 1 to 1000, a tenth to ten times the tuning rule's 100, where the reaching term alone saturates the drives")),
    gain("rho", 0.5, high=1.0, doc=f"exponent of the terminal reaching term, 0 < rho < 1; {_FIXED}"),
)


def nftsmc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = rnea(q, dq, a) with the a of the module docstring, as a compiled law kernel
    (:mod:`exosmc.control.kernel`). Gain rows follow :data:`GAINS`; signals row 0: s (rad)."""
    n = q.shape[0]
    a = work[:n]
    for i in range(n):
        k1, k2, lambda_1, lambda_2 = g[0, i], g[1, i], g[2, i], g[3, i]
        K1, K2, rho = g[4, i], g[5, i], g[6, i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        abs_e = abs(e)
        abs_de = abs(de)
        sign_e = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        sign_de = 1.0 if de > 0.0 else (-1.0 if de < 0.0 else 0.0)
        s = e + k1 * abs_e**lambda_1 * sign_e + k2 * abs_de**lambda_2 * sign_de
        abs_s = abs(s)
        sign_s = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        equivalent = (1.0 + k1 * lambda_1 * abs_e ** (lambda_1 - 1.0)) * abs_de ** (2.0 - lambda_2) * sign_de
        a[i] = ddq_d[i] - equivalent / (k2 * lambda_2) - K1 * s - K2 * abs_s**rho * sign_s
        signals[0, i] = s
    # D0 a + C0 dq + G0 in one recursive Newton-Euler pass, without forming D0
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return 0


nftsmc_law = compile_law(nftsmc_law)


@register
class NFTSMC(CompiledLaw):
    """tau = D0 (ddq_d - (1 / (k2 lambda_2)) (1 + k1 lambda_1 |e|^(lambda_1 - 1)) sig^(2 - lambda_2)(de)
    - K1 s - K2 sig^rho(s)) + F, s = e + k1 sig^lambda_1(e) + k2 sig^lambda_2(de)
    (controllers.md, law 4).

    Parameters
    ----------
    robot : Robot
        Nominal model (D0, C0, G0).
    **gains
        Any of ``k1, k2, K1, K2`` (> 0), ``lambda_2`` (in (1, 2)), ``lambda_1`` (> lambda_2),
        ``rho`` (in (0, 1)), each a number or (n,) array; defaults in :data:`GAINS` (K1 and K2 set
        by the tuning rule of :mod:`exosmc.experiments.tuning`).

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range (both lambda_1 and lambda_2 when lambda_1 <= lambda_2).
    """

    name = "nftsmc"
    display_name = "Nonsingular fast terminal SMC"
    color = "#000000"  # black
    rank = 5
    declared_gains = GAINS
    law = nftsmc_law
    signal_names = ("s",)

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        bad = np.flatnonzero(self.gains["lambda_1"] <= self.gains["lambda_2"])
        if bad.size:
            j = int(bad[0])
            raise GainError(f"{self.name}.lambda_1 must be > lambda_2 (joint {j + 1}: lambda_1 = "
                            f"{self.gains['lambda_1'][j]:g}, lambda_2 = {self.gains['lambda_2'][j]:g})")
        self._init_kernel()
