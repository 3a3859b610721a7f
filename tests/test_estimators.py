"""The velocity estimators (exosmc.sim.estimators): each against an oracle of its equations written
here in NumPy (to 1e-12), in the closed loop as in isolation; on a sine through the encoder model,
the lag and noise their analytic or published figures give; the options as configuration keys."""

import math

import numpy as np
import pytest

import exosmc
from exosmc.experiments import Config
from exosmc.schema import OptionError
from exosmc.sim.estimators import high_gain, kalman, levant
from exosmc.sim.estimators.bounds import derivative_bound
from exosmc.sim.sensors import EncoderSensor
from exosmc.sim.slots import RunFacts

DT = 1e-3
# Levant and Livne's parameters of the non-recursive form, as printed (lambda_0 first)
PRINTED_LAMBDA = {1: [1.1, 1.5], 2: [1.1, 2.12, 2.0], 3: [1.1, 3.06, 4.16, 3.0], 4: [1.1, 4.57, 9.30, 10.03, 5.0]}


# ------------------------------------------------------------------------------------------ oracles

def levant_oracle(f, dt, order, L):
    """The discrete differentiator of Livne and Levant (2014), its sum written out term by term:
    returns z_1 given at each sample (before that sample's update), (m, n)."""
    m, n = f.shape
    lam = PRINTED_LAMBDA[order]
    z = np.zeros((order + 1, n))
    z[0] = f[0]
    out = np.zeros((m, n))
    for k in range(m):
        out[k] = z[1]
        sigma = z[0] - f[k]
        new = np.empty_like(z)
        for j in range(order + 1):
            gain = lam[order - j] * L ** ((j + 1) / (order + 1))
            taylor = sum(dt**s / math.factorial(s) * z[j + s] for s in range(1, order - j + 1))
            new[j] = z[j] - dt * gain * np.abs(sigma) ** ((order - j) / (order + 1)) * np.sign(sigma) + taylor
        z = new
    return out


def riccati_gain(dt, intensity, variance, iterations=200000):
    """The Kalman filter's steady-state gain by iterating the covariance recursion to its fixed point
    (not SciPy's Riccati solver, which the package uses)."""
    F = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]])
    Q = intensity * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                              [dt**3 / 6, dt**2 / 2, dt]])
    P = np.eye(3)
    for _ in range(iterations):
        prior = F @ P @ F.T + Q
        K = prior[:, 0] / (prior[0, 0] + variance)
        P = prior - np.outer(K, prior[0])
        if _ > 100 and np.allclose(K, last, rtol=1e-14, atol=0):
            return K
        last = K
    return K


def kalman_oracle(f, dt, gains):
    """Predict and update with a fixed gain per joint (gains (3, n)); the velocity, (m, n)."""
    m, n = f.shape
    x = np.zeros((3, n))
    out = np.zeros((m, n))
    for k in range(m):
        if k == 0:
            x = np.array([f[0], np.zeros(n), np.zeros(n)])
        else:
            x = np.array([x[0] + dt * x[1] + dt * dt / 2 * x[2], x[1] + dt * x[2], x[2]])
            x = x + gains * (f[k] - x[0])
        out[k] = x[1]
    return out


def high_gain_matrices(eps, dt):
    """Phi and Gamma in closed form: A has the double eigenvalue -1/eps, so
    exp(A t) = e^(-t/eps) (I + (A + I/eps) t), and Gamma = A^-1 (Phi - I) B."""
    A = np.array([[-2 / eps, 1.0], [-1 / eps**2, 0.0]])
    B = np.array([2 / eps, 1 / eps**2])
    phi = math.exp(-dt / eps) * (np.eye(2) + (A + np.eye(2) / eps) * dt)
    return phi, np.linalg.solve(A, (phi - np.eye(2)) @ B)


def high_gain_oracle(f, dt, eps, limit):
    m, n = f.shape
    phi, gamma = high_gain_matrices(eps, dt)
    x = np.array([f[0], np.zeros(n)])
    out = np.zeros((m, n))
    for k in range(m):
        out[k] = np.clip(x[1], -limit, limit)
        x = phi @ x + np.outer(gamma, f[k])
    return out


