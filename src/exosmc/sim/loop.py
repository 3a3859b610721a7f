"""The sampled-data closed loop: controller at a fixed rate, torque held, plant integrated by RK4."""

from __future__ import annotations

from typing import Callable

import numpy as np

from exosmc.checks import check_range
from exosmc.sim.integrators import rk4_step, rk4_step_forced
from exosmc.sim.result import Result


class SimulationDiverged(RuntimeError):
    """The state or the torque became non-finite or unphysically large.

    Attributes
    ----------
    time : float
        s, when it was detected.
    joints : list of int
        1-based joints at fault.
    partial : Result
        The run up to the last good sample.
    """

    def __init__(self, message: str, time: float, joints: list[int], partial: "Result"):
        super().__init__(message)
        self.time, self.joints, self.partial = time, joints, partial


def simulate(
    plant,
    controller,
    task,
    dt: float = 1e-3,
    substeps: int = 1,
    torque_limit=None,
    *,
    initial_error=None,
    duration: float | None = None,
    max_speed: float = 100.0,
    progress: Callable[[int, int], None] | None = None,
) -> Result:
    """Run ``controller`` on ``plant`` along ``task`` and record everything.

    Parameters
    ----------
    plant : exosmc.plant.Plant
        True dynamics (``plant.acceleration(t, q, dq, tau)``).
    controller : exosmc.control.Controller
        Built on the nominal model; sampled every ``dt``.
    task : exosmc.task.RectangleTask
        Gives ``reference(t)``, ``position(t)`` and ``duration``.
    dt : float
        Controller sampling period, s, in (0, 0.05].
    substeps : int
        RK4 steps per sample (the torque is held across them), in [1, 100].
    torque_limit : None, float or (n,) array
        Actuator saturation, N m; None for none, "robot" for the robot file's efforts.
    initial_error : None or (n,) array
        q(0) - q_d(0), rad; must lie inside the controller's funnel if it has one.
    duration : float or None
        s; default the task's duration.
    max_speed : float
        rad/s; a joint faster than this is taken as divergence.
    progress : callable or None
        Called as progress(done, total) after each sample.

    Returns
    -------
    Result

    Raises
    ------
    SimulationDiverged
        With the time and joints, if the state or torque becomes non-finite or exceeds max_speed.
    ValueError
        For an out-of-range option or an initial error outside the funnel.
    """
    check_range("dt", dt, 0.0, 0.05, low_open=True)
    if not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= 100:
        raise ValueError(f"substeps = {substeps!r} is out of range; allowed: integers in [1, 100]")
    duration = task.duration if duration is None else duration
    check_range("duration", duration, 0.0, 600.0, low_open=True)
    n = plant.n
    steps = int(round(duration / dt))
    t = np.arange(steps + 1) * dt
    q_d, dq_d, ddq_d = task.reference(t)

    q = q_d[0].copy()
    if initial_error is not None:
        e0 = np.broadcast_to(np.asarray(initial_error, dtype=float), (n,))
        if hasattr(controller, "funnel_bound"):
            bound = controller.funnel_bound(0.0)
            if np.any(np.abs(e0) >= bound):
                j = int(np.argmax(np.abs(e0) >= bound)) + 1
                raise ValueError(
                    f"initial_error of joint {j} is {e0[j - 1]:g} rad; it must satisfy "
                    f"|e(0)| < delta phi_0 = {bound[j - 1]:g} rad"
                )
        q = q + e0
    dq = dq_d[0].copy()

    if isinstance(torque_limit, str):
        if torque_limit != "robot":
            raise ValueError("torque_limit: expected None, a number, a list of numbers or 'robot'")
        torque_limit = plant.robot.effort_limits
    limit = None if torque_limit is None else np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,))
    if limit is not None:
        check_range("torque_limit", limit, 0.0, 1e4, low_open=True)

    Q, DQ, TAU = (np.empty((steps + 1, n)) for _ in range(3))
    saturated_samples = np.zeros(n, dtype=int)
    controller.reset()
    signals = None
    h = dt / substeps
    # tau_p is a known function of time: sample it once, vectorised, at every Runge-Kutta stage
    # time, formed with the same floating-point operations as rk4_step forms them, instead of
    # inside each stage. The result equals the plain loop's bit for bit (tested).
    forced = getattr(plant, "forced_acceleration", None)
    stage_tau_p = None
    if forced is not None and hasattr(plant, "external_torques"):
        start = (t[:-1, None] + np.arange(substeps)[None, :] * h).reshape(-1)  # t_k + j h
        stages = np.concatenate([start, start + 0.5 * h, start + h])
        unique, where = np.unique(stages, return_inverse=True)  # a step's end is mostly the next's start
        sampled = plant.external_torques(unique)
        if sampled is not None:
            rows = list(sampled)
            stage_tau_p = [[rows[i] for i in part] for part in np.split(where.reshape(-1), 3)]
    else:
        forced = None

    def partial(upto: int) -> Result:
        return _result(t[:upto], Q[:upto], DQ[:upto], q_d[:upto], dq_d[:upto], ddq_d[:upto], TAU[:upto],
                       {k: v[:upto] for k, v in (signals or {}).items()}, info(upto))

    def info(upto: int) -> dict:
        return {
            "controller": controller.name,
            "gains": {k: v.tolist() for k, v in controller.gains.items()},
            "plant": plant.describe(),
            "dt": dt,
            "substeps": substeps,
            "duration": float(t[upto - 1]) if upto else 0.0,
            "torque_limit": None if limit is None else limit.tolist(),
            "saturated_samples": saturated_samples.tolist(),
            "diagnostics": _plain(controller.diagnostics),
        }

    def _result(*arrays) -> Result:
        tt, qq, dqq, qd, dqd, ddqd, tau, sig, meta = arrays
        x = np.array([plant.robot.forward_kinematics(qi) for qi in qq]).reshape(-1, 3)
        return Result(t=tt, q=qq, dq=dqq, q_d=qd, dq_d=dqd, ddq_d=ddqd, tau=tau, x=x,
                      x_d=np.asarray(task.position(tt)).reshape(-1, 3), diagnostics=sig, info=meta)

    # Python floats and per-sample row views, made once: indexing them in the loop is cheaper.
    times, ref_q, ref_dq, ref_ddq = t.tolist(), list(q_d), list(dq_d), list(ddq_d)
    for k in range(steps + 1):
        tau = controller.torque(times[k], q, dq, ref_q[k], ref_dq[k], ref_ddq[k])
        if not np.isfinite(tau @ tau) and not np.all(np.isfinite(tau)):
            bad = (np.flatnonzero(~np.isfinite(tau)) + 1).tolist()
            raise SimulationDiverged(f"{controller.name} returned a non-finite torque at t = {t[k]:.4f} s, "
                                     f"joint(s) {bad}", float(t[k]), bad, partial(k))
        if limit is not None:
            clipped = np.abs(tau) > limit
            if clipped.any():
                saturated_samples += clipped
                tau = np.clip(tau, -limit, limit)
        Q[k], DQ[k], TAU[k] = q, dq, tau
        current = controller.signals()
        if signals is None:
            signals = {name: np.full((steps + 1, n), np.nan) for name in current}
        for name, value in current.items():
            signals[name][k] = value
        if k == steps:
            break
        if forced is None:
            for j in range(substeps):
                q, dq = rk4_step(plant.acceleration, t[k] + j * h, q, dq, tau, h)
        else:
            for j in range(substeps):
                if stage_tau_p is None:
                    q, dq = rk4_step_forced(forced, q, dq, tau, tau, tau, h)
                else:
                    i = k * substeps + j
                    p_start, p_mid, p_end = stage_tau_p[0][i], stage_tau_p[1][i], stage_tau_p[2][i]
                    q, dq = rk4_step_forced(forced, q, dq, tau + p_start, tau + p_mid, tau + p_end, h)
        # one cheap test per sample; the joints are named only when it fails
        if not (dq @ dq < max_speed**2 and np.isfinite(q @ q)):
            bad = (np.flatnonzero(~(np.isfinite(q) & (np.abs(dq) < max_speed))) + 1).tolist()
        else:
            bad = None
        if bad:
            raise SimulationDiverged(
                f"the state diverged at t = {t[k + 1]:.4f} s: joint(s) {bad} non-finite or faster than "
                f"{max_speed:g} rad/s (controller {controller.name})",
                float(t[k + 1]), bad, partial(k + 1),
            )
        if progress is not None:
            progress(k + 1, steps)
    return partial(steps + 1)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
