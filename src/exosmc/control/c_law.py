"""A law run as its exported C: :func:`exosmc.control.export_c.export_c`, compiled with the machine's
C compiler and called through ctypes, behind the controller contract. ``[controller] implementation
= "c"`` (``--law c``) runs every controller this way, in the reference closed loop: the proof that
an export computes what the kernel does, before it is taken to a device.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from exosmc.control.contract import checked_inputs
from exosmc.control.export_c import CFLAGS, export_c

#: The implementations a controller can run with.
IMPLEMENTATIONS = ("kernel", "c")
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
#: What the C law passes on from the controller it was exported from (optional capabilities).
_DELEGATED = ("funnel_bound", "funnel", "declared_gains", "counters_of")


#: Each exported source compiled once a process: its library by the source's digest (the C keeps
#: no global state, so every CLaw of one law shares the library and has a state buffer of its own).
_LIBRARIES: dict = {}


def compile_library(export, directory: Path, flags: str = CFLAGS) -> Path:
    """``export``'s files written into ``directory`` and its law compiled there as a shared library
    with ``flags``; RuntimeError with the compiler's message if it fails or warns."""
    for name, text in export.files.items():
        (directory / name).write_text(text)
    library = directory / f"lib{export.ident}.so"
    run = subprocess.run([compiler(), *flags.split(), "-shared", "-fPIC", str(directory / f"exosmc_{export.ident}.c"),
                          "-o", str(library), "-lm"], capture_output=True, text=True)
    if run.returncode != 0 or run.stderr.strip():
        raise RuntimeError(f"{export.name}: the exported C did not compile cleanly: {run.stderr.strip()}")
    return library


def _library(export) -> Path:
    digest = hashlib.sha256(export.source.encode() + export.header.encode()).hexdigest()[:16]
    if digest not in _LIBRARIES:
        directory = Path(tempfile.mkdtemp(prefix=f"exosmc-c-{export.ident}-"))
        atexit.register(shutil.rmtree, directory, True)
        _LIBRARIES[digest] = compile_library(export, directory)
    return _LIBRARIES[digest]


class CLibrary:
    """The interface of an exported law's shared library (``ident`` its C identifier), with one
    state buffer: ``reset()`` and ``torque(t, q, dq, q_d, dq_d, ddq_d, tau)`` -> the C's return."""

    def __init__(self, library: Path, ident: str):
        self.lib = ctypes.CDLL(str(library))
        p = f"exosmc_{ident}"
        size = getattr(self.lib, f"{p}_state_size")
        size.restype = ctypes.c_size_t
        self.buffer = ctypes.create_string_buffer(size())
        self._reset = getattr(self.lib, f"{p}_reset")
        self._torque = getattr(self.lib, f"{p}_torque")
        self._torque.restype = ctypes.c_int
        self._torque.argtypes = [ctypes.c_void_p, ctypes.c_double] + [_DOUBLE_P] * 6
        getattr(self.lib, f"{p}_init")(self.buffer)

    def reset(self) -> None:
        self._reset(self.buffer)

    def torque(self, t: float, q, dq, q_d, dq_d, ddq_d, tau: np.ndarray) -> int:
        """One call; every array float64 and C-contiguous, ``tau`` written."""
        return self._torque(self.buffer, t, *(a.ctypes.data_as(_DOUBLE_P) for a in (q, dq, q_d, dq_d, ddq_d, tau)))


def compiler() -> str:
    """The C compiler on PATH (cc, gcc or clang); RuntimeError naming what is missing."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    raise RuntimeError("no C compiler on PATH (cc, gcc or clang): implementation = 'c' compiles the exported law")


class CLaw:
    """``controller``'s law as compiled C (a :class:`~exosmc.control.kernel.CompiledLaw` with the
    gains it is to run with). Same name, gains, signals and counters; no ``law_kernel``, so the
    closed loop runs it in its reference mode, one ctypes call a sample."""

    def __init__(self, controller):
        self.source_controller = controller
        self.name = controller.name
        self.display_name = getattr(controller, "display_name", controller.name)
        self.color = getattr(controller, "color", None)
        self.robot = controller.robot
        self.gains = controller.gains
        self.export = export_c(controller)
        self._c = CLibrary(_library(self.export), self.export.ident)
        # views of the C state: [state | signals | applied | work], as the header lays it out
        kernel = controller.law_kernel
        n = self.robot.n
        self._state_len = len(controller.initial_state(n))
        self._signal_names = tuple(kernel.signal_names)
        whole = np.frombuffer(self._c.buffer, dtype=np.float64)
        self._state = whole[:self._state_len]
        start = max(1, self._state_len)
        self._signals = whole[start:start + len(self._signal_names) * n].reshape(len(self._signal_names), n)
        self.count = 0

    def __getattr__(self, name):
        if name in _DELEGATED:  # the contract's optional parts that do not depend on the law's state
            return getattr(self.source_controller, name)
        raise AttributeError(name)

    def reset(self) -> None:
        """The C state of a fresh run."""
        self._c.reset()
        self.count = 0

    def torque(self, t, q, dq, q_d, dq_d, ddq_d) -> np.ndarray:
        """The exported law's torque, (n,) N m (ValueError if the C refuses a non-finite result)."""
        t, q, dq, q_d, dq_d, ddq_d = checked_inputs(self.robot.n, t, q, dq, q_d, dq_d, ddq_d)
        tau = np.empty(self.robot.n)
        status = self._c.torque(t, *(np.ascontiguousarray(a) for a in (q, dq, q_d, dq_d, ddq_d)), tau)
        if status < 0:
            raise ValueError(f"{self.name} (C): the torque at t = {t:g} s is not finite")
        self.count = status
        return tau

    def signals(self) -> dict:
        """The signals of the last call, by name, (n,) each (views of the C state)."""
        return {name: self._signals[i] for i, name in enumerate(self._signal_names)}

    def counters(self) -> dict:
        """The law's end-of-run counters, read from the C state as the kernel's are from its own."""
        counters_of = getattr(self.source_controller, "counters_of", None)
        return counters_of(self._state.copy()) if counters_of is not None else {}