# --------------------------------------------------------------------------------- the kernels alone

def _signal(m=3000, n=3, seed=0):
    """A smooth motion with encoder-like steps and noise, (m, n) rad."""
    t = np.arange(m) * DT
    rng = np.random.default_rng(seed)
    clean = np.array([0.4 * np.sin(2 * np.pi * (0.3 + 0.2 * i) * t + i) for i in range(n)]).T
    return np.round((clean + 1e-5 * rng.standard_normal(clean.shape)) / 3e-5) * 3e-5


def _through(kernel, tab, f, size):
    state, out, series = np.zeros(size), np.zeros(f.shape[1]), []
    for k in range(len(f)):
        kernel(tab, state, DT, np.ascontiguousarray(f[k]), out)
        series.append(out.copy())
    return np.array(series)


@pytest.mark.parametrize("order", levant.ORDERS)
def test_levant_kernel_is_its_equations(order):
    f = _signal()
    L = np.array([20.0, 300.0, 5000.0])
    assert levant.LAMBDA[order] == tuple(PRINTED_LAMBDA[order])
    got = _through(levant.levant_kernel, levant.coefficients(order, L), f, 3 * (order + 1) + 1)
    np.testing.assert_allclose(got, levant_oracle(f, DT, order, L), rtol=1e-12, atol=1e-12)


def test_kalman_gain_and_kernel_are_their_equations():
    f = _signal()
    jerk, variance = np.array([3.0, 300.0, 3e4]), 1e-5**2 + 3e-5**2 / 12
    gains = np.array([kalman.steady_state_gain(DT, j * j * DT, variance) for j in jerk]).T
    oracle_gains = np.array([riccati_gain(DT, j * j * DT, variance) for j in jerk]).T
    np.testing.assert_allclose(gains, oracle_gains, rtol=1e-9)
    got = _through(kalman.kalman_kernel, np.ascontiguousarray(gains), f, 3 * 3 + 1)
    np.testing.assert_allclose(got, kalman_oracle(f, DT, gains), rtol=1e-12, atol=1e-12)


