"""The compiled closed loop against the reference loop, bit for bit (they call the same kernels in
the same order), and the pieces of the fast path against plain references: tau_p by rotation
against the exact sum of sinusoids, the kernel stepper against the textbook RK4 loop, batches
against runs one by one, and the reference loop taking over (saying why) where a component has no
kernel."""

import math
import warnings

import numpy as np
import pytest

import exosmc
from exosmc.control import builtin_names, controller_class
from exosmc.control.kernel import CompiledLaw, HasKernel, compile_law
from exosmc.jit import AVAILABLE, compile_kernel, ready
from exosmc.packing import pack
from exosmc.plant.parts.perturbation import BLOCK, perturbation_at, perturbation_block
from exosmc.plant.slots import TORQUE_PART_SIGNATURE
from exosmc.schema import OptionError
from exosmc.sim import ReferenceLoopWarning, rk4_step
from tiers import slow_but

needs_numba = pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
#: Every built-in controller: each must run on the compiled loop.
CONTROLLERS = tuple(controller_class(name) for name in builtin_names())


def _both(plant, controller, task, **options):
    """The same run on the compiled and on the reference loop."""
    fast = exosmc.simulate(plant, controller, task, loop="compiled", **options)
    reference = exosmc.simulate(plant, controller, task, loop="reference", **options)
    assert (fast.info.loop, reference.info.loop) == ("compiled", "reference")
    return fast, reference


def _assert_same_run(fast, reference):
    for name in ("t", "q", "dq", "tau", "x"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name), err_msg=name)
    assert fast.signals.keys() == reference.signals.keys()
    for name in fast.signals:
        np.testing.assert_array_equal(fast.signals[name], reference.signals[name], err_msg=name)
    assert fast.counters == reference.counters
    assert (fast.status, fast.message, fast.stop_time) == (reference.status, reference.message, reference.stop_time)


def test_every_builtin_controller_has_a_compiled_law(robot):
    for cls in CONTROLLERS:
        controller = cls(robot)
        assert isinstance(controller, HasKernel), cls.name
        assert controller.law_kernel.compiled == AVAILABLE, cls.name


@needs_numba
@pytest.mark.parametrize("scenario", slow_but(["nominal", "paper"], "paper"))
@pytest.mark.parametrize("cls", slow_but(CONTROLLERS, "ppf-ftsmc", ids=lambda cls: cls.name))
def test_compiled_loop_equals_reference_loop_bit_for_bit_over_whole_runs(robot, task, cls, scenario):
    """The issue asks 1e-12 rad; the two loops perform the same operations in the same order, so
    they agree exactly, over the whole 8-s task."""
    fast, reference = _both(exosmc.make_plant(robot, scenario), cls(robot), task)
    assert fast.status == "ok" and len(fast.t) == 8001
    _assert_same_run(fast, reference)


@needs_numba
@pytest.mark.parametrize("substeps", [2, 3])
def test_substeps_torque_limit_and_funnel_exits_agree(robot, task, substeps):
    # a start near the funnel's edge and a tight saturation: exits and clipped samples to count
    plant = exosmc.make_plant(robot, "paper", rng=7, scale=2.0)
    fast, reference = _both(plant, exosmc.PPFTSMC(robot), task, dt=2e-3, substeps=substeps, duration=1.5,
                            initial_error=0.099, torque_limit=[20, 20, 10, 10, 2, 1, 1])
    _assert_same_run(fast, reference)
    assert fast.counters["funnel_exits"] > 0 and sum(fast.counters["saturated_samples"]) > 0


@needs_numba
def test_divergence_stops_both_loops_at_the_same_sample(robot, task):
    # computed torque at 20 ms with stiff gains is unstable: the state runs away
    options = dict(dt=0.02, duration=8.0, on_divergence="return", max_speed=50.0)
    fast, reference = _both(exosmc.make_plant(robot, "paper"), exosmc.ComputedTorquePD(robot, kp=4e4, kd=400),
                            task, **options)
    assert fast.status == "diverged" and fast.stop_time < 8.0
    _assert_same_run(fast, reference)
    with pytest.raises(exosmc.SimulationDiverged, match="the state diverged"):
        exosmc.simulate(exosmc.make_plant(robot, "paper"), exosmc.ComputedTorquePD(robot, kp=4e4, kd=400), task,
                        **{**options, "on_divergence": "raise"})


