"""Position inverse kinematics of a redundant arm: damped least squares with a null-space posture
term and a joint-limit margin, iterated to convergence so that q(x) is a well-defined function."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.model.robot import Robot


class IKError(RuntimeError):
    """Inverse kinematics did not converge, or left the joint limits."""


@dataclass(frozen=True)
class PositionIK:
    """Solve FK(q) = x for q, preferring a posture and keeping away from the joint limits.

    At convergence the task error is below ``tolerance`` and the posture cost
    H(q) = 1/2 |q - posture|^2 + 1/2 limit_weight sum(max(0, margin - distance to limit)^2)
    is stationary on the self-motion manifold (its gradient has no null-space component).

    Parameters
    ----------
    robot : Robot
    posture : (n,) rad
        Preferred posture (the null-space attractor).
    margin : float
        rad; inside this distance from a limit the penalty acts.
    limit_weight : float
        Weight of the limit penalty relative to the posture term.
    damping : float
        m; damped least-squares factor (lambda^2 added to J J'); small, so that the null-space
        projector is nearly exact and the posture step leaks nothing into the task.
    tolerance : float
        m; stop when |x - FK(q)| is below it and the null-space step is below tolerance rad.
    max_iterations : int
    """

    robot: Robot
    posture: np.ndarray
    margin: float = 0.1
    limit_weight: float = 100.0
    damping: float = 1e-6
    tolerance: float = 1e-10
    max_iterations: int = 500

    def cost_gradient(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient of H(q) and its (diagonal) Hessian, each (n,)."""
        lower, upper = self.robot.joint_limits
        near_lower = np.maximum(0.0, self.margin - (q - lower))
        near_upper = np.maximum(0.0, self.margin - (upper - q))
        gradient = (q - self.posture) + self.limit_weight * (near_upper - near_lower)
        hessian = 1.0 + self.limit_weight * ((near_lower > 0) | (near_upper > 0))
        return gradient, hessian

    def solve(self, x: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        """Joint position (n,) rad with FK = x (3,) m, starting from q_seed.

        Raises
        ------
        IKError
            If it does not converge in ``max_iterations``.
        """
        q = np.array(q_seed, dtype=float)
        n = self.robot.n
        eye_task = np.eye(3) * self.damping**2
        gain, previous, polish = 1.0, np.zeros(n), 0
        for _ in range(self.max_iterations):
            error = x - self.robot.forward_kinematics(q)
            J = self.robot.jacobian(q)
            J_pinv = J.T @ np.linalg.inv(J @ J.T + eye_task)
            null = np.eye(n) - J_pinv @ J
            gradient, hessian = self.cost_gradient(q)
            step_null = -null @ (gradient / hessian)  # a Newton step on the diagonal Hessian
            if polish:
                # Two full steps past the tolerance: the solution is then smooth in x to far
                # below it, which the splines' second derivatives (ddq_d) need.
                q += J_pinv @ error + step_null
                polish -= 1
                if polish == 0:
                    return q
                continue
            # Where the null space turns quickly with q (near-aligned wrist axes) the full step
            # flips between two postures; halving the gain whenever the step reverses damps that.
            gain = 0.5 * gain if step_null @ previous < 0.0 else min(1.0, 2.0 * gain)
            previous = step_null
            q += J_pinv @ error + gain * step_null
            # Converged when the task is met and the posture cost is stationary on the
            # self-motion manifold (the un-scaled null-space step vanishes).
            if np.linalg.norm(error) < self.tolerance and np.linalg.norm(step_null) < 1e-9:
                polish = 2
        raise IKError(
            f"inverse kinematics did not converge for x = {np.round(x, 4).tolist()} m "
            f"(residual {np.linalg.norm(x - self.robot.forward_kinematics(q)):.2e} m)"
        )
