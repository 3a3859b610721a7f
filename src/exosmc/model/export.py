"""Export a robot's parameters as URDF and MJCF text, for other tools and an independent engine."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from exosmc.model.mdh import mdh_transform
from exosmc.model.parameters import RobotParameters


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix, gimbal lock included."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-9:  # pitch = +-pi/2: only roll -+ yaw is defined; take yaw = 0
        return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def _joint_transforms(params: RobotParameters):
    for link in params.links:
        yield link, mdh_transform(link.alpha, link.a, link.d, link.theta_offset)


def robot_to_urdf(params: RobotParameters) -> str:
    """URDF with links ``base``, ``link1``..``linkN`` and ``end_effector`` (a fixed, massless link).

    URDF has no gravity or armature element; the robot file's gravity and rotor inertias must be
    set in the loading tool.
    """
    lines = [f'<robot name="{params.name}">', '  <link name="base"/>']
    parent = "base"
    for i, (link, T) in enumerate(_joint_transforms(params), start=1):
        rpy = matrix_to_rpy(T[:3, :3])
        I = link.inertia
        lines += [
            f'  <link name="link{i}">',
            "    <inertial>",
            f'      <origin xyz="{_fmt(link.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_fmt(link.mass)}"/>',
            f'      <inertia ixx="{_fmt(I[0, 0])}" ixy="{_fmt(I[0, 1])}" ixz="{_fmt(I[0, 2])}" '
            f'iyy="{_fmt(I[1, 1])}" iyz="{_fmt(I[1, 2])}" izz="{_fmt(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="{link.name}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i}"/>',
            f'    <origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(rpy)}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_fmt(link.lower)}" upper="{_fmt(link.upper)}" effort="{_fmt(link.effort)}" velocity="1000"/>',
            "  </joint>",
        ]
        parent = f"link{i}"
    lines += [
        '  <link name="end_effector"/>',
        '  <joint name="end_effector_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="end_effector"/>',
        f'    <origin xyz="{_fmt(params.ee_offset)}" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def robot_to_mjcf(params: RobotParameters, timestep: float = 1e-3) -> str:
    """MJCF with nested bodies, one hinge per joint, contacts off and no passive forces.

    The body frames are the MDH frames, so MuJoCo's joint vector equals ours, and the site
    ``end_effector`` is the same point as :meth:`exosmc.model.robot.Robot.forward_kinematics`.
    """
    lines = [
        f'<mujoco model="{params.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep!r}" gravity="{_fmt(params.gravity)}" integrator="RK4">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <worldbody>",
    ]
    depth = 2
    for link, T in _joint_transforms(params):
        quat = Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)
        I = link.inertia
        full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        pad = "  " * depth
        lines += [
            f'{pad}<body name="link{depth - 1}" pos="{_fmt(T[:3, 3])}" quat="{_fmt(quat)}">',
            f'{pad}  <inertial pos="{_fmt(link.com)}" mass="{_fmt(link.mass)}" fullinertia="{_fmt(full)}"/>',
            f'{pad}  <joint name="{link.name}" type="hinge" axis="0 0 1" armature="{_fmt(link.armature)}" range="{_fmt([link.lower, link.upper])}" limited="false"/>',
        ]
        depth += 1
    pad = "  " * depth
    lines.append(f'{pad}<site name="end_effector" pos="{_fmt(params.ee_offset)}"/>')
    for d in range(depth - 1, 1, -1):
        lines.append("  " * d + "</body>")
    lines += ["  </worldbody>"]
    lines += ["  <actuator>"]
    for link in params.links:
        lines.append(f'    <motor name="{link.name}" joint="{link.name}" gear="1"/>')
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"
