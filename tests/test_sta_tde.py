"""The STA + TDE controller (spec controllers.md, section 3) against an independent restatement of
its law, its start, its limiting cases, its reset, the closed loop handing it the applied
(saturated) torque, its gain checks, the rule behind its default M_bar, and a stability smoke test
on the full task."""

import itertools
import math

import numpy as np
import pytest

import exosmc
from exosmc.control import NeedsAppliedTorque, make_controller
from exosmc.control.kernel import HasKernel
from exosmc.control.laws.sta_tde import M_BAR_DEFAULT, STATDE, m_bar_rule, sta_tde_law
from exosmc.jit import AVAILABLE, python_function
from exosmc.schema import OptionError

needs_numba = pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
TS = 1e-3
STEPS = 60
#: A tight limit: the shoulder and wrist saturate along the task (as in tests/test_fast_paths.py).
TIGHT_LIMIT = [20, 20, 10, 10, 2, 1, 1]


def _sequence(robot, seed, steps=STEPS):
    """Seeded samples: times t0 + k TS, a random walk of q (so the double difference is of order
    100 rad/s^2), random velocities, references near the state (s of either sign) and applied
    torques (the one before the first sample is zero, as the closed loop hands it)."""
    rng = np.random.default_rng(seed)
    n = robot.n
    lower, upper = robot.joint_limits
    t = 0.25 + TS * np.arange(steps)
    q = np.empty((steps, n))
    q[0] = rng.uniform(lower + 0.2, upper - 0.2)
    for k in range(1, steps):
        q[k] = q[k - 1] + TS * rng.normal(0.0, 1.0, n) + rng.normal(0.0, 1e-4, n)
    dq = rng.normal(0.0, 1.0, (steps, n))
    q_d = q + rng.normal(0.0, 0.01, (steps, n))
    dq_d = dq + rng.normal(0.0, 0.1, (steps, n))
    ddq_d = rng.normal(0.0, 2.0, (steps, n))
    applied = rng.normal(0.0, 10.0, (steps, n))
    applied[0] = 0.0
    return t, q, dq, q_d, dq_d, ddq_d, applied


def _restated(robot, gains, t, q, dq, q_d, dq_d, ddq_d, applied):
    """The law written again from the spec, over a whole sequence, in NumPy (G0 from Pinocchio).
    Returns tau, the w each sample used, s and H_hat, each (m, n)."""
    m_bar, lam, k1, k2, cutoff = (np.asarray(gains[k], dtype=float) for k in ("M_bar", "Lambda", "k1", "k2",
                                                                                  "accel_cutoff"))
    steps, n = q.shape
    out = {name: np.empty((steps, n)) for name in ("tau", "w", "s", "H_hat")}
    w = np.zeros(n)
    filtered = None
    for k in range(steps):
        ts = t[k] - t[k - 1] if k >= 1 else None
        if k >= 2:
            x = (q[k] - 2.0 * q[k - 1] + q[k - 2]) / ts**2
            if filtered is None:
                filtered = x.copy()  # first available x: no filtering yet
            else:
                a = 1.0 - np.exp(-2.0 * np.pi * cutoff * ts)
                filtered = np.where(cutoff > 0.0, filtered + a * (x - filtered), x)
            h_hat = applied[k] - m_bar * filtered
        else:
            h_hat = robot.gravity(q[k])
        e, de = q[k] - q_d[k], dq[k] - dq_d[k]
        s = de + lam * e
        out["tau"][k] = m_bar * (ddq_d[k] - lam * de - k1 * np.sqrt(np.abs(s)) * np.sign(s) + w) + h_hat
        out["w"][k], out["s"][k], out["H_hat"][k] = w, s, h_hat
        if ts is not None:  # the period is first known at k = 1
            w = w - ts * k2 * np.sign(s)
    return out


def _driven(controller, t, q, dq, q_d, dq_d, ddq_d, applied):
    """The controller called along the sequence as the closed loop calls it."""
    n = controller.robot.n
    out = {name: np.empty((len(t), n)) for name in ("tau", "w", "s", "H_hat")}
    for k in range(len(t)):
        out["w"][k] = controller.w
        controller.applied_torque(applied[k])
        out["tau"][k] = controller.torque(float(t[k]), q[k], dq[k], q_d[k], dq_d[k], ddq_d[k])
        signals = controller.signals()
        out["s"][k], out["H_hat"][k] = signals["s"], signals["H_hat"]
    return out


