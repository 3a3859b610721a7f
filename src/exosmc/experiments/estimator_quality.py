"""The lag and noise of each velocity estimate on the task: ``python -m exosmc.experiments.estimator_quality``.

The task's reference motion q_d(t) (the arm as a perfect tracker would move it) goes through the
``device`` scenario's encoders (200 000 counts a turn, 1e-5 rad of noise, seeded) and each velocity
estimate (:mod:`exosmc.sim.estimators`, the difference through its low-pass), by the sensor slot's
own kernel, open loop. Against the true dq_d:

- lag: the one delay tau (s), common to the joints, that minimises the RMS of
  dq_est(t) - dq_d(t - tau) over the task after its first 0.5 s (searched to 0.05 ms up to 30 ms,
  dq_d(t - tau) from the task's own splines);
- noise: that RMS at the best tau (rad/s, over every joint and sample): what is left once the lag is
  taken out;
- error: the RMS of dq_est - dq_d itself (tau = 0), what the controller gets.

In the closed loop the arm also chatters, and an estimate's lag there costs what these figures
cannot show; the campaigns in the README measure that.
"""

from __future__ import annotations

import sys
import tomllib

import numpy as np

from exosmc.experiments.config import Config, build
from exosmc.sim.slots import RunFacts

#: The estimates shown, as [sensors] options over the device scenario's.
ESTIMATES = {
    "difference, 50 Hz low-pass (the device's)": {},
    "levant, order 2 (margin 1e4)": {"velocity": "levant"},
    "levant, order 1 (margin 100)": {"velocity": "levant", "levant_order": 1, "levant_margin": 100.0},
    "kalman (margin 1000)": {"velocity": "kalman"},
    "high-gain (eps 1 ms)": {"velocity": "high-gain"},
}
SETTLE = 0.5
#: The delays searched, s: every 0.5 ms up to 30 ms, then every 0.05 ms around the best.
MAX_LAG, LAG_STEP = 0.030, 5e-5


def _setup(options: dict):
    table = "\n".join(f"{key} = {value!r}".replace("'", '"') for key, value in options.items())
    return build(Config.from_dict(tomllib.loads(f'[plant]\nscenario = "device"\n[sensors]\n{table}\n')))


def estimate(options: dict, seed: int = 2023):
    """(t (m,), dq_est (m, n), the task) of the device's encoders with ``options`` on the reference."""
    setup = _setup(options)
    task, dt, n = setup.task, setup.sim.dt, setup.robot.n
    t = np.arange(int(round(task.duration / dt)) + 1) * dt
    q_d, dq_d, ddq_d = task.reference(t)
    facts = RunFacts(n=n, samples=len(t), dt=dt, substeps=1, rng=np.random.default_rng(seed),
                     reference=(q_d, dq_d, ddq_d))
    kernel, params, state = setup.config.sensors.slot(facts)
    q_out, dq_out, out = np.zeros(n), np.zeros(n), np.zeros((len(t), n))
    for k in range(len(t)):
        kernel(params, state, k, t[k], dt, np.ascontiguousarray(q_d[k]), np.ascontiguousarray(dq_d[k]), q_out, dq_out)
        out[k] = dq_out
    return t, out, task


def quality(options: dict, seed: int = 2023) -> dict:
    """lag_s, noise and error (rad/s) of the estimate with ``options`` (see the module docstring)."""
    t, dq_est, task = estimate(options, seed)
    keep = t >= SETTLE
    error = float(np.sqrt(np.mean((dq_est[keep] - task.reference(t[keep])[1]) ** 2)))

    def residual(lag):
        return float(np.sqrt(np.mean((dq_est[keep] - task.reference(t[keep] - lag)[1]) ** 2)))

    coarse = min(np.arange(0.0, MAX_LAG + 1e-12, 10 * LAG_STEP), key=residual)
    fine = np.arange(max(coarse - 10 * LAG_STEP, 0.0), min(coarse + 10 * LAG_STEP, MAX_LAG) + 1e-12, LAG_STEP)
    lag = min(fine, key=residual)
    return {"lag_s": float(lag), "noise": residual(lag), "error": error}


def lines() -> list[str]:
    out = [f"{'estimate':<44}{'lag ms':>8}{'noise rad/s':>13}{'error rad/s':>13}"]
    for label, options in ESTIMATES.items():
        found = quality(options)
        out.append(f"{label:<44}{1e3 * found['lag_s']:>8.2f}{found['noise']:>13.2e}{found['error']:>13.2e}")
    return out


def main(argv=None) -> int:
    print("\n".join(lines()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
