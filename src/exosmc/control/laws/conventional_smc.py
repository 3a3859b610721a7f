"""The conventional sliding mode controller the paper compares with, eq. (28)."""

from __future__ import annotations

from exosmc.control.contract import register
from exosmc.control.gains import gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot


def conventional_smc_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = rnea(q, dq, a), a = ddq_d - beta de - M sign(sigma), sigma = de + beta e (rad/s), as a
    compiled law kernel (:mod:`exosmc.control.kernel`); gain rows M (rad/s^2), beta (1/s)."""
    n = q.shape[0]
    a = work[:n]
    for i in range(n):
        M, beta = g[0, i], g[1, i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        sigma = de + beta * e
        switch = M if sigma > 0.0 else (-M if sigma < 0.0 else 0.0 * M)  # M sign(sigma)
        a[i] = ddq_d[i] - beta * de - switch
        signals[0, i] = sigma
    # D0 a + F in one recursive Newton-Euler pass, without forming D0
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return 0


conventional_smc_law = compile_law(conventional_smc_law)


@register
class ConventionalSMC(CompiledLaw):
    """tau = D0 (ddq_d - beta de - M sign(de + beta e)) + F   (paper eq. 28).

    Its sliding variable sigma = de + beta e obeys dsigma/dt = N - M sign(sigma): it rejects only a
    lumped uncertainty |N| < M (rad/s^2).

    Parameters
    ----------
    robot : Robot
        Nominal model.
    M : float or (n,) array
        Switching gain, rad/s^2, >= 0 (paper: 0.1).
    beta : float or (n,) array
        Surface slope, 1/s, > 0 (paper: 20).
    """

    name = "conventional-smc"
    display_name = "Conventional SMC"
    color = "#d55e00"  # vermilion
    rank = 1
    declared_gains = (
        gain("M", 0.1, low_open=False, unit="rad/s^2", doc="switching gain (paper eq. 29)",
             search=search(0.0, 10.0, "0 (no switching) to 10 rad/s^2, a hundred times the paper's 0.1, where the sign term alone saturates the drives", log=False)),
        gain("beta", 20.0, unit="1/s", doc="sliding-surface slope (paper eq. 29)",
             search=search(1.0, 1000.0, "from 1 1/s (slower than the task) to 1/Ts = 1000 1/s at 1 kHz sampling")),
    )
    law = conventional_smc_law
    signal_names = ("sigma",)

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()
