"""Export a robot's parameters as URDF and MJCF text, for other tools and an independent engine.

Frames
------
Our base frame (MDH frame 0) need not have z up: ETS-MARSE's z0 points down along the hanging arm.
URDF tools (ROS, PyBullet, Pinocchio) and MuJoCo assume gravity along -z of their root frame, so both
exports put frame 0 as a link (URDF) or body (MJCF) named ``base`` under a root ``world`` whose z axis
is up, rotated by :func:`world_from_base_rotation`. Joint vectors are unchanged; positions in
``world`` are ``R_world_base @ p_base``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from exosmc.model.mdh import mdh_transform
from exosmc.model.parameters import RobotParameters

#: Above this |cos| between gravity and x0, x0 is too close to vertical to define "forward": use y0.
_VERTICAL_COS = 0.9


def _fmt(values) -> str:
    # + 0.0 turns -0.0 into 0.0, which reads better and is the same number.
    return " ".join(repr(float(v) + 0.0) for v in np.ravel(values))


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix, gimbal lock included."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-9:  # pitch = +-pi/2: only roll -+ yaw is defined; take yaw = 0
        return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def world_from_base_rotation(gravity) -> np.ndarray:
    """Rotation R_world_base that makes the robot's gravity point along -z of ``world``.

    Parameters
    ----------
    gravity : (3,) array_like
        Gravitational acceleration in the base frame (MDH frame 0), m/s^2.

    Returns
    -------
    (3, 3) ndarray
        R with ``R @ gravity = (0, 0, -|gravity|)``; its rows are the world axes in base coordinates.
        World z is up (-gravity direction); world x is base x0 made horizontal, so that "forward"
        stays forward (base y0 instead when x0 is within ~26 deg of vertical); world y completes a
        right-handed frame. Identity for zero gravity, which defines no "up".

    Notes
    -----
    For ETS-MARSE, gravity = (0, 0, +9.81) (z0 down), R = Rx(pi) = diag(1, -1, -1): world x = x0
    (forward), world y = -y0 (the wearer's left), world z = -z0 (up).
    """
    g = np.asarray(gravity, dtype=float)
    magnitude = np.linalg.norm(g)
    if magnitude == 0.0:
        return np.eye(3)
    up = -g / magnitude
    axis = np.eye(3)[0] if abs(up[0]) <= _VERTICAL_COS else np.eye(3)[1]
    forward = axis - (axis @ up) * up
    forward /= np.linalg.norm(forward)
    return np.vstack([forward, np.cross(up, forward), up]) + 0.0


def _joint_transforms(params: RobotParameters):
    for link in params.links:
        yield link, mdh_transform(link.alpha, link.a, link.d, link.theta_offset)


def _armatures(params: RobotParameters) -> list[float]:
    return [float(link.armature) for link in params.links]


def _frames_note(params: RobotParameters) -> list[str]:
    """Comment lines on the world/base frames and gravity, shared by both exports."""
    R = world_from_base_rotation(params.gravity)
    rows = " / ".join(_fmt(row) for row in R)
    return [
        "Frames: root 'world' has z up; 'base' is the robot's frame 0 (MDH), rotated by",
        f"R_world_base (rows: {rows}). The joint vector is the robot's own.",
        f"Gravity: -z of 'world', |g| = {_fmt(np.linalg.norm(params.gravity))} m/s^2.",
    ]


def _limits_note(limited: bool = True) -> list[str]:
    """What the joints' limits are, in a comment of either file: the same in both (tested)."""
    lines = [
        "Joint limits (rad): each joint's travel, Table I's range. The task keeps the reference inside",
        "it. exosmc's rigid body itself has no limits: its plant's end stops are a plant part of",
        "their own ([plant.hard_stops]: a spring-damper beyond the range, 500 N m/rad and 2 N m s/rad",
        "by default; on in the 'device' scenario), not the dynamics library's limits.",
    ]
    if limited:
        return lines + [
            "A tool that enforces these limits (MuJoCo does, for this file and for the URDF: a soft",
            "limit constraint) has end stops of its own there; it agrees with exosmc's plant only",
            "inside the range, or where [plant.hard_stops] is on and the stops are the tool's.",
        ]
    return lines + ["Here the limits are not enforced (limited=\"false\"): the rigid body alone, as in exosmc."]


def _urdf_note(params: RobotParameters) -> str:
    """The XML comment saying what URDF cannot hold: the armatures, and the gravity to use."""
    width = max(len(link.name) for link in params.links)
    lines = _frames_note(params) + _limits_note() + [
        "Pinocchio's default gravity is (0, 0, -9.81) in 'world'; tools whose default differs must set",
        f"it (PyBullet: setGravity(0, 0, {_fmt(-np.linalg.norm(params.gravity))})).",
        "URDF has no rotor-inertia (armature) element. The loading tool must set the actuators'",
        "reflected rotor inertia (armature, kg m^2, added to the mass matrix diagonal) of each joint:",
        *(f"  {link.name:<{width}}  {_fmt(link.armature)}" for link in params.links),
        f"e.g. Pinocchio: model.armature[:] = [{', '.join(map(repr, _armatures(params)))}]",
    ]
    return "\n".join(["  <!--", *(f"    {line}" for line in lines), "  -->"])


def _urdf_link(index: int, link) -> list[str]:
    I = link.inertia
    return [
        f'  <link name="link{index}">',
        "    <inertial>",
        f'      <origin xyz="{_fmt(link.com)}" rpy="0 0 0"/>',
        f'      <mass value="{_fmt(link.mass)}"/>',
        f'      <inertia ixx="{_fmt(I[0, 0])}" ixy="{_fmt(I[0, 1])}" ixz="{_fmt(I[0, 2])}" '
        f'iyy="{_fmt(I[1, 1])}" iyz="{_fmt(I[1, 2])}" izz="{_fmt(I[2, 2])}"/>',
        "    </inertial>",
        "  </link>",
    ]


def _urdf_joint(name: str, kind: str, parent: str, child: str, T: np.ndarray, body=()) -> list[str]:
    """A URDF joint placed at T (4, 4) in its parent; ``body`` holds extra elements (axis, limit)."""
    return [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f'    <origin xyz="{_fmt(T[:3, 3])}" rpy="{_fmt(matrix_to_rpy(T[:3, :3]))}"/>',
        *body,
        "  </joint>",
    ]


def _transform(R=np.eye(3), p=np.zeros(3)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def robot_to_urdf(params: RobotParameters) -> str:
    """URDF text: root link ``world`` (z up), fixed joint ``world_to_base``, links ``base`` (frame 0),
    ``link1``..``linkN`` and ``end_effector`` (a fixed, massless link).

    Parameters
    ----------
    params : RobotParameters
        The robot.

    Returns
    -------
    str
        The URDF document. ``world_to_base`` carries :func:`world_from_base_rotation`, so a tool's
        default gravity (-z of ``world``) is the robot's direction; an XML comment at the top gives
        |g| (m/s^2) and every joint's armature (kg m^2), which URDF cannot hold and the loading tool
        must set.
    """
    lines = [f'<robot name="{params.name}">', _urdf_note(params), '  <link name="world"/>', '  <link name="base"/>']
    lines += _urdf_joint("world_to_base", "fixed", "world", "base", _transform(world_from_base_rotation(params.gravity)))
    parent = "base"
    for i, (link, T) in enumerate(_joint_transforms(params), start=1):
        limit = (f'    <limit lower="{_fmt(link.lower)}" upper="{_fmt(link.upper)}" '
                 f'effort="{_fmt(link.effort)}" velocity="1000"/>')
        lines += _urdf_link(i, link)
        lines += _urdf_joint(link.name, "revolute", parent, f"link{i}", T, ['    <axis xyz="0 0 1"/>', limit])
        parent = f"link{i}"
    lines += ['  <link name="end_effector"/>']
    lines += _urdf_joint("end_effector_joint", "fixed", parent, "end_effector", _transform(p=params.ee_offset))
    return "\n".join(lines + ["</robot>"]) + "\n"


def _quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) unit quaternion of a rotation matrix."""
    return Rotation.from_matrix(R).as_quat(scalar_first=True)


def robot_to_mjcf(params: RobotParameters, timestep: float = 1e-3, limited: bool = True) -> str:
    """MJCF text with nested bodies, one hinge per joint, contacts off and no passive forces.

    Parameters
    ----------
    params : RobotParameters
        The robot.
    timestep : float
        Integration step, s (integrator RK4).
    limited : bool
        Whether MuJoCo enforces the joints' ranges (``limited="true"``, as it does for the URDF's
        limits: the two files agree); False gives the rigid body alone, as exosmc's dynamics have it
        (its end stops are the plant part ``[plant.hard_stops]``). A comment in the file says so.

    Returns
    -------
    str
        The MJCF document. A massless, jointless body ``base`` (the robot's frame 0), rotated by
        :func:`world_from_base_rotation`, holds the chain, so gravity is MuJoCo's default direction
        ``0 0 -|g|`` (m/s^2). The link bodies are the MDH frames, so MuJoCo's joint vector is ours;
        the site ``end_effector`` is :meth:`exosmc.model.robot.Robot.forward_kinematics`'s point, in
        world coordinates ``R_world_base @ forward_kinematics(q)``. Joints keep their armature (kg m^2).
    """
    R = world_from_base_rotation(params.gravity)
    gravity = [0.0, 0.0, -np.linalg.norm(params.gravity)]
    lines = [
        f'<mujoco model="{params.name}">',
        "  <!--",
        *(f"    {line}" for line in _frames_note(params) + _limits_note(limited)),
        "  -->",
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep!r}" gravity="{_fmt(gravity)}" integrator="RK4">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <worldbody>",
        f'    <body name="base" pos="0 0 0" quat="{_fmt(_quat(R))}">',
    ]
    depth, flag = 3, "true" if limited else "false"
    for i, (link, T) in enumerate(_joint_transforms(params), start=1):
        I = link.inertia
        full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        pad = "  " * depth
        lines += [
            f'{pad}<body name="link{i}" pos="{_fmt(T[:3, 3])}" quat="{_fmt(_quat(T[:3, :3]))}">',
            f'{pad}  <inertial pos="{_fmt(link.com)}" mass="{_fmt(link.mass)}" fullinertia="{_fmt(full)}"/>',
            f'{pad}  <joint name="{link.name}" type="hinge" axis="0 0 1" armature="{_fmt(link.armature)}" range="{_fmt([link.lower, link.upper])}" limited="{flag}"/>',
        ]
        depth += 1
    lines.append("  " * depth + f'<site name="end_effector" pos="{_fmt(params.ee_offset)}"/>')
    lines += ["  " * d + "</body>" for d in range(depth - 1, 1, -1)]
    lines += ["  </worldbody>", "  <actuator>"]
    lines += [f'    <motor name="{link.name}" joint="{link.name}" gear="1"/>' for link in params.links]
    lines += ["  </actuator>", "</mujoco>"]
    return "\n".join(lines) + "\n"
