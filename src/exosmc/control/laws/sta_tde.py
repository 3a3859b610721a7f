"""Super-twisting algorithm with time-delay estimation (STA + TDE), spec ``controllers.md`` section 3
(TDE: Hsia and Gao 1990; STA + TDE: Kali et al. 2018).

The plant is written M_bar ddq + H = tau with a constant diagonal M_bar and H everything else;
time-delay estimation takes H from the previous sample. Per joint i, at sample k (time t_k):

    Ts_k    = t_k - t_{k-1}                                     the period, from the call times
    ddq_k-1 = (q_k - 2 q_{k-1} + q_{k-2}) / Ts_k^2              double difference (optionally low-passed)
    H_hat_k = tau_{k-1} - M_bar ddq_{k-1}                       TDE (k >= 2); G0(q_k) for k = 0, 1
    e = q - q_d,  de = dq - dq_d,  s_k = de_k + Lambda e_k
    tau_k   = M_bar (ddq_d,k - Lambda de_k - k1 sig^(1/2)(s_k) + w_k) + H_hat_k
    w_{k+1} = w_k - Ts_k k2 sign(s_k),  w_0 = 0

with sig^(1/2)(x) = sqrt(|x|) sign(x) and sign(0) = 0, so s = 0 gives no switching term and leaves
w unchanged.

Points the spec leaves to the implementation
--------------------------------------------
1. tau_{k-1} is what a device controller can know of the previous torque: the command it sent
   (before the drive's saturation, delay, lag and faults), or, with a joint torque sensor
   configured (``[sensors] torque_sensor = true``), that sensor's reading of the torque the plant
   got (:mod:`exosmc.sim.torque_sensor`). The closed loop hands it over through
   :meth:`STATDE.applied_torque` (the :class:`~exosmc.control.contract.NeedsAppliedTorque`
   capability) before each ``torque`` call, zeros before the first.
2. Until two previous samples exist (k = 0, 1), H_hat_k = G0(q_k), the nominal gravity
   (rnea(q_k, 0, 0)); the applied torque is not used then.
3. The period is not a gain: Ts_k is the difference of the times the law is called at, and the w
   update of sample k uses the same Ts_k. The law therefore assumes a uniform sampling (the closed
   loop's: t_k = k dt), where Ts_k is the period both behind and ahead of t_k. At k = 0 no period is
   known yet, so w is not updated there: w_1 = w_0 = 0 and the integration starts at k = 1 (the sum
   lacks its first term -Ts k2 sign(s_0), at most k2 Ts: 0.055 rad/s^2 with the defaults at 1 kHz,
   at the start, where H_hat is only the gravity model anyway).
4. Calling the law again at the same time or earlier than the previous call (for example a new run
   without ``reset()``) is outside its contract: the result is unspecified. (So that the kernel
   never divides by zero, it currently starts over then, as after ``reset()``; do not rely on it.)
   ``reset()`` starts over.
5. Optional first-order low-pass filter of the double difference, cut-off ``accel_cutoff`` f_c Hz
   (0: off, the default). Its discrete form (exact for a first-order lag with the input held over
   the period) is

       y_k = y_{k-1} + a (x_k - y_{k-1}),   a = 1 - exp(-2 pi f_c Ts_k),

   with x_k the double difference and y initialised with the first available x (at k = 2:
   y_2 = x_2). The filtered y is what enters H_hat. The double difference amplifies measurement
   quantisation by 1/Ts^2 (one encoder count of 3e-5 rad at 1 kHz is 30 rad/s^2); the filter trades
   that noise for lag in the estimate.
6. The acceleration from the measured velocity (``accel_from_dq`` = w in [0, 1], default 0): with
   a velocity estimator in the sensors (``[sensors] velocity = "levant" | "kalman" | "high-gain"``)
   the law may difference that estimate once instead of the position twice,

       ddq_k-1 = (1 - w) (q_k - 2 q_{k-1} + q_{k-2}) / Ts_k^2 + w (dq_k - dq_{k-1}) / Ts_k

   (the second term is centred half a sample later than the first). The estimators' own
   acceleration estimates are not handed to a law: the law signature carries q and dq only.

The law is one function, :func:`sta_tde_law`, with scalar per-joint math and no allocation: compiled
with Numba when it is installed (for ``torque`` and for the compiled closed loop alike), run as
Python otherwise.

Default gains
-------------
``M_bar``: the spec asks each M_bar_ii below min D_ii(q) (0.3 to 0.8 times it), since
||I - D(q)^-1 M_bar|| < 1 is the TDE's stability condition and too large an M_bar destabilises.
Rule: M_bar_ii = 0.5 min D0_ii(q) over the joint-limit box of the default robot
(``exosmc.load_robot()``), the minimum taken over 4096 configurations drawn uniformly in the box by
``numpy.random.default_rng(0)`` and the box's 2^7 corners (:func:`m_bar_rule` computes it; the
numbers below are its result to 3 significant digits, and tests/test_sta_tde.py recomputes them).
The same numbers are used for any 7-joint robot; for another number of joints M_bar must be given.

``Lambda``, ``k1``, ``k2``: set by the tuning rule of :mod:`exosmc.experiments.tuning` (see README),
which searches Lambda and a bound C on the rate of the estimation error with Levant's k1 =
1.5 sqrt(C), k2 = 1.1 C: Lambda = 100 1/s, C = 10 rad/s^3, so k1 = 4.74, k2 = 11.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc.control.contract import register
from exosmc.control.gains import SLOPE, Gain, GainError, gain, resolve_gains, search
from exosmc.control.kernel import LAW_VECTORS, CompiledLaw, compile_law
from exosmc.model import rbd_kernels
from exosmc.model.robot import Robot
from exosmc.schema import Spec

#: Default M_bar, kg m^2 per joint: 0.5 x min D0_ii over the default robot's joint-limit box
#: (:func:`m_bar_rule`, 3 significant digits; see the module docstring).
M_BAR_DEFAULT = [0.137, 0.198, 0.0623, 0.110, 0.0110, 0.00624, 0.00602]

#: The gains; the kernel's table rows follow this order.
GAINS = (
    # a per-joint default, so declared as a Gain directly (gain() takes one number for all joints)
    Gain("M_bar", M_BAR_DEFAULT,
         Spec("numbers", 0.0, None, True, True, "kg m^2",
              "constant diagonal inertia of the TDE; 0.5 x min D0_ii over the joint box (rule in the docstring)")),
    gain("Lambda", 100.0, unit="1/s",
         doc="sliding-surface slope; set by the tuning rule of exosmc.experiments.tuning (see README)",
         search=search(5.0, 1000.0, SLOPE)),
    gain("k1", 4.743416490252569, unit="rad^(1/2)/s^(3/2)",
         doc="STA proportional gain, Levant's 1.5 sqrt(C) with C = 10 rad/s^3 set by the tuning rule of "
             "exosmc.experiments.tuning (see README)",
         search=search(0.5, 50.0, "1.5 sqrt(C) for C from 0.1 to 1000 rad/s^3, the bound on the estimation error's rate")),
    gain("k2", 11.0, unit="rad/s^3",
         doc="STA integral gain, Levant's 1.1 C with C = 10 rad/s^3 set by the tuning rule of "
             "exosmc.experiments.tuning (see README)",
         search=search(0.1, 1100.0, "1.1 C for C from 0.1 to 1000 rad/s^3, the range of k1")),
    gain("accel_cutoff", 0.0, low_open=False, unit="Hz",
         doc="cut-off of the first-order low-pass on the double-differenced acceleration (0: off)",
         search=search(0.0, 200.0, "0 (off) to 200 Hz, below the 500-Hz Nyquist frequency of 1 kHz sampling", log=False)),
    gain("accel_from_dq", 0.0, low_open=False, high=1.0, high_open=False,
         doc="weight of the once-differenced measured velocity in the TDE's acceleration (0: the double "
             "difference of q alone; 1: the difference of a velocity estimator's output alone)",
         search=search(0.0, 1.0, "the whole blend, from the position's double difference to the velocity's difference",
                       log=False)),
)

#: Rows of the signals table.
SIGNALS = ("s", "H_hat")


def m_bar_rule(robot: Robot, fraction: float = 0.5, samples: int = 4096, seed: int = 0) -> np.ndarray:
    """``fraction`` x min D_ii(q) per joint over the joint-limit box of ``robot``, (n,) kg m^2.

    The minimum is taken over ``samples`` configurations drawn uniformly in the box by
    ``numpy.random.default_rng(seed)`` and over the box's 2^n corners. With the defaults on
    ``exosmc.load_robot()`` this is the rule behind :data:`M_BAR_DEFAULT`.
    """
    lower, upper = robot.joint_limits
    configurations = np.random.default_rng(seed).uniform(lower, upper, size=(samples, robot.n))
    corners = np.array(np.meshgrid(*zip(lower, upper), indexing="ij")).reshape(robot.n, -1).T
    floor = np.full(robot.n, np.inf)
    for q in (*configurations, *corners):
        floor = np.minimum(floor, np.diag(robot.mass_matrix(q)))
    return fraction * floor


def sta_tde_law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """The STA + TDE law per joint (see the module docstring), as a compiled law kernel
    (:mod:`exosmc.control.kernel`). Gain rows follow :data:`GAINS`: M_bar, Lambda, k1, k2,
    accel_cutoff, accel_from_dq.

    state (5n + 2,):

    ======================  =========================================================================
    [0, n)                  w_k, the STA integral term (w_{k+1} after the call)
    [n, 2n)                 q_{k-1}, the measured angles of the previous call (q_k after the call)
    [2n, 3n)                q_{k-2} (q_{k-1} after the call)
    [3n, 4n)                the acceleration estimate of the last TDE (filtered when accel_cutoff > 0)
    [4n]                    the count of samples seen (k before the call, k + 1 after)
    [4n + 1]                t_{k-1}, the time of the previous call (t_k after the call)
    [4n + 2, 5n + 2)        dq_{k-1}, the measured velocities of the previous call (dq_k after it)
    ======================  =========================================================================

    signals: row 0 s, row 1 H_hat (N m). Returns 0.
    """
    n = q.shape[0]
    count = state[4 * n]
    if count >= 1.0 and not t > state[4 * n + 1]:
        # the same time or earlier: outside the contract (module docstring, point 4); start over
        count = 0.0
        for i in range(n):
            state[i] = 0.0
    ts = t - state[4 * n + 1] if count >= 1.0 else 0.0
    gravity = work[n:2 * n]
    if count < 2.0:  # H_hat = G0(q) = rnea(q, 0, 0)
        zero = work[:n]
        for i in range(n):
            zero[i] = 0.0
        rbd_kernels.rnea(model, q, zero, zero, gravity, work[LAW_VECTORS * n:])
    for i in range(n):
        m_bar, lam, k1, k2, cutoff, from_dq = g[0, i], g[1, i], g[2, i], g[3, i], g[4, i], g[5, i]
        if count >= 2.0:
            x = (q[i] - 2.0 * state[n + i] + state[2 * n + i]) / (ts * ts)
            if from_dq > 0.0:  # point 6 (0 leaves the double difference untouched, bit for bit)
                x = (1.0 - from_dq) * x + from_dq * (dq[i] - state[4 * n + 2 + i]) / ts
            if cutoff > 0.0 and count > 2.0:
                decay = math.exp(-2.0 * math.pi * cutoff * ts)
                y = state[3 * n + i]
                x = y + (1.0 - decay) * (x - y)
            state[3 * n + i] = x
            h_hat = tau_applied[i] - m_bar * x
        else:
            h_hat = gravity[i]
        e = q[i] - q_d[i]
        de = dq[i] - dq_d[i]
        s = de + lam * e
        if s > 0.0:
            sign_s = 1.0
        elif s < 0.0:
            sign_s = -1.0
        else:
            sign_s = 0.0
        w = state[i]
        tau_out[i] = m_bar * (ddq_d[i] - lam * de - k1 * math.sqrt(abs(s)) * sign_s + w) + h_hat
        if count >= 1.0:  # no period known at k = 0 (module docstring, point 3)
            state[i] = w - ts * k2 * sign_s
        state[2 * n + i] = state[n + i]
        state[n + i] = q[i]
        state[4 * n + 2 + i] = dq[i]
        signals[0, i] = s
        signals[1, i] = h_hat
    state[4 * n] = count + 1.0
    state[4 * n + 1] = t
    return 0


sta_tde_law = compile_law(sta_tde_law)


@register
class STATDE(CompiledLaw):
    """Super-twisting algorithm with time-delay estimation (see the module docstring).

    Parameters
    ----------
    robot : Robot
        Nominal model: only its gravity G0 is used, for the first two samples.
    M_bar : float or (n,) array
        kg m^2, > 0; default :data:`M_BAR_DEFAULT` (0.5 x min D0_ii over the joint box of the
        default robot), which needs a 7-joint robot.
    Lambda : float or (n,) array
        1/s, > 0 (default 100, by the tuning rule).
    k1 : float or (n,) array
        rad^(1/2)/s^(3/2), > 0 (default 4.74 = 1.5 sqrt(C), C = 10 by the tuning rule).
    k2 : float or (n,) array
        rad/s^3, > 0 (default 11 = 1.1 C, C = 10 by the tuning rule).
    accel_cutoff : float or (n,) array
        Hz, >= 0: cut-off of the low-pass on the double-differenced acceleration (default 0: off).
    accel_from_dq : float or (n,) array
        In [0, 1]: weight of the once-differenced measured velocity in the acceleration (default
        0: the double difference alone; see point 6).

    The law needs the previous torque: :meth:`applied_torque` (the closed loop calls it before each
    ``torque`` call with the previous command, or a torque sensor's reading). It assumes uniform sampling; a call at the same time
    or earlier than the previous one is unspecified: call :meth:`reset` before a new run.

    Raises
    ------
    exosmc.control.GainError
        Naming the gain and its allowed range.
    """

    name = "sta-tde"
    display_name = "STA with TDE"
    color = "#cc79a7"  # reddish purple
    rank = 7
    declared_gains = GAINS
    law = sta_tde_law
    signal_names = SIGNALS

    def __init__(self, robot: Robot, **gains):
        self.robot = robot
        if robot.n != len(M_BAR_DEFAULT) and "M_bar" not in gains:
            raise GainError(f"{self.name}.M_bar: the default is for a {len(M_BAR_DEFAULT)}-joint robot; give M_bar "
                            f"for this {robot.n}-joint one (the rule: exosmc.control.laws.sta_tde.m_bar_rule(robot))")
        self.gains = resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()

    def initial_state(self, n: int) -> np.ndarray:
        """w = 0, no samples seen (see :func:`sta_tde_law` for the layout)."""
        return np.zeros(5 * n + 2)

    def applied_torque(self, tau: np.ndarray) -> None:
        """The previous torque, (n,) N m: the command of the previous sample, or a torque sensor's
        reading of what the plant got (zeros before the first)."""
        self.law_kernel.applied[:] = tau

    @property
    def w(self) -> np.ndarray:
        """The STA integral term the next call will use, (n,) rad/s^2 (a copy)."""
        return self.law_kernel.state[:self.robot.n].copy()

    @property
    def diagnostics(self) -> dict:
        """Copies of the last s and H_hat, and w for the next call."""
        return {**super().diagnostics, "w": self.w}