def test_high_gain_discretisation_and_kernel_are_their_equations():
    f = _signal()
    eps, limit = 0.002, np.array([0.5, 3.0, 3.0])  # the first joint's estimate saturates
    phi, gamma = high_gain.discretised(eps, DT)
    phi_closed, gamma_closed = high_gain_matrices(eps, DT)
    np.testing.assert_allclose(phi, phi_closed, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(gamma, gamma_closed, rtol=1e-12, atol=1e-15)
    tab = np.empty((7, 3))
    tab[:4], tab[4:6], tab[6] = phi.reshape(4, 1), gamma.reshape(2, 1), limit
    got = _through(high_gain.high_gain_kernel, tab, f, 2 * 3 + 1)
    expected = high_gain_oracle(f, DT, eps, limit)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.abs(got[:, 0]).max() == 0.5  # the saturation acts


def test_derivative_bound_of_a_polynomial_reference():
    t = np.arange(2001) * DT
    q = np.stack([t**4, -2 * t**3], axis=1)
    reference = (q, np.stack([4 * t**3, -6 * t**2], 1), np.stack([12 * t**2, -12 * t], 1))
    np.testing.assert_allclose(derivative_bound(reference, DT, 1), [32.0, 24.0])
    np.testing.assert_allclose(derivative_bound(reference, DT, 3), [24 * 2.0, 12.0], rtol=1e-3)  # 24 t, -12
    with pytest.raises(ValueError, match="task's reference"):
        derivative_bound(None, DT, 3)


# ------------------------------------------------------------------------------- in the closed loop

ESTIMATOR_SENSORS = {
    "levant": dict(velocity="levant", levant_order=1, levant_margin=100.0),
    "levant-2": dict(velocity="levant"),
    "kalman": dict(velocity="kalman"),
    "high-gain": dict(velocity="high-gain"),
}


def _device_run(robot, task, sensor, loop="auto", duration=0.4):
    return exosmc.simulate(exosmc.make_plant(robot, "paper"), exosmc.PPFTSMC(robot), task,
                           sensor=EncoderSensor(encoder_counts=200_000, noise_std=1e-5, **sensor),
                           rng=np.random.default_rng(7), duration=duration, loop=loop)


def _largest(ddq_d, differences):
    """The largest |d^(2 + differences) q_d / dt^(2 + differences)| over joints and samples, by
    backward differences of the reference's acceleration."""
    return float(np.abs(np.diff(ddq_d, differences, axis=0)).max() / DT**differences)


@pytest.mark.parametrize("name", list(ESTIMATOR_SENSORS))
def test_the_loop_gives_the_law_the_oracle_of_the_measured_positions(robot, task, name):
    """dq_meas of a run is the oracle applied to the run's own q_meas (the estimator sees the encoder's
    output, never the true velocity), designed by the stated rules."""
    options = ESTIMATOR_SENSORS[name]
    result = _device_run(robot, task, options)
    sensor = EncoderSensor(encoder_counts=200_000, noise_std=1e-5, **options)
    f = result.q_meas
    if options["velocity"] == "levant":
        order = sensor.levant_order
        # one bound for every joint: the margin times the reference's largest over the joints
        L = np.full(robot.n, max(sensor.levant_margin * _largest(result.ddq_d, order - 1), levant.L_FLOOR))
        expected = levant_oracle(f, DT, order, L)
    elif options["velocity"] == "kalman":
        jerk = np.full(robot.n, max(sensor.kalman_margin * _largest(result.ddq_d, 1), kalman.JERK_FLOOR))
        variance = 1e-5**2 + (2 * np.pi / 200_000) ** 2 / 12
        expected = kalman_oracle(f, DT, np.array([riccati_gain(DT, j * j * DT, variance) for j in jerk]).T)
    else:
        limit = 2 * np.abs(result.dq_d).max(axis=0) + 1.0
        expected = high_gain_oracle(f, DT, sensor.high_gain_epsilon, limit)
    np.testing.assert_allclose(result.dq_meas, expected, rtol=1e-9, atol=1e-9 if name == "kalman" else 1e-12)
    assert not np.array_equal(result.dq_meas, result.dq)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ESTIMATOR_SENSORS))
def test_both_loops_give_the_same_bits_with_each_estimator(robot, task, name):
    compiled = _device_run(robot, task, ESTIMATOR_SENSORS[name], loop="compiled", duration=0.2)
    reference = _device_run(robot, task, ESTIMATOR_SENSORS[name], loop="reference", duration=0.2)
    for field in ("q", "dq", "q_meas", "dq_meas", "tau"):
        np.testing.assert_array_equal(getattr(compiled, field), getattr(reference, field))


def test_an_estimator_without_a_reference_is_refused():
    with pytest.raises(ValueError, match="task's reference"):
        EncoderSensor(velocity="kalman").slot(RunFacts(n=2, samples=10, dt=DT, substeps=1))


# ------------------------------------------------------------------------- a sine through the encoder

def _sine(amplitude=0.3, hz=1.0, seconds=6.0, step=2 * np.pi / 200_000, noise=0.0, seed=1):
    t = np.arange(int(seconds / DT)) * DT
    w = 2 * np.pi * hz
    clean = amplitude * np.sin(w * t)
    rng = np.random.default_rng(seed)
    measured = clean + noise * rng.standard_normal(t.shape)
    if step:
        measured = np.round(measured / step) * step
    return t, w, measured[:, None], amplitude * w * np.cos(w * t)


def _fit(t, w, estimate, settle):
    """The estimate's amplitude, lag (s) and the residual's standard deviation, fitted as
    a cos(w t) + b sin(w t) after ``settle`` s."""
    keep = t >= settle
    basis = np.stack([np.cos(w * t[keep]), np.sin(w * t[keep])], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis, estimate[keep], rcond=None)
    residual = estimate[keep] - basis @ [a, b]
    return math.hypot(a, b), math.atan2(b, a) / w, float(residual.std())


def _discrete_response(w, transfer):
    """|H| and the lag (s) of the velocity estimate behind the true velocity: an exact differentiator
    leads the position by a quarter period, so the lag is (pi/2 - arg H) / w."""
    value = transfer(np.exp(1j * w * DT))
    return abs(value), (np.pi / 2 - np.angle(value)) / w


