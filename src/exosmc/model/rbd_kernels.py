"""Rigid-body dynamics of a serial chain of revolute-z joints, as Numba-compilable kernels.

What is computed, for a chain whose joint i (1..n) is placed in joint i-1's frame by a fixed SE3 and
then rotates by q_i about its own z axis (the MDH chain of :func:`exosmc.model.robot.build_pinocchio_model`):

* :func:`rnea` -- inverse dynamics tau = D(q) ddq + C(q, dq) dq + G(q), armature included
  (recursive Newton-Euler in joint frames, in its classical form: angular velocity and
  acceleration and the origins' linear accelerations out, forces back; gravity, as in Pinocchio,
  is a fictitious upward acceleration -g of the base);
* :func:`crba` -- the joint-space inertia D(q) with the armature on its diagonal (composite rigid
  bodies), both triangles filled;
* :func:`forward_dynamics` -- ddq = D(q)^-1 (tau - C(q, dq) dq - G(q)), by crba, an in-place
  Cholesky factorisation D = L L^T and two triangular solves;
* :func:`ee_position`, :func:`ee_positions` -- the end-effector point in the base frame.

They are plain Python functions over float64 NumPy arrays with scalar loops, compiled with
``numba.njit`` when Numba is installed (:mod:`exosmc.jit`); without Numba they run as they are, with
the same results. They are meant to be called from other compiled code (the closed-loop
simulator), so they allocate nothing: every intermediate lives in local scalars or in the caller's
scratch array ``work`` (length :func:`workspace_size`), and every output is written in place.
Each public kernel is one compiled function: its helpers are inlined (see the end of the module).
For n = 7, called from compiled code, rnea takes about 0.3 us, crba 0.45 us, forward_dynamics
0.85 us and ee_position 0.2 us on a 2.1 GHz Xeon; seven sin/cos pairs are 0.1 us of each.

The kernels do not check their arguments (shapes, dtype, finiteness): the caller must. Non-finite
inputs give NaN outputs, compiled and in plain Python (the angles' sines and cosines are
:func:`exosmc.elementary.sine_cosine`: NaN at inf).

Packed model layout
-------------------
:func:`pack_model` turns a ``pinocchio.Model`` into one read-only (n + 1, 26) float64 array:

=======  ==========  ================================================================
row      columns     content
=======  ==========  ================================================================
i < n    0:9         rotation of ``jointPlacements[i + 1]`` (joint i+1 in its parent), row-major
i < n    9:12        its translation, m
i < n    12          link mass, kg
i < n    13:16       centre of mass in the joint frame (``lever``), m
i < n    16:25       rotational inertia about the centre of mass, joint-frame axes, row-major, kg m^2
i < n    25          armature (reflected rotor inertia), kg m^2
n        0:3         gravity (``model.gravity.linear``) in the base frame, m/s^2
n        3:12        end-effector placement rotation (relative to joint n), row-major
n        12:15       end-effector placement translation, m
=======  ==========  ================================================================

Inside a kernel ``n = model.shape[0] - 1``. tests/test_rbd_kernels.py holds every kernel against
Pinocchio (rnea, crba, aba, nonLinearEffects, frame placement) to 1e-12 relative, compiled and as
plain Python.
"""

from __future__ import annotations

import math

import numpy as np

from exosmc.jit import AVAILABLE, compile_kernel
from exosmc.elementary import sine_cosine
from exosmc.simd import WIDTH, get, get2, inverse_root, put

#: Columns of a packed model row.
PACKED_COLUMNS = 26

# Column offsets of a joint row ...
_ROT, _POS, _MASS, _COM, _INERTIA, _ARMATURE = 0, 9, 12, 13, 16, 25
# ... and of the last row.
_GRAVITY, _EE_ROT, _EE_POS = 0, 3, 12


