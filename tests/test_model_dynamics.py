"""Dynamics of the Pinocchio-based model checked against numbers computed independently.

The reference is ``mdh_oracle``: a plain-numpy recursive Newton-Euler (Craig) written from the MDH
rows, plus physics identities (symmetry, positive definiteness, passivity, energy conservation).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import exosmc
import mdh_oracle as oracle
from conftest import random_dq, random_q, random_states, rk4, state_derivative

N_STATES = 40  # random (q, dq) samples per oracle comparison: ~1 ms each


# -- the oracle itself -----------------------------------------------------------------------------
def test_oracle_mass_matrix_is_symmetric(robot, rng):
    """Sanity check of the reference: M built by columns from tau must come out symmetric."""
    for _ in range(10):
        M = oracle.mass_matrix(robot.params, random_q(robot, rng))
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-14)


def test_oracle_static_torque_matches_hand_computation():
    """Hand check of the oracle on a one-link pendulum: tau = m g l sin(q) (z0 down, hinge about z)."""
    params = exosmc.model.parameters.RobotParameters(
        name="pendulum",
        links=(
            exosmc.model.parameters.LinkParameters(
                name="j", alpha=np.pi / 2, a=0.0, d=0.0, theta_offset=0.0, lower=-3, upper=3,
                effort=1, armature=0.0, mass=2.0, com=[0.5, 0.0, 0.0], inertia=np.diag([0.01, 0.02, 0.03]),
            ),
        ),
        gravity=[0.0, 0.0, 9.81],
        ee_offset=[1.0, 0.0, 0.0],
    )
    # alpha0 = +pi/2 makes z1 = -y0 horizontal; x1 = [cos q, 0, sin q] in frame 0, so the CoM
    # height along gravity is 0.5 sin q and V = -m g 0.5 sin q, tau_G = dV/dq = -m g 0.5 cos q.
    for q in (0.0, 0.3, 1.2, -2.0):
        G = oracle.gravity_torque(params, [q])
        assert G[0] == pytest.approx(-2.0 * 9.81 * 0.5 * np.cos(q), abs=1e-12)
        # inertia about the hinge: Izz + m l^2
        M = oracle.mass_matrix(params, [q])
        assert M[0, 0] == pytest.approx(0.03 + 2.0 * 0.25, abs=1e-12)
        # centrifugal term of a single hinge is zero
        assert oracle.bias(params, [q], [3.0])[0] == pytest.approx(G[0], abs=1e-12)


# -- mass matrix -----------------------------------------------------------------------------------
_ROBOT = exosmc.load_robot()  # @given tests should not take function-scoped fixtures


def _q_strategy():
    lower, upper = _ROBOT.joint_limits
    return st.tuples(
        *[st.floats(float(lo), float(hi), allow_nan=False) for lo, hi in zip(lower, upper)]
    ).map(np.array)


@settings(max_examples=150, deadline=None)
@given(q=_q_strategy())
def test_mass_matrix_symmetric_positive_definite(q):
    robot = _ROBOT
    M = robot.mass_matrix(q)
    assert M.shape == (7, 7)
    np.testing.assert_array_equal(M, M.T)
    eig = np.linalg.eigvalsh(M)
    # The smallest eigenvalue (wrist rotation, light distal links) is ~7e-4 kg m^2 over 2000 random
    # postures and all 128 limit corners; 1e-5 is far above round-off (~1e-16) and below that.
    assert eig[0] > 1e-5, eig
    np.linalg.cholesky(M)


def test_kinetic_energy_is_half_dq_M_dq(robot, rng):
    for q, dq in random_states(robot, rng, 20):
        T = robot.kinetic_energy(q, dq)
        assert T == pytest.approx(0.5 * dq @ robot.mass_matrix(q) @ dq, rel=1e-12, abs=1e-14)
        T_ref, V_ref = oracle.energies(robot.params, q, dq)
        assert T == pytest.approx(T_ref, rel=1e-12, abs=1e-14)
        assert robot.potential_energy(q) == pytest.approx(V_ref, rel=1e-12, abs=1e-12)


def test_gravity_is_gradient_of_potential_energy(robot, rng):
    """G = dV/dq, with V from the oracle's CoM heights: fixes the sign convention of G and V."""
    h = 1e-6  # central difference: truncation ~h^2 |V'''| ~ 1e-12, round-off ~eps |V| / h ~ 1e-9
    for _ in range(10):
        q = random_q(robot, rng)
        grad = np.array(
            [
                (oracle.energies(robot.params, q + h * e, q * 0)[1]
                 - oracle.energies(robot.params, q - h * e, q * 0)[1]) / (2 * h)
                for e in np.eye(robot.n)
            ]
        )
        np.testing.assert_allclose(robot.gravity(q), grad, rtol=0, atol=1e-7)


