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
pass, rnea(q, dq, a), which is the same quantity without forming D0. The law itself has two
implementations: :meth:`PPFTSMC.law_numpy`, the readable reference, and a Numba kernel
(:mod:`exosmc.control.ppf_kernel`, the ``fast`` extra) that the ``"auto"`` backend uses when Numba
is installed; the two agree to 1e-12 relative (tested).
"""

from __future__ import annotations

import numpy as np

from exosmc.control import ppf_kernel
from exosmc.checks import finite_time, joint_vectors
from exosmc.control.contract import checked_inputs, register
from exosmc.control.gains import GainError, gain, resolve_gains
from exosmc.model.robot import Robot

BACKENDS = ("auto", "numpy", "numba")

#: The gains, defaults from paper eq. (27); the kernel's table rows follow ppf_kernel.GAIN_ORDER.
GAINS = (
    gain("k", 150.0, unit="1/s", doc="linear term of the sliding surface (12)"),
    gain("lambda", 100.0, unit="1/s", doc="terminal term of the sliding surface (12)"),
    gain("phi_f", 0.01, unit="rad", doc="final funnel half-width, times delta (7)"),
    gain("phi_0", 0.1, unit="rad", doc="initial funnel half-width, times delta (7)"),
    gain("delta", 1.0, high=1.0, high_open=False, doc="funnel scale (10)"),
    gain("alpha", 2.0, unit="1/s", doc="funnel convergence rate (7)"),
    gain("mu", 0.3, doc="saturation level of the terminal term's derivative (20)"),
    gain("gamma_u", 0.2, doc="exponent above 1 for |eps| > 1 (13)"),
    gain("gamma_l", 0.4, high=0.5, doc="exponent below 1 for |eps| <= 1 (13)"),
    gain("nu_1", 1.7, low=1.0, doc="exponent of the fast reaching term (22)"),
    gain("nu_2", 0.7, low=0.5, high=1.0, doc="exponent of the finite-time reaching term (22)"),
    gain("beta_1", 1.0, low_open=False, unit="1/s", doc="linear reaching gain (22)"),
    gain("beta_2", 1.0, low_open=False, doc="fast reaching gain (22)"),
    gain("beta_3", 1.0, low_open=False, doc="finite-time reaching gain (22)"),
    gain("beta_4", 0.3, doc="switching gain, stability condition (26)"),
    # Not in the paper: outside the funnel the transform is evaluated at the error clipped to
    # (1 - funnel_margin) delta phi, so torques stay finite (spec point 2).
    gain("funnel_margin", 0.001, high=0.5, doc="clipping margin outside the funnel (not in the paper)"),
)


@register
class PPFTSMC:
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
    backend : {"auto", "numpy", "numba"}
        Implementation of the law: "auto" takes Numba when installed, else NumPy.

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

    def __init__(self, robot: Robot, backend: str = "auto", **gains):
        self.robot = robot
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        g = self.gains
        if np.any(g["phi_f"] >= g["phi_0"]):
            raise GainError(f"{self.name}.phi_f must be < phi_0 (allowed: 0 < phi_f < phi_0)")
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r} is unknown; allowed: {', '.join(BACKENDS)}")
        if backend == "numba" and not ppf_kernel.AVAILABLE:
            raise ValueError("backend 'numba' needs the numba package (pip install 'exosmc[fast]')")
        self.backend = "numba" if backend == "auto" and ppf_kernel.AVAILABLE else ("numpy" if backend == "auto" else backend)
        if self.backend == "numba":
            self._gain_table = ppf_kernel.gain_table(g)
            self._out = np.zeros((len(ppf_kernel.OUT_ROWS), robot.n))
        self.reset()

    # -- funnel ------------------------------------------------------------------------------------
    def funnel(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi, dphi, ddphi) at time t s, each (n,) rad, rad/s, rad/s^2 (eq. 7 and derivatives)."""
        g = self.gains
        decay = np.exp(-g["alpha"] * finite_time("t", t))
        gap = g["phi_0"] - g["phi_f"]
        return g["phi_f"] + gap * decay, -g["alpha"] * gap * decay, g["alpha"] ** 2 * gap * decay

    def funnel_bound(self, t) -> np.ndarray:
        """delta phi(t): the prescribed error bound, rad; (n,) for scalar t, (len(t), n) for arrays."""
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("t: not finite (NaN or inf)")
        g = self.gains
        phi = g["phi_f"] + (g["phi_0"] - g["phi_f"]) * np.exp(-np.multiply.outer(t, g["alpha"]))
        return g["delta"] * phi

    # -- control law -------------------------------------------------------------------------------
    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m: rnea(q, dq, a) = D0 a + C0 dq + G0 with a the law's acceleration.

        Every argument is checked (shape (n,), float64, finite) before it reaches the compiled law:
        ValueError names the one at fault."""
        t, q, dq, q_d, dq_d, ddq_d = checked_inputs(self.robot.n, t, q, dq, q_d, dq_d, ddq_d)
        e = q - q_d
        de = dq - dq_d
        if self.backend == "numba":
            out = self._out
            if ppf_kernel.ppf_ftsmc_law(float(t), e, de, ddq_d, self._gain_table, out):
                self._count_exits(t, out[6] > 0.5)
            else:
                self._outside = self._inside
            a = out[0]
        else:
            a, eps, s, phi, r, star, outside = self._law_numpy(t, e, de, ddq_d)
            if outside.any():
                self._count_exits(t, outside)
            else:
                self._outside = self._inside
            self._signals = {"eps": eps, "s": s, "phi": phi, "r": r}
            self._star = star
        return self.robot.rnea_unchecked(q, dq, a)

    def law_numpy(self, t: float, e: np.ndarray, de: np.ndarray, ddq_d: np.ndarray):
        """The law of eqs. (6)-(23) in NumPy, per joint (the reference implementation); its
        arguments are checked (ValueError names the one at fault), see :meth:`_law_numpy`.
        """
        t = finite_time("t", t)
        return self._law_numpy(t, *joint_vectors(self.robot.n, e=e, de=de, ddq_d=ddq_d))

    def _law_numpy(self, t: float, e: np.ndarray, de: np.ndarray, ddq_d: np.ndarray):
        """The law of eqs. (6)-(23) in NumPy, per joint, for checked arguments.

        Parameters
        ----------
        t : float
            s.
        e, de : (n,)
            q - q_d rad, dq - dq_d rad/s.
        ddq_d : (n,)
            rad/s^2.

        Returns
        -------
        a : (n,)
            The commanded nominal acceleration ddq_d - w (tau0 + reaching), rad/s^2.
        eps, s, phi, r, star : (n,)
            Transformed error, sliding variable, funnel (rad), r (1/rad^2 * delta), and the
            unsaturated |eps|^(gamma-1) deps.
        outside : (n,) bool
            |e| >= delta phi (before clipping).
        """
        g = self.gains
        delta = g["delta"]
        phi, dphi, ddphi = self.funnel(t)
        bound = delta * phi

        outside = np.abs(e) >= bound
        limit = (1.0 - g["funnel_margin"]) * bound
        e = np.clip(e, -limit, limit)  # point 2: outside the funnel, evaluate at its clipped edge

        gap = bound * bound - e * e  # delta^2 phi^2 - e^2 > 0
        r = delta / gap
        eps = np.arctanh(e / bound)
        v = phi * de - dphi * e
        deps = r * v
        dr = 2.0 * delta * (e * de - delta * delta * phi * dphi) / (gap * gap)

        abs_eps = np.abs(eps)
        sign_eps = np.sign(eps)
        gamma = np.where(abs_eps > 1.0, 1.0 + g["gamma_u"], 1.0 - g["gamma_l"])
        s = deps + g["k"] * eps + g["lambda"] * abs_eps**gamma * sign_eps

        # sat(|eps|^(gamma-1) deps, mu); at eps = 0 its limit is mu sign(deps) (point 1).
        nonzero = abs_eps > 0.0
        star = np.where(nonzero, np.where(nonzero, abs_eps, 1.0) ** (gamma - 1.0) * deps, g["mu"] * np.sign(deps))
        sat = np.clip(star, -g["mu"], g["mu"])

        tau0 = dr * v - r * ddphi * e + g["k"] * deps + g["lambda"] * gamma * sat
        abs_s = np.abs(s)
        sign_s = np.sign(s)
        reaching = (
            g["beta_1"] * s
            + g["beta_2"] * abs_s ** g["nu_1"] * sign_s
            + g["beta_3"] * abs_s ** g["nu_2"] * sign_s
            + g["beta_4"] * sign_s
        )
        w = 1.0 / (phi * r)
        return ddq_d - w * (tau0 + reaching), eps, s, phi, r, star, outside

    # -- bookkeeping -------------------------------------------------------------------------------
    def _count_exits(self, t: float, outside: np.ndarray) -> None:
        new = outside & ~self._outside
        if new.any():
            self._exits += new
            if self._first_exit_time is None:
                self._first_exit_time = float(t)
        self._outside = outside.copy()

    def reset(self) -> None:
        """Zero the exit counters; forget the last signals."""
        n = self.robot.n
        self._exits = np.zeros(n, dtype=int)
        self._inside = np.zeros(n, dtype=bool)
        self._inside.setflags(write=False)
        self._outside = self._inside
        self._first_exit_time = None
        if self.backend == "numba":
            # The kernel writes its outputs in place, so these views always hold the last call's.
            self._out[:] = np.nan
            out = self._out
            self._signals = {"eps": out[1], "s": out[2], "phi": out[3], "r": out[4]}
            self._star = out[5]
        else:
            nan = np.full(n, np.nan)
            self._signals = {"eps": nan, "s": nan, "phi": nan, "r": nan}
            self._star = nan

    def signals(self) -> dict[str, np.ndarray]:
        """eps (transformed error), s (sliding variable), phi (funnel, rad), r of the last call.

        The arrays may be overwritten by the next call: copy them to keep them."""
        return self._signals

    def counters(self) -> dict:
        """Funnel exits in all and per joint, and the time of the first (s, or None)."""
        return {
            "funnel_exits": int(self._exits.sum()),
            "funnel_exits_per_joint": self._exits.tolist(),
            "first_exit_time": self._first_exit_time,
        }

    @property
    def diagnostics(self) -> dict:
        """Last eps, s, phi, r; funnel exits per joint and in all; first exit time s; which joints
        are outside now; which joints' sat() term is saturated."""
        return {
            **{name: value.copy() for name, value in self.signals().items()},
            **self.counters(),
            "funnel_exits_per_joint": self._exits.copy(),
            "outside_funnel": self._outside.copy(),
            "saturated": np.abs(self._star) >= self.gains["mu"],
        }