def pack_model(model, ee_frame_id: int) -> np.ndarray:
    """Pack a serial revolute-z Pinocchio model into the array the kernels read.

    Parameters
    ----------
    model : pinocchio.Model
        Joints 1..n, each a ``JointModelRZ`` whose parent is the previous joint.
    ee_frame_id : int
        Id of the end-effector frame, attached to joint n.

    Returns
    -------
    (n + 1, 26) ndarray
        C-contiguous float64, read-only; layout in the module docstring.

    Raises
    ------
    ValueError
        If a joint is not revolute-z, the chain is not serial, or the frame is not on joint n.
    """
    n = int(model.njoints) - 1
    if n < 1:
        raise ValueError("pack_model: the model has no joints")
    for i in range(1, n + 1):
        kind = model.joints[i].shortname()
        if kind != "JointModelRZ":
            raise ValueError(
                f"pack_model: joint {i} ({model.names[i]!r}) is {kind}; the kernels support JointModelRZ only"
            )
        if model.parents[i] != i - 1:
            raise ValueError(
                f"pack_model: not a serial chain: joint {i}'s parent is {model.parents[i]}, expected {i - 1}"
            )
    if not 0 <= ee_frame_id < model.nframes:
        raise ValueError(f"pack_model: no frame with id {ee_frame_id} (the model has {model.nframes})")
    frame = model.frames[ee_frame_id]
    if frame.parentJoint != n:
        raise ValueError(
            f"pack_model: frame {frame.name!r} is on joint {frame.parentJoint}, not on the last joint {n}"
        )

    packed = np.zeros((n + 1, PACKED_COLUMNS))
    armature = np.asarray(model.armature, dtype=float)
    for i in range(1, n + 1):
        row = packed[i - 1]
        placement = model.jointPlacements[i]
        inertia = model.inertias[i]
        # Pinocchio hands out column-major (Eigen) matrices: ravel(order="C") reads them row by row.
        row[_ROT:_ROT + 9] = np.asarray(placement.rotation).ravel(order="C")
        row[_POS:_POS + 3] = placement.translation
        row[_MASS] = inertia.mass
        row[_COM:_COM + 3] = inertia.lever
        row[_INERTIA:_INERTIA + 9] = np.asarray(inertia.inertia).ravel(order="C")
        row[_ARMATURE] = armature[i - 1]
    last = packed[n]
    last[_GRAVITY:_GRAVITY + 3] = model.gravity.linear
    last[_EE_ROT:_EE_ROT + 9] = np.asarray(frame.placement.rotation).ravel(order="C")
    last[_EE_POS:_EE_POS + 3] = frame.placement.translation
    packed.setflags(write=False)
    return packed


# Scratch layout (offsets in units of n): [0, 9n) joint rotations parent_R_i row-major,
# [9n, 15n) body forces (f, torque) per joint, [15n, 16n) bias torques, [16n, 16n + n^2) D(q).
def workspace_size(n: int) -> int:
    """Length of the scratch array the kernels need for an n-joint model (float64 entries)."""
    return n * (16 + n)


def workspace(n: int) -> np.ndarray:
    """A zeroed scratch array for an n-joint model, (workspace_size(n),) float64."""
    return np.zeros(workspace_size(n))


def _joint_rotations(model, q, work):
    """work[9i : 9i + 9] = R_placement(i) Rz(q_i), joint i's axes in its parent's, row-major."""
    n = model.shape[0] - 1
    for i in range(n):
        qi = get(q, i)
        s, c = sine_cosine(qi)
        k = 9 * i
        for r in range(3):
            a = get2(model, i, 3 * r)
            b = get2(model, i, 3 * r + 1)
            # Rz(q) = [[c, -s, 0], [s, c, 0], [0, 0, 1]] mixes the first two columns only.
            put(work, k + 3 * r, a * c + b * s)
            put(work, k + 3 * r + 1, b * c - a * s)
            put(work, k + 3 * r + 2, get2(model, i, 3 * r + 2))


def _force_to_parent(model, work, i, fx, fy, fz, tx, ty, tz):
    """A force (f, t) at joint i's origin, joint-i axes, expressed at joint i-1's origin in its axes:
    f' = R f, t' = R t + p x (R f), with R, p joint i's rotation (``work``) and placement offset."""
    k = 9 * i
    r00, r01, r02 = get(work, k), get(work, k + 1), get(work, k + 2)
    r10, r11, r12 = get(work, k + 3), get(work, k + 4), get(work, k + 5)
    r20, r21, r22 = get(work, k + 6), get(work, k + 7), get(work, k + 8)
    px, py, pz = get2(model, i, _POS), get2(model, i, _POS + 1), get2(model, i, _POS + 2)
    ux = r00 * fx + r01 * fy + r02 * fz
    uy = r10 * fx + r11 * fy + r12 * fz
    uz = r20 * fx + r21 * fy + r22 * fz
    sx = r00 * tx + r01 * ty + r02 * tz + (py * uz - pz * uy)
    sy = r10 * tx + r11 * ty + r12 * tz + (pz * ux - px * uz)
    sz = r20 * tx + r21 * ty + r22 * tz + (px * uy - py * ux)
    return ux, uy, uz, sx, sy, sz


