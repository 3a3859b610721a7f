"""Injected faults: each appears at its time and joint (against the same run without it, by the
sample rule start <= t_k < start + duration written here), a sudden load moves the arm as the
true inertia predicts, both loops alike, the events, and the checks of the ``[[faults]]`` tables."""

import numpy as np
import pytest

import exosmc
from exosmc.experiments import Config, build
from exosmc.jit import AVAILABLE
from exosmc.schema import OptionError
from exosmc.sim import DeviceActuator, EncoderSensor, Fault
from exosmc.sim.safety import SafetyMonitor

LOOPS = ["compiled", "reference"] if AVAILABLE else ["reference"]
DURATION = 0.6
START, LENGTH = 0.2, 0.05


def _run(robot, task, faults=(), controller="computed-torque", **options):
    plant = exosmc.make_plant(robot, "paper")
    return exosmc.simulate(plant, exosmc.make_controller(controller, robot), task, duration=DURATION,
                           faults=faults, **options)


def _window(result, start=START, length=LENGTH) -> np.ndarray:
    return (result.t >= start) & (result.t < start + length)


@pytest.fixture(scope="module")
def free(robot, task):
    return _run(robot, task)


@pytest.mark.parametrize("loop", LOOPS)
def test_encoder_faults_act_on_their_joint_in_their_window_only(robot, task, free, loop):
    """Bias adds its size, stuck holds the reading before the window, dropout reads 0; the other
    joints read the true angle throughout, and nothing differs before the start."""
    for kind, size, joint in (("encoder-bias", 0.01, 2), ("encoder-stuck", 0.0, 3), ("encoder-dropout", 0.0, 4)):
        run = _run(robot, task, [Fault(kind, joint, START, LENGTH, size)], loop=loop)
        inside, j = _window(run), joint - 1
        first = int(np.flatnonzero(inside)[0])
        np.testing.assert_array_equal(run.q_meas[:first], free.q_meas[:first])
        np.testing.assert_array_equal(run.tau_cmd[:first], free.tau_cmd[:first])
        others = np.arange(robot.n) != j
        np.testing.assert_array_equal(run.q_meas[:, others], run.q[:, others])
        np.testing.assert_array_equal(run.q_meas[~inside, j], run.q[~inside, j])
        expected = {"encoder-bias": run.q[inside, j] + size,
                    "encoder-stuck": np.full(inside.sum(), run.q_meas[first - 1, j]),
                    "encoder-dropout": np.zeros(inside.sum())}[kind]
        np.testing.assert_allclose(run.q_meas[inside, j], expected, rtol=0, atol=1e-15)
        assert run.events == [{"t": START, "joint": joint, "kind": f"fault {kind}", "detail": size}]


def test_a_biased_encoder_still_reads_whole_counts(robot, task):
    sensor = EncoderSensor(encoder_counts=2**16)
    run = _run(robot, task, [Fault("encoder-bias", 1, START, LENGTH, 0.0123)], sensor=sensor)
    counts = run.q_meas / sensor.step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)


@pytest.mark.parametrize("loop", LOOPS)
def test_drive_faults_scale_or_add_to_the_applied_torque_in_their_window(robot, task, free, loop):
    for kind, size, joint in (("actuator-loss", 0.3, 1), ("actuator-spike", 4.0, 5)):
        run = _run(robot, task, [Fault(kind, joint, START, LENGTH, size)], loop=loop)
        inside, j = _window(run), joint - 1
        first = int(np.flatnonzero(inside)[0])
        np.testing.assert_array_equal(run.tau[:first], free.tau[:first])
        others = np.arange(robot.n) != j
        np.testing.assert_array_equal(run.tau[:, others], run.tau_cmd[:, others])
        np.testing.assert_array_equal(run.tau[~inside, j], run.tau_cmd[~inside, j])
        expected = size * run.tau_cmd[inside, j] if kind == "actuator-loss" else run.tau_cmd[inside, j] + size
        np.testing.assert_allclose(run.tau[inside, j], expected, rtol=1e-15, atol=1e-14)
        assert run.events[0]["kind"] == f"fault {kind}" and run.events[0]["joint"] == joint


