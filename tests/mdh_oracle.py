"""Independent plain-numpy reference for the MDH robot model, for the tests.

Written directly from the modified (Craig) DH rows of a robot file, without Pinocchio and without
``exosmc.model.mdh`` or ``exosmc.model.robot``: only the parsed parameters
(:class:`exosmc.model.parameters.RobotParameters`) are read.

* Forward kinematics: the product of the MDH link transforms
  ``T_{i-1,i} = Rx(alpha(i-1)) Tx(a(i-1)) Tz(d(i)) Rz(theta(i))``, built here as a product of
  elementary transforms (deliberately not the closed-form matrix used by the package).
* Inverse dynamics: recursive Newton-Euler, Craig, *Introduction to Robotics*, 3rd ed., eqs.
  (6.45)-(6.53), with gravity applied as an upward acceleration of the base, vdot_0 = -g.
"""

from __future__ import annotations

import numpy as np

Z = np.array([0.0, 0.0, 1.0])


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def link_transform(link, q_i: float) -> np.ndarray:
    """Frame i in frame i-1 for joint angle q_i: Rx(alpha) Tx(a) Tz(d) Rz(q_i + theta_offset)."""
    return rot_x(link.alpha) @ trans(x=link.a) @ trans(z=link.d) @ rot_z(q_i + link.theta_offset)


def frame_poses(params, q) -> list[np.ndarray]:
    """[T_0_1, T_0_2, ..., T_0_n], each (4, 4), frame i in the base frame."""
    T = np.eye(4)
    poses = []
    for link, q_i in zip(params.links, q):
        T = T @ link_transform(link, q_i)
        poses.append(T)
    return poses


def forward_kinematics(params, q) -> np.ndarray:
    """End-effector point (ee_offset in frame n) in the base frame, (3,)."""
    T = frame_poses(params, q)[-1]
    return T[:3, :3] @ params.ee_offset + T[:3, 3]


def rnea(params, q, dq, ddq, gravity=None) -> np.ndarray:
    """Joint torques tau(q, dq, ddq), (n,), by Craig's recursive Newton-Euler algorithm.

    ``gravity`` defaults to the robot file's gravitational acceleration in the base frame.
    """
    g = params.gravity if gravity is None else np.asarray(gravity, dtype=float)
    n = params.n
    # R[i]: rotation of frame i+1 in frame i (i.e. {}^{i}_{i+1}R); P[i]: origin of frame i+1 in frame i.
    R, P = [], []
    for link, q_i in zip(params.links, q):
        T = link_transform(link, q_i)
        R.append(T[:3, :3])
        P.append(T[:3, 3])

    # Outward recursion, frame 0 at rest with upward acceleration -g (gravity).
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = -g
    F, N = [], []
    for i, link in enumerate(params.links):
        Rt = R[i].T  # {}^{i+1}_{i}R
        w_new = Rt @ w + dq[i] * Z                                        # (6.45)
        wd_new = Rt @ wd + np.cross(Rt @ w, dq[i] * Z) + ddq[i] * Z        # (6.46)
        vd_new = Rt @ (np.cross(wd, P[i]) + np.cross(w, np.cross(w, P[i])) + vd)  # (6.47)
        w, wd, vd = w_new, wd_new, vd_new
        c = link.com
        vdc = np.cross(wd, c) + np.cross(w, np.cross(w, c)) + vd           # (6.48)
        F.append(link.mass * vdc)                                          # (6.49)
        I = link.inertia
        N.append(I @ wd + np.cross(w, I @ w))                              # (6.50)

    # Inward recursion, no external force on the last link.
    f = np.zeros(3)
    nm = np.zeros(3)
    tau = np.zeros(n)
    for i in reversed(range(n)):
        link = params.links[i]
        if i + 1 < n:
            Rn, Pn = R[i + 1], P[i + 1]  # frame i+2 in frame i+1 (0-based link i is frame i+1)
        else:
            Rn, Pn = np.eye(3), np.zeros(3)
        f_new = Rn @ f + F[i]                                                      # (6.51)
        n_new = N[i] + Rn @ nm + np.cross(link.com, F[i]) + np.cross(Pn, Rn @ f)   # (6.52)
        f, nm = f_new, n_new
        tau[i] = nm @ Z                                                            # (6.53)
    # The actuators' reflected rotor inertia spins with the joint: tau_i += armature_i ddq_i.
    return tau + np.array([link.armature for link in params.links]) * np.asarray(ddq, dtype=float)


def gravity_torque(params, q) -> np.ndarray:
    """G(q) = tau(q, 0, 0)."""
    zero = np.zeros(params.n)
    return rnea(params, q, zero, zero)


def mass_matrix(params, q) -> np.ndarray:
    """M(q) by columns: M e_i = tau(q, 0, e_i) - G(q)."""
    n = params.n
    G = gravity_torque(params, q)
    M = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        M[:, i] = rnea(params, q, np.zeros(n), e) - G
    return M


def bias(params, q, dq) -> np.ndarray:
    """C(q, dq) dq + G(q) = tau(q, dq, 0)."""
    return rnea(params, q, dq, np.zeros(params.n))


def energies(params, q, dq) -> tuple[float, float]:
    """(kinetic, potential) energy from link velocities and CoM heights, zero potential at base origin.

    Kinetic energy from body velocities computed by the same outward recursion on velocities
    (Craig 5.45, 5.47): T = sum 0.5 m |v_c|^2 + 0.5 w' I w; V = -sum m g' p_c (base frame).
    """
    g = params.gravity
    poses = frame_poses(params, q)
    w = np.zeros(3)
    v = np.zeros(3)
    T_kin = 0.0
    V_pot = 0.0
    for i, link in enumerate(params.links):
        Tl = link_transform(link, q[i])
        Rt, Pi = Tl[:3, :3].T, Tl[:3, 3]
        v = Rt @ (v + np.cross(w, Pi))
        w = Rt @ w + dq[i] * Z
        vc = v + np.cross(w, link.com)
        T_kin += 0.5 * link.mass * vc @ vc + 0.5 * w @ link.inertia @ w + 0.5 * link.armature * dq[i] ** 2
        pc = poses[i][:3, :3] @ link.com + poses[i][:3, 3]
        V_pot -= link.mass * g @ pc
    return float(T_kin), float(V_pot)
