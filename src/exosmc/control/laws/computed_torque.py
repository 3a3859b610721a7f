"""Computed torque with PD feedback: the textbook baseline (not in the paper)."""

from __future__ import annotations

from exosmc.control.contract import register
from exosmc.control.gains import gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot


def computed_torque_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """tau = rnea(q, dq, ddq_d - kp e - kd de), as a compiled law kernel
    (:mod:`exosmc.control.kernel`); gain rows kp (1/s^2), kd (1/s)."""
    n = q.shape[0]
    a = work[:n]
    for i in range(n):
        a[i] = ddq_d[i] - g[0, i] * (q[i] - q_d[i]) - g[1, i] * (dq[i] - dq_d[i])
    rbd_kernels.rnea(model, q, dq, a, tau_out, work[LAW_VECTORS * n:])
    return 0


computed_torque_law = compile_law(computed_torque_law)


@register
class ComputedTorquePD(CompiledLaw):
    """Computed torque with PD feedback: tau = D0 (ddq_d - kp e - kd de) + F.

    Exact linearisation on the nominal model, no robust term.

    Parameters
    ----------
    robot : Robot
        Nominal model.
    kp : float or (n,) array
        1/s^2, > 0 (default 400: natural frequency 20 rad/s).
    kd : float or (n,) array
        1/s, > 0 (default 40: critically damped).
    """

    name = "computed-torque"
    display_name = "Computed torque PD"
    color = "#009e73"  # bluish green
    rank = 2
    declared_gains = (
        gain("kp", 400.0, unit="1/s^2", doc="stiffness (natural frequency 20 rad/s)",
             search=search(25.0, 1e4, "natural frequency from 5 to 100 rad/s: from a loop slower than the task to a tenth of the 1 kHz sampling")),
        gain("kd", 40.0, unit="1/s", doc="damping (critically damped with kp = 400)",
             search=search(5.0, 400.0, "2 zeta omega from 5 to 400 1/s: underdamped at the lowest stiffness to twice critical at the highest")),
    )
    law = computed_torque_law

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()
