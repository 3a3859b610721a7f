"""The sensors: encoder quantisation, seeded noise, the velocity by a filtered backward difference,
each against an expectation written here, on both loops alike, and from the configuration."""

import numpy as np
import pytest

import exosmc
from exosmc.experiments import Config, build
from exosmc.jit import AVAILABLE
from exosmc.schema import OptionError
from exosmc.sim.sensors import EncoderSensor

COUNTS = 2**14  # a coarse encoder: steps of 3.8e-4 rad, large enough to see


def _run(robot, task, sensor, seed=3, loop="auto", duration=1.0, scenario="paper"):
    return exosmc.simulate(exosmc.make_plant(robot, scenario), exosmc.PPFTSMC(robot), task, sensor=sensor,
                           rng=np.random.default_rng(seed), duration=duration, loop=loop)


def test_measured_positions_are_multiples_of_the_encoder_step(robot, task):
    result = _run(robot, task, EncoderSensor(encoder_counts=COUNTS))
    step = 2 * np.pi / COUNTS
    counts = result.q_meas / step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert np.abs(result.q_meas - result.q).max() <= step / 2 * (1 + 1e-9)
    assert np.abs(result.q_meas - result.q).max() > step / 4  # it does quantise
    np.testing.assert_array_equal(result.dq_meas, result.dq)  # the true velocity by default


def test_noise_is_seeded_and_of_the_asked_size(robot, task):
    sensor = EncoderSensor(noise_std=1e-4)
    first, again, other = (_run(robot, task, sensor, seed=s) for s in (5, 5, 6))
    np.testing.assert_array_equal(first.q_meas, again.q_meas)
    np.testing.assert_array_equal(first.q, again.q)
    assert not np.array_equal(first.q_meas, other.q_meas)
    assert np.std(first.q_meas - first.q) == pytest.approx(1e-4, rel=0.05)  # 7007 draws
    with pytest.raises(ValueError, match="needs a numpy.random.Generator"):
        exosmc.simulate(exosmc.make_plant(robot, "nominal"), exosmc.PPFTSMC(robot), task, sensor=sensor,
                        duration=0.1)


@pytest.mark.parametrize("cutoff", [0.0, 50.0])
def test_the_velocity_is_the_filtered_backward_difference_of_the_measured_position(robot, task, cutoff):
    result = _run(robot, task, EncoderSensor(encoder_counts=COUNTS, velocity="difference", velocity_cutoff=cutoff))
    dt = 1e-3
    a = 1.0 - np.exp(-2 * np.pi * cutoff * dt)
    expected = np.zeros_like(result.q_meas)
    for k in range(1, len(result.t)):
        raw = (result.q_meas[k] - result.q_meas[k - 1]) / dt
        expected[k] = raw if cutoff == 0.0 else expected[k - 1] + a * (raw - expected[k - 1])
    np.testing.assert_allclose(result.dq_meas, expected, rtol=1e-12, atol=1e-12)


def test_an_exact_sensor_is_the_true_state_bit_for_bit(robot, task):
    plant = exosmc.make_plant(robot, "paper")
    plain = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0)
    exact = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0, sensor=EncoderSensor())
    np.testing.assert_array_equal(plain.q, exact.q)
    np.testing.assert_array_equal(exact.q_meas, exact.q)
    assert EncoderSensor().ideal and not EncoderSensor(encoder_counts=1).ideal


@pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
def test_both_loops_equal_with_every_sensor_option_on(robot, task):
    sensor = EncoderSensor(encoder_counts=2**18, noise_std=2e-5, velocity="difference", velocity_cutoff=100.0)
    fast = _run(robot, task, sensor, loop="compiled", duration=2.0)
    reference = _run(robot, task, sensor, loop="reference", duration=2.0)
    assert (fast.info.loop, reference.info.loop) == ("compiled", "reference")
    for name in ("q", "dq", "tau", "q_meas", "dq_meas", "tau_cmd"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name), err_msg=name)
    assert fast.info.sensor["kind"] == "encoder" and fast.info.sensor["encoder_counts"] == 2**18


def test_the_sensors_table_of_the_configuration(robot):
    config = Config.from_dict({"sensors": {"encoder_counts": COUNTS, "noise_std": 1e-5, "velocity": "difference"}})
    setup = build(config)
    stages = setup.components()
    assert stages["sensor"].encoder_counts == COUNTS and isinstance(stages["rng"], np.random.Generator)
    assert setup.merged["sensors"] == {"encoder_counts": COUNTS, "noise_std": 1e-5, "velocity": "difference",
                                       "velocity_cutoff": 0.0, "levant_order": 2, "levant_margin": 1e4,
                                       "kalman_margin": 1000.0, "high_gain_epsilon": 0.001,
                                       "high_gain_saturation": 0.0, "torque_sensor": False,
                                       "torque_noise_std": 0.0, "torque_cutoff": 0.0}
    assert build(Config()).components() == {}  # exact sensors: simulate's defaults
    with pytest.raises(OptionError, match=r"sensors.noise_std .*allowed: \[0, 0.1\]"):
        Config.from_dict({"sensors": {"noise_std": 1.0}})
    with pytest.raises(OptionError, match="sensors.bits: unknown"):
        Config.from_dict({"sensors": {"bits": 12}})
    with pytest.raises(OptionError, match="sensors.velocity"):
        Config.from_dict({"sensors": {"velocity": "estimated"}})
