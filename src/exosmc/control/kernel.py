"""A controller law as one compiled kernel, called by ``torque`` and by the compiled closed loop.

Every built-in law is one function with the signature :data:`LAW_SIGNATURE`::

    law(model, t, q, dq, q_d, dq_d, ddq_d, tau_applied, gains, state, signals, tau_out, work) -> int

    model        (n + 1, 26)  the nominal robot, packed (:func:`exosmc.model.rbd_kernels.pack_model`)
    t            s
    q, dq        (n,) rad, rad/s, measured
    q_d, dq_d, ddq_d  (n,) the reference
    tau_applied  (n,) N m, the previous torque: the command of the previous sample, or a torque
                 sensor's reading (zeros at the first)
    gains        (G, n) the law's gain table, rows in the order of its ``declared_gains``
    state        (S,) the law's memory between samples (counters, past samples), updated in place
    signals      (R, n) written at each call: the signals the run records (rows: ``signal_names``)
    tau_out      (n,) N m, the torque command, written
    work         scratch: ``workspace_size(n)`` floats
    returns      a law-specific count (the PPF-FTSMC: joints outside the funnel), 0 when none

:class:`CompiledLaw` is the Python side: it checks the arguments of ``torque`` (the kernel itself
never sees an unchecked array) and owns the state, signals and scratch arrays that ``torque`` and
a single run of the loop use, so a run in either mode leaves the controller in the same state; a
run of a batch works on fresh ones (:meth:`LawKernel.run_arrays`). The law is compiled for
:data:`LAW_SIGNATURE` when the first controller of its kind is made (from the on-disk cache after
the first time).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from exosmc.control.contract import checked_inputs
from exosmc.jit import AVAILABLE, compile_kernel, ready
from exosmc.model import rbd_kernels

#: n-vectors of scratch a law may use (``work[:LAW_VECTORS * n]``); the rest is the dynamics'.
LAW_VECTORS = 4

if AVAILABLE:
    from numba import float64, int64, types

    _vector, _table = float64[::1], float64[:, ::1]
    # inputs typed read-only take read-only and writable arrays alike
    _fixed, _input = types.Array(float64, 2, "C", readonly=True), types.Array(float64, 1, "C", readonly=True)
    #: The numba signature every compiled law has.
    LAW_SIGNATURE = int64(_fixed, float64, _input, _input, _input, _input, _input, _input, _fixed,
                          _vector, _table, _vector, _vector)
else:  # pragma: no cover - exercised where numba is absent
    LAW_SIGNATURE = None


def compile_law(function):
    """``function`` compiled for :data:`LAW_SIGNATURE` (unchanged without numba)."""
    return compile_kernel(function, LAW_SIGNATURE)


def workspace_size(n: int) -> int:
    """Floats of scratch a law of n joints gets: its own vectors, then the rigid-body kernels'."""
    return LAW_VECTORS * n + rbd_kernels.workspace_size(n)


def law_work(work: np.ndarray, n: int) -> np.ndarray:
    """The rigid-body kernels' part of a law's scratch (after the law's own vectors)."""
    return work[LAW_VECTORS * n:]


@dataclass
class LawKernel:
    """The arrays a compiled law works on, as one controller owns them.

    Attributes
    ----------
    function : callable
        The law (compiled, or the Python function without numba).
    model : (n + 1, 26) ndarray
        The nominal robot, packed.
    gains : (G, n) ndarray
        Read-only gain table.
    state, signals, applied, work : ndarray
        (S,), (R, n), (n,) and scratch; updated in place by every call.
    signal_names : tuple of str
        Names of the rows of ``signals``.
    """

    function: object
    model: np.ndarray
    gains: np.ndarray
    state: np.ndarray
    signals: np.ndarray
    applied: np.ndarray
    work: np.ndarray
    signal_names: tuple

    @property
    def compiled(self) -> bool:
        """Whether ``function`` is compiled (so the compiled loop can take it)."""
        return AVAILABLE and hasattr(self.function, "py_func")

    def run_arrays(self, state: np.ndarray) -> tuple:
        """Fresh (state, signals, applied, work) for one run, ``state`` the law's initial state: a
        run on any thread works on arrays of its own, the model and gains shared read-only."""
        n = self.model.shape[0] - 1
        return (np.array(state, dtype=float), np.full((len(self.signal_names), n), np.nan), np.zeros(n),
                np.zeros_like(self.work))


@runtime_checkable
class HasKernel(Protocol):
    """A controller whose law is a compiled kernel: the closed loop can run it in compiled code."""

    law_kernel: LawKernel


class CompiledLaw:
    """Base of the controllers whose law is one kernel (see the module docstring).

    A subclass sets the class attributes ``law`` (the kernel), ``signal_names`` and, when the law
    keeps memory, overrides :meth:`initial_state`; its constructor sets ``self.robot`` and
    ``self.gains`` (checked, per joint) and then calls :meth:`_init_kernel`.
    """

    law = None
    signal_names: tuple = ()

    def initial_state(self, n: int) -> np.ndarray:
        """The law's state before a run, (S,); empty for a memoryless law."""
        return np.zeros(0)

    def _init_kernel(self) -> None:
        n = self.robot.n
        names = [g.name for g in self.declared_gains]
        table = np.ascontiguousarray(np.array([self.gains[name] for name in names], dtype=float).reshape(-1, n))
        table.setflags(write=False)
        # the law is compiled (or loaded) when a run first needs it, not here: building a controller
        # to check its gains or its funnel (a campaign's export, a refused option) compiles nothing
        self.law_kernel = LawKernel(function=type(self).law, model=self.robot.tables, gains=table,
                                    state=self.initial_state(n), signals=np.full((len(self.signal_names), n), np.nan),
                                    applied=np.zeros(n), work=np.zeros(workspace_size(n)),
                                    signal_names=tuple(self.signal_names))
        self.reset()

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """Torque command, (n,) N m, from the law's kernel.

        Every argument is checked (shape (n,), float64, finite) before it reaches compiled code:
        ValueError names the one at fault."""
        t, q, dq, q_d, dq_d, ddq_d = checked_inputs(self.robot.n, t, q, dq, q_d, dq_d, ddq_d)
        k = self.law_kernel
        tau = np.empty(self.robot.n)
        ready(k.function)(k.model, t, q, dq, q_d, dq_d, ddq_d, k.applied, k.gains, k.state, k.signals, tau, k.work)
        return tau

    def counters_of(self, state: np.ndarray) -> dict:
        """End-of-run counters of a run whose final law state is ``state`` (none by default)."""
        return {}

    def clone(self):
        """A controller of the same law and gains with arrays of its own (for a run on another
        thread: the model and gain tables are shared, read-only)."""
        twin = copy.copy(self)
        k = self.law_kernel
        twin.law_kernel = LawKernel(function=k.function, model=k.model, gains=k.gains, state=k.state.copy(),
                                    signals=k.signals.copy(), applied=k.applied.copy(), work=np.zeros_like(k.work),
                                    signal_names=k.signal_names)
        return twin

    def reset(self) -> None:
        """Back to the state before a run; the signals are NaN until the first call."""
        k = self.law_kernel
        k.state[:] = self.initial_state(self.robot.n)
        k.signals[:] = np.nan
        k.applied[:] = 0.0

    def signals(self) -> dict[str, np.ndarray]:
        """The law's signals of the last call, name -> (n,); overwritten by the next call."""
        k = self.law_kernel
        return {name: k.signals[i] for i, name in enumerate(k.signal_names)}

    @property
    def diagnostics(self) -> dict:
        """Copies of the last signals."""
        return {name: value.copy() for name, value in self.signals().items()}