def _nan_after_half_a_second(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, g, state, signals, tau_out, work):
    """A law of the compiled kind written here: PD, then NaN from t = 0.5 s."""
    for i in range(q.shape[0]):
        tau_out[i] = -g[0, i] * (q[i] - q_d[i]) - g[1, i] * (dq[i] - dq_d[i])
        signals[0, i] = tau_applied[i]
    if t >= 0.5:
        tau_out[2] = np.nan
    state[0] += 1.0
    return 0


_nan_law = compile_law(_nan_after_half_a_second)


class BrokenPD(CompiledLaw):
    """An outside controller with a compiled law (the fast path is open to it) that also asks for
    the applied torque: the compiled loop hands it over as the reference loop does."""

    name = "broken-pd"
    declared_gains = (exosmc.control.gain("kp", 50.0), exosmc.control.gain("kd", 5.0))
    law = _nan_law
    signal_names = ("applied",)

    def __init__(self, robot, **gains):
        self.robot = robot
        self.gains = exosmc.control.gains.resolve_gains(self.name, self.declared_gains, robot.n, gains)
        self._init_kernel()

    def initial_state(self, n):
        return np.zeros(1)

    def applied_torque(self, tau):
        self.law_kernel.applied[:] = tau


@needs_numba
def test_a_non_finite_torque_stops_both_loops_and_the_applied_torque_is_handed_over(robot, task):
    controller = BrokenPD(robot)
    fast, reference = _both(exosmc.make_plant(robot, "nominal"), controller, task, duration=1.0,
                            on_divergence="return", torque_limit=5.0)
    _assert_same_run(fast, reference)
    assert fast.status == "diverged" and fast.stop_time == 0.5 and "joint(s) [3]" in fast.message
    assert len(fast.t) == 500 and controller.law_kernel.state[0] == 501  # the law ran at 0.5 s too
    # the law saw at sample k its command of sample k - 1 (no torque sensor: not the saturated torque)
    np.testing.assert_array_equal(fast.signals["applied"][1:], fast.tau_cmd[:-1])
    assert np.abs(fast.tau_cmd - fast.tau).max() > 0.0
    np.testing.assert_array_equal(fast.signals["applied"][0], np.zeros(7))


@needs_numba
def test_batch_equals_runs_one_by_one(robot, task):
    plants = [exosmc.make_plant(robot, "paper", rng=seed, scale=scale)
              for seed, scale in ((1, 1.0), (2, 0.5), (3, 2.0), (4, 1.5))]
    controller = exosmc.PPFTSMC(robot)
    done = []
    batch = exosmc.simulate_batch(plants, controller, task, dt=2e-3, duration=2.0,
                                  progress=lambda i, total: done.append((i, total)))
    assert done == [(1, 4), (2, 4), (3, 4), (4, 4)]
    for plant, result in zip(plants, batch):
        alone = exosmc.simulate(plant, controller, task, dt=2e-3, duration=2.0)
        _assert_same_run(result, alone)
    assert not np.array_equal(batch[0].q, batch[1].q)  # the plants do differ


@needs_numba
def test_a_batch_on_two_threads_equals_the_batch_on_one(robot, task):
    plants = [exosmc.make_plant(robot, "paper", rng=seed) for seed in range(5)]
    controller = exosmc.PPFTSMC(robot)
    one = exosmc.simulate_batch(plants, controller, task, duration=1.0, workers=1)
    two = exosmc.simulate_batch(plants, controller, task, duration=1.0, workers=2)
    for a, b in zip(one, two):
        _assert_same_run(a, b)
    with pytest.raises(ValueError, match=r"workers = 0 is out of range; allowed: \[1, 64\]"):
        exosmc.simulate_batch(plants, controller, task, workers=0)


def test_batch_refuses_what_it_cannot_share(robot, task):
    plants = [exosmc.make_plant(robot, "nominal")] * 2
    with pytest.raises(TypeError, match="rngs="):
        exosmc.simulate_batch(plants, exosmc.ComputedTorquePD(robot), task, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="1 generators for 2 plants"):
        exosmc.simulate_batch(plants, exosmc.ComputedTorquePD(robot), task, rngs=[np.random.default_rng(0)])
    assert exosmc.simulate_batch([], exosmc.ComputedTorquePD(robot), task) == []