def test_a_drive_fault_acts_after_the_torque_loop_which_goes_on_unaware(robot, task):
    """With a 2 ms torque loop, a dead drive (loss 0) applies nothing from the first sample of its
    window (the fault is on the drive's output, not on its lagging target)."""
    actuator = DeviceActuator(time_constant=0.002)
    free = _run(robot, task, actuator=actuator)
    run = _run(robot, task, [Fault("actuator-loss", 2, START, LENGTH, 0.0)], actuator=actuator,
               controller="computed-torque")
    inside = _window(run)
    np.testing.assert_array_equal(run.tau[inside, 1], 0.0)
    first = int(np.flatnonzero(inside)[0])
    np.testing.assert_array_equal(run.tau[:first], free.tau[:first])


def _rk4_step(f, t, q, dq, h):
    """One classic RK4 step of q'' = f(t, q, dq)."""
    a1 = f(t, q, dq)
    q2, dq2 = q + 0.5 * h * dq, dq + 0.5 * h * a1
    a2 = f(t + 0.5 * h, q2, dq2)
    q3, dq3 = q + 0.5 * h * dq2, dq + 0.5 * h * a2
    a3 = f(t + 0.5 * h, q3, dq3)
    q4, dq4 = q + h * dq3, dq + h * a3
    a4 = f(t + h, q4, dq4)
    return q + h / 6 * (dq + 2 * dq2 + 2 * dq3 + dq4), dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)


def test_a_sudden_load_is_a_torque_pulse_on_its_joint(robot, task, free):
    """Around the onset the run is RK4 on the true plant plus a pulse written here (on at every
    stage with t >= start, as tau_p's steps are), the applied torque held; and the first sample
    after it moves the arm along D(q)^-1 e_j, D the true mass matrix."""
    size, joint, start = 5.0, 2, START
    run = _run(robot, task, [Fault("sudden-load", joint, start, LENGTH, size)])
    plant = exosmc.make_plant(robot, "paper")
    push = np.zeros(robot.n)
    push[joint - 1] = size

    def pulse(t):
        return push if start <= t < start + LENGTH else 0.0

    k = int(np.searchsorted(run.t, start))
    np.testing.assert_array_equal(run.q[:k + 1], free.q[:k + 1])
    h = run.t[1] - run.t[0]
    q, dq = run.q[k - 1], run.dq[k - 1]
    for i in (k - 1, k):
        q, dq = _rk4_step(lambda t, q, dq, i=i: plant.acceleration(t, q, dq, run.tau[i] + pulse(t)), run.t[i], q, dq, h)
        np.testing.assert_allclose(q, run.q[i + 1], rtol=0, atol=1e-13)
        np.testing.assert_allclose(dq, run.dq[i + 1], rtol=0, atol=1e-10)
    direction = np.linalg.solve(plant.robot.mass_matrix(run.q[k]), push)
    moved = run.q[k + 1] - free.q[k + 1]
    cosine = moved @ direction / np.linalg.norm(moved) / np.linalg.norm(direction)
    assert cosine > 0.999
    assert run.info.plant["perturbation"]["step_time"][-2:] == [start, start + LENGTH]


def test_a_load_on_a_plant_without_tau_p(robot, task):
    plant = exosmc.make_plant(robot, "nominal")
    run = exosmc.simulate(plant, exosmc.make_controller("computed-torque", robot), task, duration=DURATION,
                          faults=[Fault("sudden-load", 1, START, None, 2.0)])
    assert run.info.plant["perturbation"]["step_time"] == [START]  # to the end: no second step
    assert np.abs(run.q[-1, 0] - run.q_d[-1, 0]) > 0  # it acted


@pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
def test_both_loops_equal_with_every_fault_and_every_stage_on(robot, task):
    faults = [Fault("encoder-bias", 2, 0.1, 0.2, 0.002), Fault("encoder-stuck", 3, 0.15, 0.02),
              Fault("encoder-dropout", 7, 0.3, 0.003), Fault("actuator-loss", 1, 0.2, 0.1, 0.5),
              Fault("actuator-spike", 5, 0.25, 0.01, 1.0), Fault("sudden-load", 4, 0.333, 0.1, -2.0)]
    stages = dict(sensor=EncoderSensor(encoder_counts=2**18, noise_std=1e-5, velocity="difference",
                                       velocity_cutoff=100.0),
                  actuator=DeviceActuator(rate_limit=2000.0, time_constant=0.002, delay_samples=1, jitter=2e-4),
                  safety=SafetyMonitor(max_jump=0.5), substeps=2, torque_limit="robot")
    runs = [_run(robot, task, faults, controller="sta-tde", loop=loop, rng=np.random.default_rng(7), **stages)
            for loop in ("compiled", "reference")]
    for name in ("q", "dq", "tau", "q_meas", "dq_meas", "tau_cmd"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)
    assert runs[0].events == runs[1].events and len(runs[0].events) == 6
    assert [e["t"] for e in runs[0].events] == sorted(e["t"] for e in runs[0].events)