# -- Coriolis --------------------------------------------------------------------------------------
def test_Mdot_minus_2C_is_skew_symmetric(robot, rng):
    # Mdot = dM/dt along the motion = directional derivative of M(q) along dq, by central difference
    # with step h (in units of time): truncation error h^2/6 |d^3M/dt^3| ~ 1e-13 for |dq| <= 2
    # rad/s, round-off ~ eps |M| / h ~ 1e-10 (|M| < 1 kg m^2). 1e-8 is 100x above both and far
    # below the size of Mdot itself (checked to be > 1e-2 so the test is not vacuous).
    h = 1e-6
    for q, dq in random_states(robot, rng, 20):
        Mdot = (robot.mass_matrix(q + h * dq) - robot.mass_matrix(q - h * dq)) / (2 * h)
        assert np.abs(Mdot).max() > 1e-2
        N = Mdot - 2.0 * robot.coriolis(q, dq)
        np.testing.assert_allclose(N, -N.T, rtol=0, atol=1e-8)


def test_bias_at_rest_is_gravity(robot, rng):
    for _ in range(20):
        q = random_q(robot, rng)
        np.testing.assert_allclose(robot.bias(q, np.zeros(7)), robot.gravity(q), rtol=0, atol=1e-12)


def test_bias_is_C_dq_plus_G(robot, rng):
    for q, dq in random_states(robot, rng, 20):
        C = robot.coriolis(q, dq)
        np.testing.assert_allclose(robot.bias(q, dq), C @ dq + robot.gravity(q), rtol=0, atol=1e-12)
        # C is linear in dq (Christoffel form), so the velocity torque is quadratic in dq.
        np.testing.assert_allclose(robot.coriolis(q, 3.0 * dq), 3.0 * C, rtol=0, atol=1e-12)


# -- against the Newton-Euler oracle ---------------------------------------------------------------
def test_inverse_dynamics_matches_oracle(robot, rng):
    for q, dq in random_states(robot, rng, N_STATES):
        ddq = rng.normal(0.0, 5.0, robot.n)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, dq, ddq), oracle.rnea(robot.params, q, dq, ddq), rtol=0, atol=1e-10
        )


def test_mass_matrix_matches_oracle(robot, rng):
    for _ in range(N_STATES):
        q = random_q(robot, rng)
        np.testing.assert_allclose(robot.mass_matrix(q), oracle.mass_matrix(robot.params, q), rtol=0, atol=1e-10)


def test_gravity_matches_oracle(robot, rng):
    for _ in range(N_STATES):
        q = random_q(robot, rng)
        np.testing.assert_allclose(robot.gravity(q), oracle.gravity_torque(robot.params, q), rtol=0, atol=1e-10)


def test_bias_matches_oracle(robot, rng):
    for q, dq in random_states(robot, rng, N_STATES):
        np.testing.assert_allclose(robot.bias(q, dq), oracle.bias(robot.params, q, dq), rtol=0, atol=1e-10)


