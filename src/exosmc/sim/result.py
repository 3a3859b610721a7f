"""One closed-loop run: every recorded array, its status, typed run information, metrics, export,
read-back and a plot."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exosmc.files import atomic_path, check_complete, clear_marker, mark_complete, write_text

#: Status of a run that went to its end.
OK = "ok"
#: Status of a run stopped by the divergence monitor.
DIVERGED = "diverged"
#: Status of a run stopped by the safety monitor (:data:`exosmc.sim.safety.PROTECTIVE_STOP`).
PROTECTIVE_STOP = "protective-stop"
#: Status of a run whose controller or component raised or returned what it must not.
ERROR = "error"
#: Every status a run can end with.
STATUSES = (OK, DIVERGED, PROTECTIVE_STOP, ERROR)

_ARRAYS = ("t", "q", "dq", "q_d", "dq_d", "ddq_d", "tau", "x", "x_d")
#: Arrays of what the controller saw and commanded (absent from results saved before them).
_MEASURED_ARRAYS = ("q_meas", "dq_meas", "tau_cmd")


def interaction_columns(name: str, width: int) -> list[str]:
    """The timeseries.csv columns of an interaction array: a wrench's fx, fy, fz, mx, my, mz (N, N
    m), the arm's angles arm_q1..7 (rad)."""
    if width == 6 and name != "arm_q":
        return [f"{name}_{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz")]
    return [f"{name}{i}" for i in range(1, width + 1)]


@dataclass(frozen=True)
class RunInfo:
    """What a run was made of, as plain data.

    Attributes
    ----------
    controller : str
        The controller's name.
    gains : dict of str to list
        The gains in use (per joint), as the controller reports them ({} if it reports none).
    plant : dict
        ``plant.describe()``: scenario, true mass and every part.
    dt : float
        Sampling period, s.
    substeps : int
        RK4 steps per sample.
    duration : float
        Asked length of the run, s.
    torque_limit : list or None
        Actuator saturation in force, N m.
    sensor, actuator : dict
        The components' descriptions.
    safety : dict or None
        The safety monitor's limits (None: no monitor).
    faults : list of dict
        The injected faults (kind, joint, start, duration, size).
    loop : str
        "compiled" or "reference": which closed loop ran (their numbers are the same).
    loop_reason : str
        Why the reference loop ran ("" when the compiled one did or it was asked for).
    """

    controller: str
    gains: dict = field(default_factory=dict)
    plant: dict = field(default_factory=dict)
    dt: float = 0.0
    substeps: int = 1
    duration: float = 0.0
    torque_limit: list | None = None
    sensor: dict = field(default_factory=dict)
    actuator: dict = field(default_factory=dict)
    safety: dict | None = None
    faults: list = field(default_factory=list)
    loop: str = "reference"
    loop_reason: str = ""

    def to_dict(self) -> dict:
        """Plain data (for JSON)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "RunInfo":
        """The inverse of :meth:`to_dict` (unknown keys are ignored, for files of later versions)."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def csv_text(header: list[str], table: np.ndarray) -> str:
    """``timeseries.csv``: the header, then each row of ``table`` (m, k) as ``%.10g`` numbers, as
    ``numpy.savetxt`` writes them (the same text, tested) at about 60 % of its time: the rows are
    formatted from Python floats, one format string a row."""
    row = ",".join(["%.10g"] * table.shape[1])
    return ",".join(header) + "\n" + "".join([row % values + "\n" for values in map(tuple, table.tolist())])


