"""URDF and MJCF exports, loaded back by Pinocchio's URDF parser and by MuJoCo (an independent engine)."""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from conftest import random_q, random_states, rk4, state_derivative
from exosmc.model.export import matrix_to_rpy, world_from_base_rotation


# -- the world frame ------------------------------------------------------------------------------
G_UP = np.array([0.0, 0.0, -9.81])  # Pinocchio's and MuJoCo's default gravity, in `world`; ours is 9.81


@pytest.fixture(scope="module")
def R_world_base(robot):
    return world_from_base_rotation(robot.params.gravity)


def test_world_rotation_of_the_default_robot_is_rx_pi(robot, R_world_base):
    """z0 points down: world keeps x0 (forward) and flips y and z, exactly."""
    np.testing.assert_array_equal(R_world_base, np.diag([1.0, -1.0, -1.0]))
    np.testing.assert_array_equal(R_world_base @ robot.params.gravity, G_UP)


@pytest.mark.parametrize(
    "gravity",
    [[0, 0, 9.81], [0, 0, -9.81], [9.81, 0, 0], [-3.0, 0.1, 0.2], [0, 9.81, 0], [1.0, -2.0, 3.0],
     *Rotation.random(10, random_state=2).apply([0, 0, 9.81])],
)
def test_world_rotation_takes_gravity_to_minus_z(gravity):
    R = world_from_base_rotation(gravity)
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(R @ gravity, [0, 0, -np.linalg.norm(gravity)], rtol=0, atol=1e-14)
    if abs(gravity[0]) < 0.9 * np.linalg.norm(gravity):  # forward (x0) stays in the world's x-z plane
        assert abs(R[1, 0]) < 1e-15 and R[0, 0] > 0


def test_world_rotation_of_zero_gravity_is_the_identity():
    np.testing.assert_array_equal(world_from_base_rotation([0.0, 0.0, 0.0]), np.eye(3))


# -- URDF through Pinocchio's parser ---------------------------------------------------------------
def _urdf_model(robot):
    """Pinocchio's model of the URDF as a standard tool loads it: DEFAULT gravity, armature by hand."""
    model = pin.buildModelFromXML(robot.to_urdf())
    model.armature[:] = [link.armature for link in robot.params.links]  # URDF has no armature element
    return model


@pytest.fixture(scope="module")
def urdf_model(robot):
    return _urdf_model(robot)


def _frame_pose(model, data, name):
    return data.oMf[model.getFrameId(name)]


def test_urdf_structure(robot, urdf_model):
    assert urdf_model.nq == urdf_model.nv == 7
    names = [urdf_model.names[j] for j in range(1, urdf_model.njoints)]
    assert names == [link.name for link in robot.params.links]
    for frame in ("world", "world_to_base", "base", "end_effector"):
        assert urdf_model.existFrame(frame), frame
    assert urdf_model.frames[urdf_model.getFrameId("world_to_base")].type == pin.FrameType.FIXED_JOINT
    root = ET.fromstring(robot.to_urdf())
    children = {joint.find("child").get("link") for joint in root.iter("joint")}
    assert [link.get("name") for link in root.iter("link") if link.get("name") not in children] == ["world"]
    np.testing.assert_array_equal(urdf_model.gravity.linear, G_UP)  # untouched: the tool's default
    lower, upper = robot.joint_limits
    np.testing.assert_allclose(urdf_model.lowerPositionLimit, lower, rtol=0, atol=1e-15)
    np.testing.assert_allclose(urdf_model.upperPositionLimit, upper, rtol=0, atol=1e-15)
    np.testing.assert_allclose(urdf_model.effortLimit, robot.effort_limits, rtol=0, atol=1e-15)


