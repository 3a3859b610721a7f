"""The strapped wearer: the human arm as its own chain, held by three compliant cuffs (MuJoCo only).

The ``segments`` wearer (:mod:`exosmc.plant.parts.wearer`) merges the arm's segments into the
exoskeleton's links. The ``strapped`` wearer is the arm as a second kinematic chain fixed to the
trunk: shoulder (3 rotations), elbow, forearm rotation, wrist (2), the same de Leva segments, and
the passive stiffness and damping of a relaxed arm's joints. It touches the exoskeleton only
through three cuffs (upper arm on link 3, forearm on link 5, hand on link 7), each a 6-DoF linear
spring-damper in physical units (N/m, N m/rad) between a point of the link and a point of the
segment, computed at every Runge-Kutta stage and applied to both bodies as equal and opposite
wrenches (``xfrc_applied``, so MuJoCo's joint reactions see them).

Geometry. The arm's chain mirrors the robot's modified Denavit-Hartenberg frames, so an aligned arm
has the robot's elbow and wrist axes: its shoulder centre is frame 0's origin plus
``shoulder_offset`` (m, in the base frame), its elbow centre frame 4's origin plus ``elbow_offset``
(m, in link 3's frame), and its segments' lengths follow. Its shoulder is the robot's three
rotations turned by :data:`SHOULDER_TURN`, so that the posture where two of its axes align (the
robot's with the arm hanging) lies outside the task (the arm pointing sideways). Each cuff sits
at its segment's centre of mass (de Leva's fraction of the link's length), its axes the link's (the
arm's long axis: z for the upper arm and forearm, the end-effector offset for the hand). The arm is
strapped in at the run's first state, its upper arm turned as the robot's link 3 and its other
joints at the robot's angles, each cuff tightened where the arm is (unloaded), so that a misaligned
arm's cuffs start at rest and load as the robot moves it.

Cuffs. Defaults from measured upper-arm cuffs (Schiebl et al. 2025, Sensors 25(15):4605, 21
subjects): 2100 N/m along the arm, 4500 N/m across it; 1.7 N m/rad about the arm's axis and 11.3 N
m/rad (the middle of 10-12.6) about the other two. A cuff is soft tissue pressed over its contact
area, so the forearm and hand cuffs are scaled by the segment's radius about its long axis relative
to the upper arm's (de Leva's longitudinal radius of gyration times the segment's length, the
contact area of cuffs of equal width scaling with it): translations and the two transverse
rotations by that ratio c, the rotation about the long axis by c^3 (shear at radius r: area r, lever
arm r^2). Damping: each axis's critical damping 2 sqrt(k m) (the segment's mass, or its moment of
inertia about that axis) times ``cuff_damping_ratio``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exosmc.jit import compile_kernel

from exosmc.model.mdh import mdh_transform
from exosmc.plant.parts.wearer import SEGMENT_LINK, segment_table

#: The cuffs, one a segment, each on the link that carries the segment (``SEGMENT_LINK``).
CUFFS = tuple(SEGMENT_LINK)
#: The arm's joints where loads are reported, and the first human body beyond each.
HUMAN_JOINTS = {"shoulder": 0, "elbow": 3, "wrist": 5}
#: Measured upper-arm cuff (Schiebl et al. 2025): translation across, across, along the arm (N/m);
#: rotation about the two transverse axes and the long axis (N m/rad).
UPPER_ARM_CUFF = {"along": 2100.0, "across": 4500.0, "about_long": 1.7, "about_across": 11.3}
#: Shoulder to wrist: the arm's joints in the robot's order.
HUMAN_JOINT_NAMES = ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "elbow_flexion",
                     "forearm_rotation", "wrist_flexion", "wrist_deviation")
#: RK4 keeps a spring-mass mode of angular frequency w accurate to a few parts in 1e4 and far from
#: its stability bound (w h = 2.8) while w h <= this.
MAX_OMEGA_H = 0.5


def _rotation_vector(E, out):
    """The rotation vector (axis times angle, rad) of the rotation matrix E (3, 3), into out (3,)."""
    trace = E[0, 0] + E[1, 1] + E[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (trace - 1.0)))
    angle = math.acos(c)
    x, y, z = E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]
    s = math.sin(angle)
    if angle < 1e-6:  # 2 sin(angle) ~ 2 angle: the skew part is the vector itself
        f = 0.5
    elif math.pi - angle < 1e-6:
        f = 0.5  # a half turn: cuffs never twist that far (it would be a torn cuff)
    else:
        f = 0.5 * angle / s
    out[0], out[1], out[2] = f * x, f * y, f * z


def _point_velocity(cvel, subtree_com, roots, body, point, w_out, v_out):
    """A body's angular velocity and the linear velocity of its ``point`` (world frame), from
    MuJoCo's com-based ``cvel`` (at the subtree centre of the body's root): v + w x (point - c)."""
    c = subtree_com[roots[body]]
    for i in range(3):
        w_out[i] = cvel[body, i]
    rx, ry, rz = point[0] - c[0], point[1] - c[1], point[2] - c[2]
    v_out[0] = cvel[body, 3] + w_out[1] * rz - w_out[2] * ry
    v_out[1] = cvel[body, 4] + w_out[2] * rx - w_out[0] * rz
    v_out[2] = cvel[body, 5] + w_out[0] * ry - w_out[1] * rx


def cuff_wrenches(site_xpos, site_xmat, xipos, cvel, subtree_com, roots, sites, bodies, rest_offset, rest_rotation,
                  stiffness, damping, wrench, xfrc):
    """Each cuff's 6-DoF spring-damper between the link's point and the arm's.

    For cuff c: the link's site ``sites[c, 0]`` (frame R, point p_r) and the arm's ``sites[c, 1]``
    (p_a), the bodies ``bodies[c]`` (link, arm); deflection d = R^T (p_a - p_r) - rest_offset[c] (m)
    and rotation theta = log(R^T R_a rest_rotation[c]^T) (rad), both in the cuff frame; their rates
    from MuJoCo's body velocities ``cvel`` (:func:`_point_velocity`: the arm's and the link's at
    p_a). The force and moment on the arm, in the cuff frame, -(k d + c d') (N, N m), into
    ``wrench[c]``; added to ``xfrc`` (nbody, 6: force, torque about the body's centre of mass) on the
    arm at p_a, and its reaction on the link at the same point."""
    R = np.empty((3, 3))
    Ra = np.empty((3, 3))
    E = np.empty((3, 3))
    theta = np.empty(3)
    w_a, v_a, w_r, v_r, dv = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for c in range(sites.shape[0]):
        r, a = sites[c, 0], sites[c, 1]
        for i in range(3):
            for j in range(3):
                R[i, j] = site_xmat[r, 3 * i + j]
                Ra[i, j] = site_xmat[a, 3 * i + j]
        gap = site_xpos[a] - site_xpos[r]
        # E = R^T Ra rest^T
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    row = 0.0
                    for l in range(3):
                        row += R[l, i] * Ra[l, m]
                    acc += row * rest_rotation[c, j, m]
                E[i, j] = acc
        _rotation_vector(E, theta)
        p_a = site_xpos[a]
        _point_velocity(cvel, subtree_com, roots, bodies[c, 1], p_a, w_a, v_a)
        _point_velocity(cvel, subtree_com, roots, bodies[c, 0], p_a, w_r, v_r)  # the link's, at the arm's point
        for i in range(3):
            dv[i] = v_a[i] - v_r[i]
        force_world = np.zeros(3)
        moment_world = np.zeros(3)
        for i in range(3):  # cuff frame
            deflection = R[0, i] * gap[0] + R[1, i] * gap[1] + R[2, i] * gap[2] - rest_offset[c, i]
            rate = R[0, i] * dv[0] + R[1, i] * dv[1] + R[2, i] * dv[2]
            spin = R[0, i] * (w_a[0] - w_r[0]) + R[1, i] * (w_a[1] - w_r[1]) + R[2, i] * (w_a[2] - w_r[2])
            f = -(stiffness[c, i] * deflection + damping[c, i] * rate)
            m = -(stiffness[c, 3 + i] * theta[i] + damping[c, 3 + i] * spin)
            wrench[c, i], wrench[c, 3 + i] = f, m
            for j in range(3):
                force_world[j] += R[j, i] * f
                moment_world[j] += R[j, i] * m
        for side in range(2):
            body = bodies[c, 1 - side]  # the arm, then the link
            sign = 1.0 if side == 0 else -1.0
            lx, ly, lz = p_a[0] - xipos[body, 0], p_a[1] - xipos[body, 1], p_a[2] - xipos[body, 2]
            fx, fy, fz = sign * force_world[0], sign * force_world[1], sign * force_world[2]
            xfrc[body, 0] += fx
            xfrc[body, 1] += fy
            xfrc[body, 2] += fz
            xfrc[body, 3] += sign * moment_world[0] + ly * fz - lz * fy
            xfrc[body, 4] += sign * moment_world[1] + lz * fx - lx * fz
            xfrc[body, 5] += sign * moment_world[2] + lx * fy - ly * fx


def joint_loads(R_world_base, xanchor, subtree_com, cfrc_int, bodies, joints, roots, out):
    """The force (N) and the moment about the joint's centre (N m) each of ``bodies`` receives from
    its parent through its first joint ``joints[i]``, in the base frame, into ``out`` (J, 6), from
    MuJoCo's com-based ``cfrc_int`` (after ``mj_rnePostConstraint``): M_centre = M_c + (c - centre) x F."""
    for j in range(bodies.shape[0]):
        b = bodies[j]
        c, centre = subtree_com[roots[b]], xanchor[joints[j]]
        m, f = cfrc_int[b, :3], cfrc_int[b, 3:]
        rx, ry, rz = c[0] - centre[0], c[1] - centre[1], c[2] - centre[2]
        mx, my, mz = m[0] + ry * f[2] - rz * f[1], m[1] + rz * f[0] - rx * f[2], m[2] + rx * f[1] - ry * f[0]
        for i in range(3):  # base = R^T world
            out[j, i] = R_world_base[0, i] * f[0] + R_world_base[1, i] * f[1] + R_world_base[2, i] * f[2]
            out[j, 3 + i] = R_world_base[0, i] * mx + R_world_base[1, i] * my + R_world_base[2, i] * mz


joint_loads = compile_kernel(joint_loads)
_rotation_vector = compile_kernel(_rotation_vector, inline="always")
_point_velocity = compile_kernel(_point_velocity, inline="always")
cuff_wrenches = compile_kernel(cuff_wrenches)


def _as_slice(indices: np.ndarray):
    """``indices`` as a slice when they are consecutive (cheaper to index with), else as they are."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


#: The arm's shoulder is the robot's three shoulder rotations (R = Rz(h1) Ry(h2) Rz(h3) in the
#: robot's MDH frames, ETS-MARSE's alphas 0, -90, 90 deg) turned by this fixed rotation, Rx(-90 deg):
#: every three-angle shoulder has a posture where two axes align (gimbal lock), the robot's with the
#: arm hanging (h2 = 0), a posture a relaxed arm sags into; turned, the arm's lies with the upper arm
#: pointing sideways (abduction 90 deg), 57 deg or more away from any posture of the task.
SHOULDER_TURN = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def check_shoulder(params) -> None:
    """Refuse a robot whose shoulder is not three rotations about one point with ETS-MARSE's alphas
    (0, -90, 90 deg, no offsets): :func:`shoulder_angles` solves that chain."""
    links = params.links[:3]
    alphas = [link.alpha for link in links]
    if not (np.allclose(alphas, [0.0, -np.pi / 2, np.pi / 2]) and all(link.a == 0.0 for link in links)
            and links[0].d == 0.0 and links[1].d == 0.0 and all(link.theta_offset == 0.0 for link in links)):
        raise ValueError("the strapped wearer's shoulder is built on ETS-MARSE's: three rotations about one point "
                         "(alpha 0, -90, 90 deg, no offsets); this robot's first three joints differ")


def shoulder_angles(R03: np.ndarray) -> np.ndarray:
    """The arm's shoulder angles (3,) rad whose upper arm has the orientation R03 (3, 3) (the robot's
    link 3 in the base frame): SHOULDER_TURN Rz(h1) Ry(h2) Rz(h3) = R03, h2 in (0, pi) away from
    the turned shoulder's lock."""
    from scipy.spatial.transform import Rotation  # 0.4 s to import: only where a strapped arm is built

    return Rotation.from_matrix(SHOULDER_TURN.T @ R03).as_euler("ZYZ")


def _long_axis(name: str, ee_offset: np.ndarray) -> int:
    """Index (0, 1, 2) of the link-frame axis along the segment."""
    if name == "hand":
        return int(np.argmax(np.abs(ee_offset)))
    return 2


@dataclass(frozen=True)
class Cuff:
    """One cuff: where it is and how stiff.

    Attributes
    ----------
    name : str
    link : int
        0-based robot link (and human body) it joins.
    point : (3,) ndarray
        m, in the link's frame (and, aligned, the human body's).
    stiffness : (6,) ndarray
        Along x, y, z of the cuff frame (N/m), then about x, y, z (N m/rad).
    damping : (6,) ndarray
        N s/m, then N m s/rad.
    inertia : (6,) ndarray
        What each axis's spring moves: the segment's mass (kg) thrice, then its moments of inertia
        about the cuff's axes (kg m^2).
    """

    name: str
    link: int
    point: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    inertia: np.ndarray


def cuffs_of(wearer, params, segments) -> list[Cuff]:
    """The three cuffs of ``wearer`` (:class:`~exosmc.plant.parts.wearer.WearerArm`) on the robot
    ``params`` holding its ``segments``, with the stated scaling and damping rule."""
    segments = {s.name: s for s in segments}
    table = segment_table()
    scale_height = wearer.height / table["reference_stature"]
    radius = {name: table[name]["radius_longitudinal"] * table[name]["length"] * scale_height for name in CUFFS}
    out = []
    for name in CUFFS:
        seg = segments[name]
        c = radius[name] / radius["upper_arm"]
        axis = _long_axis(name, params.ee_offset)
        k = np.empty(6)
        k[:3] = UPPER_ARM_CUFF["across"] * c
        k[axis] = UPPER_ARM_CUFF["along"] * c
        k[3:] = UPPER_ARM_CUFF["about_across"] * c
        k[3 + axis] = UPPER_ARM_CUFF["about_long"] * c ** 3
        k *= wearer.cuff_stiffness_scale
        inertia = np.concatenate([np.full(3, seg.mass), np.diag(seg.inertia)])
        moved = np.concatenate([np.maximum(inertia[:3], 1e-6), np.maximum(inertia[3:], 1e-9)])  # an arm of no mass
        d = 2.0 * wearer.cuff_damping_ratio * np.sqrt(k * moved)
        out.append(Cuff(name, seg.link, seg.com.copy(), k, d, inertia))
    return out


def _fmt(values) -> str:
    return " ".join(repr(float(v) + 0.0) for v in np.ravel(values))


def _quat(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat(scalar_first=True)


@dataclass(frozen=True)
class StrappedArm:
    """The strapped wearer of a plant: the human chain's MJCF, the cuffs and the arm's passive joints.

    Build it with :meth:`of`. ``stiffness`` and ``damping`` (7,) are the arm's passive joints (N m/rad,
    N m s/rad), shoulder to wrist.
    """

    wearer: object
    cuffs: tuple
    stiffness: np.ndarray
    damping: np.ndarray
    segments: tuple = ()
    n: int = 7

    @classmethod
    def of(cls, wearer, robot) -> "StrappedArm":
        params = robot.params
        if params.n != 7:
            raise ValueError("the strapped wearer is defined for a 7-joint arm (shoulder 3, elbow, forearm, wrist 2)")
        check_shoulder(params)
        k, c = wearer.passive_joints()
        segments = tuple(wearer.segments(params))
        return cls(wearer, tuple(cuffs_of(wearer, params, segments)), k, c, segments)

    # -- the model ----------------------------------------------------------------------------------

    def add_to_mjcf(self, text: str, robot) -> str:
        """``text`` (the robot's MJCF) with the human chain under ``base`` and a site per cuff on
        each side."""
        params = robot.params
        segments = {s.link: s for s in self.segments}
        shoulder = np.asarray(self.wearer.shoulder_offset, dtype=float)
        elbow = np.asarray(self.wearer.elbow_offset, dtype=float)
        lines, depth = [], 3
        for i, link in enumerate(params.links):
            T = mdh_transform(link.alpha, link.a, link.d, link.theta_offset)
            pos = T[:3, 3].copy()
            if i == 0:  # the shoulder: turned by SHOULDER_TURN, at its centre
                T = np.eye(4)
                T[:3, :3] = SHOULDER_TURN @ mdh_transform(link.alpha, link.a, link.d, link.theta_offset)[:3, :3]
                pos = SHOULDER_TURN @ pos + shoulder
            if i == 3:
                pos = pos + elbow
            pad = "  " * depth
            seg = segments.get(i)
            if seg is not None and seg.mass > 0.0:
                I = seg.inertia
                inertial = (f'{pad}  <inertial pos="{_fmt(seg.com)}" mass="{_fmt(seg.mass)}" '
                            f'fullinertia="{_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')
            else:  # a body between two joints of one anatomical joint: a speck, so MuJoCo accepts its joint
                inertial = f'{pad}  <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-10 1e-10 1e-10"/>'
            lines += [f'{pad}<body name="human{i + 1}" pos="{_fmt(pos)}" quat="{_fmt(_quat(T[:3, :3]))}">',
                      inertial,
                      f'{pad}  <joint name="human_{HUMAN_JOINT_NAMES[i]}" type="hinge" axis="0 0 1" limited="false"/>']
            for cuff in self.cuffs:
                if cuff.link == i:
                    lines.append(f'{pad}  <site name="cuff_{cuff.name}_arm" pos="{_fmt(cuff.point)}"/>')
            depth += 1
        lines += ["  " * d + "</body>" for d in range(depth - 1, 2, -1)]
        # the robot's side of each cuff: a site on its link
        for cuff in self.cuffs:
            marker = f'<body name="link{cuff.link + 1}" '
            end = text.index(">", text.index(marker)) + 1
            text = text[:end] + f'\n      <site name="cuff_{cuff.name}_robot" pos="{_fmt(cuff.point)}"/>' + text[end:]
        # after the exoskeleton's chain, inside ``base``: the exoskeleton's joints stay the first n
        close = text.rindex("</body>", 0, text.index("</worldbody>"))
        close = text.rindex("\n", 0, close) + 1
        return text[:close] + "\n".join(lines) + "\n" + text[close:]

    def substeps_needed(self, dt: float) -> int:
        """RK4 substeps per sample period ``dt`` s that the stiffest cuff needs: its fastest
        spring-mass mode w = sqrt(k / m) (each axis's stiffness on its segment's mass or moment of
        inertia) resolved with w h <= :data:`MAX_OMEGA_H`."""
        omega = 0.0
        for cuff in self.cuffs:
            good = cuff.inertia > 0
            if np.any(good):
                omega = max(omega, float(np.max(np.sqrt(cuff.stiffness[good] / cuff.inertia[good]))))
        return max(1, math.ceil(omega * dt / MAX_OMEGA_H - 1e-9))

    def describe(self) -> dict:
        return {**self.wearer.describe(), "cuffs": {c.name: {"stiffness": c.stiffness.tolist(),
                                                             "damping": c.damping.tolist()} for c in self.cuffs},
                "passive_stiffness": self.stiffness.tolist(), "passive_damping": self.damping.tolist()}

    def session(self, session, samples: int, dt: float, rng=None) -> "StrappedSession":
        """This arm's records and cuffs for one run (``session``: its :class:`~exosmc.plant.mujoco_plant.Session`)."""
        return StrappedSession(self, session, samples, dt, rng)


class StrappedSession:
    """One run's strapped arm: the cuffs' springs at every stage, and the records of every sample.

    Records (each (m, ...), NaN where the run did not reach): ``cuff_wrench`` (m, 3, 6) the force (N)
    and moment (N m) each cuff puts on the arm, in its cuff frame (link axes); ``joint_load`` (m, 3, 6)
    the force (N) and moment (N m) that the shoulder, elbow and wrist pass on to the segment beyond
    them, about the joint's centre, in the base frame; ``arm_q`` (m, 7) the arm's joint angles, rad
    (the shoulder's in its turned sequence).
    """

    def __init__(self, arm: StrappedArm, session, samples: int, dt: float, rng=None):
        import mujoco

        self.arm, self.session, self.mujoco = arm, session, mujoco
        model = session.model
        self.n = arm.n
        name = lambda kind, text: mujoco.mj_name2id(model, kind, text)  # noqa: E731
        self.human_dofs = np.array([model.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, f"human_{j}")]
                                    for j in HUMAN_JOINT_NAMES])
        self.human_qpos = np.array([model.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, f"human_{j}")]
                                    for j in HUMAN_JOINT_NAMES])
        self.human_bodies = np.array([name(mujoco.mjtObj.mjOBJ_BODY, f"human{i + 1}") for i in range(arm.n)])
        self.robot_bodies = np.array([name(mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}") for i in range(arm.n)])
        self.base_body = name(mujoco.mjtObj.mjOBJ_BODY, "base")
        self._load_bodies = np.array([self.human_bodies[i] for i in HUMAN_JOINTS.values()], dtype=np.int64)
        self._load_joints = np.array([model.body_jntadr[b] for b in self._load_bodies], dtype=np.int64)
        cuffs = len(arm.cuffs)
        # per cuff: (the link's site, the arm's site) and (the link, the arm's body)
        self._sites = np.array([(name(mujoco.mjtObj.mjOBJ_SITE, f"cuff_{c.name}_robot"),
                                 name(mujoco.mjtObj.mjOBJ_SITE, f"cuff_{c.name}_arm")) for c in arm.cuffs],
                               dtype=np.int64).reshape(cuffs, 2)
        self._bodies = np.array([(self.robot_bodies[c.link], self.human_bodies[c.link]) for c in arm.cuffs],
                                dtype=np.int64).reshape(cuffs, 2)
        self._stiffness = np.array([c.stiffness for c in arm.cuffs])
        self._damping = np.array([c.damping for c in arm.cuffs])
        # at strapping, per cuff: the arm's point in the cuff frame, and the arm's frame in it
        self._rest_offset = np.zeros((cuffs, 3))
        self._rest_rotation = np.tile(np.eye(3), (cuffs, 1, 1))
        self._roots = np.ascontiguousarray(model.body_rootid, dtype=np.int64)
        # the arm's joints as slices when they are contiguous (they are: one chain, one DoF each)
        self._dofs = _as_slice(self.human_dofs)
        self._qpos = _as_slice(self.human_qpos)
        self.q_rest = np.zeros(arm.n)
        self.started = False
        self.cuff_wrench = np.full((samples, len(arm.cuffs), 6), np.nan)
        self.joint_load = np.full((samples, len(HUMAN_JOINTS), 6), np.nan)
        self.arm_q = np.full((samples, arm.n), np.nan)
        self._wrench = np.zeros((len(arm.cuffs), 6))
        self.load_cells = LoadCells(arm.wearer.cuff_noise, arm.wearer.cuff_bandwidth, dt, (samples, len(arm.cuffs)),
                                    rng)
        self.measured = np.full((samples, len(arm.cuffs), 6), np.nan)
        self._readings = None

    def start(self, x: np.ndarray, v: np.ndarray) -> None:
        """Strap the arm in at the exoskeleton's state x[:n], v[:n]: its upper arm turned as the
        robot's link 3 (:func:`shoulder_angles`), its other joints at the robot's angles, at rest
        (the arm relaxed), each cuff at rest where it closes."""
        n, mujoco, model, data = self.n, self.mujoco, self.session.model, self.session.data
        robot = self.session.plant.robot
        arm = x[:n].copy()
        arm[:3] = shoulder_angles(robot.link_poses(x[:n])[3][:3, :3])
        x[self.human_qpos], v[self.human_dofs] = arm, 0.0
        self.q_rest = arm.copy()
        data.qpos[:], data.qvel[:] = x, v
        mujoco.mj_kinematics(model, data)
        for c, (robot_site, arm_site) in enumerate(self._sites):
            R = data.site_xmat[robot_site].reshape(3, 3)
            self._rest_offset[c] = R.T @ (data.site_xpos[arm_site] - data.site_xpos[robot_site])
            self._rest_rotation[c] = R.T @ data.site_xmat[arm_site].reshape(3, 3)
        self.started = True

    def apply(self, data) -> None:
        """Add each cuff's wrench (on the arm, and its reaction on the link) to ``xfrc_applied`` and
        the arm's passive joint torques to ``qfrc_applied``, at the stage's state (positions and
        velocities computed)."""
        data.xfrc_applied[:] = 0.0
        cuff_wrenches(data.site_xpos, data.site_xmat, data.xipos, data.cvel, data.subtree_com, self._roots,
                      self._sites, self._bodies, self._rest_offset, self._rest_rotation, self._stiffness,
                      self._damping, self._wrench, data.xfrc_applied)
        arm, dofs = self.arm, self._dofs
        bent = data.qpos[self._qpos] - self.q_rest
        data.qfrc_applied[dofs] = -(arm.stiffness * bent + arm.damping * data.qvel[dofs])

    def record(self, k: int, x: np.ndarray, v: np.ndarray) -> None:
        """Sample k's cuff wrenches, the arm's joint loads and angles, at the state x, v (with the
        exoskeleton's torque of the last stage held: the loads need the accelerations)."""
        session, mujoco, model, data = self.session, self.mujoco, self.session.model, self.session.data
        states = session.part_states()  # this evaluation is off the run's path: the parts keep their memory
        session.acceleration(float(data.time), x, v, session.last_tau)
        session.restore(states)
        mujoco.mj_rnePostConstraint(model, data)
        self.cuff_wrench[k] = self._wrench
        self.measured[k] = self.load_cells.read(k, self._wrench)
        if self._readings is not None:
            self._readings[:] = self.measured[k].ravel()
        joint_loads(data.xmat[self.base_body].reshape(3, 3), data.xanchor, data.subtree_com, data.cfrc_int,
                    self._load_bodies, self._load_joints, self._roots, self.joint_load[k])
        self.arm_q[k] = x[self.human_qpos]

    def bind_readings(self, row: np.ndarray) -> None:
        """From now on, each sample's load-cell readings also go into ``row`` (C * 6,), and the last
        one already there."""
        self._readings = row
        last = self.measured[np.isfinite(self.measured[:, 0, 0])]
        row[:] = last[-1].ravel() if len(last) else 0.0

    def records(self) -> dict:
        """The run's records by name (:attr:`exosmc.sim.Result.interaction`)."""
        out = {}
        for c, cuff in enumerate(self.arm.cuffs):
            out[f"cuff_{cuff.name}"] = self.cuff_wrench[:, c]
            out[f"cuff_{cuff.name}_measured"] = self.measured[:, c]
        for j, joint in enumerate(HUMAN_JOINTS):
            out[f"load_{joint}"] = self.joint_load[:, j]
        out["arm_q"] = self.arm_q
        return out


#: Moment noise of a load cell per newton of force noise, m (a cuff's lever arm, 5 cm).
LOAD_CELL_LEVER = 0.05
#: Seed of the load cells' noise when the run has no generator of its own.
LOAD_CELL_SEED = 2021


class LoadCells:
    """The cuffs' six-axis load cells: exact by default; with ``noise`` (N, standard deviation; the
    moments' is noise times :data:`LOAD_CELL_LEVER`) white Gaussian noise drawn once for the run,
    and with ``bandwidth`` (Hz, > 0) a first-order low-pass filter discretised at the sample period
    (y_k = y_k-1 + a (x_k - y_k-1), a = 1 - exp(-2 pi f dt), y_0 = x_0)."""

    def __init__(self, noise: float, bandwidth: float, dt: float, shape: tuple, rng=None):
        self.noise = None
        if noise > 0.0:
            rng = np.random.default_rng(LOAD_CELL_SEED) if rng is None else rng
            scale = np.concatenate([np.full(3, noise), np.full(3, noise * LOAD_CELL_LEVER)])
            self.noise = rng.standard_normal((*shape, 6)) * scale
        self.a = 1.0 - math.exp(-2.0 * math.pi * bandwidth * dt) if bandwidth > 0.0 else 1.0
        self.y = None

    def read(self, k: int, wrench: np.ndarray) -> np.ndarray:
        """The reading at sample k of the true ``wrench`` (C, 6)."""
        self.y = wrench.copy() if self.y is None or self.a == 1.0 else self.y + self.a * (wrench - self.y)
        return self.y if self.noise is None else self.y + self.noise[k]
