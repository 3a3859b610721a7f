"""Range checks shared by every layer: each error names the option and its allowed range."""

from __future__ import annotations

import math

import numpy as np

from exosmc.jit import all_finite

_FLOAT64 = np.dtype(np.float64)


def check_range(name: str, value, low: float, high: float, *, low_open: bool = False, high_open: bool = False):
    """Raise ValueError unless every element of ``value`` lies in the given interval.

    The message names ``name`` and the interval in the usual notation, e.g. ``(0, 1]``.
    """
    arr = np.asarray(value, dtype=float)
    lo_ok = arr > low if low_open else arr >= low
    hi_ok = arr < high if high_open else arr <= high
    if not (np.all(np.isfinite(arr)) and np.all(lo_ok) and np.all(hi_ok)):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {interval}")


def per_joint(name: str, value, n: int) -> np.ndarray:
    """A scalar broadcast to (n,), or an (n,) array as given; anything else is refused."""
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a number or {n} numbers, got shape {arr.shape}")
    return arr


def held_from(t: np.ndarray, holds: np.ndarray) -> np.ndarray:
    """Per column, the first time from which ``holds`` is true until the end, (n,) s.

    Parameters
    ----------
    t : (m,) s
    holds : (m, n) bool

    Returns
    -------
    (n,) ndarray
        ``t[0]`` where it always held, NaN where it does not hold at the last sample.
    """
    out = np.full(holds.shape[1], np.nan)
    for j in range(holds.shape[1]):
        failed = np.flatnonzero(~holds[:, j])
        if failed.size == 0:
            out[j] = t[0]
        elif failed[-1] + 1 < len(t):
            out[j] = t[failed[-1] + 1]
    return out


def register_class(table: dict, cls: type, attribute: str, what: str) -> type:
    """Put ``cls`` into ``table`` under its ``attribute`` (a non-empty string), refusing a name that
    another class already holds; returns ``cls`` (the body of the registration decorators)."""
    name = getattr(cls, attribute, None)
    if not isinstance(name, str) or not name:
        raise TypeError(f"{cls.__name__}: a {what} needs a non-empty {attribute!r} string")
    if name in table and table[name] is not cls:
        raise ValueError(f"{what} name {name!r} is taken by {table[name].__qualname__}")
    table[name] = cls
    return cls


#: Largest text file (config, robot file) read, bytes: a few kB is usual; this refuses a device or a
#: wrong file before reading it into memory.
MAX_TEXT_FILE = 4 * 2**20


def read_small_text(path) -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_TEXT_FILE` bytes.

    Raises
    ------
    OSError
        If it cannot be read.
    ValueError
        If it is not a regular file, is too large, or is not UTF-8 (the message says which).
    """
    import os
    import stat

    with open(path, "rb") as f:
        info = os.fstat(f.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise ValueError("not a regular file")
        if info.st_size > MAX_TEXT_FILE:
            raise ValueError(f"too large ({info.st_size} bytes; allowed: at most {MAX_TEXT_FILE})")
        data = f.read(MAX_TEXT_FILE + 1)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError("not UTF-8 text") from None


def _as_float_vector(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {type(value).__name__}") from None
    return arr


def already_joint_vectors(n: int, arrays: tuple) -> bool:
    """True when every array is already a finite float64 (n,) ndarray: the hot path's check, a few
    attribute tests and one compiled pass (false means: look closer with :func:`joint_vectors`)."""
    for array in arrays:
        if (type(array) is not np.ndarray or array.dtype is not _FLOAT64 or array.shape != (n,)
                or not array.flags.c_contiguous):
            return False
    return all_finite(arrays)


def joint_vectors(n: int, **vectors) -> list[np.ndarray]:
    """Each keyword as a float64 (n,) array, all finite, before they reach compiled code.

    The fast path (float64 arrays of the right shape, finite) is a few attribute checks and one
    compiled pass over the values (:func:`exosmc.jit.all_finite`).

    Raises
    ------
    ValueError
        Naming the argument: wrong shape (a scalar, a wrong length, a matrix), not numbers, or NaN /
        inf (with the 1-based joints).
    """
    out = []
    for name, value in vectors.items():
        arr = value if type(value) is np.ndarray and value.dtype is _FLOAT64 else _as_float_vector(name, value)
        if arr.shape != (n,):
            raise ValueError(f"{name}: expected {n} numbers (shape ({n},)), got shape {arr.shape}")
        out.append(np.ascontiguousarray(arr))  # one memory layout for the compiled code
    if not all_finite(tuple(out)):  # only a failure looks closer, to name the argument
        for name, arr in zip(vectors, out):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"{name}: not finite at joint(s) {(bad + 1).tolist()} ({arr[bad[0]]!r})")
    return out


def finite_time(name: str, t) -> float:
    """``t`` as a finite float (s), or ValueError naming it."""
    try:
        value = float(t)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number (s), got {t!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name}: not finite ({value!r})")
    return value


def real_vector(value, n: int, what: str, t: float, unit: str) -> np.ndarray:
    """What a Python component returned as a float64 (n,) array, or ValueError naming ``what`` and
    what it returned: a scalar or a wrong length (it would be broadcast over the joints without a
    word), None, strings ("1.5" would be read as a number), complex numbers (their imaginary part
    dropped), booleans or objects."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
        return value
    found = np.asarray(value) if value is not None else None
    if found is None or found.dtype.kind not in "fiu":
        kind = {"U": "strings", "S": "strings", "c": "complex numbers", "b": "booleans"}.get(
            "O" if found is None else found.dtype.kind, type(value).__name__)
        raise ValueError(f"{what} returned {kind} at t = {t:.4f} s; expected {n} real numbers ({unit})")
    if found.shape != (n,):
        raise ValueError(f"{what} returned shape {found.shape} at t = {t:.4f} s; expected ({n},)")
    return found.astype(np.float64)
