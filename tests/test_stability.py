"""The paper's stability argument evaluated along runs: condition (26) and V2 = 1/2 s's (24).

References: hand computations on synthetic arrays, an analytic V2(t), the identity
|r phi| = delta phi / (delta^2 phi^2 - e^2) >= 1 / (delta phi) recomputed from the recorded errors,
and the true lumped uncertainty N of the plant along the run.
"""

from __future__ import annotations

import numpy as np
import pytest

from exosmc.control import lyapunov_v2, stability_condition

PHI_F, PHI_0, ALPHA, DELTA, BETA_4, K, LAMBDA = 0.01, 0.1, 2.0, 1.0, 0.3, 150.0, 100.0
GAMMA_U, GAMMA_L = 0.2, 0.4


def paper_phi(t):
    return PHI_F - (PHI_F - PHI_0) * np.exp(-ALPHA * np.asarray(t))


# -- synthetic arrays ------------------------------------------------------------------------------
def test_stability_condition_by_hand():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    phi = np.full((4, 3), 0.1)
    r_phi = np.array([[10.0, 200.0, 10.0], [50.0, 100.0, 10.0], [20.0, 20.0, 10.0], [10.0, 10.0, 100.0]])
    r = r_phi / phi
    n_bar = np.array([0.01, 0.02, 0.01])
    out = stability_condition(t, r, phi, n_bar, BETA_4)
    # beta_4 >= n_bar |r phi|:  joint 1: 0.1 0.5 0.2 0.1;  joint 2: 4 2 0.4 0.2;  joint 3: 0.1 0.1 0.1 1
    np.testing.assert_array_equal(out["holds"], [[True, False, True], [False, False, True], [True, False, True],
                                                 [True, True, False]])
    np.testing.assert_allclose(out["fraction_held"], [0.75, 0.25, 0.75])
    np.testing.assert_array_equal(out["always_held"], [False, False, False])
    np.testing.assert_array_equal(out["held_from"], [2.0, 3.0, np.nan])
    np.testing.assert_allclose(out["required_beta_4"], [0.5, 4.0, 1.0], rtol=1e-14)
    np.testing.assert_allclose(out["max_n_bar_covered"], [0.3 / 50, 0.3 / 200, 0.3 / 100], rtol=1e-14)


def test_stability_condition_always_held_and_per_joint_beta_4():
    t = np.linspace(0.0, 1.0, 5)
    phi = np.full((5, 2), 0.05)
    r = np.full((5, 2), -40.0)  # |r phi| = 2; the sign does not matter
    out = stability_condition(t, r, phi, n_bar=0.1, beta_4=[0.2, 0.19])
    np.testing.assert_array_equal(out["always_held"], [True, False])
    np.testing.assert_array_equal(out["held_from"], [0.0, np.nan])
    np.testing.assert_allclose(out["max_n_bar_covered"], [0.1, 0.095], rtol=1e-14)
    np.testing.assert_allclose(out["required_beta_4"], [0.2, 0.2], rtol=1e-14)


def test_lyapunov_v2_against_an_analytic_s():
    """s = (sin t, 2 cos t): V2 = 1/2 (sin^2 + 4 cos^2), dV2/dt = -3 sin t cos t. Central
    differences: error <= dt^2/6 max|V'''| = dt^2/6 * 6 = 1e-6 at dt = 1e-3; the one-sided ends
    are first order: error <= dt/2 max|V''| = 1.5e-3."""
    dt = 1e-3
    t = np.arange(0.0, 2.0 + dt / 2, dt)
    s = np.column_stack([np.sin(t), 2 * np.cos(t)])
    v2, dv2 = lyapunov_v2(t, s)
    np.testing.assert_allclose(v2, 0.5 * (np.sin(t) ** 2 + 4 * np.cos(t) ** 2), rtol=1e-15)
    exact = -3 * np.sin(t) * np.cos(t)
    np.testing.assert_allclose(dv2[1:-1], exact[1:-1], rtol=0, atol=1.1e-6)
    np.testing.assert_allclose(dv2[[0, -1]], exact[[0, -1]], rtol=0, atol=1.5e-3)


def test_lyapunov_v2_non_uniform_times():
    t = np.array([0.0, 0.1, 0.3, 0.6])
    s = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0], [3.0, 0.0]])
    v2, dv2 = lyapunov_v2(t, s)
    np.testing.assert_allclose(v2, [0.5, 2.0, 1.0, 4.5])
    # interior: second-order non-uniform central difference (numpy.gradient's formula, by hand)
    h1, h2 = 0.1, 0.2
    mid = (h1**2 * 1.0 - h2**2 * 0.5 + (h2**2 - h1**2) * 2.0) / (h1 * h2 * (h1 + h2))
    np.testing.assert_allclose(dv2, [(2.0 - 0.5) / 0.1, mid, np.gradient(v2, t)[2], (4.5 - 1.0) / 0.3], rtol=1e-12)


