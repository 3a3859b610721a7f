"""Injected faults: what goes wrong on a real device, at a set time, on one joint.

A :class:`Fault` is one ``[[faults]]`` table (``kind``, ``joint``, ``start``, ``duration``,
``size``). Where each acts:

- ``encoder-stuck``: the encoder reading freezes at its last value (``size`` unused);
- ``encoder-dropout``: the reading is 0 rad (a lost signal; ``size`` unused);
- ``encoder-bias``: ``size`` rad is added to the angle before it is counted (a slipped index or
  a knocked encoder: the reading stays a whole number of counts);
- ``actuator-loss``: the drive delivers ``size`` (in [0, 1]) times its torque (loss of
  effectiveness: a demagnetised motor, a failing driver phase; 0 is a dead drive);
- ``actuator-spike``: ``size`` N m is added to the drive's torque (a driver fault; not saturated);
- ``sudden-load``: ``size`` N m on the joint from ``start`` for ``duration`` (the wearer's spasm),
  added to tau_p as two steps: every Runge-Kutta stage at or after the start feels it (to half an
  integration step inside a sample; exact for a start on the sample grid).

The encoder and drive faults act on whole samples: sample k is faulty when start <= t_k <
start + duration (``duration`` None: to the end of the run). They run inside the sensor and
actuator kernels (:func:`encoder_fault`, :func:`drive_fault`), so both loops inject them alike. Each
fault is an event of the run at its start (:func:`fault_events`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from exosmc.jit import compile_kernel
from exosmc.schema import OptionError, option, validate_options

KINDS = ("encoder-stuck", "encoder-dropout", "encoder-bias", "actuator-loss", "actuator-spike", "sudden-load")
ENCODER_KINDS = KINDS[:3]
DRIVE_KINDS = KINDS[3:5]
#: Codes in the fault tables (column 0): the place in :data:`KINDS`, from 1 (0 is no fault).
STUCK, DROPOUT, BIAS, LOSS, SPIKE, LOAD = range(1, 7)
#: Allowed ``size`` per kind (low, high, unit); None: the kind has no size.
SIZES = {"encoder-stuck": None, "encoder-dropout": None, "encoder-bias": (-3.2, 3.2, "rad"),
         "actuator-loss": (0.0, 1.0, ""), "actuator-spike": (-1000.0, 1000.0, "N m"),
         "sudden-load": (-50.0, 50.0, "N m")}
#: Prefix of the ``kind`` of a fault's event (the safety monitor's kinds have none).
EVENT_PREFIX = "fault "


@dataclass(frozen=True)
class Fault:
    """One injected fault (see the module docstring for each kind).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    joint : int
        1-based joint.
    start : float
        s, in [0, 600].
    duration : float or None
        s, in (0, 600]; None: to the end of the run.
    size : float
        rad (encoder-bias), the factor kept (actuator-loss, [0, 1]) or N m (spike, load); 0 and
        unused for encoder-stuck and encoder-dropout.
    """

    kind: str = option("encoder-stuck", "string", choices=KINDS, doc="what fails")
    joint: int = option(1, "int", low=1, high=64, doc="1-based joint")
    start: float = option(0.0, "number", low=0.0, high=600.0, unit="s", doc="when it starts")
    duration: float | None = option(None, "number", low=0.0, high=600.0, low_open=True, unit="s",
                                    doc="how long it lasts (default: to the end of the run)")
    size: float = option(0.0, "number", doc="rad, factor or N m, by kind")

    def __post_init__(self):
        validate_options(self, "faults")
        allowed = SIZES[self.kind]
        if allowed is None:
            if self.size != 0.0:
                raise OptionError(f"faults.size: an {self.kind} fault has no size (leave it out)")
        elif not allowed[0] <= self.size <= allowed[1]:
            raise OptionError(f"faults.size = {self.size:g} is out of range for {self.kind}; "
                              f"allowed: [{allowed[0]:g}, {allowed[1]:g}] {allowed[2]}".rstrip())

    @property
    def end(self) -> float:
        """s, when it stops (inf: never)."""
        return math.inf if self.duration is None else self.start + self.duration


def check_faults(faults, n: int, duration: float | None = None) -> tuple:
    """``faults`` as a tuple of :class:`Fault`, each on one of the n joints and, when the run's
    ``duration`` (s) is given, starting before its end (OptionError naming it: a fault that never
    acts is a typo, not a test)."""
    faults = tuple(faults)
    for i, fault in enumerate(faults):
        if not isinstance(fault, Fault):
            raise TypeError(f"faults[{i}]: expected an exosmc.sim.Fault, got {type(fault).__name__}")
        if fault.joint > n:
            raise OptionError(f"faults[{i}].joint = {fault.joint} is out of range; allowed: [1, {n}]")
        if duration is not None and not fault.start < duration:
            raise OptionError(f"faults[{i}].start = {fault.start:g} s is out of range: the run ends at "
                              f"{duration:g} s; allowed: [0, {duration:g}) s")
    return faults


def fault_table(faults, kinds) -> np.ndarray:
    """The (F, 5) table of the faults of ``kinds``: code, 0-based joint, start s, end s (inf:
    none), size; (0, 5) when there are none."""
    rows = [[KINDS.index(f.kind) + 1, f.joint - 1, f.start, f.end, f.size] for f in faults if f.kind in kinds]
    return np.array(rows, dtype=float).reshape(-1, 5)


def load_steps(faults, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The sudden loads as tau_p steps: (times (2L,) s, amplitudes (2L, n) N m), +size at the start,
    -size at the end (no end step for a load that lasts to the end of the run)."""
    times, amplitudes = [], []
    for fault in faults:
        if fault.kind != "sudden-load":
            continue
        for at, sign in ((fault.start, 1.0), (fault.end, -1.0)):
            if math.isfinite(at):
                row = np.zeros(n)
                row[fault.joint - 1] = sign * fault.size
                times.append(at)
                amplitudes.append(row)
    return np.array(times, dtype=float), np.array(amplitudes, dtype=float).reshape(-1, n)