def _rnea_passes(model, dq, ddq, with_ddq, tau_out, tau_base, work):
    """Newton-Euler passes over the rotations in ``work``, torques into tau_out[tau_base:][:n];
    ddq is read only if ``with_ddq``.

    The classical (Luh-Walker-Paul) form of Pinocchio's spatial recursion: the same forces, with
    fewer flops. No linear velocity is needed, only the angular velocity w, the angular
    acceleration b and the classical acceleration a of each frame origin. Gravity enters as an
    upward acceleration -g of the base, as in Pinocchio.
    """
    n = model.shape[0] - 1
    forces = 9 * n
    wx = wy = wz = 0.0
    bx = by = bz = 0.0
    ax = -get2(model, n, _GRAVITY)
    ay = -get2(model, n, _GRAVITY + 1)
    az = -get2(model, n, _GRAVITY + 2)
    # K = [b]x + [w]x [w]x maps a point r of the parent body to its acceleration relative to the
    # origin, b x r + w x (w x r): built once per body, applied to its com and to its child's origin.
    k00 = k01 = k02 = k10 = k11 = k12 = k20 = k21 = k22 = 0.0
    for i in range(n):
        k = 9 * i
        r00, r01, r02 = get(work, k), get(work, k + 1), get(work, k + 2)
        r10, r11, r12 = get(work, k + 3), get(work, k + 4), get(work, k + 5)
        r20, r21, r22 = get(work, k + 6), get(work, k + 7), get(work, k + 8)
        px, py, pz = get2(model, i, _POS), get2(model, i, _POS + 1), get2(model, i, _POS + 2)
        qd = get(dq, i)
        qdd = get(ddq, i) if with_ddq else 0.0

        # acceleration of this joint's origin (a point of the parent), then everything in the
        # joint's axes (R^T)
        ux = ax + (k00 * px + k01 * py + k02 * pz)
        uy = ay + (k10 * px + k11 * py + k12 * pz)
        uz = az + (k20 * px + k21 * py + k22 * pz)
        ax = r00 * ux + r10 * uy + r20 * uz
        ay = r01 * ux + r11 * uy + r21 * uz
        az = r02 * ux + r12 * uy + r22 * uz
        ux, uy, uz = wx, wy, wz
        wx = r00 * ux + r10 * uy + r20 * uz
        wy = r01 * ux + r11 * uy + r21 * uz
        wz = r02 * ux + r12 * uy + r22 * uz
        ux, uy, uz = bx, by, bz
        bx = r00 * ux + r10 * uy + r20 * uz
        by = r01 * ux + r11 * uy + r21 * uz
        bz = r02 * ux + r12 * uy + r22 * uz
        # joint terms: w += dq z, b += w x (dq z) + ddq z (w x z = (wy, -wx, 0) with or without dq z)
        bx += wy * qd
        by -= wx * qd
        bz += qdd
        wz += qd
        xx, yy, zz = wx * wx, wy * wy, wz * wz
        xy, xz, yz = wx * wy, wx * wz, wy * wz
        k00 = -(yy + zz)
        k11 = -(xx + zz)
        k22 = -(xx + yy)
        k01 = xy - bz
        k10 = xy + bz
        k02 = xz + by
        k20 = xz - by
        k12 = yz - bx
        k21 = yz + bx

        # Newton-Euler for the body: F = m a_com, N = J b + w x J w + c x F about the joint origin.
        m = get2(model, i, _MASS)
        cx, cy, cz = get2(model, i, _COM), get2(model, i, _COM + 1), get2(model, i, _COM + 2)
        fx = m * (ax + (k00 * cx + k01 * cy + k02 * cz))
        fy = m * (ay + (k10 * cx + k11 * cy + k12 * cz))
        fz = m * (az + (k20 * cx + k21 * cy + k22 * cz))
        j00, j01, j02 = get2(model, i, _INERTIA), get2(model, i, _INERTIA + 1), get2(model, i, _INERTIA + 2)
        j10, j11, j12 = get2(model, i, _INERTIA + 3), get2(model, i, _INERTIA + 4), get2(model, i, _INERTIA + 5)
        j20, j21, j22 = get2(model, i, _INERTIA + 6), get2(model, i, _INERTIA + 7), get2(model, i, _INERTIA + 8)
        hx = j00 * wx + j01 * wy + j02 * wz
        hy = j10 * wx + j11 * wy + j12 * wz
        hz = j20 * wx + j21 * wy + j22 * wz
        f = forces + 6 * i
        put(work, f, fx)
        put(work, f + 1, fy)
        put(work, f + 2, fz)
        put(work, f + 3, (j00 * bx + j01 * by + j02 * bz) + (wy * hz - wz * hy) + (cy * fz - cz * fy))
        put(work, f + 4, (j10 * bx + j11 * by + j12 * bz) + (wz * hx - wx * hz) + (cz * fx - cx * fz))
        put(work, f + 5, (j20 * bx + j21 * by + j22 * bz) + (wx * hy - wy * hx) + (cx * fy - cy * fx))

    # Backward: the force joint i transmits is its body's plus what its child transmits; a serial
    # chain needs only the running sum, moved to the parent's frame as (R f, R t + p x R f).
    fx = fy = fz = 0.0
    tx = ty = tz = 0.0
    for i in range(n - 1, -1, -1):
        f = forces + 6 * i
        fx += get(work, f)
        fy += get(work, f + 1)
        fz += get(work, f + 2)
        tx += get(work, f + 3)
        ty += get(work, f + 4)
        tz += get(work, f + 5)
        qdd = get(ddq, i) if with_ddq else 0.0
        put(tau_out, tau_base + i, tz + get2(model, i, _ARMATURE) * qdd)
        if i > 0:
            fx, fy, fz, tx, ty, tz = _force_to_parent(model, work, i, fx, fy, fz, tx, ty, tz)