class PythonPD:
    """A controller written in Python only: the reference loop must take it, and say so."""

    name = "python-pd"

    def __init__(self, robot):
        self.robot = robot

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return self.robot.inverse_dynamics(q, dq, ddq_d - 400 * (q - q_d) - 40 * (dq - dq_d))


@needs_numba
def test_a_python_controller_takes_the_reference_loop_and_says_why(robot, task):
    plant = exosmc.make_plant(robot, "paper")
    with pytest.warns(ReferenceLoopWarning, match="controller 'python-pd' .PythonPD. has no compiled law kernel"):
        slow = exosmc.simulate(plant, PythonPD(robot), task, duration=0.3)
    assert slow.info.loop == "reference" and "python-pd" in slow.info.loop_reason
    # the same law compiled: the same numbers to rounding (the Python one forms D0 a + F by rnea too)
    fast = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.3)
    np.testing.assert_allclose(slow.q, fast.q, rtol=0, atol=1e-12)
    with pytest.raises(OptionError, match="loop = 'compiled' is not possible: controller 'python-pd'"):
        exosmc.simulate(plant, PythonPD(robot), task, duration=0.3, loop="compiled")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # asked for: no warning
        exosmc.simulate(plant, PythonPD(robot), task, duration=0.1, loop="reference")


class Spring:
    """A plant part written in Python only (a torque part without a kernel)."""

    part_name = "spring"

    def joint_torque(self, t, q, dq):
        return -0.5 * q

    def describe(self):
        return {"stiffness": 0.5}


@needs_numba
def test_a_python_plant_part_takes_the_reference_loop(robot, task):
    plant = exosmc.Plant.from_parts(robot, {"spring": Spring()})
    assert plant.kernel_blocker() == "plant part 'spring' (Spring) has no compiled kernel"
    with pytest.warns(ReferenceLoopWarning, match="plant part 'spring'"):
        result = exosmc.simulate(plant, exosmc.ComputedTorquePD(robot), task, duration=0.2)
    assert result.status == "ok" and result.info.loop == "reference"
    # the oracle: RK4 on plant.acceleration (the spring's joint_torque included), the same torques
    q, dq = result.q[0], result.dq[0]
    for k in range(len(result.t) - 1):
        q, dq = rk4_step(plant.acceleration, result.t[k], q, dq, result.tau[k], 1e-3)
    np.testing.assert_allclose(q, result.q[-1], rtol=0, atol=1e-12)


@pytest.mark.slow
def test_tau_p_by_rotation_equals_the_exact_sum_of_sinusoids(robot):
    """Every stage of a whole 8-s run at 3 substeps, block by block, against perturbation_at at the
    same stage times: within 1e-12 of the signal's size (measured: about 1e-13)."""
    plant = exosmc.make_plant(robot, "paper", rng=3)
    tables = plant.part("perturbation").tables()
    substeps, dt = 3, 1e-3
    h = dt / substeps
    times = np.arange(8001) * dt
    stages = np.zeros((BLOCK * substeps, 3, robot.n))
    exact = np.empty(robot.n)
    worst, size = 0.0, 0.0
    for first in range(0, 8000, BLOCK):
        count = min(BLOCK, 8000 - first)
        perturbation_block(*tables, times, first, count, h, substeps, stages)
        for k in range(0, count, 17):  # a sample of each block, its first and last included
            for j in range(substeps):
                start = times[first + k] + j * h
                for m, t in enumerate((start, start + 0.5 * h, start + h)):
                    perturbation_at(*tables, t, exact)
                    worst = max(worst, np.abs(stages[k * substeps + j, m] - exact).max())
                    size = max(size, np.abs(exact).max())
    assert size > 1.0 and worst <= 1e-12 * size


