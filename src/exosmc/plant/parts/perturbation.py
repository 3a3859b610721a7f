"""External perturbation tau_p(t): what the wearer and the environment add to the joint torques.

Three parts, each per joint: sums of sinusoids (tremor, periodic effort), steps (a push or a spasm)
and band-limited noise. The noise is a random-phase sum of sinusoids drawn once from a seeded
``numpy.random.Generator``, so tau_p is a deterministic, smooth function of t: the same seed gives
the same bits at any sampling time, and adaptive or fixed-step integrators see the same signal.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from exosmc.checks import check_range, per_joint
from exosmc.jit import compile_kernel
from exosmc.plant.contract import PAPER_PLANT, paper_sized, register_part
from exosmc.schema import option
from exosmc.simd import WIDTH, get, put

NOISE_COMPONENTS = 32
#: Samples whose Runge-Kutta stage torques :func:`perturbation_block` forms from one exact anchor.
BLOCK = 256


def _steps(step_time, step_amplitude, t, i):
    total = 0.0
    for p in range(step_time.shape[0]):
        if step_time[p] <= t:
            total += step_amplitude[p, i]
    return total


_steps = compile_kernel(_steps, inline="always")


def perturbation_at(amplitude, omega, phase, step_time, step_amplitude, scale, t, out):
    """tau_p(t) = scale (sum_c A_c sin(omega_c t + p_c) + sum of the steps begun by t), (n,) N m.

    amplitude, omega, phase : (K, n) N m, rad/s, rad; step_time (P,) s; step_amplitude (P, n) N m;
    t s; written into ``out`` (n,)."""
    for i in range(out.shape[0]):
        total = 0.0
        for c in range(amplitude.shape[0]):
            total += amplitude[c, i] * math.sin(omega[c, i] * t + phase[c, i])
        out[i] = scale * (total + _steps(step_time, step_amplitude, t, i))


def perturbation_block(amplitude, omega, phase, step_time, step_amplitude, scale, times, first, count,
                       h, substeps, out):
    """tau_p at every Runge-Kutta stage of samples [first, first + count), (count * substeps, 3, n).

    Row k * substeps + j (k counted from ``first``) holds tau_p at the start, middle and end of
    substep j of that sample: t_k + j h, + h / 2, + h. Each sinusoid, as the pair (A sin, A cos)
    of its angle, is evaluated exactly at t_first and carried along the half-step grid by a
    rotation through omega h / 2: four products instead of a ``sin`` per component and stage, and
    a substep's end is the next one's start. Over a block of :data:`BLOCK` samples the rotation's
    rounding stays below 1e-13 of the amplitude (tested against :func:`perturbation_at`). The steps
    are evaluated at each stage's own time.
    """
    components, n = amplitude.shape
    # The sinusoids as lane rows (exosmc.simd): row c * groups + i // WIDTH, lane i % WIDTH holds
    # component c of joint i, so that one rotation is a few vector instructions; the padding lanes
    # stay 0. Each lane performs the scalar operations in the scalar order, so the bits are those
    # of one joint at a time.
    groups = -(-n // WIDTH)
    rows = components * groups
    y_sin = np.zeros((rows, WIDTH))  # A sin(theta)
    y_cos = np.zeros((rows, WIDTH))
    turn_sin = np.zeros((rows, WIDTH))
    turn_cos = np.zeros((rows, WIDTH))
    t0 = times[first]
    for c in range(components):
        for i in range(n):
            r, j = c * groups + i // WIDTH, i % WIDTH
            angle = omega[c, i] * t0 + phase[c, i]
            y_sin[r, j] = amplitude[c, i] * math.sin(angle)
            y_cos[r, j] = amplitude[c, i] * math.cos(angle)
            turn_sin[r, j] = math.sin(omega[c, i] * (0.5 * h))
            turn_cos[r, j] = math.cos(omega[c, i] * (0.5 * h))
    # the sum of the sinusoids at every point of the half-step grid, g = 2 (k substeps + j) + m,
    # summed over the components in their order: row g * groups + i // WIDTH, lane i % WIDTH
    points = 2 * count * substeps + 1
    waves = np.empty((points * groups, WIDTH))
    for group in range(groups):  # the grid's first point: the sinusoids at t_first
        total = 0.0
        for c in range(components):
            total = total + get(y_sin, c * groups + group)
        put(waves, group, total)
    # then two points at a time, each component on by half a step twice: two sums in flight at
    # once (each still over the components in their order), where one would wait on the last add
    for g in range(1, points, 2):
        pair = g + 1 < points
        for group in range(groups):
            one, two = 0.0, 0.0
            for c in range(components):
                r = c * groups + group
                ys, yc, ts, tc = get(y_sin, r), get(y_cos, r), get(turn_sin, r), get(turn_cos, r)
                ys, yc = ys * tc + yc * ts, yc * tc - ys * ts
                one = one + ys
                if pair:
                    ys, yc = ys * tc + yc * ts, yc * tc - ys * ts
                    two = two + ys
                put(y_sin, r, ys)
                put(y_cos, r, yc)
            put(waves, g * groups + group, one)
            if pair:
                put(waves, (g + 1) * groups + group, two)
    stepped = step_time.shape[0] > 0
    for k in range(count):
        for j in range(substeps):
            row = k * substeps + j
            start = times[first + k] + j * h
            for m in range(3):
                g = 2 * row + m
                if not stepped:
                    for i in range(n):
                        out[row, m, i] = scale * (waves[g * groups + i // WIDTH, i % WIDTH] + 0.0)
                    continue
                t = start if m == 0 else (start + 0.5 * h if m == 1 else start + h)
                for i in range(n):
                    out[row, m, i] = scale * (waves[g * groups + i // WIDTH, i % WIDTH]
                                              + _steps(step_time, step_amplitude, t, i))


perturbation_at = compile_kernel(perturbation_at)
perturbation_block = compile_kernel(perturbation_block)


def _array(value, ndmin=1) -> np.ndarray:
    arr = np.array(value, dtype=float, ndmin=ndmin)
    arr.setflags(write=False)
    return arr


def _rows(value, k: int, n: int, name: str, per: str) -> np.ndarray:
    """(k,) or (k, n) values as a (k, n) array; k may be 0 (no sinusoid or no step).

    Raises ValueError naming the option when the shape is neither."""
    try:
        arr = np.array(value, dtype=float)
        if k == 0 and arr.size == 0:
            return np.zeros((0, n))
        return np.broadcast_to(arr.reshape(k, -1), (k, n))
    except ValueError:
        raise ValueError(
            f"perturbation.{name}: expected {k} numbers (one per {per}) or {k} lists of 1 or {n} numbers"
        ) from None


@register_part
@dataclass(frozen=True)
class ExternalPerturbation:
    """tau_p(t), (n,) N m.

    Parameters
    ----------
    n : int
        Number of joints.
    sine_amplitude : (k,) or (k, n) array
        Amplitude of each sinusoid, N m, |a| <= 50.
    sine_frequency : (k,) array
        Hz, in [0, 100].
    sine_phase : (k,) or (k, n) array
        rad.
    step_time : (m,) array
        Onset of each step, s, >= 0.
    step_amplitude : (m,) or (m, n) array
        N m, |a| <= 50.
    noise_rms : float or (n,) array
        RMS of the band-limited noise per joint, N m, in [0, 10].
    noise_cutoff : float
        Highest noise frequency, Hz, in (0, 500].
    rng : numpy.random.Generator or None
        Draws the noise frequencies and phases once, at construction; needed when ``noise_rms`` is
        non-zero.
    scale : float
        Multiplies the whole signal (for sensitivity studies), in [0, 10].
    """

    part_name: ClassVar[str] = "perturbation"
    rank: ClassVar[int] = 3

    n: int
    sine_amplitude: np.ndarray = option(kind="table", low=-50.0, high=50.0, unit="N m", factory=lambda: _array([]),
                                        doc="amplitude of each sinusoid (one row per frequency)")
    sine_frequency: np.ndarray = option(kind="numbers", low=0.0, high=100.0, unit="Hz", factory=lambda: _array([]),
                                        doc="frequency of each sinusoid")
    sine_phase: np.ndarray | None = option(None, "table", unit="rad", doc="phase of each sinusoid")
    step_time: np.ndarray = option(kind="numbers", low=0.0, high=1e6, unit="s", factory=lambda: _array([]),
                                   doc="onset of each step")
    step_amplitude: np.ndarray = option(kind="table", low=-50.0, high=50.0, unit="N m", factory=lambda: _array([]),
                                        doc="amplitude of each step (one row per step)")
    noise_rms: np.ndarray | float = option(0.0, "numbers", low=0.0, high=10.0, unit="N m",
                                           doc="RMS of the band-limited noise per joint")
    noise_cutoff: float = option(20.0, "number", low=0.0, high=500.0, low_open=True, unit="Hz",
                                 doc="highest noise frequency")
    rng: np.random.Generator | None = field(default=None, repr=False, compare=False)
    scale: float = 1.0

    def __post_init__(self):
        n = self.n
        freq = _array(self.sine_frequency)
        amp = _rows(self.sine_amplitude, len(freq), n, "sine_amplitude", "sine_frequency")
        phase = np.zeros((len(freq), n)) if self.sine_phase is None else self.sine_phase
        phase = _rows(phase, len(freq), n, "sine_phase", "sine_frequency")
        t_step = _array(self.step_time)
        a_step = _rows(self.step_amplitude, len(t_step), n, "step_amplitude", "step_time")
        check_range("perturbation.sine_amplitude", amp, -50.0, 50.0)
        check_range("perturbation.sine_frequency", freq, 0.0, 100.0)
        check_range("perturbation.step_time", t_step, 0.0, 1e6)
        check_range("perturbation.step_amplitude", a_step, -50.0, 50.0)
        noise_rms = per_joint("perturbation.noise_rms", self.noise_rms, n)
        check_range("perturbation.noise_rms", noise_rms, 0.0, 10.0)
        check_range("perturbation.noise_cutoff", self.noise_cutoff, 0.0, 500.0, low_open=True)
        check_range("perturbation.scale", self.scale, 0.0, 10.0)
        for name, value in (("sine_amplitude", amp), ("sine_frequency", freq), ("sine_phase", phase),
                            ("step_time", t_step), ("step_amplitude", a_step), ("noise_rms", noise_rms)):
            object.__setattr__(self, name, _array(value))
        # All sinusoids (deterministic and noise) as one table: tau = sum_k A_k sin(w_k t + p_k).
        omega = [2 * np.pi * freq]
        amps, phases = [amp], [phase]
        if np.any(noise_rms > 0):
            if self.rng is None:
                raise ValueError("perturbation.noise_rms > 0 needs a numpy.random.Generator (rng)")
            k = NOISE_COMPONENTS
            f_noise = self.rng.uniform(0.0, self.noise_cutoff, (k, n))
            p_noise = self.rng.uniform(0.0, 2 * np.pi, (k, n))
            # each component has variance A^2 / 2, so A = rms sqrt(2 / k) gives the asked RMS
            amps.append(np.broadcast_to(noise_rms * np.sqrt(2.0 / k), (k, n)))
            omega.append(2 * np.pi * f_noise)
            phases.append(p_noise)
        omega_table = np.concatenate([_rows(w, len(w), n, "sine_frequency", "sinusoid") for w in omega])
        for name, value in (("_omega", omega_table), ("_amplitude", np.concatenate(amps)),
                            ("_phase", np.concatenate(phases)), ("_step_time", t_step), ("_step_amplitude", a_step)):
            value = np.ascontiguousarray(value, dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def tables(self) -> tuple:
        """(amplitude (K, n), omega (K, n), phase (K, n), step_time (P,), step_amplitude (P, n),
        scale): the arguments :func:`perturbation_at` and :func:`perturbation_block` take, every
        sinusoid (the noise's too) one row."""
        return (self._amplitude, self._omega, self._phase, self._step_time, self._step_amplitude, float(self.scale))

    def sample(self, times: np.ndarray) -> np.ndarray:
        """tau_p at each of ``times`` s, (m, n) N m (equal to calling it at each time)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        out = np.empty((len(times), self.n))
        tables = self.tables()
        for row, t in zip(out, times.tolist()):
            perturbation_at(*tables, t, row)
        return out

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """In "paper": a 0.5 Hz effort (1 N m at the shoulder), a 5 Hz tremor (0.3 N m), a step at 4 s
        (1 N m) and 20 Hz band-limited noise (0.2 N m RMS), tapering shoulder to wrist."""
        if scenario not in PAPER_PLANT:
            return None
        return {
            "sine_amplitude": [paper_sized(1.0, n), paper_sized(0.3, n)],
            "sine_frequency": [0.5, 5.0],
            "sine_phase": [np.round(np.arange(n) * np.pi / 4, 6).tolist(), np.round(np.arange(n) * np.pi / 3, 6).tolist()],
            "step_time": [4.0],
            "step_amplitude": [[1.0, -1.0, 0.5, 0.5, 0.0, 0.0, 0.0][:n]],
            "noise_rms": paper_sized(0.2, n),
            "noise_cutoff": 20.0,
        }

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "ExternalPerturbation":
        """From checked fields; the noise is drawn from ``rng``."""
        return cls(n=n, rng=rng, **fields)

    def joint_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """tau_p(t), (n,) N m; q and dq are ignored."""
        return self(t)

    def describe(self) -> dict:
        """Plain data for reports."""
        return {name: (None if getattr(self, name) is None else np.asarray(getattr(self, name)).tolist())
                for name in ("sine_amplitude", "sine_frequency", "sine_phase", "step_time", "step_amplitude",
                             "noise_rms", "noise_cutoff", "scale")}

    def __call__(self, t: float) -> np.ndarray:
        """tau_p at time t (s), (n,) N m."""
        out = np.empty(self.n)
        perturbation_at(*self.tables(), float(t), out)
        return out

    def with_steps(self, times, amplitudes) -> "ExternalPerturbation":
        """The same signal (same noise realisation) plus steps at ``times`` (P,) s of ``amplitudes``
        (P, n) N m, which :attr:`scale` does not multiply (so this needs scale > 0)."""
        if not self.scale > 0.0:
            raise ValueError("perturbation.with_steps: the signal is scaled to zero; make a new one with the steps")
        times = _array(times)
        amplitudes = _rows(amplitudes, len(times), self.n, "step_amplitude", "step_time")
        out = copy.copy(self)  # no __post_init__: the noise is not drawn again
        step_time = _array(np.concatenate([self._step_time, times]))
        step_amplitude = _array(np.concatenate([self._step_amplitude, np.asarray(amplitudes) / self.scale]))
        for name, value in (("step_time", step_time), ("step_amplitude", step_amplitude),
                            ("_step_time", step_time), ("_step_amplitude", step_amplitude)):
            object.__setattr__(out, name, value)
        return out

    def scaled(self, factor: float) -> "ExternalPerturbation":
        """The same signal (same noise realisation), factor times as large."""
        check_range("factor", factor, 0.0, 10.0)
        scaled = copy.copy(self)  # no __post_init__: the noise is not drawn again
        object.__setattr__(scaled, "scale", self.scale * factor)
        return scaled