def _crba_passes(model, work):
    """Composite-rigid-body algorithm over the rotations in ``work``; writes all of D(q) into
    work[16n:16n + n^2], row-major."""
    n = model.shape[0] - 1
    d = 16 * n
    # Composite inertia of bodies i..n-1 in frame i as mass m, first moment h = m c and rotational
    # inertia about the frame origin (symmetric: i00 .. i22): in this form, adding a body is a sum.
    m = 0.0
    hx = hy = hz = 0.0
    i00 = i01 = i02 = i11 = i12 = i22 = 0.0
    for i in range(n - 1, -1, -1):
        if i < n - 1:
            # Move the composite of i+1 into frame i (R = R_{i+1}, p = p_{i+1}): h -> R h + m p,
            # I -> R I R^T + (2 (Rh.p) E - Rh p^T - p Rh^T) + m (|p|^2 E - p p^T).
            k = 9 * (i + 1)
            r00, r01, r02 = get(work, k), get(work, k + 1), get(work, k + 2)
            r10, r11, r12 = get(work, k + 3), get(work, k + 4), get(work, k + 5)
            r20, r21, r22 = get(work, k + 6), get(work, k + 7), get(work, k + 8)
            px, py, pz = get2(model, i + 1, _POS), get2(model, i + 1, _POS + 1), get2(model, i + 1, _POS + 2)
            gx = r00 * hx + r01 * hy + r02 * hz
            gy = r10 * hx + r11 * hy + r12 * hz
            gz = r20 * hx + r21 * hy + r22 * hz
            # A = R I
            a00 = r00 * i00 + r01 * i01 + r02 * i02
            a01 = r00 * i01 + r01 * i11 + r02 * i12
            a02 = r00 * i02 + r01 * i12 + r02 * i22
            a10 = r10 * i00 + r11 * i01 + r12 * i02
            a11 = r10 * i01 + r11 * i11 + r12 * i12
            a12 = r10 * i02 + r11 * i12 + r12 * i22
            a20 = r20 * i00 + r21 * i01 + r22 * i02
            a21 = r20 * i01 + r21 * i11 + r22 * i12
            a22 = r20 * i02 + r21 * i12 + r22 * i22
            gp2 = 2.0 * (gx * px + gy * py + gz * pz)
            pp = px * px + py * py + pz * pz
            n00 = a00 * r00 + a01 * r01 + a02 * r02 + gp2 - 2.0 * gx * px + m * (pp - px * px)
            n11 = a10 * r10 + a11 * r11 + a12 * r12 + gp2 - 2.0 * gy * py + m * (pp - py * py)
            n22 = a20 * r20 + a21 * r21 + a22 * r22 + gp2 - 2.0 * gz * pz + m * (pp - pz * pz)
            n01 = a00 * r10 + a01 * r11 + a02 * r12 - (gx * py + px * gy) - m * px * py
            n02 = a00 * r20 + a01 * r21 + a02 * r22 - (gx * pz + px * gz) - m * px * pz
            n12 = a10 * r20 + a11 * r21 + a12 * r22 - (gy * pz + py * gz) - m * py * pz
            i00, i01, i02, i11, i12, i22 = n00, n01, n02, n11, n12, n22
            hx = gx + m * px
            hy = gy + m * py
            hz = gz + m * pz
        # Add body i: parallel-axis shift of its inertia from the centre of mass c to the origin.
        mb = get2(model, i, _MASS)
        cx, cy, cz = get2(model, i, _COM), get2(model, i, _COM + 1), get2(model, i, _COM + 2)
        cc = cx * cx + cy * cy + cz * cz
        m += mb
        hx += mb * cx
        hy += mb * cy
        hz += mb * cz
        i00 += get2(model, i, _INERTIA) + mb * (cc - cx * cx)
        i11 += get2(model, i, _INERTIA + 4) + mb * (cc - cy * cy)
        i22 += get2(model, i, _INERTIA + 8) + mb * (cc - cz * cz)
        # the packed inertia is symmetric up to rounding: average to keep D exactly symmetric
        i01 += 0.5 * (get2(model, i, _INERTIA + 1) + get2(model, i, _INERTIA + 3)) - mb * cx * cy
        i02 += 0.5 * (get2(model, i, _INERTIA + 2) + get2(model, i, _INERTIA + 6)) - mb * cx * cz
        i12 += 0.5 * (get2(model, i, _INERTIA + 5) + get2(model, i, _INERTIA + 7)) - mb * cy * cz

        # Column i: the force F = Ic S_i needed to spin the composite about z_i at unit rate,
        # F = (z x h, I z); D[j, i] = z_j . (torque of F in frame j) for every ancestor j.
        put(work, d + i * (n + 1), i22 + get2(model, i, _ARMATURE))
        fx = -hy
        fy = hx
        fz = 0.0
        tx = i02
        ty = i12
        tz = i22
        for j in range(i, 1, -1):
            fx, fy, fz, tx, ty, tz = _force_to_parent(model, work, j, fx, fy, fz, tx, ty, tz)
            put(work, d + (j - 1) * n + i, tz)
            put(work, d + i * n + j - 1, tz)
        if i > 0:
            # into frame 0 only the z torque is needed (a third of the work of the steps above)
            r00, r01, r02 = get(work, 9), get(work, 10), get(work, 11)
            r10, r11, r12 = get(work, 12), get(work, 13), get(work, 14)
            px, py = get2(model, 1, _POS), get2(model, 1, _POS + 1)
            ux = r00 * fx + r01 * fy + r02 * fz
            uy = r10 * fx + r11 * fy + r12 * fz
            tz = get(work, 15) * tx + get(work, 16) * ty + get(work, 17) * tz + (px * uy - py * ux)
            put(work, d + i, tz)
            put(work, d + i * n, tz)


