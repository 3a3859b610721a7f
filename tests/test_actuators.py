"""The actuators: the delay, the rate limit, the first-order torque loop and the jitter, each
against an expectation written here, then on both loops alike and from the configuration."""

import math

import numpy as np
import pytest

import exosmc
from exosmc.experiments import Config, build
from exosmc.jit import AVAILABLE
from exosmc.schema import OptionError
from exosmc.sim.actuators import DeviceActuator
from exosmc.sim.slots import RunFacts
from tiers import slow_but


def _drive(actuator, commands, substeps=1, dt=1e-3, rng=None, limit=None):
    """Feed the commands (m, n) sample by sample through the actuator's slot kernel; (applied (m, n),
    stage torques (m, S, 3, n)); the counters of the run are ``_drive.counters``."""
    actuator = actuator.with_limit(limit)
    n = commands.shape[1]
    kernel, params, state = actuator.slot(RunFacts(n=n, samples=len(commands), dt=dt, substeps=substeps, rng=rng))
    applied, stages = [], []
    stage = np.zeros((substeps, 3, n))
    for k, command in enumerate(commands):
        out = np.empty(n)
        kernel(params, state, k, k * dt, dt, np.ascontiguousarray(command, dtype=float), stage, out)
        applied.append(out)
        stages.append(stage.copy())
    _drive.counters = actuator.counters_of(state, n)
    return np.array(applied), np.array(stages)


def test_the_applied_torque_is_the_command_d_samples_earlier(rng):
    commands = rng.normal(0, 5, (50, 7))
    applied, _ = _drive(DeviceActuator(delay_samples=3), commands)
    np.testing.assert_array_equal(applied[3:], commands[:-3])
    np.testing.assert_array_equal(applied[:3], np.tile(commands[0], (3, 1)))  # before: the first command


def test_the_torque_loop_is_the_first_order_solution():
    """A step of 1 N m at sample 1: every stage torque is 1 - exp(-(t - t_1) / T) (the drive starts
    settled at sample 0's 0 N m)."""
    T, dt, substeps = 0.004, 1e-3, 3
    commands = np.zeros((20, 1))
    commands[1:] = 1.0
    applied, stages = _drive(DeviceActuator(time_constant=T), commands, substeps=substeps, dt=dt)
    h = dt / substeps
    for k in range(1, 20):
        for j in range(substeps):
            for m, offset in enumerate((0.0, 0.5 * h, h)):
                elapsed = (k - 1) * dt + j * h + offset
                assert stages[k, j, m, 0] == pytest.approx(1.0 - math.exp(-elapsed / T), rel=1e-12, abs=1e-15)
    # the applied torque is the sample's average (Simpson's rule per substep, exact to h^4)
    exact = [1.0 - T / dt * (math.exp(-(k - 1) * dt / T) - math.exp(-k * dt / T)) for k in range(1, 20)]
    np.testing.assert_allclose(applied[1:, 0], exact, rtol=1e-6)
    assert np.all(stages[0] == 0.0)


def test_the_rate_limit_bounds_each_change_of_the_target():
    commands = np.zeros((30, 2))
    commands[1:, 0], commands[1:, 1] = 10.0, -3.0
    applied, _ = _drive(DeviceActuator(rate_limit=1000.0), commands)  # 1 N m a sample at 1 kHz
    np.testing.assert_allclose(applied[:12, 0], np.minimum(np.arange(12), 10.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(applied[:5, 1], -np.minimum(np.arange(5), 3.0), rtol=0, atol=1e-12)
    assert np.all(np.abs(np.diff(applied, axis=0)) <= 1.0 + 1e-12)


def test_the_target_is_saturated_and_each_clipped_sample_counted():
    commands = np.full((10, 1), 50.0)
    commands[5:] = 10.0
    applied, _ = _drive(DeviceActuator(delay_samples=1), commands, limit=np.array([20.0]))
    np.testing.assert_array_equal(applied[:, 0], [20.0] * 6 + [10.0] * 4)  # the 10 N m arrive a sample late
    assert _drive.counters == {"saturated_samples": [6]}


def test_jitter_lands_each_update_late_by_whole_substeps_from_the_seeded_generator():
    """Lateness u * jitter, u uniform from the run's Generator, to the nearest substep: never more
    than ``jitter`` late (spread / h = 2.4 substeps: at most 2)."""
    substeps, dt, spread = 4, 1e-3, 6e-4
    commands = np.arange(40, dtype=float)[:, None]  # a new target every sample
    actuator = DeviceActuator(jitter=spread)
    applied, stages = _drive(actuator, commands, substeps=substeps, dt=dt, rng=np.random.default_rng(4))
    draws = np.random.default_rng(4).random(40)
    h = dt / substeps
    for k in range(1, 40):
        late = min(substeps, math.floor(draws[k] * spread / h + 0.5))
        assert late * h <= spread
        expected = [k - 1.0] * late + [float(k)] * (substeps - late)
        np.testing.assert_array_equal(stages[k, :, 0, 0], expected)
        assert applied[k, 0] == pytest.approx(np.mean(expected), rel=1e-12)
    again, _ = _drive(actuator, commands, substeps=substeps, dt=dt, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(applied, again)
    with pytest.raises(ValueError, match="needs a numpy.random.Generator"):
        DeviceActuator(jitter=1e-4).slot(RunFacts(n=7, samples=10, dt=1e-3, substeps=1))


@pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
@pytest.mark.parametrize("name", slow_but(["ppf-ftsmc", "sta-tde"], "sta-tde"))
def test_both_loops_equal_with_every_actuator_option_on(robot, task, name):
    """sta-tde receives the torque actually applied (the sample's average) on both loops."""
    actuator = DeviceActuator(rate_limit=2000.0, time_constant=0.002, delay_samples=1, jitter=2e-4)
    plant = exosmc.make_plant(robot, "paper")
    runs = [exosmc.simulate(plant, exosmc.make_controller(name, robot), task, actuator=actuator, substeps=2,
                            rng=np.random.default_rng(1), torque_limit="robot", duration=2.0, loop=loop)
            for loop in ("compiled", "reference")]
    for field in ("q", "dq", "tau", "tau_cmd"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field), err_msg=field)
    assert runs[0].info.actuator["kind"] == "device" and runs[0].info.actuator["torque_limit"][0] == 40.0
    assert not np.array_equal(runs[0].tau, runs[0].tau_cmd)  # what the plant got is not the command


def test_an_ideal_device_actuator_is_the_ideal_one_bit_for_bit(robot, task):
    plant = exosmc.make_plant(robot, "paper")
    plain = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0, torque_limit=15.0)
    device = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0, torque_limit=15.0,
                             actuator=DeviceActuator())
    np.testing.assert_array_equal(plain.q, device.q)
    assert plain.counters["saturated_samples"] == device.counters["saturated_samples"]
    assert sum(device.counters["saturated_samples"]) > 0


def test_the_actuators_table_of_the_configuration():
    config = Config.from_dict({"actuators": {"time_constant": 0.001, "delay_samples": 2}})
    stages = build(config).components()
    assert stages["actuator"].delay_samples == 2 and "sensor" not in stages
    assert build(config).merged["actuators"] == {"rate_limit": 0.0, "time_constant": 0.001, "delay_samples": 2,
                                                 "jitter": 0.0}
    with pytest.raises(OptionError, match=r"actuators.delay_samples .*allowed: \[0, 100\]"):
        Config.from_dict({"actuators": {"delay_samples": 1000}})
    with pytest.raises(OptionError, match="actuators.lag: unknown"):
        Config.from_dict({"actuators": {"lag": 1}})
