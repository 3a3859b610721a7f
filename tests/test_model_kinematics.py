"""Forward kinematics, Jacobian and link poses against the product of MDH transforms and by hand."""

from __future__ import annotations

import numpy as np
import pytest

import mdh_oracle as oracle
from conftest import random_q


def test_fk_matches_product_of_mdh_transforms(robot, rng):
    for _ in range(50):
        q = random_q(robot, rng)
        np.testing.assert_allclose(
            robot.forward_kinematics(q), oracle.forward_kinematics(robot.params, q), rtol=0, atol=1e-12
        )


def test_link_poses_match_oracle_frames(robot, rng):
    for _ in range(20):
        q = random_q(robot, rng)
        poses = robot.link_poses(q)
        assert poses.shape == (robot.n + 2, 4, 4)
        np.testing.assert_array_equal(poses[0], np.eye(4))
        for i, T in enumerate(oracle.frame_poses(robot.params, q), start=1):
            np.testing.assert_allclose(poses[i], T, rtol=0, atol=1e-12)
        # end effector: frame n's rotation, translation = FK
        np.testing.assert_allclose(poses[-1][:3, :3], poses[-2][:3, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(poses[-1][:3, 3], robot.forward_kinematics(q), rtol=0, atol=1e-12)


def test_fk_at_zero_is_arm_hanging_straight_down(robot):
    """At q = 0 every alpha rotation cancels pairwise and the arm is one vertical line along z0.

    Frames 1, 3 and 5 are parallel to frame 0 (alpha pairs -pi/2, +pi/2 cancel), so the joint
    offsets d1, d3, d5 add up along z0 (down). Frame 7 at q = 0 is frame 5 rotated by
    Rx(-pi/2) Rz(-pi/2) Rx(-pi/2) (theta6 offset -pi/2): x7 = z0, y7 = -y0, z7 = x0, so the offset
    (ex, ey, ez) in frame 7 lands at (ez, -ey, ex) in frame 0.
    """
    p = robot.params
    d = [link.d for link in p.links]
    ex, ey, ez = p.ee_offset
    # The derivation assumes the file's structure: no a's, alphas as in the spec's DH table.
    assert all(link.a == 0 for link in p.links)
    np.testing.assert_allclose([l.alpha for l in p.links], np.pi / 2 * np.array([0, -1, 1, -1, 1, -1, -1]))
    np.testing.assert_allclose([l.theta_offset for l in p.links], [0, 0, 0, 0, 0, -np.pi / 2, 0])
    assert d[1] == d[3] == d[5] == d[6] == 0

    expected = np.array([ez, -ey, d[0] + d[2] + d[4] + ex])
    np.testing.assert_allclose(robot.forward_kinematics(np.zeros(7)), expected, rtol=0, atol=1e-12)
    # the default file's numbers: 0.26 m upper arm + 0.25 m forearm + 0.08 m hand, straight down
    np.testing.assert_allclose(expected, [0.0, 0.0, 0.59], rtol=0, atol=1e-12)

    poses = robot.link_poses(np.zeros(7))
    R7 = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])  # columns x7, y7, z7 in frame 0
    np.testing.assert_allclose(poses[7][:3, :3], R7, rtol=0, atol=1e-12)
    # elbow (frame 3/4 origin) and wrist (frame 5/6/7 origin) on the z0 axis
    for i, z in [(3, 0.26), (4, 0.26), (5, 0.51), (6, 0.51), (7, 0.51)]:
        np.testing.assert_allclose(poses[i][:3, 3], [0, 0, z], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "joint, angle, expected",
    [
        # q2 = 90 deg raises the straight arm forward (+x0): the whole 0.59 m arm is horizontal
        (1, np.pi / 2, [0.59, 0.0, 0.0]),
        # q4 = 90 deg flexes the elbow: forearm + hand (0.33 m) point forward from the elbow at 0.26 m
        (3, np.pi / 2, [0.33, 0.0, 0.26]),
        # q3, q5 rotate about the vertical arm axis: a straight hanging arm does not move
        (2, 1.0, [0.0, 0.0, 0.59]),
        (4, -1.0, [0.0, 0.0, 0.59]),
        # q6 turns about z6 = +y0 at the wrist (0.51 m): Ry(q6) tips the hand (0.08 m along z0)
        # forward, to 0.08 (sin q6, 0, cos q6)
        (5, 0.5, [0.08 * np.sin(0.5), 0.0, 0.51 + 0.08 * np.cos(0.5)]),
        # q7 turns about z7 = +x0 at the wrist: Rx(q7) e_z = (0, -sin q7, cos q7), hand toward -y0
        (6, 0.3, [0.0, -0.08 * np.sin(0.3), 0.51 + 0.08 * np.cos(0.3)]),
    ],
)
def test_fk_single_joint_motions_by_hand(robot, joint, angle, expected):
    q = np.zeros(7)
    q[joint] = angle
    np.testing.assert_allclose(robot.forward_kinematics(q), expected, rtol=0, atol=1e-12)


