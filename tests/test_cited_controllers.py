"""The cited controllers of controllers.md (laws 1, 2, 4, 5) against scalar restatements of the spec.

Each oracle below is written from the spec of the cited controllers (restated in each law module) with ``math`` only, one joint
at a time; D0, F = C0 dq + G0, C0 and G0 come from Pinocchio through ``robot.mass_matrix``,
``robot.bias``, ``robot.coriolis`` and ``robot.gravity`` (never from the package's kernels). The
torques must agree to 1e-12 relative (atol 1e-12 max|tau|) over random states, with the default
gains and with random per-joint gains; the limiting cases (s = 0, e = 0, de = 0, |s| = Phi) are
built from dyadic numbers so that they are hit exactly.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import exosmc
from exosmc.control import builtin_names, controller_class, default_gains
from exosmc.control.laws import ppf_ftsmc
from exosmc.jit import AVAILABLE, python_function
from exosmc.model import rbd_kernels
from conftest import random_dq, random_q

NAMES = ("exponential-smc", "slotine-li-smc", "nftsmc", "ftsmc")
STATES = 100  # random states per comparison


def _sign(x: float) -> float:
    return math.copysign(1.0, x) if x != 0 else 0.0


def _sig(x: float, a: float) -> float:
    return abs(x) ** a * _sign(x)


def _joint(gains: dict, i: int) -> dict:
    return {k: float(np.broadcast_to(v, (7,))[i]) for k, v in gains.items()}


def _errors(q, dq, q_d, dq_d):
    return [float(x) for x in q - q_d], [float(x) for x in dq - dq_d]


# -- the oracles: (tau, s), each from the spec's formulas ------------------------------------------
def oracle_exponential(robot, q, dq, q_d, dq_d, ddq_d, gains):
    """Law 1: s = de + Lambda e, N = delta_0 + (1 - delta_0) exp(-alpha |s|^p),
    tau = D0 (ddq_d - Lambda de - (K / N) sign(s)) + F."""
    e, de = _errors(q, dq, q_d, dq_d)
    v, s = np.empty(7), np.empty(7)
    for i in range(7):
        g = _joint(gains, i)
        s[i] = de[i] + g["Lambda"] * e[i]
        N = g["delta_0"] + (1 - g["delta_0"]) * math.exp(-g["alpha"] * abs(s[i]) ** g["p"])
        v[i] = ddq_d[i] - g["Lambda"] * de[i] - g["K"] / N * _sign(s[i])
    return robot.mass_matrix(q) @ v + robot.bias(q, dq), s


def oracle_slotine_li(robot, q, dq, q_d, dq_d, ddq_d, gains):
    """Law 2: tau = D0 ddq_r + C0(q, dq) dq_r + G0 - K sat(s / Phi), with Pinocchio's C0."""
    e, de = _errors(q, dq, q_d, dq_d)
    dq_r, ddq_r, s, switch = np.empty(7), np.empty(7), np.empty(7), np.empty(7)
    for i in range(7):
        g = _joint(gains, i)
        dq_r[i] = dq_d[i] - g["Lambda"] * e[i]
        ddq_r[i] = ddq_d[i] - g["Lambda"] * de[i]
        s[i] = de[i] + g["Lambda"] * e[i]
        if g["Phi"] > 0:
            x = s[i] / g["Phi"]
            sat = x if abs(x) <= 1 else _sign(x)
        else:  # Phi = 0 means sign(s)
            sat = _sign(s[i])
        switch[i] = g["K"] * sat
    tau = robot.mass_matrix(q) @ ddq_r + robot.coriolis(q, dq) @ dq_r + robot.gravity(q) - switch
    return tau, s


def oracle_nftsmc(robot, q, dq, q_d, dq_d, ddq_d, gains):
    """Law 4: s = e + k1 sig^l1(e) + k2 sig^l2(de),
    a = ddq_d - (1 + k1 l1 |e|^(l1-1)) sig^(2-l2)(de) / (k2 l2) - K1 s - K2 sig^rho(s), tau = D0 a + F."""
    e, de = _errors(q, dq, q_d, dq_d)
    v, s = np.empty(7), np.empty(7)
    for i in range(7):
        g = _joint(gains, i)
        l1, l2 = g["lambda_1"], g["lambda_2"]
        s[i] = e[i] + g["k1"] * _sig(e[i], l1) + g["k2"] * _sig(de[i], l2)
        v[i] = (ddq_d[i] - (1 + g["k1"] * l1 * abs(e[i]) ** (l1 - 1)) * _sig(de[i], 2 - l2) / (g["k2"] * l2)
                - g["K1"] * s[i] - g["K2"] * _sig(s[i], g["rho"]))
    return robot.mass_matrix(q) @ v + robot.bias(q, dq), s