def _cholesky_solve(work, n, x):
    """Overwrite the lower triangle of D = work[16n:16n + n^2] (row-major) with L, D = L L^T
    (diagonal stored as 1 / L[j, j]), and x (n,) with D^-1 x.

    D must be symmetric positive definite; if it is not (or holds NaN), x becomes NaN rather than
    raising, so that a compiled caller can test the result. The sums run so that the newest term
    comes last: each step then waits on one product only (the factorisation is latency-bound)."""
    d = 16 * n
    for j in range(n):
        rj = d + j * n
        s = get(work, rj + j)
        for k in range(j):
            s -= get(work, rj + k) * get(work, rj + k)
        inv = inverse_root(s)
        # store 1 / L[j, j]: the solves then multiply instead of dividing
        put(work, rj + j, inv)
        for i in range(j + 1, n):
            ri = d + i * n
            s = get(work, ri + j)
            for k in range(j):
                s -= get(work, ri + k) * get(work, rj + k)
            put(work, ri + j, s * inv)
        # forward substitution L y = x, row j, as soon as L's row j is known
        s = get(x, j)
        for k in range(j):
            s -= get(work, rj + k) * get(x, k)
        put(x, j, s * inv)
    # back substitution L^T x = y
    for i in range(n - 1, -1, -1):
        s = get(x, i)
        for k in range(n - 1, i, -1):
            s -= get(work, d + k * n + i) * get(x, k)
        put(x, i, s * get(work, d + i * (n + 1)))