def _assert_close(got, want, rtol=1e-12):
    for name in want:
        for k in range(len(want[name])):
            scale = max(1.0, float(np.abs(want[name][k]).max()))
            np.testing.assert_allclose(got[name][k], want[name][k], rtol=rtol, atol=rtol * scale,
                                       err_msg=f"{name} at sample {k}")


def _random_gains(robot, seed, filtered):
    rng = np.random.default_rng(seed)
    n = robot.n
    return {"M_bar": rng.uniform(0.005, 0.3, n), "Lambda": rng.uniform(5.0, 50.0, n), "k1": rng.uniform(1.0, 20.0, n),
            "k2": rng.uniform(1.0, 100.0, n), "accel_cutoff": rng.uniform(5.0, 200.0, n) if filtered else 0.0}


# -- the class --------------------------------------------------------------------------------------
def test_registered_with_its_name_style_and_capabilities(robot):
    controller = make_controller("sta-tde", robot)
    assert type(controller) is STATDE and "sta-tde" in exosmc.control.builtin_names()
    assert (STATDE.display_name, STATDE.color, STATDE.rank) == ("STA with TDE", "#cc79a7", 7)
    assert isinstance(controller, NeedsAppliedTorque) and isinstance(controller, HasKernel)
    assert controller.law_kernel.compiled == AVAILABLE
    assert controller.law_kernel.signal_names == ("s", "H_hat")
    assert controller.law_kernel.state.shape == (5 * robot.n + 2,)
    np.testing.assert_array_equal(controller.gains["M_bar"], M_BAR_DEFAULT)
    # the tuning rule's C = 10 rad/s^3 through Levant's k1 = 1.5 sqrt(C), k2 = 1.1 C
    assert {k: controller.gains[k][0] for k in ("Lambda", "k1", "k2", "accel_cutoff")} == {
        "Lambda": 100.0, "k1": 1.5 * np.sqrt(10.0), "k2": 11.0, "accel_cutoff": 0.0}


# -- the law against its restatement ---------------------------------------------------------------
@pytest.mark.parametrize("gains", ["default", "default-filtered", "random", "random-filtered"])
def test_torque_w_and_signals_equal_the_restated_law(robot, gains):
    seed = {"default": 1, "default-filtered": 2, "random": 3, "random-filtered": 4}[gains]
    if gains.startswith("default"):
        given = {"accel_cutoff": 30.0} if gains.endswith("filtered") else {}
    else:
        given = _random_gains(robot, seed, gains.endswith("filtered"))
    controller = STATDE(robot, **given)
    sequence = _sequence(robot, seed)
    want = _restated(robot, controller.gains, *sequence)
    assert np.any(want["s"] > 0) and np.any(want["s"] < 0) and np.any(want["w"] != 0)
    _assert_close(_driven(controller, *sequence), want)
    # the state after the last call: w_{m}, q_{m-1}, q_{m-2}, m samples, t_{m-1}
    n, state = robot.n, controller.law_kernel.state
    t, q = sequence[0], sequence[1]
    np.testing.assert_array_equal(state[n:2 * n], q[-1])
    np.testing.assert_array_equal(state[2 * n:3 * n], q[-2])
    assert (state[4 * n], state[4 * n + 1]) == (STEPS, t[-1])


def test_the_filter_changes_the_estimate_and_off_means_off(robot):
    sequence = _sequence(robot, 5)
    plain = _driven(STATDE(robot), *sequence)
    off = _driven(STATDE(robot, accel_cutoff=[0.0] * 7), *sequence)
    low = _driven(STATDE(robot, accel_cutoff=10.0), *sequence)
    np.testing.assert_array_equal(plain["tau"], off["tau"])
    np.testing.assert_array_equal(low["H_hat"][:3], plain["H_hat"][:3])  # y_2 = x_2: the first x as it is
    assert np.all(low["H_hat"][3:] != plain["H_hat"][3:])


