"""Sliding mode control with switching in torque space (Slotine and Li 1991), the standard form of a
model-based switching function: law 2 of ``controllers.md``.

Per joint i (gains diagonal):

    e     = q - q_d,  de = dq - dq_d                  rad, rad/s
    dq_r  = dq_d - Lambda e                           reference velocity, rad/s
    ddq_r = ddq_d - Lambda de                         reference acceleration, rad/s^2
    s     = dq - dq_r = de + Lambda e                 sliding variable, rad/s
    tau   = D0(q) ddq_r + C0(q, dq) dq_r + G0(q) - K sat(s / Phi)          N m

sat(x) = x for |x| <= 1, sign(x) otherwise; Phi (rad/s) is the boundary layer, Phi = 0 means
sign(s) (sign(0) = 0). K (N m) acts on each joint's torque directly: inside the layer it is a gain
K / Phi on s through the joint's inertia, so K must scale with D_ii (sampled at Ts it is stable for
roughly K Ts / (Phi D_ii) < 2). C0 is the Christoffel-consistent Coriolis matrix (Pinocchio's
``computeCoriolisMatrix``, :meth:`exosmc.Robot.coriolis`), for which D0' - 2 C0 is skew and the
closed loop is D s' + C s = -K sat(s / Phi) + disturbance.

No source gives gains for ETS-MARSE: Lambda and K are set by the tuning rule of
:mod:`exosmc.experiments.tuning` (see README); Phi is fixed at 0.1 rad/s (K Ts / (Phi D_ii) below 1 on
the wrist for the K of the rule). Each default is one literal, in its ``gain(...)`` below.

How D0 ddq_r + C0(q, dq) dq_r + G0 is computed (two Newton-Euler passes, no matrix)
----------------------------------------------------------------------------------
rnea(q, v, a) = D0 a + h(v) + G0 with h(v) = C0(q, v) v, and C0(q, u) w = sum_jk Gamma_ijk u_j w_k
with Christoffel symbols Gamma_ijk symmetric in j and k. So B(u, w) = C0(q, u) w is a symmetric
bilinear form with B(v, v) = h(v), and C0(q, dq) dq_r = B(dq, dq_r) is an exact polarisation of h:
with u1 = (dq + dq_r) / (2 sqrt 2) and u2 = (dq - dq_r) / 2 = s / 2,

    2 h(u1) - h(u2) = (h(dq) + 2 B + h(dq_r)) / 4 - (h(dq) - 2 B + h(dq_r)) / 4 = B(dq, dq_r),

and therefore, exactly (no differentiation, no approximation),

    D0 ddq_r + C0(q, dq) dq_r + G0 = 2 rnea(q, u1, ddq_r / 2) - rnea(q, u2, 0)

(D0: 2 (ddq_r / 2) - 0; G0: 2 - 1 = 1). On the sliding surface u2 = s / 2 is small, so little
cancels. tests/test_cited_controllers.py holds it against ``Robot.coriolis(q, dq) @ dq_r`` from
Pinocchio (and checks the symmetry C0(q, u) w = C0(q, w) u it rests on) to 1e-12 relative.

Finite everywhere: sat() is evaluated as s / Phi only when Phi > 0 and |s| <= Phi (so |s / Phi| <= 1,
exactly 1 at the edge |s| = Phi, where both branches agree). The law is one scalar per-joint
kernel, :func:`slotine_li_smc_law`, compiled with Numba when it is installed.
"""

from __future__ import annotations

import math

from exosmc.control.contract import register
from exosmc.control.gains import SLOPE, gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot

_TUNED = "default set by the tuning rule of exosmc.experiments.tuning (see README)"
_FIXED = "fixed, not searched by the tuning rule (see exosmc.experiments.tuning)"

#: The gains; the kernel's table rows follow this order.
GAINS = (
    gain("Lambda", 100.0, unit="1/s", doc=f"sliding-surface slope, dq_r = dq_d - Lambda e; {_TUNED}",
          search=search(5.0, 1000.0, SLOPE)),
    gain("K", 1.0, low_open=False, unit="N m", doc=f"switching torque, per joint (scale with D_ii); {_TUNED}",
          search=search(0.0, 30.0, "0 (no switching) to 30 N m, about the drives' continuous torque", log=False)),
    gain("Phi", 0.1, low_open=False, unit="rad/s", doc=f"boundary-layer width of sat(s / Phi), 0: sign(s); {_FIXED}",
          search=search(0.0, 1.0, "0 (sign) to 1 rad/s, beyond which the layer holds the whole error of a lap", log=False)),
)

#: 1 / (2 sqrt 2): u1 = (dq + dq_r) / (2 sqrt 2) in the polarisation (module docstring).
_U1_SCALE = 1.0 / (2.0 * math.sqrt(2.0))


def slotine_li_smc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = D0 ddq_r + C0(q, dq) dq_r + G0 - K sat(s / Phi), computed as
    2 rnea(q, u1, ddq_r / 2) - rnea(q, s / 2, 0) - K sat(s / Phi) with u1 = (dq + dq_r) / (2 sqrt 2)
    (module docstring), as a compiled law kernel (:mod:`exosmc.control.kernel`). Gain rows follow
    :data:`GAINS`; signals row 0: s (rad/s)."""
    n = q.shape[0]
    a = work[:n]  # ddq_r / 2, then 0
    u = work[n:2 * n]  # (dq + dq_r) / (2 sqrt 2)
    w = work[2 * n:3 * n]  # (dq - dq_r) / 2 = s / 2
    bias = work[3 * n:4 * n]  # rnea(q, s / 2, 0) = h(s / 2) + G0
    dyn = work[LAW_VECTORS * n:]
    for i in range(n):
        lam = g[0, i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        s = de + lam * e
        dq_r = dq_d[i] - lam * e
        a[i] = 0.5 * (ddq_d[i] - lam * de)
        u[i] = (dq[i] + dq_r) * _U1_SCALE
        w[i] = 0.5 * s
        signals[0, i] = s
    rbd_kernels.rnea(model, q, u, a, tau_out, dyn)  # D0 ddq_r / 2 + h(u1) + G0
    for i in range(n):
        a[i] = 0.0
    rbd_kernels.rnea(model, q, w, a, bias, dyn)  # h(u2) + G0
    for i in range(n):
        K, phi = g[1, i], g[2, i]
        s = signals[0, i]
        if phi > 0.0 and abs(s) <= phi:
            sat = s / phi
        else:
            sat = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        tau_out[i] = 2.0 * tau_out[i] - bias[i] - K * sat
    return 0


slotine_li_smc_law = compile_law(slotine_li_smc_law)


@register
class SlotineLiSMC(CompiledLaw):
    """tau = D0 ddq_r + C0(q, dq) dq_r + G0 - K sat(s / Phi), dq_r = dq_d - Lambda e,
    ddq_r = ddq_d - Lambda de, s = de + Lambda e   (controllers.md, law 2).

    Parameters
    ----------
    robot : Robot
        Nominal model (D0, C0, G0).
    **gains
        Any of ``Lambda`` (1/s, > 0), ``K`` (N m, >= 0), ``Phi`` (rad/s, >= 0; 0: sign(s)), each a
        number or (n,) array; defaults in :data:`GAINS` (Lambda and K set by the tuning
        rule of :mod:`exosmc.experiments.tuning`).

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range.
    """

    name = "slotine-li-smc"
    display_name = "Slotine-Li SMC"
    color = "#56b4e9"  # sky blue
    rank = 4
    declared_gains = GAINS
    law = slotine_li_smc_law
    signal_names = ("s",)

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()