def oracle_ftsmc(robot, q, dq, q_d, dq_d, ddq_d, gains):
    """Law 5: the PPF-FTSMC with eps = e, phi r = 1, dr = dphi = ddphi = 0."""
    e, de = _errors(q, dq, q_d, dq_d)
    v, s = np.empty(7), np.empty(7)
    for i in range(7):
        g = _joint(gains, i)
        gamma = 1 + g["gamma_u"] if abs(e[i]) > 1 else 1 - g["gamma_l"]
        s[i] = de[i] + g["k"] * e[i] + g["lambda"] * _sig(e[i], gamma)
        star = g["mu"] * _sign(de[i]) if e[i] == 0 else abs(e[i]) ** (gamma - 1) * de[i]  # ppf-ftsmc.md point 1
        sat = star if abs(star) < g["mu"] else g["mu"] * _sign(star)
        tau0 = g["k"] * de[i] + g["lambda"] * gamma * sat
        bracket = (g["beta_1"] * s[i] + g["beta_2"] * _sig(s[i], g["nu_1"]) + g["beta_3"] * _sig(s[i], g["nu_2"])
                   + g["beta_4"] * _sign(s[i]))
        v[i] = ddq_d[i] - tau0 - bracket
    return robot.mass_matrix(q) @ v + robot.bias(q, dq), s


# -- random per-joint gains within each law's ranges -----------------------------------------------
def gains_exponential(rng):
    return {"Lambda": rng.uniform(1, 60, 7), "K": rng.uniform(0, 20, 7), "delta_0": rng.uniform(0.02, 0.98, 7),
            "alpha": 10 ** rng.uniform(-1, 2, 7), "p": rng.uniform(0.2, 3, 7)}


def gains_slotine_li(rng):
    phi = rng.uniform(0.01, 1.0, 7)
    phi[rng.uniform(size=7) < 0.3] = 0.0  # Phi = 0: sign(s)
    return {"Lambda": rng.uniform(1, 60, 7), "K": rng.uniform(0, 20, 7), "Phi": phi}


def gains_nftsmc(rng):
    lambda_2 = rng.uniform(1.05, 1.95, 7)
    return {"k1": rng.uniform(0.1, 5, 7), "k2": rng.uniform(0.01, 1, 7), "lambda_1": lambda_2 + rng.uniform(0.05, 2, 7),
            "lambda_2": lambda_2, "K1": rng.uniform(0.1, 50, 7), "K2": rng.uniform(0.1, 20, 7),
            "rho": rng.uniform(0.05, 0.95, 7)}


def gains_ftsmc(rng):
    return {"k": rng.uniform(1, 200, 7), "lambda": rng.uniform(1, 150, 7), "mu": rng.uniform(0.05, 2, 7),
            "gamma_u": rng.uniform(0.05, 1, 7), "gamma_l": rng.uniform(0.05, 0.49, 7),
            "nu_1": rng.uniform(1.05, 2.5, 7), "nu_2": rng.uniform(0.55, 0.95, 7), "beta_1": rng.uniform(0, 3, 7),
            "beta_2": rng.uniform(0, 3, 7), "beta_3": rng.uniform(0, 3, 7), "beta_4": rng.uniform(0.01, 2, 7)}


LAWS = {
    "exponential-smc": (oracle_exponential, gains_exponential),
    "slotine-li-smc": (oracle_slotine_li, gains_slotine_li),
    "nftsmc": (oracle_nftsmc, gains_nftsmc),
    "ftsmc": (oracle_ftsmc, gains_ftsmc),
}


def _all_gains(name, overrides):
    return {**default_gains(controller_class(name)), **overrides}


def random_state(robot, rng):
    """(q, dq, q_d, dq_d, ddq_d): errors over four decades and more (|e| up to 2.5 rad: both gamma branches)."""
    q = random_q(robot, rng, margin=0.1)
    dq = random_dq(robot, rng, 1.5)
    e = rng.uniform(-1, 1, 7) * 10 ** rng.uniform(-4, 0.4, 7)
    de = rng.uniform(-1, 1, 7) * 10 ** rng.uniform(-4, 1.0, 7)
    return q, dq, q - e, dq - de, rng.uniform(-2, 2, 7)