def test_plain_python_form_gives_the_compiled_numbers(robot):
    sequence = _sequence(robot, 6)
    compiled = _driven(STATDE(robot, accel_cutoff=40.0), *sequence)
    python = STATDE(robot, accel_cutoff=40.0)
    python.law_kernel.function = python_function(sta_tde_law)
    _assert_close(_driven(python, *sequence), compiled, rtol=1e-14)


def test_start_uses_gravity_then_the_first_tde_estimate(robot):
    t, q, dq, q_d, dq_d, ddq_d, applied = _sequence(robot, 7, steps=3)
    applied[1] = 1e3  # not used at k = 1
    controller = STATDE(robot)
    m_bar = controller.gains["M_bar"]
    h_hat = []
    for k in range(3):
        controller.applied_torque(applied[k])
        controller.torque(float(t[k]), q[k], dq[k], q_d[k], dq_d[k], ddq_d[k])
        h_hat.append(controller.signals()["H_hat"].copy())
    for k in (0, 1):
        np.testing.assert_allclose(h_hat[k], robot.gravity(q[k]), rtol=1e-12, atol=1e-12)
    ts = t[2] - t[1]
    first = applied[2] - m_bar * (q[2] - 2.0 * q[1] + q[0]) / (ts * ts)
    np.testing.assert_allclose(h_hat[2], first, rtol=1e-12, atol=1e-12 * np.abs(first).max())


def test_limiting_cases_are_finite(robot):
    controller = STATDE(robot, Lambda=2.0)
    q = np.array([0.5, 0.7, 0.1, 1.0, 0.2, 0.1, 0.0])
    zero = np.zeros(7)
    # e = de = 0, hence s = 0: no switching term, w unchanged
    for k in range(4):
        tau = controller.torque(k * TS, q, zero, q, zero, zero)
        assert np.all(np.isfinite(tau)) and np.all(controller.signals()["s"] == 0.0)
        np.testing.assert_array_equal(controller.w, zero)
    # s = 0 exactly with e != 0 (Lambda e = -de in binary): the same
    e = np.full(7, 0.25)
    tau = controller.torque(4 * TS, q, -0.5 * np.ones(7), q - e, zero, zero)
    assert np.all(np.isfinite(tau)) and np.all(controller.signals()["s"] == 0.0)
    np.testing.assert_array_equal(controller.w, zero)
    # standing still on the reference, the torque is TDE's: tau_{k-1} - M_bar * 0 = tau_{k-1}
    controller.reset()
    for k in range(3):
        controller.applied_torque(np.full(7, 3.0))
        tau = controller.torque(k * TS, q, zero, q, zero, zero)
    np.testing.assert_allclose(tau, 3.0, rtol=0, atol=1e-15)
    # a call at the same time again is outside the contract, but nothing is divided by zero
    assert np.all(np.isfinite(controller.torque(2 * TS, q, zero, q, zero, zero)))


def test_reset_gives_the_same_sequence_bit_for_bit(robot):
    sequence = _sequence(robot, 8)
    controller = STATDE(robot, accel_cutoff=25.0)
    first = _driven(controller, *sequence)
    controller.reset()
    assert np.all(controller.law_kernel.state == 0.0) and np.all(np.isnan(controller.law_kernel.signals))
    again = _driven(controller, *sequence)
    for name in first:
        np.testing.assert_array_equal(again[name], first[name], err_msg=name)


# -- the closed loop ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def saturated_runs(robot, task):
    """One second on the paper plant with a tight torque limit, on each loop."""
    plant = exosmc.make_plant(robot, "paper")
    options = dict(duration=1.0, torque_limit=TIGHT_LIMIT, on_divergence="return")
    loops = ["reference", "compiled"] if AVAILABLE else ["reference"]
    return {loop: exosmc.simulate(plant, STATDE(robot), task, loop=loop, **options) for loop in loops}


@needs_numba
def test_compiled_and_reference_loops_agree_bit_for_bit(saturated_runs):
    fast, reference = saturated_runs["compiled"], saturated_runs["reference"]
    assert (fast.info.loop, reference.info.loop) == ("compiled", "reference")
    for name in ("q", "dq", "tau"):
        assert np.array_equal(getattr(fast, name), getattr(reference, name)), name
    for name in ("s", "H_hat"):
        assert np.array_equal(fast.signals[name], reference.signals[name]), name


