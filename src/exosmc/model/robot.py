"""The rigid-body model of a serial robot, built on Pinocchio from its MDH parameters.

A :class:`Robot` wraps an immutable ``pinocchio.Model`` and a private ``pinocchio.Data`` workspace.
Methods are pure functions of their arguments (the workspace is scratch space, never state), but a
single Robot must not be used from two threads at once: use :meth:`Robot.copy` for each thread.

Inverse and forward dynamics and the end-effector position, which the closed loop evaluates at
every step, run on the compiled kernels of :mod:`exosmc.model.rbd_kernels` when numba is installed
(the compiled closed loop calls the same kernels, on :attr:`Robot.tables`); they are held against
Pinocchio to 1e-12 in the tests. Without numba, Pinocchio computes them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from exosmc.checks import joint_vectors
from exosmc.jit import AVAILABLE as COMPILED
from exosmc.model import rbd_kernels
from exosmc.model.mdh import mdh_transform
from exosmc.model.parameters import RobotFileError, RobotParameters, read_robot_file
from exosmc.robots import DEFAULT_ROBOT_FILE

END_EFFECTOR = "end_effector"


def build_pinocchio_model(params: RobotParameters) -> pin.Model:
    """A Pinocchio model with one revolute-z joint per MDH row and an ``end_effector`` frame.

    Joint i is placed in its parent at Rx(alpha) Tx(a) Tz(d) Rz(theta_offset); link i's inertia is
    attached to joint i, centre of mass and inertia expressed in MDH frame i; the actuators'
    reflected rotor inertias are the model's armature (added to D's diagonal by crba, rnea, aba).
    """
    model = pin.Model()
    model.name = params.name
    parent, parent_frame = 0, 0
    for link in params.links:
        placement = pin.SE3(mdh_transform(link.alpha, link.a, link.d, link.theta_offset))
        joint_id = model.addJoint(
            parent,
            pin.JointModelRZ(),
            placement,
            link.name,
            np.array([link.effort]),
            np.array([1e3]),
            np.array([link.lower]),
            np.array([link.upper]),
        )
        model.appendBodyToJoint(
            joint_id, pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia)), pin.SE3.Identity()
        )
        joint_frame = model.addJointFrame(joint_id, parent_frame)
        parent_frame = model.addBodyFrame(f"link{joint_id}", joint_id, pin.SE3.Identity(), joint_frame)
        parent = joint_id
    model.addFrame(
        pin.Frame(
            END_EFFECTOR,
            parent,
            parent_frame,
            pin.SE3(np.eye(3), np.array(params.ee_offset)),
            pin.FrameType.OP_FRAME,
        )
    )
    model.gravity.linear = np.array(params.gravity)
    model.armature = np.array([link.armature for link in params.links])
    return model


class Robot:
    """Kinematics and dynamics of a serial robot: D(q), C(q, dq), G(q), FK and Jacobian.

    Parameters
    ----------
    params : RobotParameters
        The robot's numbers; see :func:`exosmc.load_robot` to read them from a file.

    Notes
    -----
    Equation of motion: D(q) ddq + C(q, dq) dq + G(q) = tau. All joint vectors are (n,) in rad,
    rad/s, rad/s^2 or N m; positions are in the base frame, m.
    """

    def __init__(self, params: RobotParameters):
        self._params = params
        self._model = build_pinocchio_model(params)
        self._data = self._model.createData()
        self._ee_frame = self._model.getFrameId(END_EFFECTOR)
        self._upper_mask = np.triu(np.ones((params.n, params.n), dtype=bool), 1)
        self._tables = rbd_kernels.pack_model(self._model, self._ee_frame)
        self._work = rbd_kernels.workspace(params.n)

    # -- identity ------------------------------------------------------------------------------
    @property
    def params(self) -> RobotParameters:
        """The parameters this robot was built from (immutable)."""
        return self._params

    @property
    def model(self) -> pin.Model:
        """The underlying Pinocchio model. Treat as read-only."""
        return self._model

    @property
    def tables(self) -> np.ndarray:
        """The rigid body packed for the compiled kernels, (n + 1, 26), read-only (see
        :func:`exosmc.model.rbd_kernels.pack_model`)."""
        return self._tables

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._params.n

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), each (n,) rad."""
        return self._params.lower, self._params.upper

    @property
    def effort_limits(self) -> np.ndarray:
        """Actuator torque limits, (n,) N m."""
        return np.array([link.effort for link in self._params.links])

    @property
    def total_mass(self) -> float:
        """Sum of the link masses, kg."""
        return self._params.total_mass

    def copy(self) -> "Robot":
        """A robot with the same parameters and its own workspace (for another thread)."""
        return Robot(self._params)

    def with_parameters(self, params: RobotParameters) -> "Robot":
        """A new robot built from ``params``; this one is unchanged."""
        return Robot(params)

    def __repr__(self) -> str:
        return f"Robot({self._params.name!r}, n={self.n}, mass={self.total_mass:.3g} kg)"

    def _vectors(self, **vectors) -> list[np.ndarray]:
        # Pinocchio checks sizes (with C++ messages) but takes NaN and broadcasts nothing: check
        # here, naming the argument.
        return joint_vectors(self.n, **vectors)

    # -- dynamics ------------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia D(q), (n, n) kg m^2, symmetric positive definite."""
        q, = self._vectors(q=q)
        upper = pin.crba(self._model, self._data, q)
        # crba fills the upper triangle only.
        return np.where(self._upper_mask.T, upper.T, upper)

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq + G(q), (n,) N m."""
        q, dq = self._vectors(q=q, dq=dq)
        return pin.nonLinearEffects(self._model, self._data, q, dq).copy()

    def mass_matrix_and_bias(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(D(q), C(q, dq) dq + G(q)) in one call, as a controller needs them."""
        return self.mass_matrix(q), self.bias(q, dq)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q), (n,) N m."""
        q, = self._vectors(q=q)
        return pin.computeGeneralizedGravity(self._model, self._data, q).copy()

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal matrix C(q, dq), (n, n), with D' - 2C skew-symmetric."""
        q, dq = self._vectors(q=q, dq=dq)
        return pin.computeCoriolisMatrix(self._model, self._data, q, dq).copy()

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """tau = D(q) ddq + C(q, dq) dq + G(q), (n,) N m (recursive Newton-Euler)."""
        return self.rnea_unchecked(*self._vectors(q=q, dq=dq, ddq=ddq))

    def rnea_unchecked(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """:meth:`inverse_dynamics` for arrays the caller has already checked (float64, (n,),
        C-contiguous, finite). Never pass anything else."""
        if not COMPILED:
            return pin.rnea(self._model, self._data, q, dq, ddq).copy()
        tau = np.empty(self.n)
        rbd_kernels.rnea(self._tables, q, dq, ddq, tau, self._work)
        return tau

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ddq = D(q)^-1 (tau - C(q, dq) dq - G(q)), (n,) rad/s^2 (articulated-body algorithm)."""
        return self.forward_dynamics_unchecked(*self._vectors(q=q, dq=dq, tau=tau))

    def forward_dynamics_unchecked(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """:meth:`forward_dynamics` for arrays the caller has already checked (float64, (n,),
        C-contiguous, finite): the plant's Runge-Kutta stages. Never pass anything else."""
        if not COMPILED:
            return pin.aba(self._model, self._data, q, dq, tau).copy()
        ddq = np.empty(self.n)
        rbd_kernels.forward_dynamics(self._tables, q, dq, tau, ddq, self._work)
        return ddq

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """0.5 dq' D(q) dq, J."""
        q, dq = self._vectors(q=q, dq=dq)
        return float(pin.computeKineticEnergy(self._model, self._data, q, dq))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy, J, zero at the base origin."""
        q, = self._vectors(q=q)
        return float(pin.computePotentialEnergy(self._model, self._data, q))

    # -- kinematics ----------------------------------------------------------------------------
    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """End-effector position in the base frame, (3,) m."""
        q, = self._vectors(q=q)
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, self._ee_frame).translation.copy()

    def end_effector_path(self, q: np.ndarray) -> np.ndarray:
        """End-effector positions for joint positions q (m, n) rad, (m, 3) m, base frame."""
        q = np.ascontiguousarray(q, dtype=float).reshape(-1, self.n)
        if not np.all(np.isfinite(q)):
            raise ValueError("q: not finite (NaN or inf)")
        if not COMPILED:
            return np.array([self.forward_kinematics(row) for row in q]).reshape(-1, 3)
        x = np.empty((len(q), 3))
        rbd_kernels.ee_positions(self._tables, q, x, self._work)
        return x

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Translational Jacobian of the end-effector point, base-frame axes, (3, n) m/rad."""
        q, = self._vectors(q=q)
        J = pin.computeFrameJacobian(
            self._model, self._data, q, self._ee_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return J[:3].copy()

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """Poses of the base, MDH frames 1..n and the end effector, (n + 2, 4, 4), for plotting."""
        q, = self._vectors(q=q)
        pin.forwardKinematics(self._model, self._data, q)
        pin.updateFramePlacements(self._model, self._data)
        poses = [np.eye(4)]
        poses += [self._data.oMi[j].homogeneous for j in range(1, self.n + 1)]
        poses.append(self._data.oMf[self._ee_frame].homogeneous)
        return np.array(poses)

    # -- export --------------------------------------------------------------------------------
    def to_urdf(self) -> str:
        """This robot as URDF text (loadable by Pinocchio, ROS, PyBullet and other URDF tools).

        The root link ``world`` has z up: the fixed joint ``world_to_base`` places ``base`` (frame 0)
        with :func:`exosmc.model.export.world_from_base_rotation` of :attr:`params`' gravity, so the
        tools' default gravity (-z of ``world``, 9.81 m/s^2 in Pinocchio) is this robot's. URDF has
        no rotor-inertia element: an XML comment at the top lists each joint's armature (kg m^2),
        which the loading tool must set (``model.armature[:] = [link.armature for link in
        params.links]``). Positions relative to ``base`` are :meth:`forward_kinematics`'s."""
        from exosmc.model.export import robot_to_urdf

        return robot_to_urdf(self._params)

    def to_mjcf(self, limited: bool = True) -> str:
        """This robot as MuJoCo MJCF text, with a site named ``end_effector``.

        A massless, jointless body ``base`` (frame 0) rotated as in :meth:`to_urdf` holds the chain,
        under MuJoCo's default gravity direction with this robot's magnitude (``0 0 -|g|``, m/s^2).
        The joint vector and armature (kg m^2) are ours; the site is at
        ``R_world_base @ forward_kinematics(q)`` in MuJoCo's world frame, m. The joints' ranges are
        enforced (``limited``, as MuJoCo does for :meth:`to_urdf`'s limits) unless ``limited`` is
        False: the rigid body alone, as exosmc's dynamics have it (its end stops are a plant part)."""
        from exosmc.model.export import robot_to_mjcf

        return robot_to_mjcf(self._params, limited=limited)


def load_robot(path: str | Path | None = None) -> Robot:
    """Load a robot from a TOML robot file; the default is ETS-MARSE (estimated parameters).

    Raises
    ------
    exosmc.RobotFileError
        If the file is unreadable or invalid (the message names the offending key), or if Pinocchio
        refuses to build the model from it.
    """
    path = DEFAULT_ROBOT_FILE if path is None else path
    params = read_robot_file(path)
    try:
        return Robot(params)
    except (ValueError, RuntimeError, TypeError, ArithmeticError) as error:
        # our checks passed but the dynamics library refuses the numbers: say so in one line
        first = str(error).strip().splitlines()[-1] if str(error).strip() else type(error).__name__
        raise RobotFileError(f"{Path(str(path)).name}: the dynamics library refuses this robot ({first})") from None