def test_high_gain_observer_lag_and_noise_on_a_sine():
    """The lag is the exact discrete observer's phase at the sine's frequency (to 2 %), close to its
    low-frequency figure 2 eps + T/2 (2 eps the continuous observer's, T/2 the hold of the sample,
    which the output at t_k, taken before the update, has seen through t_k; to 5 %); white measurement noise comes out with the observer's noise
    gain sqrt(sum h_k^2) (to 10 %)."""
    eps = 0.004
    phi, gamma = high_gain_matrices(eps, DT)
    t, w, f, truth = _sine(step=0.0)
    tab = np.empty((7, 1))
    tab[:4], tab[4:6], tab[6] = phi.reshape(4, 1), gamma.reshape(2, 1), 100.0
    estimate = _through(high_gain.high_gain_kernel, tab, f, 3)[:, 0]

    def velocity_transfer(z):  # x2 / y: [0 1] (z I - Phi)^-1 Gamma, output before the update
        return np.linalg.solve(z * np.eye(2) - phi, gamma)[1]

    gain, lag = _discrete_response(w, velocity_transfer)
    amplitude, measured_lag, _ = _fit(t, w, estimate, settle=1.0)
    assert amplitude == pytest.approx(0.3 * gain, rel=0.02)
    assert measured_lag == pytest.approx(lag, rel=0.02)
    assert measured_lag == pytest.approx(2 * eps + DT / 2, rel=0.05)

    sigma = 1e-5
    noisy = _through(high_gain.high_gain_kernel, tab, _sine(step=0.0, noise=sigma)[2], 3)[:, 0]
    impulse, state = [], np.zeros(2)
    for k in range(5000):
        impulse.append(state[1])
        state = phi @ state + gamma * (1.0 if k == 0 else 0.0)
    expected_noise = sigma * math.sqrt(np.sum(np.square(impulse)))
    assert _fit(t, w, noisy, settle=1.0)[2] == pytest.approx(expected_noise, rel=0.10)


def test_kalman_filter_lag_and_noise_on_a_sine():
    """The steady-state filter is linear: its lag and noise are those of its transfer function and
    impulse response (to 2 % and 10 %), on the device's encoder and noise."""
    sigma, step = 1e-5, 2 * np.pi / 200_000
    variance = sigma**2 + step**2 / 12
    jerk = 300.0
    K = kalman.steady_state_gain(DT, jerk**2 * DT, variance)
    F = kalman.transition(DT)
    t, w, f, truth = _sine(step=0.0)
    estimate = _through(kalman.kalman_kernel, K[:, None].copy(), f, 4)[:, 0]
    A = (np.eye(3) - np.outer(K, [1, 0, 0])) @ F  # x_k = A x_k-1 + K y_k

    def velocity_transfer(z):
        return np.linalg.solve(np.eye(3) - A / z, K)[1]

    gain, lag = _discrete_response(w, velocity_transfer)
    amplitude, measured_lag, _ = _fit(t, w, estimate, settle=1.0)
    assert amplitude == pytest.approx(0.3 * gain, rel=0.02)
    assert measured_lag == pytest.approx(lag, rel=0.02, abs=2e-5)

    noisy = _through(kalman.kalman_kernel, K[:, None].copy(), _sine(step=step, noise=sigma)[2], 4)[:, 0]
    impulse, state = [], np.zeros(3)
    for k in range(20000):
        state = A @ state + K * (1.0 if k == 0 else 0.0)
        impulse.append(state[1])
    expected_noise = math.sqrt(variance) * math.sqrt(np.sum(np.square(impulse)))
    assert _fit(t, w, noisy, settle=1.0)[2] == pytest.approx(expected_noise, rel=0.10)


