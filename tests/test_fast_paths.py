"""The fast paths against their plain references: the Numba PPF-FTSMC law against the NumPy law,
torque by one RNEA pass against D0 a + F, and the closed loop's pre-sampled tau_p with the forced
RK4 against the plain loop that evaluates the plant at every stage (bit for bit, seeded)."""

import numpy as np
import pytest

import exosmc
from exosmc.control import ppf_kernel
from exosmc.sim import rk4_step

needs_numba = pytest.mark.skipif(not ppf_kernel.AVAILABLE, reason="numba not installed")


def _states(robot, rng, count):
    """Random states: errors inside, at the edge of and outside the funnel, and exactly zero."""
    lower, upper = robot.joint_limits
    for i in range(count):
        t = float(rng.uniform(0.0, 8.0))
        bound = 0.01 + 0.09 * np.exp(-2.0 * t)  # delta phi(t) with the paper's gains
        scale = (0.3, 0.9, 0.999, 2.0)[i % 4]
        e = rng.uniform(-scale, scale, robot.n) * bound
        if i % 5 == 0:
            e[rng.integers(robot.n)] = 0.0  # eps = 0 exactly: the sat() limit branch
        q_d = rng.uniform(lower + 0.2, upper - 0.2)
        yield t, q_d + e, rng.normal(0, 0.3, robot.n), q_d, rng.normal(0, 0.3, robot.n), rng.normal(0, 1, robot.n)


@needs_numba
@pytest.mark.parametrize("gains", [{}, {"k": np.linspace(50, 200, 7), "beta_4": np.linspace(0.1, 2, 7),
                                        "delta": 0.7, "phi_f": 0.02, "gamma_l": 0.3}])
def test_numba_law_matches_numpy_law(robot, rng, gains):
    fast = exosmc.PPFTSMC(robot, backend="numba", **gains)
    plain = exosmc.PPFTSMC(robot, backend="numpy", **gains)
    for t, q, dq, q_d, dq_d, ddq_d in _states(robot, rng, 200):
        tau_fast = fast.torque(t, q, dq, q_d, dq_d, ddq_d)
        tau_plain = plain.torque(t, q, dq, q_d, dq_d, ddq_d)
        # |tau| ~ 1..1e4 N m near the funnel edge; both evaluate the same IEEE operations except
        # exp, atanh and pow, each within an ulp: 1e-12 relative leaves room for their spread.
        np.testing.assert_allclose(tau_fast, tau_plain, rtol=1e-12, atol=1e-12 * np.abs(tau_plain).max())
        for name in ("eps", "s", "phi", "r"):
            np.testing.assert_allclose(fast.signals()[name], plain.signals()[name], rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(fast.diagnostics["saturated"], plain.diagnostics["saturated"])
    assert fast.counters()["funnel_exits"] == plain.counters()["funnel_exits"] > 0


def test_torque_by_rnea_equals_mass_matrix_form(robot, rng):
    """rnea(q, dq, a) is D0 a + C0 dq + G0: the controllers' one-pass torque against the explicit form."""
    controller = exosmc.PPFTSMC(robot, backend="numpy")
    for t, q, dq, q_d, dq_d, ddq_d in _states(robot, rng, 50):
        a = controller.law_numpy(t, q - q_d, dq - dq_d, ddq_d)[0]
        explicit = robot.mass_matrix(q) @ a + robot.bias(q, dq)
        np.testing.assert_allclose(controller.torque(t, q, dq, q_d, dq_d, ddq_d), explicit,
                                   rtol=1e-12, atol=1e-12 * np.abs(explicit).max())


def test_sampled_perturbation_equals_calls(robot):
    plant = exosmc.make_plant(robot, "paper", rng=11)
    times = np.arange(4001) * 5e-4
    sampled = plant.external_torques(times)
    called = np.array([plant.external_torque(t) for t in times])
    np.testing.assert_allclose(sampled, called, rtol=0, atol=1e-15 * np.abs(called).max())


class _PlainPlant:
    """The same plant seen only through ``acceleration(t, q, dq, tau)``: the loop must then take
    its plain path, evaluating tau_p inside every Runge-Kutta stage."""

    def __init__(self, plant):
        self._plant = plant
        self.n, self.robot, self.describe = plant.n, plant.robot, plant.describe

    def acceleration(self, t, q, dq, tau):
        return self._plant.acceleration(t, q, dq, tau)


@pytest.mark.parametrize("substeps", [1, 3])
def test_fast_loop_bit_for_bit_against_plain_loop(robot, task, substeps):
    plant = exosmc.make_plant(robot, "paper", rng=5)
    fast = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, dt=2e-3, substeps=substeps, duration=1.0)
    plain = exosmc.simulate(_PlainPlant(plant), exosmc.PPFTSMC(robot), task, dt=2e-3, substeps=substeps,
                            duration=1.0)
    np.testing.assert_array_equal(fast.q, plain.q)
    np.testing.assert_array_equal(fast.tau, plain.tau)