def _assert_tau(tau, expected, what=""):
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max(), err_msg=what)


def _check(controller, name, state, overrides, what=""):
    """Torque and the recorded s against the oracle; returns the torque."""
    oracle = LAWS[name][0]
    tau = controller.torque(0.25, *state)
    expected, s = oracle(controller.robot, *state, _all_gains(name, overrides))
    assert np.all(np.isfinite(tau)), what
    _assert_tau(tau, expected, what)
    np.testing.assert_allclose(controller.signals()["s"], s, rtol=1e-13, atol=1e-14, err_msg=what)
    return tau


def _strict(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return fn()


# -- the registry --------------------------------------------------------------------------------
@pytest.mark.parametrize("name, cls_name, display, color, rank", [
    ("exponential-smc", "ExponentialSMC", "Exponential-reaching SMC", "#e69f00", 3),
    ("slotine-li-smc", "SlotineLiSMC", "Slotine-Li SMC", "#56b4e9", 4),
    ("nftsmc", "NFTSMC", "Nonsingular fast terminal SMC", "#000000", 5),
    ("ftsmc", "FTSMC", "FTSMC (no funnel)", "#999999", 6),
])
def test_registered_with_name_style_and_signals(robot, name, cls_name, display, color, rank):
    cls = controller_class(name)
    assert name in builtin_names()
    assert (cls.__name__, cls.display_name, cls.color, cls.rank) == (cls_name, display, color, rank)
    assert cls.signal_names == ("s",)
    controller = exosmc.make_controller(name, robot)
    assert np.all(np.isnan(controller.signals()["s"]))  # NaN until the first call


def test_ftsmc_shares_the_ppf_declarations_and_paper_defaults():
    ppf = {g.name: g for g in ppf_ftsmc.GAINS}
    declared = controller_class("ftsmc").declared_gains
    assert [g.name for g in declared] == ["k", "lambda", "mu", "gamma_u", "gamma_l", "nu_1", "nu_2",
                                          "beta_1", "beta_2", "beta_3", "beta_4"]
    assert all(g is ppf[g.name] for g in declared)
    paper = {"k": 150, "lambda": 100, "mu": 0.3, "gamma_u": 0.2, "gamma_l": 0.4, "nu_1": 1.7, "nu_2": 0.7,
             "beta_1": 1, "beta_2": 1, "beta_3": 1, "beta_4": 0.3}  # eq. (27)
    assert default_gains(controller_class("ftsmc")) == paper


# -- against the oracles ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_default_gains_against_oracle(robot, rng, name):
    controller = exosmc.make_controller(name, robot)
    for k in range(STATES):
        _check(controller, name, random_state(robot, rng), {}, f"{name} state {k}")


@pytest.mark.parametrize("name", NAMES)
def test_random_per_joint_gains_against_oracle(robot, rng, name):
    draw = LAWS[name][1]
    for k in range(STATES):
        if k % 10 == 0:  # ten gain sets, ten states each
            gains = draw(rng)
            controller = exosmc.make_controller(name, robot, **gains)
        _check(controller, name, random_state(robot, rng), gains, f"{name} state {k}")


def test_ftsmc_random_states_reach_both_gamma_branches_and_both_sat_states(robot, rng):
    """Guards the test above: its states reach |e| > 1 and |e| <= 1, sat() saturated and not."""
    seen = set()
    mu = 0.3
    for _ in range(STATES):
        q, dq, q_d, dq_d, _ = random_state(robot, rng)
        e, de = q - q_d, dq - dq_d
        gamma = np.where(np.abs(e) > 1, 1.2, 0.6)
        seen |= set(zip(np.abs(e) > 1, np.abs(np.abs(e) ** (gamma - 1) * de) >= mu))
    assert seen == {(False, False), (False, True), (True, False), (True, True)}


# -- Slotine-Li: C0(q, dq) dq_r ----------------------------------------------------------------------
def test_pinocchio_coriolis_is_christoffel_symmetric(robot, rng):
    """What the Slotine-Li kernel's polarisation rests on: C0(q, u) w = C0(q, w) u, C0(q, v) v = h(v)."""
    for _ in range(20):
        q, u, w = random_q(robot, rng), random_dq(robot, rng, 3.0), random_dq(robot, rng, 3.0)
        cuw, cwu = robot.coriolis(q, u) @ w, robot.coriolis(q, w) @ u
        np.testing.assert_allclose(cuw, cwu, rtol=1e-12, atol=1e-12 * np.abs(cuw).max())
        h = robot.bias(q, u) - robot.gravity(q)
        np.testing.assert_allclose(robot.coriolis(q, u) @ u, h, rtol=1e-12, atol=1e-12 * np.abs(h).max())


@pytest.mark.parametrize("scale", [0.01, 1.0, 10.0])
def test_slotine_li_coriolis_term_against_pinocchio(robot, rng, scale):
    """With K = 0 and ddq_d = Lambda de (ddq_r = 0), tau - G0 is C0(q, dq) dq_r alone: against
    Pinocchio's C0(q, dq) @ dq_r, velocities small to large, dq_r unrelated to dq."""
    for _ in range(STATES // 2):
        lam = rng.uniform(1, 50, 7)
        controller = exosmc.make_controller("slotine-li-smc", robot, Lambda=lam, K=0.0)
        q, q_d = random_q(robot, rng), random_q(robot, rng)
        dq, dq_d = random_dq(robot, rng, scale), random_dq(robot, rng, scale)
        ddq_d = lam * (dq - dq_d)
        dq_r = dq_d - lam * (q - q_d)
        tau = controller.torque(0.0, q, dq, q_d, dq_d, ddq_d)
        expected = robot.coriolis(q, dq) @ dq_r
        ddq_r = ddq_d - lam * (dq - dq_d)
        assert np.abs(ddq_r).max() <= 1e-12 * np.abs(ddq_d).max()
        got = tau - robot.gravity(q) - robot.mass_matrix(q) @ ddq_r
        np.testing.assert_allclose(got, expected, rtol=1e-12,
                                   atol=1e-12 * max(np.abs(expected).max(), np.abs(tau).max()))


# -- limiting cases, hit exactly -------------------------------------------------------------------
def _dyadic(x, bits=6):
    return np.round(np.asarray(x) * 2.0**bits) / 2.0**bits


def _limit_state(robot, rng, e, de):
    """q_d, dq_d dyadic so that q - q_d = e and dq - dq_d = de exactly (e, de dyadic)."""
    q_d = _dyadic(random_q(robot, rng, margin=0.2))
    dq_d = _dyadic(random_dq(robot, rng, 1.0))
    return q_d + e, dq_d + de, q_d, dq_d, rng.uniform(-2, 2, 7)


def _exact_e_de(robot, rng):
    e = _dyadic(rng.uniform(-0.5, 0.5, 7))
    e[e == 0] = 1 / 64
    de = _dyadic(rng.uniform(-1, 1, 7))
    de[de == 0] = -1 / 32
    return e, de


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("case", ["e=0", "de=0", "e=de=0"])
@pytest.mark.parametrize("which", ["defaults", "random"])
def test_zero_errors_finite_and_equal_to_oracle(robot, rng, name, case, which):
    gains = {} if which == "defaults" else LAWS[name][1](rng)
    controller = exosmc.make_controller(name, robot, **gains)
    for _ in range(5):
        e, de = _exact_e_de(robot, rng)
        if case in ("e=0", "e=de=0"):
            e = np.zeros(7)
        if case in ("de=0", "e=de=0"):
            de = np.zeros(7)
        state = _limit_state(robot, rng, e, de)
        np.testing.assert_array_equal(state[0] - state[2], e)
        np.testing.assert_array_equal(state[1] - state[3], de)
        _strict(lambda: _check(controller, name, state, gains, f"{name} {case}"))


def _s_zero_cases():
    """(name, gains, e, de) with s = 0 exactly per joint (dyadic numbers; s evaluated as the spec writes it)."""
    e = np.array([1, -2, 3, -4, 5, -6, 7]) / 64.0
    cases = [
        ("exponential-smc", {"Lambda": 16.0}, e, -16.0 * e),
        ("slotine-li-smc", {"Lambda": 16.0}, e, -16.0 * e),
        ("slotine-li-smc", {"Lambda": 16.0, "Phi": 0.0}, e, -16.0 * e),
        # s = e + 16 e|e| + sig^1.5(de): e = 1/16, de = -1/4 gives 1/16 + 1/16 - 1/8
        ("nftsmc", {"k1": 16.0, "lambda_1": 2.0, "k2": 1.0, "lambda_2": 1.5},
         np.array([1, -1, 1, -1, 1, -1, 1]) / 16.0, np.array([-1, 1, -1, 1, -1, 1, -1]) / 4.0),
    ]
    # ftsmc, |e| <= 1: s = de + 150 e + 100 sig^0.6(e); e = 1/32 gives |e|^0.6 = 1/8
    sign = np.array([1, -1, 1, -1, 1, -1, 1.0])
    cases.append(("ftsmc", {}, sign / 32, -sign * (150 / 32 + 100 / 8)))
    # ftsmc, |e| > 1: gamma = 1 + gamma_u = 1.5; e = 4 gives |e|^1.5 = 8
    cases.append(("ftsmc", {"gamma_u": 0.5}, sign * 4, -sign * (150 * 4 + 100 * 8)))
    return cases


@pytest.mark.parametrize("name, gains, e, de", _s_zero_cases())
def test_s_exactly_zero_finite_and_equal_to_oracle(robot, rng, name, gains, e, de):
    controller = exosmc.make_controller(name, robot, **gains)
    state = _limit_state(robot, rng, e, de)
    _strict(lambda: _check(controller, name, state, gains, f"{name} s = 0"))
    np.testing.assert_array_equal(controller.signals()["s"], np.zeros(7))  # the case is hit


@pytest.mark.parametrize("phi", [0.25, 0.0])
def test_slotine_li_boundary_layer_edge(robot, rng, phi):
    """|s| = Phi exactly (e = +-1/64, Lambda = 16, de = 0 gives s = +-1/4), just inside and just
    outside: finite, equal to the oracle, and sat() continuous across the edge."""
    gains = {"Lambda": 16.0, "Phi": phi, "K": 2.0}
    controller = exosmc.make_controller("slotine-li-smc", robot, **gains)
    e = np.array([1, -1, 1, -1, 1, -1, 1]) / 64.0
    state = _limit_state(robot, rng, e, np.zeros(7))
    tau = _strict(lambda: _check(controller, "slotine-li-smc", state, gains, "|s| = Phi"))
    np.testing.assert_array_equal(np.abs(controller.signals()["s"]), np.full(7, 0.25))
    q, dq, q_d, dq_d, ddq_d = state
    for step in (-1e-12, 1e-12):  # |s| just inside and just outside the layer
        near = _check(controller, "slotine-li-smc", (q, dq + step * np.sign(e), q_d, dq_d, ddq_d), gains)
        np.testing.assert_allclose(near, tau, rtol=0, atol=1e-9)


@pytest.mark.parametrize("de", [0.3, -0.02])
def test_ftsmc_zero_error_uses_the_sat_limit(robot, rng, de):
    """e = 0: sat(|e|^(gamma-1) de, mu) = mu sign(de), the limit of the saturated term as e -> 0."""
    controller = exosmc.make_controller("ftsmc", robot)
    state = _limit_state(robot, rng, np.zeros(7), np.full(7, de))
    tau = _strict(lambda: _check(controller, "ftsmc", state, {}, "ftsmc e = 0"))
    q, dq, q_d, dq_d, ddq_d = state
    near = controller.torque(0.0, q + 1e-15, dq, q_d, dq_d, ddq_d)
    np.testing.assert_allclose(near, tau, rtol=1e-6, atol=1e-6 * np.abs(tau).max())


# -- on the reference ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("which", ["defaults", "random"])
def test_on_the_reference_the_law_is_the_model(robot, rng, name, which):
    """e = de = 0 (so s = 0): exponential-smc, nftsmc and ftsmc give D0 ddq_d + F; slotine-li-smc
    gives D0 ddq_d + C0(q, dq_d) dq_d + G0."""
    gains = {} if which == "defaults" else LAWS[name][1](rng)
    controller = exosmc.make_controller(name, robot, **gains)
    for _ in range(20):
        q = random_q(robot, rng)
        dq, ddq_d = random_dq(robot, rng, 2.0), rng.uniform(-3, 3, 7)
        tau = _strict(lambda: controller.torque(1.0, q, dq, q.copy(), dq.copy(), ddq_d))
        if name == "slotine-li-smc":
            expected = robot.mass_matrix(q) @ ddq_d + robot.coriolis(q, dq) @ dq + robot.gravity(q)
        else:
            expected = robot.mass_matrix(q) @ ddq_d + robot.bias(q, dq)
        _assert_tau(tau, expected, name)
        np.testing.assert_array_equal(controller.signals()["s"], np.zeros(7))


# -- gains -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, gains, bad", [
    ("exponential-smc", {"delta_0": 1.0}, "delta_0"),
    ("exponential-smc", {"Lambda": 0.0}, "Lambda"),
    ("slotine-li-smc", {"Phi": -0.1}, "Phi"),
    ("slotine-li-smc", {"K": [1, 1, 1, -1, 1, 1, 1]}, "K"),
    ("nftsmc", {"rho": 1.0}, "rho"),
    ("nftsmc", {"lambda_2": 2.0, "lambda_1": 3.0}, "lambda_2"),
    ("nftsmc", {"lambda_2": 1.0}, "lambda_2"),
    ("ftsmc", {"gamma_l": 0.5}, "gamma_l"),
    ("ftsmc", {"nu_1": 1.0}, "nu_1"),
])
def test_out_of_range_gain_is_named(robot, name, gains, bad):
    with pytest.raises(exosmc.GainError, match=rf"{name}\.{bad}\b"):
        exosmc.make_controller(name, robot, **gains)