def test_levant_accuracy_follows_its_published_asymptotics():
    """Levant (2003): without noise the velocity error of order r shrinks as T^r; with noise bounded
    by eps it grows as eps^(r/(r+1)). The measured exponents, r = 1 and 2, within 0.25 of them."""
    for order in (1, 2):
        def worst(dt, noise):
            t = np.arange(int(4.0 / dt)) * dt
            w, amplitude = 2 * np.pi * 1.0, 0.3
            rng = np.random.default_rng(3)
            f = amplitude * np.sin(w * t) + noise * rng.uniform(-1, 1, t.shape)
            L = np.array([2 * amplitude * w ** (order + 1)])
            state, out, series = np.zeros(order + 2), np.zeros(1), []
            for k in range(len(t)):
                levant.levant_kernel(levant.coefficients(order, L), state, dt, f[k:k + 1], out)
                series.append(out[0])
            return np.abs(np.array(series) - amplitude * w * np.cos(w * t))[t >= 2.0].max()

        sampling = math.log(worst(2e-3, 0.0) / worst(5e-4, 0.0)) / math.log(4.0)
        assert sampling == pytest.approx(order, abs=0.25), (order, sampling)
        noise = math.log(worst(1e-4, 1e-3) / worst(1e-4, 1e-5)) / math.log(100.0)
        assert noise == pytest.approx(order / (order + 1), abs=0.25), (order, noise)


# --------------------------------------------------------------------------------- as configuration

def test_estimators_are_configuration_keys_with_ranges():
    config = Config.from_toml(None).replace(scenario="device")
    assert config.sensors.velocity == "difference"
    for velocity in ("levant", "kalman", "high-gain"):
        EncoderSensor(velocity=velocity)
    with pytest.raises(OptionError, match=r"sensors.levant_order = 5 .*\[1, 4\]"):
        EncoderSensor(levant_order=5)
    with pytest.raises(OptionError, match=r"sensors.high_gain_epsilon = 0 .*1e-04|0.0001"):
        EncoderSensor(high_gain_epsilon=0.0)
    with pytest.raises(OptionError, match="velocity"):
        EncoderSensor(velocity="luenberger")
    described = EncoderSensor(velocity="kalman", kalman_margin=50.0).describe()
    assert described["kalman_margin"] == 50.0 and "levant_order" not in described


def test_a_campaign_draws_and_a_search_searches_the_estimators_options(tmp_path):
    """The estimators' options are keys like any other: a campaign draws them per run (into the run's
    configuration and its parameters), a gain search searches them (into the trial's document)."""
    from exosmc.experiments.campaign import Campaign
    from exosmc.experiments.tune import Space

    config = tmp_path / "c.toml"
    config.write_text('[plant]\nscenario = "device"\n[sensors]\nvelocity = "kalman"\n'
                      '[campaign.distributions]\n'
                      '"sensors.kalman_margin" = { distribution = "loguniform", low = 100.0, high = 10000.0 }\n'
                      '"sensors.levant_order" = { distribution = "integers", low = 1, high = 3 }\n')
    campaign = Campaign.create(seed=4, controllers=["ppf-ftsmc"], config=config)
    drawn = [campaign.run_config(r).sensors for r in range(20)]
    margins = [s.kalman_margin for s in drawn]
    assert all(100.0 <= m <= 10000.0 for m in margins) and len(set(margins)) == 20
    assert {s.levant_order for s in drawn} <= {1, 2, 3} and all(s.velocity == "kalman" for s in drawn)

    table = {"space": {"sensors.high_gain_epsilon": {"low": 0.0005, "high": 0.01},
                       "sensors.levant_margin": {"low": 1.0, "high": 1e5}}}
    base = {"plant": {"scenario": "device"}, "sensors": {"velocity": "high-gain"}}
    space = Space("ppf-ftsmc", base, 7, table)
    by_name = {p.name: p for p in space.parameters}
    assert by_name["sensors.high_gain_epsilon"].default == 0.001 and by_name["sensors.high_gain_epsilon"].log
    document = space.document(base, {**space.defaults(), "sensors.high_gain_epsilon": 0.004})
    assert document["sensors"]["high_gain_epsilon"] == 0.004
    with pytest.raises(Exception, match="sensors.high_gain_epsilon"):
        Space("ppf-ftsmc", base, 7, {"space": {"sensors.high_gain_epsilon": {"low": 0.0, "high": 2.0}}})