def _h_hat_from(result, m_bar, previous):
    """H_hat of samples 2.. as the law's docstring states it, with ``previous`` (m, n) N m as tau_{k-1}."""
    ts = (result.t[2:] - result.t[1:-1])[:, None]
    q = result.q_meas
    return previous[1:-1] - m_bar * ((q[2:] - 2.0 * q[1:-1] + q[:-2]) / (ts * ts))


@pytest.mark.parametrize("loop", ["reference", "compiled"])
def test_the_law_is_given_the_command_it_sent_not_the_saturated_torque(robot, saturated_runs, loop):
    """Without a torque sensor a controller knows its own command, not what the drive delivered
    (here clipped by a tight limit): H_hat uses the previous command, tau_cmd."""
    if loop not in saturated_runs:
        pytest.skip("numba not installed")
    result = saturated_runs[loop]
    assert result.status == "ok" and sum(result.counters["saturated_samples"]) > 0
    assert np.any(np.abs(result.tau) == np.asarray(TIGHT_LIMIT, dtype=float))  # commands were clipped
    assert np.abs(result.tau_cmd - result.tau).max() > 1.0  # so the two differ
    m_bar = STATDE(robot).gains["M_bar"]
    h_hat = result.signals["H_hat"]
    for k in (0, 1):
        np.testing.assert_allclose(h_hat[k], robot.gravity(result.q[k]), rtol=1e-12, atol=1e-12)
    want = _h_hat_from(result, m_bar, result.tau_cmd)
    np.testing.assert_allclose(h_hat[2:], want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def _device_run(robot, task, loop, **sensors):
    """0.5 s of STA-TDE behind the device's drives (delay, lag, rate limit, jitter) and a drive at
    50 % on joint 2 from 0.2 s: what the plant gets is far from the command."""
    plant = exosmc.make_plant(robot, "paper")
    sensor = exosmc.sim.EncoderSensor(**sensors)
    actuator = exosmc.sim.DeviceActuator(delay_samples=1, time_constant=1e-3, rate_limit=2000.0, jitter=2.5e-4)
    fault = exosmc.sim.Fault("actuator-loss", joint=2, start=0.2, duration=1.0, size=0.5)
    return exosmc.simulate(plant, STATDE(robot), task, duration=0.5, substeps=4, loop=loop, sensor=sensor,
                           actuator=actuator, faults=[fault], rng=np.random.default_rng(5), on_divergence="return")


def _torque_sensor_oracle(tau, noise_std, cutoff, dt, rng_draws):
    """The torque sensor of exosmc.sim.torque_sensor's docstring, in NumPy."""
    x = tau + noise_std * rng_draws
    y = np.empty_like(x)
    a = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt) if cutoff > 0 else 1.0
    y[0] = x[0]
    for k in range(1, len(x)):
        y[k] = y[k - 1] + a * (x[k] - y[k - 1])
    return y


@pytest.mark.parametrize("loop", ["reference", "compiled"])
def test_on_the_device_the_law_gets_the_command_unless_a_torque_sensor_is_configured(robot, task, loop):
    if loop == "compiled" and not AVAILABLE:
        pytest.skip("numba not installed")
    m_bar = STATDE(robot).gains["M_bar"]
    plain = _device_run(robot, task, loop)
    assert plain.info.loop == loop and plain.status == "ok"
    assert np.abs(plain.tau_cmd - plain.tau).max() > 1.0  # the drive's lag, delay and the fault
    want = _h_hat_from(plain, m_bar, plain.tau_cmd)
    np.testing.assert_allclose(plain.signals["H_hat"][2:], want, rtol=1e-12, atol=1e-12 * np.abs(want).max())

    sensed = _device_run(robot, task, loop, torque_sensor=True, torque_noise_std=0.05, torque_cutoff=200.0)
    assert sensed.info.loop == loop and sensed.info.sensor["torque_sensor"] is True
    # the noise is drawn after the encoders' (none here) from the run's Generator
    draws = np.random.default_rng(5).standard_normal(sensed.q.shape)
    reading = _torque_sensor_oracle(sensed.tau, 0.05, 200.0, 1e-3, draws)
    want = _h_hat_from(sensed, m_bar, reading)
    np.testing.assert_allclose(sensed.signals["H_hat"][2:], want, rtol=1e-11, atol=1e-11 * np.abs(want).max())
    # before the first torque is read, the two runs are the same; then they part
    np.testing.assert_array_equal(sensed.q[:3], plain.q[:3])
    assert np.abs(sensed.q - plain.q).max() > 1e-6