def _perturbation_block_oracle(amplitude, omega, phase, step_time, step_amplitude, scale, times, first, count, h,
                               substeps):
    """perturbation_block's arithmetic one joint and one float at a time, in plain Python: the
    rotation component by component, the sum over the components in their order."""
    components, n = amplitude.shape
    ys = [[amplitude[c, i] * math.sin(omega[c, i] * times[first] + phase[c, i]) for i in range(n)]
          for c in range(components)]
    yc = [[amplitude[c, i] * math.cos(omega[c, i] * times[first] + phase[c, i]) for i in range(n)]
          for c in range(components)]
    turn = [[(math.sin(omega[c, i] * (0.5 * h)), math.cos(omega[c, i] * (0.5 * h))) for i in range(n)]
            for c in range(components)]
    waves = []
    for g in range(2 * count * substeps + 1):
        if g > 0:
            for c in range(components):
                for i in range(n):
                    s, co = turn[c][i]
                    ys[c][i], yc[c][i] = ys[c][i] * co + yc[c][i] * s, yc[c][i] * co - ys[c][i] * s
        sums = [0.0] * n
        for c in range(components):
            for i in range(n):
                sums[i] += ys[c][i]
        waves.append(sums)
    out = np.zeros((count * substeps, 3, n))
    for k in range(count):
        for j in range(substeps):
            start = times[first + k] + j * h
            for m, t in enumerate((start, start + 0.5 * h, start + h)):
                for i in range(n):
                    steps = sum((step_amplitude[p, i] for p in range(len(step_time)) if step_time[p] <= t), 0.0)
                    out[k * substeps + j, m, i] = scale * (waves[2 * (k * substeps + j) + m][i] + steps)
    return out


@pytest.mark.parametrize("n", [1, 7, 10])
def test_tau_p_by_rotation_lane_vectors_equal_one_joint_at_a_time_bit_for_bit(n):
    """perturbation_block rotates the joints' sinusoids in vectors of exosmc.simd.WIDTH joints: each
    joint's bits are those of the scalar arithmetic (oracle above), for a joint count below, at and
    above one vector, with steps and a scale."""
    part = exosmc.plant.ExternalPerturbation(n=n, rng=np.random.default_rng(4), noise_rms=0.5, step_time=[0.004],
                                            step_amplitude=[[1.5] * n], sine_amplitude=[[0.7] * n, [0.2] * n],
                                            sine_frequency=[0.5, 5.0], scale=0.9)
    tables = part.tables()
    times = np.arange(40) * 1e-3
    stages = np.full((10 * 2, 3, n), np.nan)
    perturbation_block(*tables, times, 3, 10, 0.5e-3, 2, stages)
    expected = _perturbation_block_oracle(*tables, times, 3, 10, 0.5e-3, 2)
    assert np.abs(expected).max() > 0.1
    assert stages.tobytes() == expected.tobytes()


@pytest.mark.slow
def test_tau_p_steps_switch_at_their_time(robot):
    part = exosmc.plant.ExternalPerturbation(n=robot.n, step_time=[0.01], step_amplitude=[[2.0] * robot.n])
    stages = np.zeros((4, 3, robot.n))
    perturbation_block(*part.tables(), np.arange(5) * 5e-3, 0, 4, 5e-3, 1, stages)
    # samples at 0, 5, 10, 15 ms; stages at t, t + 2.5 ms, t + 5 ms
    np.testing.assert_array_equal(stages[:, :, 0], [[0, 0, 0], [0, 0, 2], [2, 2, 2], [2, 2, 2]])


class _AccelerationOnlyPlant:
    """The same plant seen only through ``acceleration(t, q, dq, tau)``: the loop must then take
    the adapter of the plant step, evaluating tau_p (exactly) inside every Runge-Kutta stage."""

    def __init__(self, plant):
        self._plant = plant
        self.n, self.robot, self.describe = plant.n, plant.robot, plant.describe

    def acceleration(self, t, q, dq, tau):
        return self._plant.acceleration(t, q, dq, tau)


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_plant_step_against_rk4_on_the_plant_acceleration(robot, task, substeps):
    """The plant's own step (tau_p by rotation) against RK4 on plant.acceleration (tau_p exact):
    they differ by tau_p's rounding only (1e-13 N m), which a 1-s run keeps below 1e-11 rad."""
    plant = exosmc.make_plant(robot, "paper", rng=5)
    fast = exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, dt=2e-3, substeps=substeps, duration=1.0)
    with pytest.warns(ReferenceLoopWarning, match="the plant .*has no compiled kernel"):
        textbook = exosmc.simulate(_AccelerationOnlyPlant(plant), exosmc.PPFTSMC(robot), task, dt=2e-3,
                                   substeps=substeps, duration=1.0)
    np.testing.assert_allclose(fast.q, textbook.q, rtol=0, atol=1e-11)


