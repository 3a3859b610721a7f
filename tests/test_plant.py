"""The true plant (exosmc.plant) checked against numbers computed independently in this file.

References: exact identities of the nominal scenario, the de Leva (1996) male table typed in here from
the paper (not read from the package's data file), a point-mass / rigid-body oracle built from the
robot's frame poses only (no Pinocchio dynamics), hand computations of the friction and
perturbation formulas, and the statistics of a sum of random-phase sinusoids.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import exosmc
from conftest import random_dq, random_q, random_states
from exosmc.plant import ExternalPerturbation, JointFriction, ParameterUncertainty, WearerArm
from exosmc.plant.inertia import combine_bodies

# de Leva (1996), Tables 1 and 4, adult males: mass fraction of body mass; CoM as a fraction of the
# segment length from the proximal joint centre; radii of gyration (sagittal, transverse,
# longitudinal) as fractions of the segment length; segment length (m) at the reference stature.
DE_LEVA_STATURE = 1.741
DE_LEVA = {
    "upper_arm": dict(mass=0.0271, com=0.5772, length=0.2817, r_sag=0.285, r_trans=0.269, r_long=0.158),
    "forearm": dict(mass=0.0162, com=0.4574, length=0.2689, r_sag=0.276, r_trans=0.265, r_long=0.121),
    "hand": dict(mass=0.0061, com=0.7900, length=0.0862, r_sag=0.628, r_trans=0.513, r_long=0.401),
}
ARM_MASS_FRACTION = 0.0271 + 0.0162 + 0.0061

WEARER_ONLY = dict(uncertainty=False, friction=False, perturbation=False)


def assert_same_parameters(a, b):
    """Every number of two RobotParameters equal (dataclass == cannot compare the arrays)."""
    assert a.n == b.n
    np.testing.assert_array_equal(a.gravity, b.gravity)
    np.testing.assert_array_equal(a.ee_offset, b.ee_offset)
    for la, lb in zip(a.links, b.links):
        for name in ("name", "alpha", "a", "d", "theta_offset", "lower", "upper", "effort", "armature", "mass"):
            assert getattr(la, name) == getattr(lb, name), name
        np.testing.assert_array_equal(la.com, lb.com)
        np.testing.assert_array_equal(la.inertia, lb.inertia)


# -- nominal scenario ------------------------------------------------------------------------------
def test_nominal_plant_is_the_nominal_model(robot, rng):
    plant = exosmc.make_plant(robot, "nominal")
    assert plant.part("friction") is None and plant.part("perturbation") is None
    assert_same_parameters(plant.robot.params, robot.params)
    for q, dq in random_states(robot, rng, 10):
        tau = rng.uniform(-20, 20, robot.n)
        t = rng.uniform(0, 8)
        np.testing.assert_array_equal(plant.acceleration(t, q, dq, tau), robot.forward_dynamics(q, dq, tau))
        np.testing.assert_array_equal(plant.lumped_uncertainty(robot, t, q, dq, tau), np.zeros(robot.n))
        np.testing.assert_array_equal(plant.external_torque(t), np.zeros(robot.n))
        # no friction (nor any other state-dependent torque): the forced dynamics are the nominal ones
        np.testing.assert_array_equal(plant.forced_acceleration(q, dq, tau), robot.forward_dynamics(q, dq, tau))


def test_scale_zero_gives_the_nominal_model(robot, rng):
    """scale = 0 shrinks every part of the paper scenario to nothing: exactly the nominal dynamics."""
    plant = exosmc.make_plant(robot, "paper", scale=0.0)
    for q, dq in random_states(robot, rng, 10):
        tau = rng.uniform(-20, 20, robot.n)
        t = rng.uniform(0, 8)
        np.testing.assert_array_equal(plant.acceleration(t, q, dq, tau), robot.forward_dynamics(q, dq, tau))
    assert plant.robot.total_mass == robot.total_mass


def test_paper_plant_differs_from_nominal(robot, rng):
    """Sanity of the oracle above: the paper scenario does change the dynamics."""
    plant = exosmc.make_plant(robot, "paper")
    q, dq = random_q(robot, rng), random_dq(robot, rng)
    N = plant.lumped_uncertainty(robot, 1.0, q, dq, np.zeros(robot.n))
    assert np.linalg.norm(N) > 1e-2


# -- the wearer's arm ------------------------------------------------------------------------------
@pytest.mark.parametrize("body_mass", [30.0, 60.0, 75.0, 110.0, 150.0])
def test_wearer_adds_de_leva_arm_mass(robot, body_mass):
    plant = exosmc.make_plant(robot, "paper", wearer={"body_mass": body_mass}, **WEARER_ONLY)
    expected = robot.total_mass + ARM_MASS_FRACTION * body_mass
    assert plant.robot.total_mass == pytest.approx(expected, rel=1e-13)
    assert WearerArm(body_mass=body_mass).total_mass() == pytest.approx(ARM_MASS_FRACTION * body_mass, rel=1e-13)
    # only links 3, 5 and 7 carry the segments
    for i, (nominal, true) in enumerate(zip(robot.params.links, plant.robot.params.links)):
        added = {2: 0.0271, 4: 0.0162, 6: 0.0061}.get(i, 0.0) * body_mass
        assert true.mass == pytest.approx(nominal.mass + added, rel=1e-13)


def _segment_bodies(robot, q, body_mass, height):
    """Oracle: each arm segment as (link index, mass, world CoM, world inertia about CoM).

    Placed from the robot's joint centres only: upper arm shoulder -> elbow (origins of frames 2 and
    3), forearm elbow -> wrist (frames 4 and 5), hand from the wrist (frame 7) toward the
    end-effector point; CoM at de Leva's fraction of that segment. Principal axes: the segment's long
    axis, and the link frame's remaining axes in the documented order (upper arm and forearm: x
    transverse, y sagittal; hand: y sagittal, z transverse)."""
    poses = robot.link_poses(q)
    origin = poses[:, :3, 3]
    stature = height / DE_LEVA_STATURE
    out = []
    for name, link, (prox, dist) in (("upper_arm", 2, (2, 3)), ("forearm", 4, (4, 5)), ("hand", 6, (7, 8))):
        row = DE_LEVA[name]
        m = row["mass"] * body_mass
        length = row["length"] * stature
        R = poses[link + 1, :3, :3]  # MDH frame link+1 is carried by joint link+1
        if name == "hand":
            axis = (origin[dist] - origin[prox]) / np.linalg.norm(origin[dist] - origin[prox])
            com = origin[prox] + row["com"] * length * axis
            radii = (row["r_long"], row["r_sag"], row["r_trans"])
        else:
            com = origin[prox] + row["com"] * (origin[dist] - origin[prox])
            radii = (row["r_trans"], row["r_sag"], row["r_long"])
        inertia_local = np.diag([m * (r * length) ** 2 for r in radii])
        out.append((link, m, com, R @ inertia_local @ R.T))
    return poses, out


def _point_jacobians(poses, link, p):
    """Linear and angular Jacobian (3, n) of a point p fixed to link (0-based), from frame poses."""
    n = poses.shape[0] - 2
    Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
    for j in range(link + 1):
        z, o = poses[j + 1, :3, 2], poses[j + 1, :3, 3]
        Jv[:, j] = np.cross(z, p - o)
        Jw[:, j] = z
    return Jv, Jw


@pytest.mark.parametrize("body_mass, height", [(75.0, 1.75), (50.0, 1.55), (120.0, 2.0)])
def test_wearer_gravity_is_nominal_plus_point_masses(robot, rng, body_mass, height):
    """G_true(q) = G_0(q) - sum_s m_s Jv_s(q)' g: each segment acts on gravity as a point mass."""
    plant = exosmc.make_plant(robot, "paper", wearer={"body_mass": body_mass, "height": height}, **WEARER_ONLY)
    g = robot.params.gravity
    for _ in range(8):
        q = random_q(robot, rng)
        poses, segments = _segment_bodies(robot, q, body_mass, height)
        expected = robot.gravity(q).copy()
        for link, m, com, _ in segments:
            Jv, _ = _point_jacobians(poses, link, com)
            expected -= m * Jv.T @ g
        np.testing.assert_allclose(plant.robot.gravity(q), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("body_mass, height", [(75.0, 1.75), (120.0, 2.0)])
def test_wearer_mass_matrix_is_nominal_plus_segment_bodies(robot, rng, body_mass, height):
    """D_true(q) = D_0(q) + sum_s (m_s Jv' Jv + Jw' I_s Jw): the combined link inertia obeys the
    parallel-axis theorem (any error in the combined CoM or inertia shows up here)."""
    plant = exosmc.make_plant(robot, "paper", wearer={"body_mass": body_mass, "height": height}, **WEARER_ONLY)
    for _ in range(8):
        q = random_q(robot, rng)
        poses, segments = _segment_bodies(robot, q, body_mass, height)
        expected = robot.mass_matrix(q).copy()
        for link, m, com, inertia in segments:
            Jv, Jw = _point_jacobians(poses, link, com)
            expected += m * Jv.T @ Jv + Jw.T @ inertia @ Jw
        np.testing.assert_allclose(plant.robot.mass_matrix(q), expected, rtol=1e-12, atol=1e-12)


def test_combine_bodies_two_point_masses():
    """Two point masses m1, m2 a distance d apart on x: CoM at m2 d / (m1 + m2), inertia about it
    m1 m2 / (m1 + m2) d^2 about y and z, zero about x."""
    m1, m2, d = 2.0, 3.0, 0.4
    mass, com, inertia = combine_bodies(m1, [0, 0, 0], np.zeros((3, 3)), m2, [d, 0, 0], np.zeros((3, 3)))
    reduced = m1 * m2 / (m1 + m2) * d * d
    assert mass == 5.0
    np.testing.assert_allclose(com, [m2 * d / (m1 + m2), 0, 0], rtol=1e-15)
    np.testing.assert_allclose(inertia, np.diag([0.0, reduced, reduced]), rtol=1e-14, atol=1e-15)


def test_wearer_scale_zero_is_no_load(robot):
    plant = exosmc.make_plant(robot, "paper", wearer={"scale": 0.0}, **WEARER_ONLY)
    assert_same_parameters(plant.robot.params, robot.params)


def test_wearer_options_refused():
    with pytest.raises(ValueError, match=r"wearer\.body_mass.*\[30, 150\]"):
        WearerArm(body_mass=20.0)
    with pytest.raises(ValueError, match=r"wearer\.height.*\[1\.3, 2\.1\]"):
        WearerArm(height=2.5)


# -- parameter uncertainty -------------------------------------------------------------------------
def test_mass_scale_scales_gravity_exactly(robot, rng):
    """G is linear in the link masses when the CoMs are unchanged: 1.2 m gives 1.2 G."""
    true = robot.with_parameters(ParameterUncertainty(mass_scale=1.2).apply(robot.params))
    assert true.total_mass == pytest.approx(1.2 * robot.total_mass, rel=1e-14)
    for _ in range(10):
        q = random_q(robot, rng)
        np.testing.assert_allclose(true.gravity(q), 1.2 * robot.gravity(q), rtol=1e-12, atol=1e-13)


def test_per_link_scales_and_com_shift_applied(robot):
    scales = np.linspace(0.6, 1.8, robot.n)
    shift = np.arange(3 * robot.n).reshape(robot.n, 3) * 1e-3
    params = ParameterUncertainty(mass_scale=scales, inertia_scale=scales[::-1], com_shift=shift).apply(robot.params)
    for i, (nominal, true) in enumerate(zip(robot.params.links, params.links)):
        assert true.mass == nominal.mass * scales[i]
        np.testing.assert_array_equal(true.inertia, nominal.inertia * scales[::-1][i])
        np.testing.assert_array_equal(true.com, nominal.com + shift[i])
        assert (true.d, true.alpha, true.armature) == (nominal.d, nominal.alpha, nominal.armature)


def test_apply_does_not_mutate_its_input(robot):
    before = robot.params
    snapshot = [(link.mass, link.com.copy(), link.inertia.copy()) for link in before.links]
    ParameterUncertainty(mass_scale=1.5, inertia_scale=0.7, com_shift=[0.01, -0.02, 0.03]).apply(before)
    for link, (mass, com, inertia) in zip(before.links, snapshot):
        assert link.mass == mass
        np.testing.assert_array_equal(link.com, com)
        np.testing.assert_array_equal(link.inertia, inertia)
    assert robot.params is before


@pytest.mark.parametrize(
    "option, value, pattern",
    [
        ("mass_scale", 2.5, r"uncertainty\.mass_scale.*\[0\.5, 2\]"),
        ("mass_scale", 0.4, r"uncertainty\.mass_scale.*\[0\.5, 2\]"),
        ("inertia_scale", 3.0, r"uncertainty\.inertia_scale.*\[0\.5, 2\]"),
        ("com_shift", [0.0, 0.06, 0.0], r"uncertainty\.com_shift.*\[-0\.05, 0\.05\]"),
        ("mass_scale", float("nan"), r"uncertainty\.mass_scale"),
    ],
)
def test_uncertainty_out_of_range_refused(option, value, pattern):
    with pytest.raises(ValueError, match=pattern):
        ParameterUncertainty(**{option: value})


# -- friction --------------------------------------------------------------------------------------
def test_friction_torque_hand_computation():
    viscous = [0.5, 0.2, 0.0]
    coulomb = [0.8, 0.0, 0.3]
    friction = JointFriction(viscous=viscous, coulomb=coulomb, smoothing_velocity=0.02)
    dq = np.array([0.1, -0.5, -0.005])
    expected = [v * w + c * math.tanh(w / 0.02) for v, c, w in zip(viscous, coulomb, dq)]
    np.testing.assert_allclose(friction.torque(dq), expected, rtol=1e-15)
    # odd, zero at rest, Coulomb part saturates at +-coulomb far from zero
    np.testing.assert_array_equal(friction.torque(np.zeros(3)), np.zeros(3))
    np.testing.assert_allclose(friction.torque(-dq), -friction.torque(dq), rtol=1e-15)
    np.testing.assert_allclose(friction.torque(np.full(3, 10.0)) - 10.0 * np.array(viscous), coulomb, rtol=1e-14)


def test_friction_in_plant_opposes_motion(robot, rng):
    """plant ddq = FD(q, dq, tau - tau_f(dq)) with the friction formula computed here."""
    plant = exosmc.make_plant(robot, "nominal", friction={"viscous": 0.4, "coulomb": 0.3, "smoothing_velocity": 0.05})
    q, dq = random_q(robot, rng), random_dq(robot, rng)
    tau = rng.uniform(-5, 5, robot.n)
    tau_f = 0.4 * dq + 0.3 * np.tanh(dq / 0.05)
    np.testing.assert_allclose(plant.acceleration(0.0, q, dq, tau), robot.forward_dynamics(q, dq, tau - tau_f),
                               rtol=1e-12, atol=1e-12)


def test_friction_scaled_and_refused():
    friction = JointFriction(viscous=[0.5, 0.1], coulomb=[0.2, 0.4], smoothing_velocity=0.01)
    half = friction.scaled(0.5)
    dq = np.array([0.3, -0.02])
    np.testing.assert_allclose(half.torque(dq), 0.5 * friction.torque(dq), rtol=1e-15)
    with pytest.raises(ValueError, match=r"friction\.viscous.*\[0, 10\]"):
        JointFriction(viscous=-0.1)
    with pytest.raises(ValueError, match=r"friction\.smoothing_velocity.*\(0, 1\]"):
        JointFriction(smoothing_velocity=0.0)


# -- external perturbation -------------------------------------------------------------------------
def test_perturbation_sines_and_steps_hand_computation():
    amp = [[1.0, -0.5], [0.3, 0.2]]  # 2 sinusoids x 2 joints
    freq = [0.5, 5.0]
    phase = [[0.0, math.pi / 4], [math.pi / 3, 0.0]]
    p = ExternalPerturbation(n=2, sine_amplitude=amp, sine_frequency=freq, sine_phase=phase,
                             step_time=[1.0, 2.5], step_amplitude=[[1.0, 0.0], [-0.25, 2.0]])
    for t in (0.0, 0.3, 0.999, 1.0, 1.7, 2.5, 3.14159):
        expected = []
        for j in range(2):
            value = sum(amp[k][j] * math.sin(2 * math.pi * freq[k] * t + phase[k][j]) for k in range(2))
            value += (1.0 if t >= 1.0 else 0.0) * [1.0, 0.0][j] + (1.0 if t >= 2.5 else 0.0) * [-0.25, 2.0][j]
            expected.append(value)
        np.testing.assert_allclose(p(t), expected, rtol=1e-13, atol=1e-14)


def test_perturbation_with_only_sines_only_steps_or_nothing():
    """Any of the three parts may be absent (regression: an empty sine or step table used to fail
    with "cannot reshape array of size 0")."""
    sines = ExternalPerturbation(n=2, sine_amplitude=[1.0], sine_frequency=[1.0])
    np.testing.assert_allclose(sines(0.1), np.full(2, math.sin(0.2 * math.pi)), rtol=1e-14)
    steps = ExternalPerturbation(n=2, step_time=[0.5], step_amplitude=[[0.2, -0.4]])
    np.testing.assert_array_equal(steps(0.4), [0.0, 0.0])
    np.testing.assert_array_equal(steps(0.5), [0.2, -0.4])
    np.testing.assert_array_equal(ExternalPerturbation(n=3)(1.0), np.zeros(3))


def test_perturbation_scalar_amplitude_broadcasts_to_joints():
    p = ExternalPerturbation(n=3, sine_amplitude=[2.0], sine_frequency=[1.0], step_time=[0.5], step_amplitude=[0.7])
    t = 0.8
    np.testing.assert_allclose(p(t), np.full(3, 2.0 * math.sin(2 * math.pi * t) + 0.7), rtol=1e-14)


def _noise(seed, rms=(0.2, 0.05, 1.0), cutoff=20.0):
    return ExternalPerturbation(n=len(rms), noise_rms=list(rms), noise_cutoff=cutoff, rng=np.random.default_rng(seed))


def test_noise_rms_over_a_long_window():
    """The noise is a sum of K = 32 sinusoids with amplitude rms sqrt(2/K) and independent uniform
    phases at random frequencies below the cutoff; its time-mean square over [0, T] tends to rms^2.
    Over a finite window each pair of components 2 pi df apart adds a cross term of relative size
    at most (2/K) / (2 pi df T) to the mean square, each component at frequency f at most
    (1/K) / (2 pi f T). With T = 200 s a pair 1 mHz apart (a few % chance among 496 pairs) gives
    5 % on the mean square, 2.5 % on the RMS; seed 11 measures 2.6 %, 0.3 %, 0.03 % on the three
    joints. Sampling at 100 Hz, above twice the 40 Hz top frequency of tau_p^2, adds no aliasing to
    the mean. Tolerance: 5 % on the RMS."""
    rms = np.array([0.2, 0.05, 1.0])
    p = _noise(11, rms)
    t = np.arange(0.0, 200.0, 0.01)
    samples = np.array([p(ti) for ti in t])
    measured = np.sqrt(np.mean(samples**2, axis=0))
    np.testing.assert_allclose(measured, rms, rtol=0.05)
    assert abs(np.mean(samples, axis=0)).max() < 0.05 * rms.max()
    # band-limited: no sample-to-sample jump larger than the largest slope allows
    # (|d tau/dt| <= sum |A| 2 pi f_cut = rms sqrt(2K) 2 pi f_cut)
    slope_bound = rms * math.sqrt(2 * 32) * 2 * math.pi * 20.0
    assert np.all(np.abs(np.diff(samples, axis=0)).max(axis=0) <= slope_bound * 0.01)


def test_noise_same_seed_same_bits_other_seed_differs():
    a, b, c = _noise(3), _noise(3), _noise(4)
    times = np.linspace(0.0, 8.0, 57)
    A = np.array([a(t) for t in times])
    np.testing.assert_array_equal(A, np.array([b(t) for t in times]))
    assert not np.allclose(A, np.array([c(t) for t in times]))


def test_scaled_halves_and_keeps_the_noise_realisation():
    p = ExternalPerturbation(n=2, sine_amplitude=[1.0], sine_frequency=[2.0], step_time=[0.5],
                             step_amplitude=[0.3], noise_rms=0.1, rng=np.random.default_rng(5))
    half = p.scaled(0.5)
    for t in np.linspace(0.0, 3.0, 31):
        np.testing.assert_array_equal(half(t), 0.5 * p(t))  # x 0.5 is exact in binary
    assert p.scale == 1.0  # the original is unchanged


def test_perturbation_refusals():
    with pytest.raises(ValueError, match="rng"):
        ExternalPerturbation(n=2, noise_rms=0.1)
    with pytest.raises(ValueError, match=r"perturbation\.sine_amplitude.*\[-50, 50\]"):
        ExternalPerturbation(n=2, sine_amplitude=[60.0], sine_frequency=[1.0])
    with pytest.raises(ValueError, match=r"perturbation\.noise_rms.*\[0, 10\]"):
        ExternalPerturbation(n=2, noise_rms=11.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"factor.*\[0, 10\]"):
        ExternalPerturbation(n=2).scaled(-1.0)


def test_perturbation_enters_the_plant(robot, rng):
    """plant ddq = FD(q, dq, tau + tau_p(t))."""
    perturbation = {"sine_amplitude": [0.5], "sine_frequency": [1.0], "step_time": [0.2], "step_amplitude": [0.1]}
    plant = exosmc.make_plant(robot, "nominal", perturbation=perturbation)
    noise_only = exosmc.make_plant(robot, "nominal", perturbation={"noise_rms": 0.1})
    assert np.all(np.abs(noise_only.external_torque(0.3)) > 0)
    q, dq = random_q(robot, rng), random_dq(robot, rng)
    tau = rng.uniform(-5, 5, robot.n)
    t = 0.3
    tau_p = 0.5 * math.sin(2 * math.pi * t) + 0.1
    np.testing.assert_allclose(plant.acceleration(t, q, dq, tau), robot.forward_dynamics(q, dq, tau + tau_p),
                               rtol=1e-12, atol=1e-12)


# -- make_plant options ----------------------------------------------------------------------------
def test_make_plant_dict_overrides_one_field(robot):
    plant = exosmc.make_plant(robot, "paper", wearer={"body_mass": 90.0})
    wearer = plant.parts["wearer"]
    assert (wearer.body_mass, wearer.height) == (90.0, 1.75)  # height kept from the scenario
    friction = exosmc.make_plant(robot, "paper", friction={"smoothing_velocity": 0.05}).part("friction")
    assert friction.smoothing_velocity == 0.05
    np.testing.assert_allclose(friction.viscous, 0.5 * np.array([1.0, 1.0, 0.6, 0.6, 0.25, 0.1, 0.1]))


def test_make_plant_false_switches_a_part_off(robot):
    plant = exosmc.make_plant(robot, "paper", friction=False, perturbation=False)
    assert plant.part("friction") is None and plant.part("perturbation") is None
    assert plant.parts["wearer"] is not None and plant.parts["uncertainty"] is not None
    plant = exosmc.make_plant(robot, "paper", uncertainty=False, wearer=False, friction=False, perturbation=False)
    assert_same_parameters(plant.robot.params, robot.params)


def test_make_plant_instance_used_as_given(robot):
    friction = JointFriction(viscous=0.3)
    assert exosmc.make_plant(robot, "nominal", friction=friction).part("friction") is friction


def test_make_plant_refusals(robot):
    with pytest.raises(ValueError, match=r"wearer\.weight.*unknown option"):
        exosmc.make_plant(robot, "paper", wearer={"weight": 80.0})
    with pytest.raises(ValueError, match=r"scenario 'lab'.*unknown.*nominal.*paper"):
        exosmc.make_plant(robot, "lab")
    with pytest.raises(ValueError, match=r"scale.*\[0, 3\]"):
        exosmc.make_plant(robot, "paper", scale=4.0)
    with pytest.raises(TypeError, match="friction"):
        exosmc.make_plant(robot, "paper", friction=0.5)


def test_make_plant_seed_controls_noise_only(robot):
    a = exosmc.make_plant(robot, "paper", rng=7)
    b = exosmc.make_plant(robot, "paper", rng=7)
    c = exosmc.make_plant(robot, "paper", rng=8)
    np.testing.assert_array_equal(a.external_torque(1.234), b.external_torque(1.234))
    assert not np.array_equal(a.external_torque(1.234), c.external_torque(1.234))
    assert_same_parameters(a.robot.params, c.robot.params)