def fault_events(faults, until: float) -> list[dict]:
    """Each fault that started by ``until`` s as an event: t (its start) s, 1-based joint,
    ``"fault <kind>"`` and its size."""
    return [{"t": float(f.start), "joint": int(f.joint), "kind": EVENT_PREFIX + f.kind, "detail": float(f.size)}
            for f in faults if f.start <= until]


def encoder_fault(faults, t, i):
    """(mode, bias rad) of joint i's encoder at sample time t s: mode 0 reads, :data:`STUCK` holds
    the last reading, :data:`DROPOUT` reads 0; bias is added before counting."""
    mode = 0
    bias = 0.0
    for r in range(faults.shape[0]):
        if int(faults[r, 1]) != i or not (faults[r, 2] <= t < faults[r, 3]):
            continue
        code = int(faults[r, 0])
        if code == BIAS:
            bias += faults[r, 4]
        elif mode == 0 or code == DROPOUT:  # a lost signal overrides a stuck one
            mode = code
    return mode, bias


def drive_fault(faults, t, i):
    """(factor, spike N m) of joint i's drive at sample time t s: it delivers factor x torque + spike."""
    factor = 1.0
    spike = 0.0
    for r in range(faults.shape[0]):
        if int(faults[r, 1]) != i or not (faults[r, 2] <= t < faults[r, 3]):
            continue
        if int(faults[r, 0]) == LOSS:
            factor *= faults[r, 4]
        else:
            spike += faults[r, 4]
    return factor, spike


encoder_fault = compile_kernel(encoder_fault, inline="always")
drive_fault = compile_kernel(drive_fault, inline="always")


def no_faults() -> np.ndarray:
    """The empty (0, 5) fault table."""
    return np.zeros((0, 5))