def rnea(model, q, dq, ddq, tau_out, work):
    """Inverse dynamics: tau = D(q) ddq + C(q, dq) dq + G(q), armature included.

    Parameters
    ----------
    model : (n + 1, 26) ndarray
        From :func:`pack_model`.
    q, dq, ddq : (n,) ndarray
        Joint angles rad, velocities rad/s, accelerations rad/s^2.
    tau_out : (n,) ndarray
        Written with the joint torques, N m.
    work : (workspace_size(n),) ndarray
        Scratch space.
    """
    _joint_rotations(model, q, work)
    _rnea_passes(model, dq, ddq, True, tau_out, 0, work)


def crba(model, q, M_out, work):
    """Joint-space inertia D(q) with the armature on its diagonal.

    Parameters
    ----------
    model : (n + 1, 26) ndarray
        From :func:`pack_model`.
    q : (n,) ndarray
        Joint angles, rad.
    M_out : (n, n) ndarray
        Written with D(q), kg m^2, symmetric (both triangles).
    work : (workspace_size(n),) ndarray
        Scratch space.
    """
    _joint_rotations(model, q, work)
    _crba_passes(model, work)
    n = model.shape[0] - 1
    d = 16 * n
    for i in range(n):
        for j in range(n):
            M_out[i, j] = work[d + i * n + j]


def forward_dynamics(model, q, dq, tau, ddq_out, work):
    """Forward dynamics: ddq = D(q)^-1 (tau - C(q, dq) dq - G(q)).

    Parameters
    ----------
    model : (n + 1, 26) ndarray
        From :func:`pack_model`.
    q, dq, tau : (n,) ndarray
        Joint angles rad, velocities rad/s, torques N m.
    ddq_out : (n,) ndarray
        Written with the joint accelerations, rad/s^2 (may be ``tau`` itself).
    work : (workspace_size(n),) ndarray
        Scratch space; holds D(q)'s Cholesky factor afterwards.
    """
    n = model.shape[0] - 1
    # One set of rotations serves both passes: their sines and cosines are a third of rnea's time.
    _joint_rotations(model, q, work)
    # Everything stays in ``work`` by index: a slice or a reshape would be a new array object,
    # with atomic reference counting in compiled code.
    bias = 15 * n
    _rnea_passes(model, dq, dq, False, work, bias, work)  # ddq = 0: the second dq is never read
    _crba_passes(model, work)
    for i in range(n):
        put(ddq_out, i, get(tau, i) - get(work, bias + i))
    _cholesky_solve(work, n, ddq_out)