def test_a_batch_injects_the_same_faults_in_every_run(robot, task):
    plants = [exosmc.make_plant(robot, "paper", rng=seed) for seed in (1, 2)]
    faults = [Fault("encoder-dropout", 4, START, LENGTH)]
    controller = exosmc.make_controller("computed-torque", robot)
    batch = exosmc.simulate_batch(plants, controller, task, duration=DURATION, faults=faults, workers=2)
    for plant, result in zip(plants, batch):
        alone = exosmc.simulate(plant, controller, task, duration=DURATION, faults=faults)
        np.testing.assert_array_equal(result.q, alone.q)
        assert result.events == alone.events


def test_a_fault_that_starts_after_the_run_ends_is_refused(robot, task):
    """It was accepted and did nothing (issue 24, item 13): a fault that never acts is a typo."""
    from exosmc.schema import OptionError

    with pytest.raises(OptionError, match=rf"faults\[0\]\.start = {DURATION + 1.0:g} s is out of range"):
        _run(robot, task, [Fault("actuator-spike", 1, DURATION + 1.0, 0.1, 1.0)])


def test_the_fault_tables_of_the_configuration(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text('[[faults]]\nkind = "encoder-stuck"\njoint = 3\nstart = 2.0\nduration = 0.5\n\n'
                    '[[faults]]\nkind = "sudden-load"\njoint = 2\nstart = 4.0\nduration = 0.2\nsize = 8.0\n')
    config = Config.from_toml(path)
    assert config.faults == (Fault("encoder-stuck", 3, 2.0, 0.5), Fault("sudden-load", 2, 4.0, 0.2, 8.0))
    setup = build(config)
    assert setup.components()["faults"] == config.faults
    merged = setup.merged["faults"]
    assert merged == [{"kind": "encoder-stuck", "joint": 3, "start": 2.0, "duration": 0.5, "size": 0.0},
                      {"kind": "sudden-load", "joint": 2, "start": 4.0, "duration": 0.2, "size": 8.0}]
    again = tmp_path / "again.toml"
    again.write_text(config.to_toml())
    assert Config.from_toml(again).faults == config.faults


@pytest.mark.parametrize("row, message", [
    ({"kind": "encoder-melted", "joint": 1, "start": 0.0}, "allowed: encoder-stuck"),
    ({"kind": "actuator-loss", "joint": 1, "start": 0.0, "size": 1.5}, r"allowed: \[0, 1\]"),
    ({"kind": "sudden-load", "joint": 1, "start": 0.0, "size": 80.0}, r"allowed: \[-50, 50\] N m"),
    ({"kind": "encoder-stuck", "joint": 1, "start": 0.0, "size": 1.0}, "has no size"),
    ({"kind": "encoder-stuck", "joint": 1, "start": -1.0}, r"allowed: \[0, 600\] s"),
    ({"kind": "encoder-stuck", "joint": 1, "start": 0.0, "when": 2}, "unknown key"),
    ({"kind": "encoder-stuck", "joint": 9, "start": 0.0}, r"faults\[0\].joint = 9 is out of range; allowed: \[1, 7\]"),
])
def test_bad_fault_tables_are_refused_naming_the_key(row, message):
    with pytest.raises(OptionError, match=message):
        build(Config.from_dict({"faults": [row]}))


def test_a_fault_the_stage_cannot_take_is_refused(robot, task):
    class Camera:
        def reset(self, n, rng=None):
            pass

        def measure(self, t, q, dq):
            return q, dq

    with pytest.raises(TypeError, match="encoder faults need an exosmc.sim.EncoderSensor"):
        _run(robot, task, [Fault("encoder-stuck", 1, 0.1)], sensor=Camera())