def test_urdf_dynamics_match_with_the_default_gravity(robot, urdf_model, rng):
    data = urdf_model.createData()
    for q, dq in random_states(robot, rng, 30):
        M = pin.crba(urdf_model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, robot.mass_matrix(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(pin.nonLinearEffects(urdf_model, data, q, dq), robot.bias(q, dq), rtol=0, atol=1e-10)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(urdf_model, data, q), robot.gravity(q), rtol=0, atol=1e-10
        )


def test_urdf_end_effector_relative_to_base_is_our_forward_kinematics(robot, urdf_model, R_world_base, rng):
    data = urdf_model.createData()
    ee = urdf_model.getFrameId("end_effector")
    for q in [random_q(robot, rng) for _ in range(30)]:
        pin.framesForwardKinematics(urdf_model, data, q)
        base_ee = _frame_pose(urdf_model, data, "base").actInv(data.oMf[ee])
        np.testing.assert_allclose(base_ee.translation, robot.forward_kinematics(q), rtol=0, atol=1e-12)
        J = pin.computeFrameJacobian(urdf_model, data, q, ee, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(J, R_world_base @ robot.jacobian(q), rtol=0, atol=1e-10)  # world axes


def test_urdf_world_z_points_up(robot, urdf_model):
    data = urdf_model.createData()
    pin.framesForwardKinematics(urdf_model, data, np.zeros(7))
    world_base = _frame_pose(urdf_model, data, "base")
    np.testing.assert_allclose(world_base.rotation @ robot.params.gravity, G_UP, rtol=0, atol=1e-12)
    np.testing.assert_allclose(world_base.translation, 0.0, rtol=0, atol=0)
    # q = 0: the arm hangs straight down, the hand below the shoulder
    reach = np.linalg.norm(robot.forward_kinematics(np.zeros(7)))
    assert reach > 0.5
    hand = _frame_pose(urdf_model, data, "end_effector").translation
    np.testing.assert_allclose(hand, [0.0, 0.0, -reach], rtol=0, atol=1e-12)
    # arm raised forward (q2 = 90 deg), elbow flexed: the gravity torque is large and has our sign
    q = np.array([0.0, np.pi / 2, 0.0, np.pi / 4, 0.0, 0.0, 0.0])
    G = pin.computeGeneralizedGravity(urdf_model, data, q)
    assert abs(robot.gravity(q)[1]) > 5.0
    np.testing.assert_allclose(G, robot.gravity(q), rtol=0, atol=1e-10)


def _urdf_note(text):
    notes = re.findall(r"<!--(.*?)-->", text, flags=re.DOTALL)
    assert len(notes) == 1
    return notes[0]


def test_urdf_comment_gives_the_armature_and_gravity(robot):
    text = robot.to_urdf()
    assert text.index("<!--") < text.index("<link")  # near the top
    note = _urdf_note(text)
    assert "URDF has no rotor-inertia (armature) element" in note
    armature = [link.armature for link in robot.params.links]
    listed = [float(re.search(rf"^\s*{re.escape(link.name)}\s+(\S+)\s*$", note, re.MULTILINE).group(1))
              for link in robot.params.links]
    assert listed == armature
    pinocchio_line = re.search(r"model\.armature\[:\] = \[([^]]*)\]", note).group(1)
    assert [float(v) for v in pinocchio_line.split(",")] == armature
    assert float(re.search(r"\|g\| = (\S+) m/s\^2", note).group(1)) == np.linalg.norm(robot.params.gravity)


def test_urdf_comment_follows_the_parameters(robot):
    """The listed armature is the robot's, not constant text."""
    other = robot.with_parameters(robot.params.replace_link(4, armature=0.0375))
    assert re.search(r"forearm_pronation_supination\s+0\.0375\s*$", _urdf_note(other.to_urdf()), re.MULTILINE)


def test_exports_of_a_tilted_gravity_robot_still_match(robot, rng):
    """The world rotation comes from the robot's gravity, not from a constant."""
    tilted = Rotation.from_euler("xy", [0.7, -0.4]).apply([0.0, 0.0, 9.81])
    other = robot.with_parameters(dataclasses.replace(robot.params, gravity=tilted))
    model = _urdf_model(other)
    data = model.createData()
    mj = mujoco.MjModel.from_xml_string(other.to_mjcf(limited=False))
    for q, dq in random_states(robot, rng, 10):
        G = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(G, other.gravity(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(_mj_state(mj, q, dq).qfrc_bias, other.bias(q, dq), rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "R",
    [
        np.eye(3),
        Rotation.from_euler("x", -np.pi / 2).as_matrix(),
        # the wrist joint 6 placement Rx(-pi/2) Rz(-pi/2): pitch = -pi/2, gimbal lock
        Rotation.from_euler("xz", [-np.pi / 2, -np.pi / 2]).as_matrix(),
        Rotation.from_euler("ZYX", [0.4, np.pi / 2, -0.3]).as_matrix(),
        Rotation.from_euler("ZYX", [-1.0, -np.pi / 2, 2.0]).as_matrix(),
        *Rotation.random(20, random_state=1).as_matrix(),
    ],
)
def test_matrix_to_rpy_round_trip(R):
    """URDF rpy means R = Rz(yaw) Ry(pitch) Rx(roll) (fixed axes x, y, z)."""
    roll, pitch, yaw = matrix_to_rpy(R)
    back = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()  # extrinsic x, y, z
    np.testing.assert_allclose(back, R, rtol=0, atol=1e-12)


# -- MJCF through MuJoCo ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mj_model(robot):
    """The rigid body alone, as exosmc's dynamics have it: no limits (the falling rollouts cross them)."""
    return mujoco.MjModel.from_xml_string(robot.to_mjcf(limited=False))


def _mj_state(mj_model, q, dq, ctrl=None):
    data = mujoco.MjData(mj_model)
    data.qpos[:] = q
    data.qvel[:] = dq
    if ctrl is not None:
        data.ctrl[:] = ctrl
    mujoco.mj_forward(mj_model, data)
    return data


def test_mjcf_structure(robot, mj_model):
    m = mj_model
    assert m.nq == m.nv == m.nu == 7
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)] == [
        "base", *(f"link{i}" for i in range(1, 8))
    ]
    assert m.body_parentid[1] == 0 and m.body_mass[1] == 0.0  # base: massless, welded to the world
    assert m.body_jntnum[1] == 0
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)] == [
        link.name for link in robot.params.links
    ]
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "end_effector") == 0
    np.testing.assert_array_equal(m.opt.gravity, G_UP)  # MuJoCo's default direction, our magnitude
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == 1e-3
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    # the rotor inertias, and nothing that our model does not have: no damping, friction, springs, limits
    np.testing.assert_array_equal(m.dof_armature, [link.armature for link in robot.params.links])
    for field in ("dof_damping", "dof_frictionloss", "jnt_stiffness"):
        np.testing.assert_array_equal(getattr(m, field), 0.0, err_msg=field)
    np.testing.assert_array_equal(m.jnt_limited, 0)
    np.testing.assert_array_equal(m.body_mass[2:], [link.mass for link in robot.params.links])
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)


