"""The recorder of a closed-loop run: it owns the arrays and makes the :class:`Result`."""

from __future__ import annotations

import numpy as np

from exosmc.sim.result import Result


class Recorder:
    """Arrays for ``m`` samples of an n-joint run, filled sample by sample.

    Parameters
    ----------
    t : (m,) s
    q_d, dq_d, ddq_d : (m, n)
        The reference at every sample.
    """

    def __init__(self, t: np.ndarray, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray):
        m, n = q_d.shape
        self.t, self.q_d, self.dq_d, self.ddq_d = t, q_d, dq_d, ddq_d
        self.q, self.dq, self.tau, self.q_meas, self.dq_meas, self.tau_cmd = (np.empty((m, n)) for _ in range(6))
        self.signals: dict[str, np.ndarray] | None = None

    def record(self, k: int, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, signals: dict | None,
               q_meas: np.ndarray, dq_meas: np.ndarray, tau_cmd: np.ndarray) -> None:
        """Sample k: the true state, the applied torque, the controller's signals, what it measured
        and what it commanded (all copied)."""
        self.q[k], self.dq[k], self.tau[k] = q, dq, tau
        self.q_meas[k], self.dq_meas[k], self.tau_cmd[k] = q_meas, dq_meas, tau_cmd
        if signals:
            if self.signals is None:
                self.signals = {name: np.full(self.q.shape, np.nan) for name in signals}
            for name, value in signals.items():
                self.signals[name][k] = value

    def result(self, upto: int, *, robot, task, info, counters: dict, funnel_bound, status: str,
               message: str = "", stop_time: float | None = None, events=()) -> Result:
        """The first ``upto`` samples as a :class:`Result`; x from the forward kinematics of ``robot``."""
        t, q = self.t[:upto], self.q[:upto]
        x = robot.end_effector_path(q)
        return Result(t=t, q=q, dq=self.dq[:upto], q_d=self.q_d[:upto], dq_d=self.dq_d[:upto],
                      ddq_d=self.ddq_d[:upto], tau=self.tau[:upto], x=x, q_meas=self.q_meas[:upto],
                      dq_meas=self.dq_meas[:upto], tau_cmd=self.tau_cmd[:upto],
                      x_d=np.asarray(task.position(t)).reshape(-1, 3),
                      signals={k: v[:upto] for k, v in (self.signals or {}).items()}, counters=counters,
                      funnel_bound=None if funnel_bound is None else funnel_bound[:upto], info=info,
                      status=status, message=message, stop_time=stop_time, events=list(events))
