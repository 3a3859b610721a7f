"""One closed-loop run: every recorded array, with metrics, export and a plot."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Result:
    """Arrays recorded at each controller sample t_k = k dt, k = 0..m-1.

    Attributes
    ----------
    t : (m,) s
    q, dq : (m, n) rad, rad/s, the true joint state at t_k
    q_d, dq_d, ddq_d : (m, n) rad, rad/s, rad/s^2, the reference
    tau : (m, n) N m, the torque applied over [t_k, t_k + dt) (after any saturation)
    x, x_d : (m, 3) m, end-effector actual and desired positions, base frame
    diagnostics : dict of str to (m, n)
        The controller's internal signals (PPF-FTSMC: ``eps``, ``s``, ``phi``, ``r``;
        conventional SMC: ``sigma``).
    info : dict
        Controller name and gains, plant description, dt, substeps, torque limit, saturation counts
        and the controller's final diagnostics (funnel exits), all plain data.

    Notes
    -----
    ``metrics()`` and ``plot()`` are conveniences that call :mod:`exosmc.metrics` and
    :mod:`exosmc.plots`, which work on this object's arrays.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    ddq_d: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    diagnostics: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def controller(self) -> str:
        """Name of the controller that made this run."""
        return self.info.get("controller", "?")

    @property
    def e(self) -> np.ndarray:
        """Joint tracking error q - q_d, (m, n) rad."""
        return self.q - self.q_d

    @property
    def workspace_error(self) -> np.ndarray:
        """x - x_d, (m, 3) m."""
        return self.x - self.x_d

    def funnel(self) -> np.ndarray | None:
        """delta phi(t_k), (m, n) rad, the prescribed error bound, if the controller has one."""
        if "phi" not in self.diagnostics:
            return None
        delta = np.asarray(self.info["gains"]["delta"])
        return delta * self.diagnostics["phi"]

    def metrics(self, **options) -> dict:
        """Every metric of :func:`exosmc.metrics.compute_metrics` as a plain dict."""
        from exosmc.metrics import compute_metrics  # the metrics layer sits above sim

        return compute_metrics(self, **options)

    def plot(self, path=None):
        """A figure of joint errors, torques and the workspace path; saved if ``path`` is given."""
        from exosmc.plots import plot_result  # the plotting layer sits above sim

        return plot_result(self, path)

    # -- export ----------------------------------------------------------------------------------
    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header and (m, 1 + 4n + 6) table: t, q1..qn, dq1..dqn, q_d1..q_dn, tau1..taun,
        x, y, z, x_d, y_d, z_d."""
        n = self.q.shape[1]
        header = ["t"]
        for prefix in ("q", "dq", "q_d", "tau"):
            header += [f"{prefix}{i}" for i in range(1, n + 1)]
        header += ["x", "y", "z", "x_d", "y_d", "z_d"]
        table = np.column_stack([self.t, self.q, self.dq, self.q_d, self.tau, self.x, self.x_d])
        return header, table

    def save(self, directory) -> Path:
        """Write ``timeseries.csv``, ``metrics.json`` and ``run.json`` (settings) into ``directory``.

        Returns
        -------
        Path
            The directory.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        header, table = self.columns()
        np.savetxt(directory / "timeseries.csv", table, delimiter=",", header=",".join(header), comments="",
                   fmt="%.10g")
        (directory / "metrics.json").write_text(json.dumps(self.metrics(), indent=2) + "\n")
        (directory / "run.json").write_text(json.dumps(self.info, indent=2) + "\n")
        return directory