def ee_position(model, q, x_out, work):
    """End-effector position in the base frame.

    Parameters
    ----------
    model : (n + 1, 26) ndarray
        From :func:`pack_model`.
    q : (n,) ndarray
        Joint angles, rad; or a lane array (n, W) of W configurations (:mod:`exosmc.simd`).
    x_out : (3,) ndarray
        Written with the position, m; (3, W) for lanes.
    work : (workspace_size(n),) ndarray
        Scratch space (unused: kept for a uniform signature).
    """
    n = model.shape[0] - 1
    # Base pose of frame i: oR (row-major o00..o22) and origin (ox, oy, oz), composed joint by joint.
    o00, o01, o02 = 1.0, 0.0, 0.0
    o10, o11, o12 = 0.0, 1.0, 0.0
    o20, o21, o22 = 0.0, 0.0, 1.0
    ox = oy = oz = 0.0
    for i in range(n):
        px, py, pz = model[i, _POS], model[i, _POS + 1], model[i, _POS + 2]
        ox += o00 * px + o01 * py + o02 * pz
        oy += o10 * px + o11 * py + o12 * pz
        oz += o20 * px + o21 * py + o22 * pz
        qi = get(q, i)
        s, c = sine_cosine(qi)
        # R = R_placement Rz(q): only its first two columns depend on q
        r00 = model[i, 0] * c + model[i, 1] * s
        r01 = model[i, 1] * c - model[i, 0] * s
        r02 = model[i, 2]
        r10 = model[i, 3] * c + model[i, 4] * s
        r11 = model[i, 4] * c - model[i, 3] * s
        r12 = model[i, 5]
        r20 = model[i, 6] * c + model[i, 7] * s
        r21 = model[i, 7] * c - model[i, 6] * s
        r22 = model[i, 8]
        n00 = o00 * r00 + o01 * r10 + o02 * r20
        n01 = o00 * r01 + o01 * r11 + o02 * r21
        n02 = o00 * r02 + o01 * r12 + o02 * r22
        n10 = o10 * r00 + o11 * r10 + o12 * r20
        n11 = o10 * r01 + o11 * r11 + o12 * r21
        n12 = o10 * r02 + o11 * r12 + o12 * r22
        n20 = o20 * r00 + o21 * r10 + o22 * r20
        n21 = o20 * r01 + o21 * r11 + o22 * r21
        n22 = o20 * r02 + o21 * r12 + o22 * r22
        o00, o01, o02, o10, o11, o12, o20, o21, o22 = n00, n01, n02, n10, n11, n12, n20, n21, n22
    ex, ey, ez = model[n, _EE_POS], model[n, _EE_POS + 1], model[n, _EE_POS + 2]
    put(x_out, 0, ox + o00 * ex + o01 * ey + o02 * ez)
    put(x_out, 1, oy + o10 * ex + o11 * ey + o12 * ez)
    put(x_out, 2, oz + o20 * ex + o21 * ey + o22 * ez)


def ee_positions(model, Q, X_out, work):
    """End-effector positions for many joint vectors, row by row.

    Rows go through :func:`ee_position` :data:`~exosmc.simd.WIDTH` at a time as lanes (the rows
    left over one by one): each row's bits are those of :func:`ee_position` on it alone.

    Parameters
    ----------
    model : (n + 1, 26) ndarray
        From :func:`pack_model`.
    Q : (m, n) ndarray
        Joint angles, rad, one configuration per row.
    X_out : (m, 3) ndarray
        Written with the positions, m.
    work : (workspace_size(n),) ndarray
        Scratch space.
    """
    m, n = Q.shape
    whole = m - m % WIDTH
    q_lanes = np.empty((n, WIDTH))
    x_lanes = np.empty((3, WIDTH))
    for first in range(0, whole, WIDTH):
        for i in range(n):
            for j in range(WIDTH):
                q_lanes[i, j] = Q[first + j, i]
        ee_position(model, q_lanes, x_lanes, work)
        for j in range(WIDTH):
            for k in range(3):
                X_out[first + j, k] = x_lanes[k, j]
    for r in range(whole, m):
        ee_position(model, Q[r], X_out[r], work)


if AVAILABLE:
    # The helpers first, inlined into the public kernels at Numba's IR level: a compiled call
    # between them costs two atomic reference-count updates per array argument (NRT incref and
    # decref), more than a third of rnea's time; inlined, Numba prunes them.
    _force_to_parent = compile_kernel(_force_to_parent, inline="always")
    _joint_rotations = compile_kernel(_joint_rotations, inline="always")
    _rnea_passes = compile_kernel(_rnea_passes, inline="always")
    _crba_passes = compile_kernel(_crba_passes, inline="always")
    _cholesky_solve = compile_kernel(_cholesky_solve, inline="always")
    rnea = compile_kernel(rnea)
    crba = compile_kernel(crba)
    forward_dynamics = compile_kernel(forward_dynamics)
    ee_position = compile_kernel(ee_position)
    ee_positions = compile_kernel(ee_positions)