def test_oracle_agrees_for_changed_parameters(robot, rng):
    """The agreement is not an accident of the default numbers: perturb every link and compare."""
    params = robot.params
    for i, link in enumerate(params.links):
        params = params.replace_link(
            i,
            a=0.03 * (i + 1),
            theta_offset=link.theta_offset + 0.1 * i,
            com=np.array(link.com) + rng.uniform(-0.02, 0.02, 3),
            inertia=np.array(link.inertia) + np.array([[0, 1, 2], [1, 0, 3], [2, 3, 0]]) * 1e-5,
        )
    other = robot.with_parameters(params)
    for q, dq in random_states(other, rng, 10):
        ddq = rng.normal(0.0, 5.0, 7)
        np.testing.assert_allclose(other.inverse_dynamics(q, dq, ddq), oracle.rnea(params, q, dq, ddq), rtol=0, atol=1e-10)
        np.testing.assert_allclose(other.mass_matrix(q), oracle.mass_matrix(params, q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(other.forward_kinematics(q), oracle.forward_kinematics(params, q), rtol=0, atol=1e-12)


# -- forward dynamics ------------------------------------------------------------------------------
def test_forward_dynamics_inverts_inverse_dynamics(robot, rng):
    for q, dq in random_states(robot, rng, 20):
        ddq = rng.normal(0.0, 5.0, robot.n)
        tau = robot.inverse_dynamics(q, dq, ddq)
        np.testing.assert_allclose(robot.forward_dynamics(q, dq, tau), ddq, rtol=0, atol=1e-9)
        # and the other way round, against the oracle's M and bias
        tau = rng.uniform(-5.0, 5.0, robot.n)
        ddq_ref = np.linalg.solve(oracle.mass_matrix(robot.params, q), tau - oracle.bias(robot.params, q, dq))
        np.testing.assert_allclose(robot.forward_dynamics(q, dq, tau), ddq_ref, rtol=1e-9, atol=1e-9)


# -- energy conservation ---------------------------------------------------------------------------
def _max_energy_drift(robot, x0, dt, duration, reference=None):
    """Max |E(t) - E(0)| over an RK4 run with zero torque, divided by the energy exchanged.

    The potential energy's zero (base origin) is arbitrary, so relative drift is measured against
    the largest kinetic energy reached, i.e. the amount of energy the motion actually converts.
    ``reference`` is the robot whose energy is measured (default: the integrated one).
    """
    ref = robot if reference is None else reference
    n = robot.n
    f = state_derivative(robot)

    def energy(x):
        return ref.kinetic_energy(x[:n], x[n:]) + ref.potential_energy(x[:n])

    E0 = energy(x0)
    x = x0.copy()
    drift, T_max = 0.0, ref.kinetic_energy(x0[:n], x0[n:])
    chunk = max(1, round(0.01 / dt))  # sample the energy every 10 ms
    for _ in range(round(duration / dt) // chunk):
        x = rk4(f, x, dt, chunk)
        drift = max(drift, abs(energy(x) - E0))
        T_max = max(T_max, ref.kinetic_energy(x[:n], x[n:]))
    return drift / T_max


@pytest.fixture
def energy_start(robot, rng):
    return np.concatenate([random_q(robot, rng), random_dq(robot, rng, 1.0)])


def test_energy_conserved_under_zero_torque(robot, energy_start):
    # Falling from a random state, the arm converts a few J of potential into kinetic energy and the
    # light wrist links spin up to ~40 rad/s. RK4's global error scales as dt^4: at dt = 1e-3 the
    # measured drift is ~2e-7 of the exchanged energy, so at dt = 1e-4 we expect ~2e-11 (measured
    # 2e-11 here, 5e-14..8e-11 over other seeds). 1e-9 leaves a >10x margin and is still ~1e6 below
    # what an inconsistent model gives (3e-3, see test_energy_check_detects_a_wrong_model).
    drift = _max_energy_drift(robot, energy_start, dt=1e-4, duration=1.0)
    assert drift < 1e-9, drift


def test_energy_drift_shrinks_with_dt(robot, energy_start):
    """The check above measures integration error only: it must fall by ~dt^4 as dt falls."""
    drifts = [_max_energy_drift(robot, energy_start, dt, duration=1.0) for dt in (4e-3, 2e-3, 1e-3)]
    assert drifts[0] > 1e-9  # a coarse step does fail the bound used above
    # Halving dt must cut the drift by ~2^4 = 16 (measured 15..21 over several seeds); ask for 8.
    assert drifts[1] < drifts[0] / 8 and drifts[2] < drifts[1] / 8, drifts


def test_energy_check_detects_a_wrong_model(robot, energy_start):
    """Integrating a robot whose wrist mass is 1 % off and measuring energy with the true one drifts."""
    link = robot.params.links[6]
    wrong = robot.with_parameters(robot.params.replace_link(6, mass=link.mass * 1.01))
    drift = _max_energy_drift(wrong, energy_start, dt=1e-3, duration=1.0, reference=robot)
    assert drift > 1e-4, drift


def test_results_are_not_views_of_the_workspace(robot, rng):
    """Results must survive later calls: the Pinocchio Data workspace is reused between calls."""
    (q1, dq1), (q2, dq2) = random_states(robot, rng, 2)
    calls = {
        "mass_matrix": lambda q, dq: robot.mass_matrix(q),
        "bias": robot.bias,
        "gravity": lambda q, dq: robot.gravity(q),
        "coriolis": robot.coriolis,
        "inverse_dynamics": lambda q, dq: robot.inverse_dynamics(q, dq, dq),
        "forward_dynamics": lambda q, dq: robot.forward_dynamics(q, dq, dq),
        "forward_kinematics": lambda q, dq: robot.forward_kinematics(q),
        "jacobian": lambda q, dq: robot.jacobian(q),
        "link_poses": lambda q, dq: robot.link_poses(q),
    }
    first = {name: f(q1, dq1) for name, f in calls.items()}
    kept = {name: np.array(v, copy=True) for name, v in first.items()}
    for f in calls.values():
        f(q2, dq2)
    for name in calls:
        np.testing.assert_array_equal(first[name], kept[name], err_msg=name)
    M, b = robot.mass_matrix_and_bias(q1, dq1)
    np.testing.assert_array_equal(M, kept["mass_matrix"])
    np.testing.assert_array_equal(b, kept["bias"])
