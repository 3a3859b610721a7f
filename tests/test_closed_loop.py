"""The closed loop (exosmc.simulate), its record (Result) and the metrics.

References: the prescribed funnel of eq. (7) written out here; the paper's Table II ordering; a plain
RK4 + zero-order-hold loop written in this file; convergence of RK4 under step refinement; hand
computations on synthetic Results. The 8 s runs are session fixtures (conftest.py), made once.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import exosmc
from exosmc.metrics import chattering_index, compute_metrics, settling_time, workspace_mse
from exosmc.sim import Result, RunInfo
from conftest import NOMINAL_INITIAL_ERROR

PHI_F, PHI_0, ALPHA, DELTA = 0.01, 0.1, 2.0, 1.0


def paper_funnel(t):
    """delta phi(t) of eq. (7) with the paper's gains."""
    return DELTA * (PHI_F - (PHI_F - PHI_0) * np.exp(-ALPHA * np.asarray(t)))


class Recorder:
    """Wraps a controller: records every torque it returns, optionally spoils one joint with NaN
    from time t_bad on."""

    name = "recorder"

    def __init__(self, inner, t_bad=None, joint=None):
        self.inner, self.t_bad, self.joint = inner, t_bad, joint
        self.gains = {}
        self.raw = []

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = np.array(self.inner.torque(t, q, dq, q_d, dq_d, ddq_d))
        if self.t_bad is not None and t >= self.t_bad:
            tau[self.joint] = np.nan
        self.raw.append(tau.copy())
        return tau

    def reset(self):
        self.raw = []

    def signals(self):
        return {}

    def counters(self):
        return {}


# -- PPF-FTSMC keeps the prescribed performance ----------------------------------------------------
def test_nominal_run_stays_strictly_inside_the_funnel(nominal_ppf_run, task):
    result = nominal_ppf_run
    assert result.t[-1] == pytest.approx(task.duration, abs=1e-12)
    assert result.t.shape == (8001,)
    funnel = result.funnel()
    np.testing.assert_allclose(funnel, np.repeat(paper_funnel(result.t)[:, None], 7, axis=1), rtol=1e-14)
    np.testing.assert_allclose(result.e[0], NOMINAL_INITIAL_ERROR, atol=1e-15)
    assert np.all(np.abs(result.e) < funnel)
    assert np.all(np.abs(result.e[-1]) < PHI_F)
    assert result.counters["funnel_exits"] == 0
    assert result.metrics()["funnel_exits"] == 0 and result.metrics()["first_exit_time"] is None


def test_nominal_run_error_follows_the_shrinking_funnel(nominal_ppf_run):
    """The transformed error eps = atanh(e / (delta phi)) is bounded and decays: the error is a
    shrinking fraction of a shrinking bound (the funnel at t = 4 s is 0.0103 rad)."""
    result = nominal_ppf_run
    eps = np.arctanh(result.e / result.funnel())
    np.testing.assert_allclose(result.signals["eps"], eps, rtol=1e-6, atol=1e-12)
    late = result.t >= 4.0
    assert np.abs(result.e[late]).max() < 0.1 * PHI_F


def test_paper_scenario_ppf_beats_conventional_smc(paper_ppf_run, paper_smc_run):
    """Table II's ordering on every axis, and PPF-FTSMC MSE at the paper's order (<= 1e-5 m^2)."""
    ppf, smc = paper_ppf_run.metrics(), paper_smc_run.metrics()
    for axis in ("mse_x", "mse_y", "mse_z"):
        assert ppf[axis] < smc[axis], axis
        assert ppf[axis] <= 1e-5, axis
    assert ppf["funnel_exits"] == 0
    # the mse values are those of the formula on the recorded arrays
    err = paper_ppf_run.x - paper_ppf_run.x_d
    np.testing.assert_allclose([ppf["mse_x"], ppf["mse_y"], ppf["mse_z"]], np.mean(err**2, axis=0), rtol=1e-12)


def test_paper_scenario_ppf_inside_the_funnel(paper_ppf_run):
    assert np.all(np.abs(paper_ppf_run.e) < paper_ppf_run.funnel())


def test_recorded_workspace_arrays(paper_ppf_run, paper_plant, task):
    result = paper_ppf_run
    for k in (0, 1234, 4000, 8000):
        np.testing.assert_allclose(result.x[k], paper_plant.robot.forward_kinematics(result.q[k]), atol=1e-15)
        np.testing.assert_allclose(result.x_d[k], task.position(result.t[k]), atol=1e-15)
    q_d, dq_d, ddq_d = task.reference(result.t)
    np.testing.assert_array_equal(result.q_d, q_d)
    np.testing.assert_array_equal(result.dq_d, dq_d)
    np.testing.assert_array_equal(result.ddq_d, ddq_d)
    np.testing.assert_array_equal(result.q[0], q_d[0])  # no initial error asked