@needs_numba
def test_the_torque_sensor_is_the_same_on_both_loops_bit_for_bit(robot, task):
    options = dict(torque_sensor=True, torque_noise_std=0.05, torque_cutoff=200.0)
    fast, reference = (_device_run(robot, task, loop, encoder_counts=200_000, noise_std=1e-5, **options)
                       for loop in ("compiled", "reference"))
    for name in ("q", "dq", "tau", "tau_cmd", "q_meas"):
        assert np.array_equal(getattr(fast, name), getattr(reference, name)), name
    assert np.array_equal(fast.signals["H_hat"], reference.signals["H_hat"])


def test_a_noisy_torque_sensor_needs_a_generator_and_its_options_are_checked(robot, task):
    with pytest.raises(ValueError, match="torque_noise_std"):
        exosmc.simulate(exosmc.make_plant(robot, "nominal"), STATDE(robot), task, duration=0.01,
                        sensor=exosmc.sim.EncoderSensor(torque_sensor=True, torque_noise_std=0.1))
    for bad in ({"torque_noise_std": -1.0}, {"torque_cutoff": math.inf}, {"torque_noise_std": 11.0}):
        with pytest.raises(OptionError, match=next(iter(bad))):
            exosmc.sim.EncoderSensor(**bad)
    assert not exosmc.sim.EncoderSensor(torque_sensor=True).ideal


# -- gains ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("given, name", [
    ({"M_bar": 0.0}, "M_bar"), ({"M_bar": [0.1, 0.1, 0.1, 0.1, -0.01, 0.01, 0.01]}, "M_bar"),
    ({"M_bar": [0.1, 0.1, 0.1]}, "M_bar"), ({"Lambda": 0.0}, "Lambda"), ({"k1": -1.0}, "k1"),
    ({"k2": 0.0}, "k2"), ({"accel_cutoff": -1.0}, "accel_cutoff"), ({"accel_cutoff": math.inf}, "accel_cutoff"),
    ({"k3": 1.0}, "k3"),
])
def test_out_of_range_gains_are_refused_by_name(robot, given, name):
    with pytest.raises(exosmc.GainError, match=rf"{name}"):
        STATDE(robot, **given)


def test_default_m_bar_is_half_the_smallest_diagonal_inertia_over_the_joint_box(robot):
    """The rule of the module docstring, recomputed: 4096 configurations of default_rng(0) uniform in
    the joint-limit box plus its 128 corners; the defaults are its numbers to 3 digits."""
    lower, upper = robot.joint_limits
    samples = np.random.default_rng(0).uniform(lower, upper, size=(4096, robot.n))
    corners = np.array(list(itertools.product(*zip(lower, upper))))
    floor = np.min([np.diag(robot.mass_matrix(q)) for q in np.vstack([samples, corners])], axis=0)
    rule = 0.5 * floor
    assert [float(f"{x:.3g}") for x in rule] == M_BAR_DEFAULT
    np.testing.assert_allclose(m_bar_rule(robot), rule, rtol=1e-15)
    assert np.all(np.asarray(M_BAR_DEFAULT) < floor)  # below min D_ii, as the spec asks


# -- stability smoke test ----------------------------------------------------------------------------
#: Bound on every joint error over the whole 8-s task with the defaults, rad. Measured (ideal sensor,
#: dt = 1 ms, starting on the reference): largest |e| 1.0e-5 rad on "nominal", 4.4e-4 rad on "paper"
#: (joint 6, during the first second; 1.4e-4 rad after it).
ERROR_BOUND = 1e-3


@pytest.mark.parametrize("scenario", ["nominal", "paper"])
def test_defaults_track_the_full_task(robot, task, scenario):
    result = exosmc.simulate(exosmc.make_plant(robot, scenario), STATDE(robot), task)
    assert result.status == "ok" and len(result.t) == 8001
    assert np.abs(result.q - result.q_d).max() < ERROR_BOUND