@pytest.mark.parametrize("lambda_1, lambda_2", [(1.5, 1.5), (1.2, 1.5), ([2.0, 2.0, 1.4, 2.0, 2.0, 2.0, 2.0], 1.5)])
def test_nftsmc_lambda_1_must_exceed_lambda_2(robot, lambda_1, lambda_2):
    with pytest.raises(exosmc.GainError, match="lambda_1") as error:
        exosmc.make_controller("nftsmc", robot, lambda_1=lambda_1, lambda_2=lambda_2)
    assert "lambda_2" in str(error.value)


def test_ftsmc_has_no_funnel_gains(robot):
    with pytest.raises(exosmc.GainError, match="phi_f"):
        exosmc.make_controller("ftsmc", robot, phi_f=0.01)


def test_defaults_are_in_range_and_documented():
    for name in NAMES:
        cls = controller_class(name)
        for g in cls.declared_gains:
            assert g.spec.in_range(np.array([g.default])), (name, g.name)
            assert g.spec.doc, (name, g.name)
            if name != "ftsmc":  # ftsmc has the paper's eq. (27) gains; the others say where theirs come from
                assert ("tuning rule of exosmc.experiments.tuning" in g.spec.doc
                        or "not searched by the tuning rule" in g.spec.doc), (name, g.name)