# -- determinism -----------------------------------------------------------------------------------
def test_same_seed_bit_identical_other_seed_differs(robot, task):
    def run(seed):
        plant = exosmc.make_plant(robot, "paper", rng=seed)
        return exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0)

    a, b, c = run(7), run(7), run(8)
    for name in ("q", "dq", "tau", "x"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("eps", "s", "phi", "r"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    assert not np.array_equal(a.q, c.q) and not np.array_equal(a.tau, c.tau)


def test_controller_reused_gives_the_same_run(robot, task):
    """simulate() resets the controller: a second run with the same object is identical."""
    plant = exosmc.make_plant(robot, "nominal")
    controller = exosmc.PPFTSMC(robot)
    first = exosmc.simulate(plant, controller, task, duration=0.2, initial_error=0.05)
    second = exosmc.simulate(plant, controller, task, duration=0.2, initial_error=0.05)
    np.testing.assert_array_equal(first.tau, second.tau)


# -- the integrator --------------------------------------------------------------------------------
def _reference_loop(robot, controller, task, dt, steps, e0):
    """Zero-order hold over each sample, one classical RK4 step of x = (q, dq), nominal dynamics."""
    n = robot.n
    t = np.arange(steps + 1) * dt
    q_d, dq_d, ddq_d = task.reference(t)
    x = np.concatenate([q_d[0] + e0, dq_d[0]])
    Q, TAU = np.empty((steps + 1, n)), np.empty((steps + 1, n))
    for k in range(steps + 1):
        tau = controller.torque(t[k], x[:n], x[n:], q_d[k], dq_d[k], ddq_d[k])
        Q[k], TAU[k] = x[:n], tau

        def f(state):
            return np.concatenate([state[n:], robot.forward_dynamics(state[:n], state[n:], tau)])

        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return Q, TAU


def test_simulate_matches_a_plain_rk4_zoh_loop(robot, task):
    """Same scheme, different floating-point grouping: agreement to rounding (1e-12)."""
    plant = exosmc.make_plant(robot, "nominal")
    e0 = np.linspace(-0.03, 0.03, 7)
    result = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.5, initial_error=e0)
    Q, TAU = _reference_loop(robot, exosmc.ComputedTorquePD(robot), task, 1e-3, 500, e0)
    np.testing.assert_allclose(result.q, Q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.tau, TAU, rtol=1e-12, atol=1e-10)


def test_rk4_converges_under_substeps(robot, task, paper_plant):
    """Torque held per sample, so refining the RK4 step converges to the exact sampled-data
    solution: |q(1) - q(8)| > |q(4) - q(8)| (4th order: ratio ~ 4^4 for a smooth right side), and
    two substeps change the run only slightly."""
    runs = {s: exosmc.simulate(paper_plant, exosmc.ComputedTorquePD(robot), task, substeps=s, duration=0.3)
            for s in (1, 2, 4, 8)}
    err = {s: np.abs(runs[s].q - runs[8].q).max() for s in (1, 2, 4)}
    assert err[1] > err[4] > 0
    assert err[1] > 50 * err[4]  # measured ~650; asymptotic 4th order would give ~270
    assert err[2] < 1e-6
    assert runs[2].info.substeps == 2


# -- refusals and failures -------------------------------------------------------------------------
def test_initial_error_outside_the_funnel_refused(robot, task):
    plant = exosmc.make_plant(robot, "nominal")
    e0 = np.zeros(7)
    e0[2] = 0.1  # = delta phi_0: |e(0)| < delta phi_0 is required
    with pytest.raises(ValueError, match=r"initial_error of joint 3 is 0\.1 rad.*delta phi_0 = 0\.1 rad"):
        exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, initial_error=e0)
    e0[2], e0[5] = 0.05, -0.2
    with pytest.raises(ValueError, match=r"joint 6"):
        exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, initial_error=e0)


def test_nan_torque_raises_simulation_diverged(robot, task):
    plant = exosmc.make_plant(robot, "nominal")
    stub = Recorder(exosmc.ComputedTorquePD(robot), t_bad=0.0045, joint=2)
    with pytest.raises(exosmc.SimulationDiverged, match=r"recorder .*non-finite torque at t = 0\.0050 s, joint\(s\) \[3\]") as info:
        exosmc.simulate(plant, stub, task, duration=0.1)
    error = info.value
    assert error.time == pytest.approx(0.005, abs=1e-15) and error.joints == [3]
    assert error.partial.t.shape == (5,)
    np.testing.assert_array_equal(error.partial.tau, np.array(stub.raw[:5]))