def test_an_acceleration_only_plant_runs_the_textbook_loop(robot, task):
    """The adapter of such a plant against a loop written here: controller, hold, RK4 with plant.acceleration."""
    plant = exosmc.make_plant(robot, "paper", rng=5)
    controller = exosmc.ConventionalSMC(robot)
    with pytest.warns(ReferenceLoopWarning):
        result = exosmc.simulate(_AccelerationOnlyPlant(plant), controller, task, dt=1e-3, duration=0.5)
    t = np.arange(501) * 1e-3
    q_d, dq_d, ddq_d = task.reference(t)
    q, dq = q_d[0].copy(), dq_d[0].copy()
    controller.reset()
    for k in range(len(t) - 1):
        tau = controller.torque(float(t[k]), q, dq, q_d[k], dq_d[k], ddq_d[k])
        q, dq = rk4_step(plant.acceleration, t[k], q, dq, tau, 1e-3)
    np.testing.assert_array_equal(result.q[-1], q)


def test_rk4_step_is_the_classical_method_on_an_oscillator():
    """q'' = -w^2 q from (1, 0): the classical method's step is the Taylor series of the exact
    rotation up to (w h)^4, so its errors are the first terms left out: (w h)^6 / 720 in q and
    w (w h)^5 / 120 in dq (to 1 %: the next terms are (w h)^2 smaller)."""
    w, h = 3.0, 0.01
    q, dq = rk4_step(lambda t, q, dq, tau: -w * w * q, 0.0, np.array([1.0]), np.array([0.0]), np.zeros(1), h)
    assert q[0] - np.cos(w * h) == pytest.approx((w * h) ** 6 / 720, rel=0.01)
    assert dq[0] + w * np.sin(w * h) == pytest.approx(w * (w * h) ** 5 / 120, rel=0.01)


def _spring_kernel(params, state, t, q, dq, out):
    for i in range(q.shape[0]):
        out[i] = -0.5 * q[i]


_spring_kernel = compile_kernel(_spring_kernel, TORQUE_PART_SIGNATURE)


class KernelSpring(Spring):
    """The same spring with a kernel of the torque-part signature."""

    def kernel_slot(self, n):
        return ready(_spring_kernel), pack(0.0), 1


@pytest.mark.parametrize("substeps", [1, 2])
def test_a_python_part_in_the_interpreted_plant_step_equals_its_kernel_in_the_compiled_one(robot, task, substeps):
    """The plant step's own code, interpreted, with a Python part's adapter, against the compiled step
    with the same part as a kernel: bit for bit, across many tau_p blocks (0.6 s at 1 kHz, 256 a block)."""
    paper = exosmc.make_plant(robot, "paper", rng=5)
    python = exosmc.Plant.from_parts(robot, {**paper.parts, "spring": Spring()})
    kernel = exosmc.Plant.from_parts(robot, {**paper.parts, "spring": KernelSpring()})
    assert kernel.kernel_blocker() is None
    with pytest.warns(ReferenceLoopWarning, match="plant part 'spring'"):
        slow = exosmc.simulate(python, exosmc.ConventionalSMC(robot), task, substeps=substeps, duration=0.6)
    fast = exosmc.simulate(kernel, exosmc.ConventionalSMC(robot), task, substeps=substeps, duration=0.6)
    assert (slow.info.loop, fast.info.loop) == ("reference", "compiled")
    np.testing.assert_array_equal(slow.q, fast.q)
    assert np.abs(slow.q - exosmc.simulate(paper, exosmc.ConventionalSMC(robot), task, substeps=substeps,
                                           duration=0.6).q).max() > 1e-4  # the spring does act


@needs_numba
def test_progress_is_reported_from_the_compiled_loop(robot, task):
    seen = []
    exosmc.simulate(exosmc.make_plant(robot, "nominal"), exosmc.ComputedTorquePD(robot), task, duration=10.0,
                    progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (10000, 10000) and len(seen) >= 2 and all(total == 10000 for _, total in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
