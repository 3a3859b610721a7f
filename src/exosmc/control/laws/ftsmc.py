"""The paper's fast terminal SMC without its funnel (an ablation of the PPF-FTSMC): law 5 of
``controllers.md``.

The PPF-FTSMC of :mod:`exosmc.control.laws.ppf_ftsmc` with the prescribed-performance transform
removed: eps = e, deps = de, phi r = 1 and dr = dphi = ddphi = 0. Per joint i (gains diagonal),
with sig^a(x) = |x|^a sign(x) and sign(0) = 0:

    e     = q - q_d,  de = dq - dq_d                                   rad, rad/s
    gamma = 1 + gamma_u  if |e| > 1,   1 - gamma_l  if |e| <= 1          (13) on |e|
    s     = de + k e + lambda sig^gamma(e)                              (12), rad/s
    tau0  = k de + lambda gamma sat(|e|^(gamma - 1) de, mu)             (20), rad/s^2
    tau   = D0 (ddq_d - tau0 - [beta_1 s + beta_2 sig^nu_1(s) + beta_3 sig^nu_2(s)
                                + beta_4 sign(s)]) + F                   (19), (22), (23), N m
    F     = C0(q, dq) dq + G0(q)

sat(x, mu) = x if |x| < mu, else mu sign(x). It shows what the funnel itself contributes.

Gains: the paper's eq. (27) (``k, lambda, mu, gamma_u, gamma_l, nu_1, nu_2, beta_1..beta_4``), the
very ``gain(...)`` declarations of :data:`exosmc.control.laws.ppf_ftsmc.GAINS` (same defaults,
ranges and meanings); the funnel's gains (phi_f, phi_0, delta, alpha, funnel_margin) do not apply.
As an ablation of the PPF-FTSMC it shares its gains and is not tuned.

e = 0 (the limit convention of the PPF law, ppf-ftsmc.md point 1): |e|^(gamma - 1) is infinite
there (gamma - 1 = -gamma_l < 0); sat(|e|^(gamma - 1) de, mu) has the limit mu sign(de), 0 when
de = 0 too, which is what is used. No inf or NaN is formed. The torque D0 a + F is one recursive
Newton-Euler pass, rnea(q, dq, a), without forming D0; the law is one scalar per-joint kernel,
:func:`ftsmc_law`, compiled with Numba when it is installed.
"""

from __future__ import annotations

from exosmc.control.contract import register
from exosmc.control.gains import resolve_gains
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.control.laws import ppf_ftsmc
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot

_PPF = {g.name: g for g in ppf_ftsmc.GAINS}

#: The gains: the PPF-FTSMC's own declarations (paper eq. 27); the kernel's table rows follow this order.
GAINS = tuple(_PPF[name] for name in ("k", "lambda", "mu", "gamma_u", "gamma_l", "nu_1", "nu_2",
                                      "beta_1", "beta_2", "beta_3", "beta_4"))


def ftsmc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = rnea(q, dq, ddq_d - tau0 - reaching) with tau0 and the reaching bracket of the module
    docstring, as a compiled law kernel (:mod:`exosmc.control.kernel`). Gain rows follow
    :data:`GAINS`; signals row 0: s (rad/s)."""
    n = q.shape[0]
    a = work[:n]
    for i in range(n):
        k, lam, mu, gamma_u, gamma_l, nu_1, nu_2 = g[0, i], g[1, i], g[2, i], g[3, i], g[4, i], g[5, i], g[6, i]
        beta_1, beta_2, beta_3, beta_4 = g[7, i], g[8, i], g[9, i], g[10, i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        abs_e = abs(e)
        sign_e = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        sign_de = 1.0 if de > 0.0 else (-1.0 if de < 0.0 else 0.0)
        gamma = 1.0 + gamma_u if abs_e > 1.0 else 1.0 - gamma_l  # (13)
        s = de + k * e + lam * abs_e**gamma * sign_e  # (12)

        # sat(|e|^(gamma-1) de, mu); at e = 0 its limit is mu sign(de) (ppf-ftsmc.md point 1).
        star = abs_e ** (gamma - 1.0) * de if abs_e > 0.0 else mu * sign_de
        sat = min(max(star, -mu), mu)
        tau0 = k * de + lam * gamma * sat  # (20) without the funnel

        abs_s = abs(s)
        sign_s = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        reaching = beta_1 * s + beta_2 * abs_s**nu_1 * sign_s + beta_3 * abs_s**nu_2 * sign_s + beta_4 * sign_s
        a[i] = ddq_d[i] - tau0 - reaching  # (19), (22), (23) with phi r = 1
        signals[0, i] = s
    # D0 a + C0 dq + G0 in one recursive Newton-Euler pass, without forming D0
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return 0


ftsmc_law = compile_law(ftsmc_law)


@register
class FTSMC(CompiledLaw):
    """The PPF-FTSMC without its funnel: tau = D0 (ddq_d - tau0 - [beta_1 s + beta_2 sig^nu_1(s)
    + beta_3 sig^nu_2(s) + beta_4 sign(s)]) + F, s = de + k e + lambda sig^gamma(e)
    (controllers.md, law 5).

    Parameters
    ----------
    robot : Robot
        Nominal model (D0, C0, G0).
    **gains
        Any of ``k, lambda (or lambda_), mu, gamma_u, gamma_l, nu_1, nu_2, beta_1, beta_2, beta_3,
        beta_4``, each a number or (n,) array; defaults and ranges are the PPF-FTSMC's (paper
        eq. 27, :data:`exosmc.control.laws.ppf_ftsmc.GAINS`): k, lambda, mu, gamma_u, beta_4 > 0,
        gamma_l in (0, 0.5), nu_1 > 1, nu_2 in (0.5, 1), beta_1..beta_3 >= 0.

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range.
    """

    name = "ftsmc"
    display_name = "FTSMC (no funnel)"
    color = "#999999"  # grey
    rank = 6
    declared_gains = GAINS
    law = ftsmc_law
    signal_names = ("s",)

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()
