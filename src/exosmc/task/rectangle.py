"""The passive rehabilitation task of the paper's Section IV: the end effector goes once around a
rectangle in a plane of the workspace, in 8 s by default.

The hand rests at each corner: each side is a rest-to-rest quintic time law
s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 (zero velocity and acceleration at both ends), with side
durations proportional to side lengths, so the path is C^2 in time and slow at the corners, as a
therapist would move the arm. Joint references come from inverse kinematics (:mod:`exosmc.task.ik`)
at nodes ``node_spacing`` apart, interpolated per side by quintic splines whose first and second
derivatives vanish at the corners; nothing is solved inside the control loop.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import make_interp_spline

from exosmc import libm
from exosmc.interrupts import checkpoint
from exosmc.model.robot import Robot
from exosmc.task import node_cache
from exosmc.task.ik import IKError, PositionIK
from exosmc.task.options import DEFAULT_POSTURE_DEG, TaskOptions


def _unit(v, name) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
        raise ValueError(f"{name}: expected 3 finite numbers, not all zero")
    return v / np.linalg.norm(v)


class RectangleTask:
    """Reference for one lap of a rectangle: x_d(t) in the workspace, q_d, dq_d, ddq_d in joints.

    Parameters
    ----------
    robot : Robot
        Nominal model used for inverse kinematics.
    progress : callable or None
        ``progress(done, total)`` after each inverse-kinematics node (a fine ``node_spacing``
        takes a while).
    **options
        Any field of :class:`exosmc.task.options.TaskOptions` (defaults there):
    width, height : float
        Side lengths along ``u`` and ``v``, m, in (0, 0.5].
    centre : (3,) m or None
        Rectangle centre in the base frame; None: FK of ``posture``.
    u, v : (3,)
        Directions of the width and height sides (v is made orthogonal to u). Default: u to the
        wearer's right (y0), v tilted 27 deg from the vertical toward the front, so the rectangle
        spans all three axes.
    posture : (n,) rad or None
        Preferred posture for the redundancy and the IK seed; None: ``DEFAULT_POSTURE_DEG``.
    duration : float
        s, in (0, 120].
    node_spacing : float
        Time between IK nodes, s, in (0, 0.05].
    joint_margin : float
        rad; IK keeps this far from the limits where it can, and the task is refused if q_d comes
        closer than a tenth of it.

    Raises
    ------
    ValueError
        If an option is out of range, or the rectangle cannot be followed inside the joint limits.
    """

    def __init__(self, robot: Robot, *, progress=None, **options):
        opts = TaskOptions(**options)  # every option checked, defaults in one place
        width, height, duration = opts.width, opts.height, opts.duration
        centre, u, v, posture = opts.centre, opts.u, opts.v, opts.posture
        node_spacing, joint_margin = opts.node_spacing, opts.joint_margin
        self.options = opts
        self.robot = robot
        self.width, self.height, self.duration = float(width), float(height), float(duration)
        posture = np.radians(DEFAULT_POSTURE_DEG) if posture is None else np.asarray(posture, dtype=float)
        if posture.shape != (robot.n,):
            raise ValueError(f"task.posture: expected {robot.n} numbers (rad)")
        lower, upper = robot.joint_limits
        if np.any(posture < lower) or np.any(posture > upper):
            raise ValueError("task.posture: outside the joint limits")
        self.posture = posture
        u = _unit(u, "task.u")
        v = _unit(v, "task.v")
        v = v - (v @ u) * u
        if np.linalg.norm(v) < 1e-6:
            raise ValueError("task.u and task.v must not be parallel")
        self.u, self.v = u, v / np.linalg.norm(v)
        self.centre = robot.forward_kinematics(posture) if centre is None else np.asarray(centre, dtype=float)
        if self.centre.shape != (3,):
            raise ValueError("task.centre: expected 3 numbers (m)")
        half_u, half_v = 0.5 * self.width * self.u, 0.5 * self.height * self.v
        c = self.centre
        #: (5, 3) corners in visiting order, back to the start.
        self.corners = np.array([c - half_u - half_v, c + half_u - half_v, c + half_u + half_v,
                                 c - half_u + half_v, c - half_u - half_v])
        lengths = np.linalg.norm(np.diff(self.corners, axis=0), axis=1)
        #: (5,) times at which the hand is at each corner, s.
        self.corner_times = np.concatenate([[0.0], np.cumsum(lengths) / lengths.sum() * self.duration])
        self._ik = PositionIK(robot, posture, margin=joint_margin)
        self._splines = self._fit_joint_splines(node_spacing, joint_margin, progress)

    # -- workspace path ----------------------------------------------------------------------------
    def _locate(self, t):
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("t: not finite (NaN or inf); the reference is defined for finite times")
        t = np.clip(t, 0.0, self.duration)
        side = np.clip(np.searchsorted(self.corner_times, t, side="right") - 1, 0, 3)
        t0, t1 = self.corner_times[side], self.corner_times[side + 1]
        return t, side, t0, t1 - t0

    def position(self, t) -> np.ndarray:
        """Desired end-effector position x_d(t), (3,) m for scalar t, (m, 3) for an array.

        The path of the last long array of times asked is kept: every run of a batch or a campaign
        asks for the same sample grid (a copy is returned, the same numbers)."""
        last = getattr(self, "_last_path", None)
        if last is not None and np.ndim(t) == 1 and len(t) == len(last[0]) and np.array_equal(t, last[0]):
            return last[1].copy()
        path = self._position(t)
        if np.ndim(t) == 1 and len(t) >= 256:
            self._last_path = (np.array(t, dtype=float), path.copy())  # one tuple: safe between threads
        return path

    def _position(self, t) -> np.ndarray:
        t, side, t0, T = self._locate(t)
        tau = (t - t0) / T
        s = libm.power(tau, 3) * (10 - 15 * tau + 6 * tau**2)  # not tau**3: the same bits on every CPU
        a, b = self.corners[side], self.corners[side + 1]
        return a + np.multiply.outer(s, np.ones(3)) * (b - a) if np.ndim(t) else a + s * (b - a)

    # -- joint references --------------------------------------------------------------------------
    def _fit_joint_splines(self, node_spacing, joint_margin, progress=None):
        bc = ([(1, np.zeros(self.robot.n)), (2, np.zeros(self.robot.n))],) * 2
        sides = [np.linspace(t0, t1, max(8, int(np.ceil((t1 - t0) / node_spacing)) + 1))
                 for t0, t1 in zip(self.corner_times[:-1], self.corner_times[1:])]
        targets = [self.position(nodes) for nodes in sides]
        q_sides = self._solve_nodes(sides, targets, joint_margin, progress)
        return [make_interp_spline(nodes, q_side, k=5, bc_type=bc) for nodes, q_side in zip(sides, q_sides)]

    def _check_side(self, q_side: np.ndarray, joint_margin: float) -> None:
        lower, upper = self.robot.joint_limits
        too_close = (q_side < lower + 0.1 * joint_margin) | (q_side > upper - 0.1 * joint_margin)
        if too_close.any():
            joint = int(np.argwhere(too_close)[0, 1]) + 1
            raise ValueError(f"task: the rectangle drives joint {joint} to its limit; move or shrink it")

    def _solve_nodes(self, sides, targets, joint_margin, progress=None) -> list[np.ndarray]:
        """The joint positions at each side's nodes, (nodes, n) rad a side, each side checked
        against the joint limits: each node's inverse kinematics seeded by the previous node's
        solution; from the on-disk cache (:mod:`exosmc.task.node_cache`) when this robot, task and
        code solved them before."""
        counts = [len(nodes) for nodes in sides]
        total, ik = sum(counts), self._ik
        settings = {f.name: getattr(ik, f.name) for f in dataclasses.fields(ik) if f.name != "robot"}
        name = node_cache.key(self.robot.params, settings, sides, targets)
        q_nodes = node_cache.load(name, (total, self.robot.n))
        if q_nodes is not None:
            q_sides = np.split(q_nodes, np.cumsum(counts)[:-1])
            for q_side in q_sides:
                self._check_side(q_side, joint_margin)
            if progress is not None:
                progress(total, total)
            return q_sides
        q_sides, q_seed, done = [], self.posture.copy(), 0
        for nodes, points in zip(sides, targets):
            q_side = np.empty((len(nodes), self.robot.n))
            for i, (t, x) in enumerate(zip(nodes, points)):
                checkpoint()  # a few ms a node; many with a fine node_spacing
                try:
                    q_seed = ik.solve(x, q_seed)
                except IKError as error:
                    raise ValueError(f"task: rectangle not reachable at t = {t:.3f} s: {error}") from None
                q_side[i] = q_seed
                done += 1
                if progress is not None:
                    progress(done, total)
            self._check_side(q_side, joint_margin)
            q_sides.append(q_side)
        node_cache.store(name, np.concatenate(q_sides))
        return q_sides

    def reference(self, t):
        """(q_d, dq_d, ddq_d) at time t: each (n,) for scalar t, (m, n) for an array; rad, rad/s, rad/s^2.

        Before 0 and after ``duration`` the reference rests at its start and end posture.
        """
        scalar = np.ndim(t) == 0
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        inside = (t_arr >= 0.0) & (t_arr <= self.duration)
        tc, side, _, _ = self._locate(t_arr)
        out = [np.empty((len(t_arr), self.robot.n)) for _ in range(3)]
        for k in range(4):
            mask = side == k
            if mask.any():
                for order in range(3):
                    out[order][mask] = self._splines[k](tc[mask], nu=order)
        for order in (1, 2):
            out[order][~inside] = 0.0
        return tuple(o[0] for o in out) if scalar else tuple(out)
