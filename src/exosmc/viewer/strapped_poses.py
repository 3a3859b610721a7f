"""The strapped wearer's chain posed by MuJoCo's kinematics, from a run's recorded angles."""

from __future__ import annotations

import numpy as np

from exosmc.plant.strapped import HUMAN_JOINT_NAMES, StrappedArm
from exosmc.viewer.sampling import held


class StrappedPoses:
    """The human chain of ``wearer`` (a strapped :class:`~exosmc.plant.parts.wearer.WearerArm`) beside
    ``robot``, as the MuJoCo plant builds it (:meth:`StrappedArm.add_to_mjcf`).

    Poses are in MuJoCo's world frame, which is :mod:`exosmc.viewer.scene`'s (the MJCF export's).
    """

    def __init__(self, robot, wearer):
        import mujoco

        self.mujoco = mujoco
        self.arm = StrappedArm.of(wearer, robot)
        self.model = mujoco.MjModel.from_xml_string(self.arm.add_to_mjcf(robot.to_mjcf(limited=False), robot))
        self.data = mujoco.MjData(self.model)
        self.n = robot.n
        name = lambda kind, text: mujoco.mj_name2id(self.model, kind, text)  # noqa: E731
        self.robot_qpos = np.array([self.model.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, link.name)]
                                    for link in robot.params.links])
        self.human_qpos = np.array([self.model.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, f"human_{j}")]
                                    for j in HUMAN_JOINT_NAMES])
        self.bodies = [name(mujoco.mjtObj.mjOBJ_BODY, "base")]
        self.bodies += [name(mujoco.mjtObj.mjOBJ_BODY, f"human{i}") for i in range(1, self.n + 1)]

    def _frames(self) -> np.ndarray:
        """(n + 1, 4, 4): the base and human1..n in the world, at the data's posture."""
        T = np.tile(np.eye(4), (len(self.bodies), 1, 1))
        T[:, :3, :3] = self.data.xmat[self.bodies].reshape(-1, 3, 3)
        T[:, :3, 3] = self.data.xpos[self.bodies]
        return T

    def poses_at_rest(self) -> np.ndarray:
        """(n + 1, 4, 4): the chain's frames with every joint at zero (0 the base, i human i)."""
        self.data.qpos[:] = 0.0
        self.mujoco.mj_kinematics(self.model, self.data)
        return self._frames()

    def poses(self, q: np.ndarray, arm_q: np.ndarray, frames) -> np.ndarray:
        """World poses (F, len(frames), 4, 4) of the human frames ``frames`` (1-based) with the
        exoskeleton at ``q`` (F, n) rad and the arm at ``arm_q`` (F, n) rad; a row of ``arm_q``
        that is not finite (a sample the run did not reach) holds the last finite one."""
        out = np.empty((len(q), len(frames), 4, 4))
        for f, (row, arm) in enumerate(zip(q, held(arm_q))):
            self.data.qpos[self.robot_qpos] = row
            self.data.qpos[self.human_qpos] = arm
            self.mujoco.mj_kinematics(self.model, self.data)
            out[f] = self._frames()[list(frames)]
        return out