def test_fk_raised_arm_swings_outward_with_q1(robot):
    """q2 = 90 deg then q1 = 90 deg: the horizontal arm swings from forward (+x0) to the right (+y0)."""
    q = np.zeros(7)
    q[1] = np.pi / 2
    for q1 in (0.3, np.pi / 2):
        q[0] = q1
        np.testing.assert_allclose(robot.forward_kinematics(q), 0.59 * np.array([np.cos(q1), np.sin(q1), 0]),
                                   rtol=0, atol=1e-12)


def test_fk_preserves_distances_between_joint_centres(robot, rng):
    """Shoulder-elbow = d3 and elbow-wrist = d5 in every posture (rigid links)."""
    for _ in range(20):
        poses = robot.link_poses(random_q(robot, rng))
        assert np.linalg.norm(poses[3][:3, 3] - poses[1][:3, 3]) == pytest.approx(0.26, abs=1e-12)
        assert np.linalg.norm(poses[5][:3, 3] - poses[3][:3, 3]) == pytest.approx(0.25, abs=1e-12)
        assert np.linalg.norm(poses[-1][:3, 3] - poses[5][:3, 3]) == pytest.approx(0.08, abs=1e-12)
        for T in poses:  # rotations are orthonormal, right-handed
            np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), rtol=0, atol=1e-12)
            assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0, abs=1e-12)


def test_jacobian_matches_finite_differences_of_fk(robot, rng):
    # Central differences with h = 1e-6 rad: truncation h^2/6 |FK'''| ~ 1e-13 (|FK'''| < 0.6 m),
    # round-off ~ eps * 0.6 m / h ~ 1e-10. Tolerance 1e-8 m/rad is 100x above both.
    h = 1e-6
    for _ in range(20):
        q = random_q(robot, rng)
        J = robot.jacobian(q)
        assert J.shape == (3, robot.n)
        J_fd = np.column_stack(
            [(robot.forward_kinematics(q + h * e) - robot.forward_kinematics(q - h * e)) / (2 * h)
             for e in np.eye(robot.n)]
        )
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-8)
        # and against the oracle's FK, so the check does not rest on robot.forward_kinematics alone
        J_or = np.column_stack(
            [(oracle.forward_kinematics(robot.params, q + h * e)
              - oracle.forward_kinematics(robot.params, q - h * e)) / (2 * h)
             for e in np.eye(robot.n)]
        )
        np.testing.assert_allclose(J, J_or, rtol=0, atol=1e-8)


def test_jacobian_at_zero_by_hand(robot):
    """At q = 0: joints 1, 3, 5 turn about z0 on the axis through the hand (zero column); joint 2
    (axis +y0 at the shoulder) moves the hand 0.59 m forward per rad; joint 4 (axis +y0 at the elbow)
    0.33 m; joint 6 (axis z6 = +y0 at the wrist) 0.08 m; joint 7 (axis x0) sideways toward -y0."""
    J = robot.jacobian(np.zeros(7))
    expected = np.zeros((3, 7))
    expected[0, 1] = 0.59
    expected[0, 3] = 0.33
    expected[0, 5] = 0.08
    expected[1, 6] = -0.08
    np.testing.assert_allclose(J, expected, rtol=0, atol=1e-12)


def test_joint_limits(robot):
    lower, upper = robot.joint_limits
    assert lower.shape == upper.shape == (7,)
    assert np.all(lower < upper)