def test_torque_limit_clips_and_counts(robot, task, paper_plant):
    limit = np.array([6.0, 6.0, 3.0, 3.0, 1.0, 0.5, 0.5])
    stub = Recorder(exosmc.ComputedTorquePD(robot))
    result = exosmc.simulate(paper_plant, stub, task, torque_limit=limit, duration=0.3, initial_error=0.02)
    raw = np.array(stub.raw)
    assert raw.shape == result.tau.shape
    np.testing.assert_array_equal(result.tau, np.clip(raw, -limit, limit))
    assert np.all(np.abs(result.tau) <= limit)
    counted = (np.abs(raw) > limit).sum(axis=0)
    assert counted.sum() > 0  # the test does exercise the saturation
    assert result.counters["saturated_samples"] == counted.tolist()
    assert result.metrics()["saturated_samples"] == int(counted.sum())


def test_torque_limit_robot_uses_the_efforts(robot, task):
    plant = exosmc.make_plant(robot, "nominal")
    result = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, torque_limit="robot", duration=0.01)
    assert result.info.torque_limit == robot.effort_limits.tolist()
    with pytest.raises(ValueError, match="torque_limit"):
        exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, torque_limit="motor", duration=0.01)


@pytest.mark.parametrize(
    "options, pattern",
    [({"dt": 0.0}, r"dt .*\(0, 0\.05\]"), ({"dt": 0.1}, r"dt .*\(0, 0\.05\]"),
     ({"substeps": 0}, r"substeps .*\[1, 100\]"), ({"substeps": 2.0}, r"substeps"),
     ({"duration": -1.0}, r"duration .*\(0, 600\]"), ({"torque_limit": 0.0}, r"torque_limit")],
)
def test_simulate_options_refused(robot, task, options, pattern):
    plant = exosmc.make_plant(robot, "nominal")
    with pytest.raises(ValueError, match=pattern):
        exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, **options)


# -- export ----------------------------------------------------------------------------------------
EXPECTED_HEADER = ",".join(
    ["t"] + [f"q{i}" for i in range(1, 8)] + [f"dq{i}" for i in range(1, 8)] + [f"q_d{i}" for i in range(1, 8)]
    + [f"tau{i}" for i in range(1, 8)] + ["x", "y", "z", "x_d", "y_d", "z_d"]
    + [f"{p}{i}" for p in ("q_meas", "dq_meas", "tau_cmd") for i in range(1, 8)]
)


def test_result_save_round_trips(tmp_path, robot, task):
    plant = exosmc.make_plant(robot, "paper")
    result = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=0.25, initial_error=0.01)
    out = result.save(tmp_path / "run")
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert lines[0] == EXPECTED_HEADER
    assert len(lines) == 1 + len(result.t)
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    expected = np.column_stack([result.t, result.q, result.dq, result.q_d, result.tau, result.x, result.x_d,
                                result.q_meas, result.dq_meas, result.tau_cmd])
    np.testing.assert_allclose(table, expected, rtol=1e-9, atol=0)  # "%.10g": 5e-10 relative
    metrics = json.loads((out / "metrics.json").read_text())
    direct = result.metrics()
    for key in ("mse_x", "mse_y", "mse_z", "workspace_rms", "chattering_total"):
        assert metrics[key] == direct[key], key  # JSON floats round-trip exactly
    assert metrics["controller"] == "ppf-ftsmc"
    run = json.loads((out / "run.json").read_text())
    assert run["dt"] == 1e-3 and run["substeps"] == 1 and run["plant"]["scenario"] == "paper"


# -- metrics on synthetic results ------------------------------------------------------------------
def _synthetic(t, e, tau, x_err, counters=None):
    """q_d = 0 so that e = q - q_d is exactly the given e (band edges are compared exactly);
    x - x_d carries rounding ~1e-17 m, hence the relative tolerances on workspace metrics."""
    m, n = e.shape
    q_d = np.zeros((m, n))
    x_d = np.tile([0.5, 0.25, -0.125], (m, 1))
    return Result(t=np.asarray(t, float), q=q_d + e, dq=np.zeros((m, n)), q_d=q_d, dq_d=np.zeros((m, n)),
                  ddq_d=np.zeros((m, n)), tau=np.asarray(tau, float), x=x_d + x_err, x_d=x_d,
                  counters=counters or {}, info=RunInfo("synthetic"))