def _comment(text: str) -> str:
    return " ".join(line.strip() for line in text.split("<!--", 1)[1].split("-->", 1)[0].splitlines())


def test_the_urdf_and_the_mjcf_agree_on_the_limits_and_say_what_they_mean(robot, tmp_path):
    """Issue 24, item 13: the MJCF's joints were limited="false" while MuJoCo enforces the URDF's
    limits. By default both are limited in MuJoCo, with the same ranges; each file says what the
    limits are and that exosmc's end stops are the plant part [plant.hard_stops]; --no-limits gives
    the rigid body alone."""
    from_urdf = mujoco.MjModel.from_xml_string(robot.to_urdf())
    from_mjcf = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    lower, upper = robot.joint_limits
    for m in (from_urdf, from_mjcf):
        np.testing.assert_array_equal(m.jnt_limited, 1)
        np.testing.assert_allclose(m.jnt_range, np.column_stack([lower, upper]), rtol=0, atol=1e-12)
    for text in (robot.to_urdf(), robot.to_mjcf(), robot.to_mjcf(limited=False)):
        note = _comment(text)
        assert "Joint limits (rad): each joint's travel" in note and "[plant.hard_stops]" in note, note
    assert "not enforced" in _comment(robot.to_mjcf(limited=False))
    np.testing.assert_array_equal(mujoco.MjModel.from_xml_string(robot.to_mjcf(limited=False)).jnt_limited, 0)