# -- along real runs -------------------------------------------------------------------------------
def test_recorded_r_phi_s_match_the_formulas(paper_ppf_run):
    """r = delta / (delta^2 phi^2 - e^2), phi of eq. (7), s of eq. (12) from the recorded e, de."""
    result = paper_ppf_run
    t, e, de = result.t, result.e, result.dq - result.dq_d
    phi = np.repeat(paper_phi(t)[:, None], 7, axis=1)
    dphi = ALPHA * (PHI_F - PHI_0) * np.exp(-ALPHA * t)[:, None]
    np.testing.assert_allclose(result.signals["phi"], phi, rtol=1e-14)
    r = DELTA / (DELTA**2 * phi**2 - e**2)
    np.testing.assert_allclose(result.signals["r"], r, rtol=1e-9)
    eps = np.arctanh(e / (DELTA * phi))
    gamma = np.where(np.abs(eps) > 1, 1 + GAMMA_U, 1 - GAMMA_L)
    s = r * (phi * de - dphi * e) + K * eps + LAMBDA * np.abs(eps) ** gamma * np.sign(eps)
    np.testing.assert_allclose(result.signals["s"], s, rtol=1e-7, atol=1e-9 * np.abs(s).max())


def test_paper_beta_4_covers_only_a_tiny_uncertainty(paper_ppf_run):
    """|r phi| = delta phi / (delta^2 phi^2 - e^2) >= 1 / (delta phi) >= 1 / (delta phi(T)), so
    beta_4 covers at most N_bar = beta_4 delta phi(T) ~ 0.3 * 0.01 = 0.003 rad/s^2 (the spec's
    remark); with |e| a small fraction of the funnel it covers nearly that much."""
    result = paper_ppf_run
    r, phi = result.signals["r"], result.signals["phi"]
    out = stability_condition(result.t, r, phi, n_bar=0.003, beta_4=BETA_4)
    ceiling = BETA_4 * DELTA * paper_phi(result.t[-1])
    covered = out["max_n_bar_covered"]
    assert np.all(covered <= ceiling * (1 + 1e-12))
    fill = np.abs(result.e / result.funnel()).max(axis=0)  # largest |e| / (delta phi) per joint
    np.testing.assert_array_less(ceiling * (1 - fill**2) * (1 - 1e-9), covered)
    assert np.all(covered > 0.0025)
    # independent recomputation of the peak of |r phi|
    r_phi = DELTA * phi / (DELTA**2 * phi**2 - result.e**2)
    np.testing.assert_allclose(covered, BETA_4 / r_phi.max(axis=0), rtol=1e-9)
    np.testing.assert_allclose(out["required_beta_4"], 0.003 * r_phi.max(axis=0), rtol=1e-9)


def test_condition_fails_for_the_true_lumped_uncertainty(robot, paper_plant, paper_ppf_run):
    """The paper plant's actual N (eq. 2) along the run is far above what beta_4 = 0.3 covers:
    report it as not holding (spec: "do not pretend it holds")."""
    result = paper_ppf_run
    idx = np.arange(0, len(result.t), 20)
    N = np.array([paper_plant.lumped_uncertainty(robot, result.t[k], result.q[k], result.dq[k], result.tau[k])
                  for k in idx])
    n_bar = np.abs(N).max(axis=0)
    out = stability_condition(result.t, result.signals["r"], result.signals["phi"], n_bar, BETA_4)
    assert np.all(n_bar > 10 * out["max_n_bar_covered"])
    assert not out["always_held"].any()
    assert np.all(out["required_beta_4"] > 10 * BETA_4)


def test_v2_along_the_nominal_run(nominal_ppf_run):
    """V2 = 1/2 s's at every sample; its derivative is numpy.gradient's central difference on
    the uniform grid (one-sided at the ends); s is driven from its initial value to near zero."""
    result = nominal_ppf_run
    t, s = result.t, result.signals["s"]
    v2, dv2 = lyapunov_v2(t, s)
    np.testing.assert_allclose(v2, 0.5 * np.sum(s**2, axis=1), rtol=1e-14)
    dt = t[1] - t[0]
    np.testing.assert_allclose(dv2[1:-1], (v2[2:] - v2[:-2]) / (2 * dt), rtol=1e-9, atol=1e-12 * v2.max() / dt)
    assert dv2[0] == pytest.approx((v2[1] - v2[0]) / dt, rel=1e-9)
    assert dv2[-1] == pytest.approx((v2[-1] - v2[-2]) / dt, rel=1e-9)
    np.testing.assert_allclose(dv2, np.gradient(v2, t), rtol=1e-12, atol=1e-12 * np.abs(dv2).max())
    assert v2[-1] < 1e-6 * v2[0]
    late = t >= 2.0
    assert v2[late].max() < 1e-6 * v2[0]  # measured ~9e-8