# -- the plain-Python form -------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_plain_python_law_matches_the_compiled_one(robot, rng, name, monkeypatch):
    """The law as it runs without numba (its Python function, calling plain rigid-body kernels)."""
    controller = exosmc.make_controller(name, robot)
    k = controller.law_kernel
    law = python_function(type(controller).law)
    for attr, value in list(vars(rbd_kernels).items()):
        if hasattr(value, "py_func"):
            monkeypatch.setattr(rbd_kernels, attr, python_function(value))
    for _ in range(5):
        state = random_state(robot, rng)
        tau = np.empty(7)
        assert law(k.model, 0.25, *state, k.applied, k.gains, k.state, k.signals, tau, k.work) == 0
        expected, _ = LAWS[name][0](robot, *state, default_gains(type(controller)))
        _assert_tau(tau, expected, f"plain {name}")


# -- closed loop -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_short_closed_loop_on_both_loops(robot, task, name):
    plant = exosmc.make_plant(robot, "nominal")
    controller = exosmc.make_controller(name, robot)
    reference = exosmc.simulate(plant, controller, task, duration=0.5, loop="reference")
    assert reference.status == "ok" and reference.info.loop == "reference"
    assert np.all(np.isfinite(reference.q)) and np.all(np.isfinite(reference.signals["s"]))
    if not AVAILABLE:
        pytest.skip("numba not installed: no compiled loop")
    fast = exosmc.simulate(plant, controller, task, duration=0.5, loop="compiled")
    assert fast.status == "ok" and fast.info.loop == "compiled"
    assert np.array_equal(fast.q, reference.q)
    assert np.array_equal(fast.tau, reference.tau)
    assert np.array_equal(fast.signals["s"], reference.signals["s"])