def test_plain_loop_is_the_textbook_loop(robot, task):
    """The plain path itself against a loop written here: controller, hold, RK4 with plant.acceleration."""
    plant = exosmc.make_plant(robot, "paper", rng=5)
    controller = exosmc.ConventionalSMC(robot)
    result = exosmc.simulate(_PlainPlant(plant), controller, task, dt=1e-3, duration=0.5)
    t = np.arange(501) * 1e-3
    q_d, dq_d, ddq_d = task.reference(t)
    q, dq = q_d[0].copy(), dq_d[0].copy()
    controller.reset()
    for k in range(len(t) - 1):
        tau = controller.torque(float(t[k]), q, dq, q_d[k], dq_d[k], ddq_d[k])
        q, dq = rk4_step(plant.acceleration, t[k], q, dq, tau, 1e-3)
    np.testing.assert_array_equal(result.q[-1], q)


@needs_numba
def test_numba_and_numpy_runs_agree(robot, task):
    plant = exosmc.make_plant(robot, "paper")
    fast = exosmc.simulate(plant, exosmc.PPFTSMC(robot, backend="numba"), task, duration=2.0)
    plain = exosmc.simulate(plant, exosmc.PPFTSMC(robot, backend="numpy"), task, duration=2.0)
    # a stable closed loop does not amplify the 1e-15 differences of the two laws much
    np.testing.assert_allclose(fast.q, plain.q, rtol=0, atol=1e-10)


def test_backend_is_validated(robot):
    with pytest.raises(ValueError, match="backend 'fortran' is unknown; allowed: auto, numpy, numba"):
        exosmc.PPFTSMC(robot, backend="fortran")


@pytest.mark.parametrize("substeps", [1, 2])
def test_blocks_of_presampled_tau_p_join_bit_for_bit(robot, task, substeps, monkeypatch):
    """tau_p is sampled a block at a time; across block edges the run equals the plain loop's."""
    from exosmc.plant.stepper import Stepper

    monkeypatch.setattr(Stepper, "BLOCK", 37)  # many edges in a short run, one not on a round number
    plant = exosmc.make_plant(robot, "paper", rng=5)
    fast = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, dt=2e-3, substeps=substeps, duration=0.5)
    plain = exosmc.simulate(_PlainPlant(plant), exosmc.ConventionalSMC(robot), task, dt=2e-3, substeps=substeps,
                            duration=0.5)
    np.testing.assert_array_equal(fast.q, plain.q)
    stepper = plant.stepper(np.arange(251) * 2e-3, substeps)
    q, dq = fast.q[0], fast.dq[0]
    for k in range(250):
        q, dq = stepper.advance(k, q, dq, fast.tau[k])
        assert len(stepper._stage[0]) <= 37 * substeps  # the memory held is one block, not the run
    np.testing.assert_array_equal(q, fast.q[-1])