@dataclass(frozen=True)
class Result:
    """Arrays recorded at each controller sample t_k = k dt, k = 0..m-1.

    Attributes
    ----------
    t : (m,) s
    q, dq : (m, n) rad, rad/s, the true joint state at t_k
    q_d, dq_d, ddq_d : (m, n) rad, rad/s, rad/s^2, the reference
    tau : (m, n) N m, the torque applied over [t_k, t_k + dt) (after the actuator)
    x, x_d : (m, 3) m, end-effector actual and desired positions, base frame
    q_meas, dq_meas : (m, n) rad, rad/s, what the controller measured (the sensor's output)
    tau_cmd : (m, n) N m, what the controller commanded (before the actuator)
    signals : dict of str to (m, n)
        Per-sample internal signals of the controller (PPF-FTSMC: ``eps``, ``s``, ``phi``, ``r``;
        conventional SMC: ``sigma``).
    counters : dict
        End-of-run counters: the controller's (``funnel_exits``, ``first_exit_time``) and the
        actuator's (``saturated_samples``), plain data.
    funnel_bound : (m, n) rad or None
        delta phi(t_k) of a controller with a funnel.
    info : RunInfo
    status : str
        ``"ok"``, ``"diverged"``, or a monitor's stop reason.
    message : str
        Why it stopped early ("" when ok).
    stop_time : float or None
        s, when a stopped run was stopped (None when ok).
    events : list of dict
        In time order, each fault injected (kind ``"fault <kind>"``, detail its size) and the safety
        monitor's protective stop (kind the condition, detail the value): t s, joint (1-based),
        kind, detail.
    interaction : dict of str to ndarray
        With the strapped wearer (:mod:`exosmc.plant.strapped`), per sample: ``cuff_<name>`` (m,
        6) the force (N) and moment (N m) cuff <name> puts on the arm, in the cuff's frame (the
        link's axes); ``cuff_<name>_measured`` (m, 6) its load cell's reading; ``load_<joint>``
        (m, 6) the force (N) and moment about the joint's centre (N m) that the patient's shoulder,
        elbow or wrist passes on, base frame; ``arm_q`` (m, 7) the arm's joint angles, rad (its
        shoulder's three in its own turned sequence, :data:`exosmc.plant.strapped.SHOULDER_TURN`).
        Empty otherwise.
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
    signals: dict = field(default_factory=dict)
    counters: dict = field(default_factory=dict)
    funnel_bound: np.ndarray | None = None
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    tau_cmd: np.ndarray | None = None
    events: list = field(default_factory=list)
    info: RunInfo = field(default_factory=lambda: RunInfo("?"))
    status: str = OK
    message: str = ""
    stop_time: float | None = None
    interaction: dict = field(default_factory=dict)

    @property
    def controller(self) -> str:
        """Name of the controller that made this run."""
        return self.info.controller

    @property
    def ok(self) -> bool:
        """True when the run went to its end."""
        return self.status == OK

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
        return self.funnel_bound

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
        """Header and (m, 1 + 7n + 6) table: t, q1..qn, dq1..dqn, q_d1..q_dn, tau1..taun (applied
        to the plant), x, y, z, x_d, y_d, z_d, then q_meas1..n, dq_meas1..n (what the controller
        saw) and tau_cmd1..n (what it commanded), when the result has them."""
        n = self.q.shape[1]
        header = ["t"]
        for prefix in ("q", "dq", "q_d", "tau"):
            header += [f"{prefix}{i}" for i in range(1, n + 1)]
        header += ["x", "y", "z", "x_d", "y_d", "z_d"]
        parts = [self.t, self.q, self.dq, self.q_d, self.tau, self.x, self.x_d]
        for name in _MEASURED_ARRAYS:
            if getattr(self, name) is not None:
                header += [f"{name}{i}" for i in range(1, n + 1)]
                parts.append(getattr(self, name))
        for name, values in self.interaction.items():
            header += interaction_columns(name, values.shape[1])
            parts.append(values)
        return header, np.column_stack(parts)

    def run_record(self) -> dict:
        """``run.json``: status, message, stop time, counters and the run information."""
        return {"status": self.status, "message": self.message, "stop_time": self.stop_time,
                "counters": self.counters, "events": self.events, **self.info.to_dict()}

    def save(self, directory) -> Path:
        """Write ``timeseries.csv`` (for reading), ``arrays.npz`` (every array, exact),
        ``metrics.json`` and ``run.json`` into ``directory``, each whole or not at all, then
        ``COMPLETE.json`` last; :meth:`load` reads them back.

        Returns
        -------
        Path
            The directory.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        clear_marker(directory)  # a rewrite in progress never passes for complete
        metrics = self.metrics() if len(self.t) else {}  # computed before anything is written
        header, table = self.columns()
        write_text(directory / "timeseries.csv", csv_text(header, table))
        rows = "".join(f"{e['t']:.10g},{e['joint']},{e['kind']},{e['detail']:.10g}\n" for e in self.events)
        write_text(directory / "events.csv", "t,joint,kind,detail\n" + rows)
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        arrays |= {name: getattr(self, name) for name in _MEASURED_ARRAYS if getattr(self, name) is not None}
        arrays |= {f"signal_{name}": value for name, value in self.signals.items()}
        if self.funnel_bound is not None:
            arrays["funnel_bound"] = self.funnel_bound
        arrays |= {f"interaction_{name}": value for name, value in self.interaction.items()}
        with atomic_path(directory / "arrays.npz") as tmp:
            np.savez(tmp, **arrays)
        write_text(directory / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        write_text(directory / "run.json", json.dumps(self.run_record(), indent=2) + "\n")
        mark_complete(directory, status=self.status)
        return directory

    @classmethod
    def load(cls, directory, *, require_complete: bool = True) -> "Result":
        """The result that :meth:`save` wrote into ``directory``, arrays equal bit for bit.

        Raises
        ------
        ValueError
            Naming the file, if ``directory`` does not pass :func:`exosmc.files.check_complete`
            (a save that was interrupted, a file changed since: its size or its SHA-256 digest),
            unless ``require_complete`` is false; and, either way, if a file cannot be read as a
            result (a broken archive, a missing array, a status outside :data:`STATUSES`).
        """
        directory = Path(directory)
        if require_complete:
            try:
                check_complete(directory)
            except ValueError as error:
                raise ValueError(f"{error}; Result.load(..., require_complete=False) reads it anyway") from None
        try:
            record = json.loads((directory / "run.json").read_text())
            status = record["status"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise ValueError(f"{directory / 'run.json'}: not a run record ({type(error).__name__}: {error})") from None
        if status not in STATUSES:
            raise ValueError(f"{directory / 'run.json'}: status {status!r} is unknown (allowed: {', '.join(STATUSES)})")
        try:
            with np.load(directory / "arrays.npz", allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
            missing = [name for name in _ARRAYS if name not in arrays]
            if missing:
                raise KeyError(f"no array {missing[0]!r}")
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as error:
            raise ValueError(f"{directory / 'arrays.npz'}: not the arrays of a result "
                             f"({type(error).__name__}: {error})") from None
        signals = {name[len("signal_"):]: arrays.pop(name) for name in list(arrays) if name.startswith("signal_")}
        interaction = {name[len("interaction_"):]: arrays.pop(name) for name in list(arrays)
                       if name.startswith("interaction_")}
        return cls(**{name: arrays[name] for name in _ARRAYS}, **{name: arrays.get(name) for name in _MEASURED_ARRAYS},
                   signals=signals, counters=record["counters"],
                   funnel_bound=arrays.get("funnel_bound"), info=RunInfo.from_dict(record),
                   status=record["status"], message=record["message"], stop_time=record["stop_time"],
                   events=record.get("events", []), interaction=interaction)