def test_mjcf_dynamics_and_kinematics_match(robot, mj_model, R_world_base, rng):
    m = mj_model
    R = R_world_base
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
    M = np.zeros((m.nv, m.nv))
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    for q, dq in random_states(robot, rng, 30):
        d = _mj_state(m, q, dq)
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.qfrc_bias, robot.bias(q, dq), rtol=0, atol=1e-9)
        # world coordinates, rotated back to the base frame
        np.testing.assert_allclose(R.T @ d.site_xpos[site], robot.forward_kinematics(q), rtol=0, atol=1e-9)
        mujoco.mj_jacSite(m, d, jacp, jacr, site)
        np.testing.assert_allclose(R.T @ jacp, robot.jacobian(q), rtol=0, atol=1e-9)
        # body frames: base is R_world_base, the links are the MDH frames
        np.testing.assert_allclose(d.xmat[1].reshape(3, 3), R, rtol=0, atol=1e-15)
        poses = robot.link_poses(q)
        np.testing.assert_allclose(d.xpos[2:] @ R, poses[1:8, :3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(R.T @ d.xmat[2:].reshape(-1, 3, 3), poses[1:8, :3, :3], rtol=0, atol=1e-9)


def test_mjcf_forward_dynamics_with_motor_torques(robot, mj_model, rng):
    """ctrl = tau (gear 1) gives MuJoCo's qacc = robot.forward_dynamics(q, dq, tau)."""
    for q, dq in random_states(robot, rng, 20):
        tau = rng.uniform(-5.0, 5.0, 7)
        d = _mj_state(mj_model, q, dq, ctrl=tau)
        np.testing.assert_allclose(d.qacc, robot.forward_dynamics(q, dq, tau), rtol=1e-9, atol=1e-9)


def _mujoco_rollout(mj_model, q, dq, duration):
    d = mujoco.MjData(mj_model)
    d.qpos[:] = q
    d.qvel[:] = dq
    d.ctrl[:] = 0.0
    for _ in range(round(duration / mj_model.opt.timestep)):
        mujoco.mj_step(mj_model, d)
    return d.qpos.copy(), d.qvel.copy()


# MuJoCo's RK4 and ours integrate the same ODE with the same classic tableau and the same step, so
# they differ only by round-off in each acceleration (~1e-15), amplified by this chaotic falling
# 7-link chain (wrist speeds reach ~40 rad/s). Measured over six seeds after 0.5 s: <= 5e-14 rad in
# q and <= 1.3e-12 rad/s in dq. Tolerances 1e-9 rad / 1e-8 rad/s leave a >1000x margin, yet a
# 1e-6 relative change of one link mass already moves the 0.5 s state by ~2e-5 rad (tested below).
Q_TOL, DQ_TOL, DURATION = 1e-9, 1e-8, 0.5


@pytest.fixture
def start(robot, rng):
    return random_q(robot, rng), rng.uniform(-1.0, 1.0, 7)


def test_mujoco_rk4_rollout_matches_our_rk4(robot, mj_model, start):
    q0, dq0 = start
    qm, dqm = _mujoco_rollout(mj_model, q0, dq0, DURATION)
    x = rk4(state_derivative(robot), np.concatenate([q0, dq0]), mj_model.opt.timestep,
            round(DURATION / mj_model.opt.timestep))
    assert np.abs(x[7:]).max() > 1.0  # the arm really moved
    np.testing.assert_allclose(qm, x[:7], rtol=0, atol=Q_TOL)
    np.testing.assert_allclose(dqm, x[7:], rtol=0, atol=DQ_TOL)


def test_rollout_comparison_detects_a_tiny_model_change(robot, start):
    """Sensitivity of the comparison above: a 1e-6 relative change of the hand mass fails it."""
    link = robot.params.links[6]
    other = robot.with_parameters(robot.params.replace_link(6, mass=link.mass * (1 + 1e-6)))
    m = mujoco.MjModel.from_xml_string(other.to_mjcf(limited=False))
    q0, dq0 = start
    qm, dqm = _mujoco_rollout(m, q0, dq0, DURATION)
    x = rk4(state_derivative(robot), np.concatenate([q0, dq0]), m.opt.timestep, round(DURATION / m.opt.timestep))
    assert np.abs(qm - x[:7]).max() > 100 * Q_TOL
    assert np.abs(dqm - x[7:]).max() > 100 * DQ_TOL
