"""Controllers checked against a scalar re-implementation of the spec's equations (6)-(23).

The oracle below is written from the project spec (ppf-ftsmc.md, the paper restated) with ``math``
only, one joint at a time; D0 and F come either from a one-joint pendulum whose dynamics are known in closed form, or
from the 7-joint robot's own mass_matrix and bias (the controller must use exactly those).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import exosmc
from exosmc.control import controller_class, default_gains
from exosmc.model.parameters import LinkParameters, RobotParameters
from conftest import random_dq, random_q

PAPER = {k: v for k, v in default_gains(controller_class("ppf-ftsmc")).items()}  # eq. (27) plus funnel_margin


def _sign(x: float) -> float:
    return math.copysign(1.0, x) if x != 0 else 0.0


def oracle_funnel(t, g):
    """phi, dphi, ddphi of eq. (7) and below."""
    decay = math.exp(-g["alpha"] * t)
    phi = g["phi_f"] - (g["phi_f"] - g["phi_0"]) * decay
    dphi = g["alpha"] * (g["phi_f"] - g["phi_0"]) * decay
    ddphi = g["alpha"] ** 2 * (g["phi_0"] - g["phi_f"]) * decay
    return phi, dphi, ddphi


def oracle_ppf(t, e, de, g):
    """Scalar PPF-FTSMC: returns (w * (tau0 + bracket), eps, s, saturated) for one joint, so that
    tau = D0 (ddq_d - that) + F. Gains g: dict of floats for this joint."""
    e, de = float(e), float(de)
    delta = g["delta"]
    phi, dphi, ddphi = oracle_funnel(t, g)
    assert abs(e) < delta * phi, "oracle defined inside the funnel only"
    eps = 0.5 * math.log((delta * phi + e) / (delta * phi - e))
    r = delta / (delta**2 * phi**2 - e**2)
    deps = r * (phi * de - dphi * e)
    dr = (2 * delta * e * de - 2 * delta**3 * phi * dphi) / (delta**2 * phi**2 - e**2) ** 2
    gamma = 1 + g["gamma_u"] if abs(eps) > 1 else 1 - g["gamma_l"]
    s = deps + g["k"] * eps + g["lambda"] * abs(eps) ** gamma * _sign(eps)
    star = g["mu"] * _sign(deps) if eps == 0 else abs(eps) ** (gamma - 1) * deps  # spec point 1
    sat = star if abs(star) < g["mu"] else g["mu"] * _sign(star)
    tau0 = dr * (phi * de - dphi * e) - r * ddphi * e + g["k"] * deps + g["lambda"] * gamma * sat
    w = 1 / (phi * r)
    bracket = (g["beta_1"] * s + g["beta_2"] * abs(s) ** g["nu_1"] * _sign(s)
               + g["beta_3"] * abs(s) ** g["nu_2"] * _sign(s) + g["beta_4"] * _sign(s))
    return w * (tau0 + bracket), eps, s, abs(star) >= g["mu"]


def joint_gains(gains: dict, i: int) -> dict:
    return {k: float(np.broadcast_to(v, (7,))[i]) if np.ndim(v) else float(v) for k, v in gains.items()}


# -- a one-joint pendulum with D0 and F known in closed form ---------------------------------------
M1, L1, IZZ, ARM, G0 = 2.0, 0.3, 0.03, 0.1, 9.81


@pytest.fixture(scope="module")
def pendulum():
    """Hinge about z0, CoM at (L1 cos q, L1 sin q, 0), gravity -G0 along y0:
    D0 = Izz + m L^2 + armature, F = m G0 L cos q (no Coriolis term with one joint)."""
    link = LinkParameters(name="hinge", alpha=0.0, a=0.0, d=0.0, theta_offset=0.0, lower=-3.0, upper=3.0,
                          effort=100.0, armature=ARM, mass=M1, com=[L1, 0.0, 0.0],
                          inertia=np.diag([0.01, 0.02, IZZ]))
    params = RobotParameters(name="pendulum", links=(link,), gravity=[0.0, -G0, 0.0], ee_offset=[0.5, 0.0, 0.0])
    return exosmc.Robot(params)


def pendulum_D0_F(q):
    return IZZ + M1 * L1**2 + ARM, M1 * G0 * L1 * math.cos(q)


def test_pendulum_model_is_what_the_oracle_assumes(pendulum):
    for q in (-1.0, 0.0, 0.4, 2.0):
        D0, F = pendulum_D0_F(q)
        M, b = pendulum.mass_matrix_and_bias(np.array([q]), np.array([0.7]))
        assert M[0, 0] == pytest.approx(D0, rel=1e-13)
        assert b[0] == pytest.approx(F, rel=1e-12, abs=1e-13)


def _de_for(t, e, deps_target, g):
    """The velocity error that gives the transformed-error rate deps_target (to pick the branch)."""
    phi, dphi, _ = oracle_funnel(t, g)
    r = g["delta"] / (g["delta"] ** 2 * phi**2 - e**2)
    return (deps_target / r + dphi * e) / phi


# (t, e / (delta phi), deps): |eps| > 1 and <= 1, both signs, sat() saturated and not
CASES = [
    (0.0, 0.30, 0.05),     # |eps| = 0.31 <= 1, star small: unsaturated
    (0.0, 0.30, 5.0),      # saturated
    (0.3, -0.90, 0.02),    # |eps| = 1.47 > 1, unsaturated
    (0.3, -0.90, -40.0),   # saturated
    (1.5, 0.95, 0.1),      # |eps| = 1.83
    (2.0, -0.10, -0.08),   # |eps| = 0.1: |eps|^-0.4 = 2.5, star = -0.2: unsaturated
    (4.0, 0.70, 1.0),      # |eps| = 0.87, just below the switch at tanh(1) = 0.7616
    (4.0, 0.80, 1.0),      # |eps| = 1.10, just above
    (6.0, 0.0, 0.5),       # eps = 0 exactly: sat limit mu sign(deps)
]


@pytest.mark.parametrize("gains", [{}, {"delta": 0.8, "k": 40.0, "lambda": 7.0, "alpha": 3.0, "beta_4": 1.2}])
@pytest.mark.parametrize("t, ratio, deps", CASES)
def test_ppf_torque_single_joint_against_scalar_oracle(pendulum, gains, t, ratio, deps):
    controller = exosmc.PPFTSMC(pendulum, **gains)
    g = {**PAPER, **gains}
    phi, _, _ = oracle_funnel(t, g)
    e = ratio * g["delta"] * phi
    de = _de_for(t, e, deps, g)
    q_d, dq_d, ddq_d = 0.4, -0.3, 1.1
    q, dq = q_d + e, dq_d + de
    wterm, eps, s, saturated = oracle_ppf(t, e, de, g)
    D0, F = pendulum_D0_F(q)
    expected = D0 * (ddq_d - wterm) + F
    tau = controller.torque(t, np.array([q]), np.array([dq]), np.array([q_d]), np.array([dq_d]), np.array([ddq_d]))
    # w tau0 can be ~1e4 times the result: compare to the size of the terms that were summed
    scale = D0 * (abs(ddq_d) + abs(wterm)) + abs(F)
    assert tau[0] == pytest.approx(expected, rel=1e-10, abs=1e-11 * scale)
    diag = controller.diagnostics
    assert diag["eps"][0] == pytest.approx(eps, rel=1e-9, abs=1e-15)
    assert diag["s"][0] == pytest.approx(s, rel=1e-9, abs=1e-12)
    assert diag["phi"][0] == pytest.approx(phi, rel=1e-14)
    assert bool(diag["saturated"][0]) == saturated
    assert diag["funnel_exits"] == 0 and diag["first_exit_time"] is None


def test_case_table_covers_both_gamma_branches_and_sat_states():
    """The CASES above do reach every branch of the law (guards the test itself)."""
    seen = set()
    for t, ratio, deps in CASES:
        phi, _, _ = oracle_funnel(t, PAPER)
        e = ratio * phi
        _, eps, _, saturated = oracle_ppf(t, e, _de_for(t, e, deps, PAPER), PAPER)
        seen.add((abs(eps) > 1, saturated))
    assert seen == {(False, False), (False, True), (True, False), (True, True)}


def _random_inside_state(robot, rng, t, gains=PAPER, fraction=0.95):
    q_d = random_q(robot, rng, margin=0.2)
    dq_d = random_dq(robot, rng, 0.5)
    ddq_d = rng.uniform(-1, 1, robot.n)
    phi, _, _ = oracle_funnel(t, gains)
    e = rng.uniform(-fraction, fraction, robot.n) * gains["delta"] * phi
    de = rng.uniform(-0.3, 0.3, robot.n)
    return q_d + e, dq_d + de, q_d, dq_d, ddq_d


def _oracle_tau_7(robot, t, q, dq, q_d, dq_d, ddq_d, gains):
    e, de = q - q_d, dq - dq_d
    wterm = np.array([oracle_ppf(t, e[i], de[i], joint_gains(gains, i))[0] for i in range(robot.n)])
    D0, F = robot.mass_matrix(q), robot.bias(q, dq)
    v = ddq_d - wterm
    return D0 @ v + F, D0, v


@pytest.mark.parametrize("t", [0.0, 0.7, 3.0, 7.9])
def test_ppf_torque_seven_joints_against_oracle(robot, rng, t):
    controller = exosmc.PPFTSMC(robot)
    for _ in range(5):
        state = _random_inside_state(robot, rng, t)
        expected, D0, v = _oracle_tau_7(robot, t, *state, PAPER)
        tau = controller.torque(t, *state)
        scale = np.abs(D0) @ np.abs(v) + np.abs(robot.bias(state[0], state[1]))
        np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-11 * scale.max())


def test_per_joint_gain_changes_only_that_joint_before_D0_mixing(robot, rng):
    """k = 300 on joint 3 only: D0^-1 (tau - F) changes in component 3 only, and matches the oracle."""
    t = 0.5
    k = np.full(7, 150.0)
    k[2] = 300.0
    base, changed = exosmc.PPFTSMC(robot), exosmc.PPFTSMC(robot, k=k)
    np.testing.assert_array_equal(changed.gains["k"], k)
    state = _random_inside_state(robot, rng, t)
    q, dq = state[0], state[1]
    D0, F = robot.mass_matrix(q), robot.bias(q, dq)
    v_base = np.linalg.solve(D0, base.torque(t, *state) - F)
    v_changed = np.linalg.solve(D0, changed.torque(t, *state) - F)
    differs = ~np.isclose(v_base, v_changed, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(differs, np.arange(7) == 2)
    expected, _, v_oracle = _oracle_tau_7(robot, t, *state, {**PAPER, "k": k})
    np.testing.assert_allclose(v_changed, v_oracle, rtol=1e-8, atol=1e-8)


def test_per_joint_arrays_for_every_gain_used_per_joint(robot, rng):
    """Different numbers on every joint for several gains at once, against the oracle."""
    gains = {"k": np.linspace(50, 200, 7), "lambda": np.linspace(10, 100, 7), "beta_4": np.linspace(0.1, 2, 7),
             "alpha": np.linspace(1, 4, 7), "nu_2": np.linspace(0.55, 0.95, 7)}
    controller = exosmc.PPFTSMC(robot, **gains)
    t = 0.4
    g = {**PAPER, **gains}
    for _ in range(3):
        state = [None] * 5
        q_d = random_q(robot, rng, margin=0.2)
        e = np.array([rng.uniform(-0.9, 0.9) * oracle_funnel(t, joint_gains(g, i))[0] for i in range(7)])
        state = (q_d + e, rng.uniform(-0.3, 0.3, 7), q_d, np.zeros(7), np.zeros(7))
        expected, D0, v = _oracle_tau_7(robot, t, *state, g)
        np.testing.assert_allclose(controller.torque(t, *state), expected, rtol=1e-10,
                                   atol=1e-11 * (np.abs(D0) @ np.abs(v)).max())


# -- numerical points of the spec ------------------------------------------------------------------
def _strict(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return fn()


@pytest.mark.parametrize("de", [0.0, 0.02, -0.3])
def test_zero_error_gives_finite_torque_and_the_sat_limit(pendulum, de):
    """e = 0: no inf/NaN/warning; the torque equals the oracle with sat = mu sign(deps) (0 if
    deps = 0), and is the limit of the torque as e -> 0."""
    controller = exosmc.PPFTSMC(pendulum)
    t, q_d = 0.8, 0.2
    tau = _strict(lambda: controller.torque(t, np.array([q_d]), np.array([de]), np.array([q_d]),
                                            np.array([0.0]), np.array([0.0])))
    assert np.all(np.isfinite(tau))
    wterm, _, _, _ = oracle_ppf(t, 0.0, de, PAPER)
    D0, F = pendulum_D0_F(q_d)
    assert tau[0] == pytest.approx(D0 * -wterm + F, rel=1e-10, abs=1e-10)
    if de != 0.0:
        # |eps|^-0.4 deps blows up as e -> 0, so sat() is saturated near 0: the torque is continuous
        near = controller.torque(t, np.array([q_d + 1e-13]), np.array([de]), np.array([q_d]), np.zeros(1), np.zeros(1))
        assert near[0] == pytest.approx(tau[0], rel=1e-6, abs=1e-6)
        assert bool(controller.diagnostics["saturated"][0])


def test_zero_error_seven_joints_strict(robot, rng):
    controller = exosmc.PPFTSMC(robot)
    q = random_q(robot, rng, margin=0.2)
    for dq_err in (np.zeros(7), rng.uniform(-1, 1, 7)):
        tau = _strict(lambda: controller.torque(0.0, q, dq_err, q, np.zeros(7), np.zeros(7)))
        assert np.all(np.isfinite(tau))
        expected, _, _ = _oracle_tau_7(robot, 0.0, q, dq_err, q, np.zeros(7), np.zeros(7), PAPER)
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9)


def _call(controller, t, e, de=0.0, q_d=0.3):
    return controller.torque(t, np.array([q_d + e]), np.array([de]), np.array([q_d]), np.zeros(1), np.zeros(1))


def test_outside_funnel_finite_clipped_and_counted(pendulum):
    controller = exosmc.PPFTSMC(pendulum)
    bound = lambda t: PAPER["delta"] * oracle_funnel(t, PAPER)[0]  # noqa: E731
    # inside: no exit
    _call(controller, 0.00, 0.5 * bound(0.00))
    assert controller.diagnostics["funnel_exits"] == 0
    # out (2x the bound): finite, equal to the law at the clipped error (1 - margin) delta phi
    tau = _strict(lambda: _call(controller, 0.01, 2.0 * bound(0.01), de=0.1))
    assert np.all(np.isfinite(tau))
    clipped = (1 - PAPER["funnel_margin"]) * bound(0.01)
    wterm, _, _, _ = oracle_ppf(0.01, clipped, 0.1, PAPER)
    D0, F = pendulum_D0_F(0.3 + 2.0 * bound(0.01))  # D0 and F at the true q
    assert tau[0] == pytest.approx(D0 * -wterm + F, rel=1e-9)
    d = controller.diagnostics
    assert d["funnel_exits"] == 1 and d["first_exit_time"] == 0.01 and bool(d["outside_funnel"][0])
    # still out, on the bound exactly (|e| >= delta phi counts as out), and on the other side
    _call(controller, 0.02, bound(0.02))
    _call(controller, 0.03, -3.0 * bound(0.03))
    assert controller.diagnostics["funnel_exits"] == 1
    # back in, then out again: a second exit; the first time is kept
    _call(controller, 0.04, 0.0)
    assert not controller.diagnostics["outside_funnel"][0]
    tau = _call(controller, 0.05, -2.0 * bound(0.05))
    assert np.all(np.isfinite(tau))
    d = controller.diagnostics
    assert d["funnel_exits"] == 2 and d["first_exit_time"] == 0.01
    np.testing.assert_array_equal(d["funnel_exits_per_joint"], [2])
    controller.reset()
    d = controller.diagnostics
    assert d["funnel_exits"] == 0 and d["first_exit_time"] is None and not d["outside_funnel"].any()
    assert np.isnan(d["eps"]).all()


def test_exits_counted_per_joint(robot, rng):
    controller = exosmc.PPFTSMC(robot)
    q_d = random_q(robot, rng, margin=0.3)
    zeros = np.zeros(7)
    e = np.zeros(7)
    e[[1, 4]] = 0.2  # twice delta phi_0
    tau = controller.torque(0.0, q_d + e, zeros, q_d, zeros, zeros)
    assert np.all(np.isfinite(tau))
    d = controller.diagnostics
    np.testing.assert_array_equal(d["funnel_exits_per_joint"], [0, 1, 0, 0, 1, 0, 0])
    assert d["funnel_exits"] == 2 and d["first_exit_time"] == 0.0


def test_funnel_bound_matches_eq_7(pendulum):
    controller = exosmc.PPFTSMC(pendulum, delta=0.5)
    g = {**PAPER, "delta": 0.5}
    t = np.array([0.0, 0.5, 2.0, 8.0])
    np.testing.assert_allclose(controller.funnel_bound(t)[:, 0], [0.5 * oracle_funnel(ti, g)[0] for ti in t], rtol=1e-14)
    phi, dphi, ddphi = controller.funnel(1.3)
    np.testing.assert_allclose([phi[0], dphi[0], ddphi[0]], oracle_funnel(1.3, g), rtol=1e-14)


# -- the comparison controllers --------------------------------------------------------------------
def test_conventional_smc_formula(robot, rng):
    for gains, M, beta in (({}, 0.1, 20.0), ({"M": 0.5, "beta": 7.0}, 0.5, 7.0)):
        controller = exosmc.ConventionalSMC(robot, **gains)
        for _ in range(5):
            q_d, dq_d, ddq_d = random_q(robot, rng), random_dq(robot, rng, 0.5), rng.uniform(-1, 1, 7)
            q, dq = q_d + rng.uniform(-0.05, 0.05, 7), dq_d + rng.uniform(-0.2, 0.2, 7)
            e, de = q - q_d, dq - dq_d
            expected = robot.mass_matrix(q) @ (ddq_d - beta * de - M * np.sign(de + beta * e)) + robot.bias(q, dq)
            np.testing.assert_allclose(controller.torque(0.0, q, dq, q_d, dq_d, ddq_d), expected, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(controller.diagnostics["sigma"], de + beta * e, rtol=1e-15)


def test_conventional_smc_on_the_pendulum(pendulum):
    """Hand numbers: e = 0.01, de = -0.1, beta = 20: sigma = 0.1 > 0."""
    controller = exosmc.ConventionalSMC(pendulum)
    q_d, dq_d, ddq_d = 0.5, 0.2, -0.4
    tau = controller.torque(0.0, np.array([q_d + 0.01]), np.array([dq_d - 0.1]), np.array([q_d]),
                            np.array([dq_d]), np.array([ddq_d]))
    D0, F = pendulum_D0_F(q_d + 0.01)
    assert tau[0] == pytest.approx(D0 * (ddq_d - 20 * -0.1 - 0.1 * 1.0) + F, rel=1e-13)


def test_computed_torque_formula(robot, rng):
    controller = exosmc.ComputedTorquePD(robot, kp=np.linspace(100, 700, 7), kd=30.0)
    for _ in range(5):
        q_d, dq_d, ddq_d = random_q(robot, rng), random_dq(robot, rng, 0.5), rng.uniform(-1, 1, 7)
        q, dq = q_d + rng.uniform(-0.05, 0.05, 7), dq_d + rng.uniform(-0.2, 0.2, 7)
        v = ddq_d - np.linspace(100, 700, 7) * (q - q_d) - 30.0 * (dq - dq_d)
        np.testing.assert_allclose(controller.torque(0.0, q, dq, q_d, dq_d, ddq_d),
                                   robot.mass_matrix(q) @ v + robot.bias(q, dq), rtol=1e-12, atol=1e-12)


def test_on_reference_all_controllers_give_inverse_dynamics(robot, rng):
    """e = de = 0: every law reduces to the nominal inverse dynamics D0 ddq_d + F (PPF-FTSMC too at
    t = 0 only because ddphi e = 0 and s = 0; dr v with v = 0 vanishes)."""
    q, dq, ddq = random_q(robot, rng), random_dq(robot, rng, 0.5), rng.uniform(-1, 1, 7)
    expected = robot.inverse_dynamics(q, dq, ddq)
    for controller in (exosmc.PPFTSMC(robot), exosmc.ConventionalSMC(robot), exosmc.ComputedTorquePD(robot)):
        np.testing.assert_allclose(controller.torque(1.0, q, dq, q, dq, ddq), expected, rtol=1e-10, atol=1e-10)


# -- gain validation -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "gains, pattern",
    [
        ({"delta": 0.0}, r"ppf-ftsmc\.delta = 0 is out of range; allowed: \(0, 1\]"),
        ({"delta": 1.5}, r"ppf-ftsmc\.delta = 1\.5 is out of range; allowed: \(0, 1\]"),
        ({"phi_f": 0.1}, r"phi_f must be < phi_0"),
        ({"phi_f": 0.2}, r"phi_f must be < phi_0"),
        ({"phi_0": 0.005}, r"phi_f must be < phi_0"),
        ({"alpha": 0.0}, r"ppf-ftsmc\.alpha = 0 .*\(0, inf\)"),
        ({"alpha": -1.0}, r"ppf-ftsmc\.alpha = -1 .*\(0, inf\)"),
        ({"k": 0.0}, r"ppf-ftsmc\.k = 0 .*\(0, inf\)"),
        ({"k": -5.0}, r"ppf-ftsmc\.k = -5 .*\(0, inf\)"),
        ({"gamma_l": 0.5}, r"ppf-ftsmc\.gamma_l = 0\.5 .*\(0, 0\.5\)"),
        ({"nu_1": 1.0}, r"ppf-ftsmc\.nu_1 = 1 .*\(1, inf\)"),
        ({"nu_2": 0.5}, r"ppf-ftsmc\.nu_2 = 0\.5 .*\(0\.5, 1\)"),
        ({"nu_2": 1.0}, r"ppf-ftsmc\.nu_2 = 1 .*\(0\.5, 1\)"),
        ({"beta_1": -1.0}, r"ppf-ftsmc\.beta_1 = -1 .*\[0, inf\)"),
        ({"beta_4": 0.0}, r"ppf-ftsmc\.beta_4 = 0 .*\(0, inf\)"),
        ({"mu": float("nan")}, r"ppf-ftsmc\.mu"),
        ({"k": [150.0, 150.0, 150.0]}, r"ppf-ftsmc\.k: expected a number or 7 numbers"),
        ({"k": np.full(7, 150.0).tolist()[:-1] + [-1.0]}, r"ppf-ftsmc\.k = \[150, .*-1\] .*\(0, inf\)"),
        ({"kappa": 1.0}, r"unknown gain 'kappa'"),
        ({"delta": True}, r"ppf-ftsmc\.delta"),
    ],
)
def test_ppf_gain_validation(robot, gains, pattern):
    with pytest.raises(exosmc.GainError, match=pattern):
        exosmc.PPFTSMC(robot, **gains)


def test_gain_error_is_a_value_error():
    assert issubclass(exosmc.GainError, ValueError)


@pytest.mark.parametrize(
    "cls, gains, pattern",
    [
        (exosmc.ConventionalSMC, {"beta": 0.0}, r"conventional-smc\.beta = 0 .*\(0, inf\)"),
        (exosmc.ConventionalSMC, {"M": -0.1}, r"conventional-smc\.M = -0\.1 .*\[0, inf\)"),
        (exosmc.ConventionalSMC, {"k": 1.0}, r"unknown gain 'k'"),
        (exosmc.ComputedTorquePD, {"kp": 0.0}, r"computed-torque\.kp = 0 .*\(0, inf\)"),
        (exosmc.ComputedTorquePD, {"kd": [1.0, 2.0]}, r"computed-torque\.kd: expected a number or 7 numbers"),
    ],
)
def test_other_gain_validation(robot, cls, gains, pattern):
    with pytest.raises(exosmc.GainError, match=pattern):
        cls(robot, **gains)


def test_defaults_are_the_paper_gains_and_lambda_alias(robot):
    controller = exosmc.PPFTSMC(robot)
    paper = dict(k=150, phi_f=0.01, phi_0=0.1, delta=1, alpha=2, mu=0.3, gamma_u=0.2, gamma_l=0.4, nu_1=1.7,
                 nu_2=0.7, beta_1=1, beta_2=1, beta_3=1, beta_4=0.3)
    paper["lambda"] = 100
    for name, value in paper.items():
        np.testing.assert_array_equal(controller.gains[name], np.full(7, float(value)), err_msg=name)
    np.testing.assert_array_equal(exosmc.PPFTSMC(robot, lambda_=5.0).gains["lambda"], np.full(7, 5.0))
    smc = exosmc.ConventionalSMC(robot)
    np.testing.assert_array_equal(smc.gains["M"], np.full(7, 0.1))
    np.testing.assert_array_equal(smc.gains["beta"], np.full(7, 20.0))
    with pytest.raises(ValueError):
        controller.gains["k"][0] = 1.0  # read-only


def test_make_controller(robot):
    assert isinstance(exosmc.make_controller("ppf-ftsmc", robot, k=10.0), exosmc.PPFTSMC)
    assert isinstance(exosmc.make_controller("conventional-smc", robot), exosmc.ConventionalSMC)
    assert isinstance(exosmc.make_controller("computed-torque", robot), exosmc.ComputedTorquePD)
    with pytest.raises(exosmc.ControllerError, match=r"controller 'pid' is unknown"):
        exosmc.make_controller("pid", robot)
