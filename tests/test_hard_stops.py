"""Joint hard stops: the kernel against its formula, a joint pressed into a stop settling at the
penetration the stiffness predicts, the integration accuracy the module states, and both loops
equal with the stops on."""

import warnings

import numpy as np
import pytest

import exosmc
from exosmc.jit import AVAILABLE
from exosmc.plant.parts.hard_stops import JointHardStops, hard_stop_torque

JOINT = 3  # the elbow: upper limit 2.094 rad (Table I)
PUSH = 5.0  # N m, pressing the elbow into its upper stop


def _oracle(lower, upper, k, c, q, dq):
    if q > upper:
        return -max(0.0, k * (q - upper) + c * dq)
    if q < lower:
        return max(0.0, k * (lower - q) - c * dq)
    return 0.0


def test_the_kernel_is_the_non_adhesive_spring_damper(rng):
    lower, upper = -np.ones(7), np.ones(7)
    k, c = rng.uniform(100, 1000, 7), rng.uniform(0, 10, 7)
    stops = np.array([lower, upper, k, c])
    out = np.empty(7)
    for _ in range(200):
        q, dq = rng.uniform(-1.05, 1.05, 7), rng.normal(0, 5, 7)  # inside, in contact, leaving fast
        hard_stop_torque(stops, q, dq, out)
        np.testing.assert_allclose(out, [_oracle(lower[i], upper[i], k[i], c[i], q[i], dq[i]) for i in range(7)],
                                   rtol=1e-14, atol=0)
    stops[2] = 0.0  # no stiffness: no stop at all
    hard_stop_torque(stops, np.full(7, 5.0), np.zeros(7), out)
    assert not out.any()


class HoldTask:
    """Hold one posture for ``duration`` s (``joint`` at its upper limit)."""

    def __init__(self, robot, joint=JOINT, duration=3.0):
        lower, upper = robot.joint_limits
        self.q = 0.5 * (lower + upper)
        self.q[joint] = upper[joint]
        self.duration, self._x = duration, robot.forward_kinematics(self.q)

    def reference(self, t):
        m = len(np.atleast_1d(t))
        return np.tile(self.q, (m, 1)), np.zeros((m, 7)), np.zeros((m, 7))

    def position(self, t):
        return np.tile(self._x, (len(np.atleast_1d(t)), 1))


class GravityPDPush:
    """Gravity compensation and PD on every joint but ``joint``, which gets gravity plus PUSH."""

    name = "gravity-pd-push"

    def __init__(self, robot, joint=JOINT):
        self.robot, self.joint = robot, joint

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = self.robot.gravity(q) - 200.0 * (q - q_d) - 20.0 * dq
        tau[self.joint] = self.robot.gravity(q)[self.joint] + PUSH
        return tau


def _pressed(robot, substeps=1, stops=None, joint=JOINT):
    plant = exosmc.make_plant(robot, "nominal", hard_stops={} if stops is None else stops)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", exosmc.sim.ReferenceLoopWarning)  # a Python controller
        return plant, exosmc.simulate(plant, GravityPDPush(robot, joint), HoldTask(robot, joint), substeps=substeps)


@pytest.mark.slow
def test_a_joint_pressed_into_its_stop_settles_at_the_penetration_the_stiffness_predicts(robot):
    plant, result = _pressed(robot)
    stops = plant.part("hard_stops")
    depth = result.q[:, JOINT] - stops.upper[JOINT]
    predicted = PUSH / float(np.broadcast_to(stops.stiffness, 7)[JOINT])  # 10 mrad at 500 N m/rad
    assert depth[-1] == pytest.approx(predicted, rel=1e-3)  # at rest: k d = PUSH
    assert depth.max() <= 2.0 * predicted  # a step from rest overshoots at most to twice the static depth
    without = exosmc.make_plant(robot, "nominal")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", exosmc.sim.ReferenceLoopWarning)
        free = exosmc.simulate(without, GravityPDPush(robot), HoldTask(robot))
    assert free.q[-1, JOINT] - stops.upper[JOINT] > 0.5  # without the stop the elbow goes far past it


@pytest.mark.slow
def test_one_substep_resolves_the_default_stop(robot):
    """The module's claim: at 1 ms, 1 substep agrees with 8 to 1e-6 rad over a contact."""
    _, one = _pressed(robot, substeps=1)
    _, eight = _pressed(robot, substeps=8)
    assert np.abs(one.q - eight.q).max() < 1e-6


@pytest.mark.slow
def test_a_stiffer_stop_needs_substeps(robot):
    """At the largest stiffness allowed, 1e6 N m/rad, sqrt(k / D_ii) h exceeds RK4's stability
    bound (2.8) on the wrist at 1 substep: the run diverges. With the substeps the module's rule
    asks for (sqrt(k / D_ii) h <= 0.2) it converges and settles at PUSH / k."""
    wrist = 5
    stiff = {"stiffness": 1e6, "damping": 20.0}
    omega = np.sqrt(1e6 / robot.mass_matrix(HoldTask(robot, wrist).q)[wrist, wrist])
    assert omega * 1e-3 > 2.8
    substeps = int(np.ceil(omega * 1e-3 / 0.2))
    with pytest.raises(exosmc.SimulationDiverged):
        _pressed(robot, substeps=1, stops=stiff, joint=wrist)
    plant, enough = _pressed(robot, substeps=substeps, stops=stiff, joint=wrist)
    _, twice = _pressed(robot, substeps=2 * substeps, stops=stiff, joint=wrist)
    assert np.abs(enough.q - twice.q).max() < 1e-6
    depth = enough.q[-1, wrist] - plant.part("hard_stops").upper[wrist]
    assert depth == pytest.approx(PUSH / 1e6, rel=1e-3)


@pytest.mark.skipif(not AVAILABLE, reason="numba not installed")
@pytest.mark.slow
def test_both_loops_equal_with_the_stops_on_and_the_stops_hold(robot, task):
    """The conventional SMC sags joint 2 to -0.35 rad against a lower limit of 0 on the paper plant;
    with the stops it stays within the gravity torque over the stiffness."""
    plant = exosmc.make_plant(robot, "paper", hard_stops={})
    fast = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, loop="compiled")
    reference = exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, loop="reference")
    np.testing.assert_array_equal(fast.q, reference.q)
    lower = robot.joint_limits[0][1]
    assert lower - fast.q[:, 1].min() < 0.03  # 500 N m/rad holds about 8 N m within 16 mrad
    free = exosmc.simulate(exosmc.make_plant(robot, "paper"), exosmc.ConventionalSMC(robot), task)
    assert lower - free.q[:, 1].min() > 0.3


def test_options_are_checked_and_the_limits_are_the_robots(robot):
    stops = exosmc.make_plant(robot, "nominal", hard_stops={"stiffness": 800.0}).part("hard_stops")
    lower, upper = robot.joint_limits
    np.testing.assert_array_equal(stops.lower, lower)
    np.testing.assert_array_equal(stops.upper, upper)
    with pytest.raises(ValueError, match=r"hard_stops.stiffness .*allowed: \(0, 1e\+06\]"):
        JointHardStops(stiffness=-1.0)
    with pytest.raises(ValueError, match="lower must be below"):
        JointHardStops(lower=np.ones(7), upper=np.zeros(7))
    assert exosmc.make_plant(robot, "paper").part("hard_stops") is None  # off in the named scenarios