def test_chattering_index_by_hand():
    t = [0.0, 0.5, 1.0]
    tau = np.array([[0.0, 0.0], [1.0, -1.0], [0.0, 2.0]])
    # total variation per second: joint 1 |1| + |-1| = 2, joint 2 |-1| + |3| = 4, over 1 s
    np.testing.assert_allclose(chattering_index(np.array(t), tau), [2.0, 4.0], rtol=1e-15)
    np.testing.assert_allclose(chattering_index(np.array(t) * 4, tau), [0.5, 1.0], rtol=1e-15)
    result = _synthetic(t, np.zeros((3, 2)), tau, np.zeros((3, 3)))
    metrics = compute_metrics(result)
    assert metrics["chattering_index"] == [2.0, 4.0] and metrics["chattering_total"] == 6.0
    assert metrics["torque_peak"] == [1.0, 2.0]
    np.testing.assert_allclose(metrics["torque_rms"], [math.sqrt(1 / 3), math.sqrt(5 / 3)], rtol=1e-15)


def test_chattering_index_of_a_square_wave():
    """A +-A square wave switching every sample over T s has total variation 2A per sample."""
    m, A = 101, 3.0
    t = np.linspace(0.0, 1.0, m)
    tau = (A * (-1.0) ** np.arange(m))[:, None]
    np.testing.assert_allclose(chattering_index(t, tau), [2 * A * (m - 1) / 1.0], rtol=1e-14)


def test_settling_time_by_hand():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    e = np.array([[0.5, 0.001, 0.5], [0.005, -0.002, 0.0], [-0.02, 0.003, 0.0], [0.001, 0.0, 0.0],
                  [0.0, 0.01, 0.02]])
    # joint 1 last outside at 0.2 -> 0.3; joint 2 never outside (0.01 is on the band) -> 0.0;
    # joint 3 outside at the end -> never settles
    np.testing.assert_array_equal(settling_time(t, e, 0.01), [0.3, 0.0, np.nan])
    metrics = compute_metrics(_synthetic(t, e, np.zeros((5, 3)), np.zeros((5, 3))), band=0.01)
    assert metrics["time_in_band"] == [0.3, 0.0, None] and metrics["time_in_band_all"] is None
    metrics = compute_metrics(_synthetic(t, e[:, :2], np.zeros((5, 2)), np.zeros((5, 3))), band=0.01)
    assert metrics["time_in_band_all"] == 0.3


def test_workspace_and_joint_error_metrics_by_hand():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    x_err = np.array([[0.0, 0.0, 0.0], [1e-3, -2e-3, 0.0], [0.0, 2e-3, 3e-3], [-1e-3, 0.0, 0.0]])
    e = np.array([[0.1, 0.0], [-0.2, 0.01], [0.05, 0.0], [0.0, -0.03]])
    counters = {"funnel_exits": 3, "first_exit_time": 1.5, "saturated_samples": [2, 5]}
    metrics = compute_metrics(_synthetic(t, e, np.zeros((4, 2)), x_err, counters), transient=1.5)
    np.testing.assert_allclose([metrics["mse_x"], metrics["mse_y"], metrics["mse_z"]],
                               [2e-6 / 4, 8e-6 / 4, 9e-6 / 4], rtol=1e-12)
    np.testing.assert_allclose(workspace_mse(x_err, np.zeros_like(x_err)), [0.5e-6, 2e-6, 2.25e-6], rtol=1e-12)
    radial_sq = [0.0, 5e-6, 13e-6, 1e-6]
    assert metrics["workspace_rms"] == pytest.approx(math.sqrt(sum(radial_sq) / 4), rel=1e-12)
    assert metrics["workspace_max"] == pytest.approx(math.sqrt(13e-6), rel=1e-12)
    np.testing.assert_allclose(metrics["joint_rms"], [math.sqrt(0.0525 / 4), math.sqrt(0.001 / 4)], rtol=1e-12)
    assert metrics["joint_max"] == [0.2, 0.03]
    # steady: t >= 1.5, samples 2 and 3
    np.testing.assert_allclose(metrics["steady_joint_rms"], [math.sqrt(0.0025 / 2), math.sqrt(0.0009 / 2)], rtol=1e-12)
    assert metrics["steady_joint_max"] == [0.05, 0.03]
    assert metrics["funnel_exits"] == 3 and metrics["first_exit_time"] == 1.5
    assert metrics["saturated_samples"] == 7 and metrics["duration"] == 3.0


def test_timeseries_csv_is_the_text_numpy_savetxt_writes():
    import io

    from exosmc.sim.result import csv_text

    rng = np.random.default_rng(5)
    table = rng.standard_normal((40, 6)) * 10.0 ** rng.integers(-15, 15, (40, 6))
    table[0, 0], table[1, 1], table[2, 2], table[3, 3] = np.nan, np.inf, -0.0, -np.inf
    expected = io.StringIO()
    np.savetxt(expected, table, delimiter=",", header="a,b,c,d,e,f", comments="", fmt="%.10g")
    assert csv_text(list("abcdef"), table) == expected.getvalue()
