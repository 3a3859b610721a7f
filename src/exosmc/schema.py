"""Typed, strictly checked options: dataclass fields that carry their kind, range, unit and meaning.

Every option of the package (simulation, task, plant parts, controller gains) is a dataclass field
made with :func:`option`. The same declaration gives the default, the TOML schema (kind and range),
the error messages and the documentation, so a default lives in exactly one place.

    @dataclass(frozen=True)
    class SimOptions:
        dt: float = option(1e-3, "number", low=0.0, high=0.05, low_open=True, unit="s",
                           doc="controller sampling period")

:func:`from_table` builds such a dataclass from a parsed TOML table, refusing unknown keys, wrong
kinds and out-of-range values with a message naming the key and what is allowed; :func:`to_table`
gives the plain data back (what ``to_toml`` writes).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: What each kind accepts, as said in error messages.
KINDS = {
    "number": "a number",
    "int": "an integer",
    "bool": "true or false",
    "string": "a string",
    "numbers": "a number or a list of numbers",
    "vector3": "a list of 3 numbers",
    "table": "a number, a list of numbers or a list of lists of numbers",
    "limit": '"none", "robot", a number or a list of numbers',
}


class OptionError(ValueError):
    """An option is unknown, of the wrong kind, or out of range; the message names it."""


@dataclass(frozen=True)
class Spec:
    """What an option accepts.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    low, high : float or None
        Allowed interval for every number in the value (None: unbounded).
    low_open, high_open : bool
        Whether the interval excludes its ends.
    unit : str
        SI unit, for messages and documentation ("" when dimensionless).
    doc : str
        One-line meaning.
    choices : tuple of str
        For a string option, the allowed values (empty: any).
    """

    kind: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    unit: str = ""
    doc: str = ""
    choices: tuple = ()

    def interval(self) -> str:
        """The allowed interval in the usual notation, e.g. ``(0, 0.05] s``."""
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        text = (f"{'(' if self.low_open or self.low is None else '['}{lo}, {hi}"
                f"{')' if self.high_open or self.high is None else ']'}")
        return f"{text} {self.unit}".rstrip()

    def in_range(self, value) -> bool:
        """True when every number of ``value`` is finite and inside the interval."""
        if _is_number(value):  # one number: plain comparisons (a run's configuration checks hundreds)
            v = float(value)
            return (math.isfinite(v)
                    and (self.low is None or (v > self.low if self.low_open else v >= self.low))
                    and (self.high is None or (v < self.high if self.high_open else v <= self.high)))
        arr = np.asarray(value, dtype=float)
        ok = np.isfinite(arr)
        if self.low is not None:
            ok &= arr > self.low if self.low_open else arr >= self.low
        if self.high is not None:
            ok &= arr < self.high if self.high_open else arr <= self.high
        return bool(np.all(ok))


def option(default: Any = dataclasses.MISSING, kind: str = "number", *, low=None, high=None, low_open=False,
           high_open=False, unit: str = "", doc: str = "", choices: tuple = (), factory=None):
    """A dataclass field that is a checked option (see the module docstring)."""
    if kind not in KINDS:
        raise ValueError(f"unknown option kind {kind!r}")
    spec = Spec(kind, low, high, low_open, high_open, unit, doc, tuple(choices))
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={"option": spec})
    return dataclasses.field(default=default, metadata={"option": spec})


def specs(cls) -> dict[str, Spec]:
    """The options of a dataclass (or instance), by name, in declaration order."""
    return {f.name: f.metadata["option"] for f in dataclasses.fields(cls) if "option" in f.metadata}


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _numbers(v) -> bool:
    if _is_number(v):
        return True
    if isinstance(v, np.ndarray):
        return v.ndim <= 1 and v.dtype.kind in "if"
    return isinstance(v, (list, tuple)) and all(_is_number(x) for x in v)


def _table(v) -> bool:
    if isinstance(v, np.ndarray):
        return v.ndim <= 2 and v.dtype.kind in "if"
    return _numbers(v) or (isinstance(v, (list, tuple)) and all(_numbers(x) for x in v))


_ACCEPTS = {
    "number": _is_number,
    "int": lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)),
    "bool": lambda v: isinstance(v, (bool, np.bool_)),
    "string": lambda v: isinstance(v, str),
    "numbers": _numbers,
    "vector3": lambda v: _numbers(v) and not _is_number(v) and len(v) == 3,
    "table": _table,
    "limit": lambda v: v in ("none", "robot") if isinstance(v, str) else (v is None or _numbers(v)),
}


def check(key: str, value, spec: Spec):
    """Raise :class:`OptionError` unless ``value`` is of ``spec``'s kind and inside its range."""
    if not _ACCEPTS[spec.kind](value):
        raise OptionError(f"{key}: expected {KINDS[spec.kind]}, got {value!r}")
    if spec.kind == "string":
        if spec.choices and value not in spec.choices:
            raise OptionError(f"{key}: {value!r} is unknown (allowed: {', '.join(spec.choices)})")
        return
    if spec.kind == "bool" or (spec.kind == "limit" and (value is None or isinstance(value, str))):
        return
    if _is_number(value):
        if (spec.low is not None or spec.high is not None) and not spec.in_range(value):
            raise OptionError(f"{key} = {_show(value)} is out of range; allowed: {spec.interval()}")
        if not math.isfinite(float(value)):
            raise OptionError(f"{key} = {_show(value)} is not finite")
        return
    try:
        numbers = np.asarray(value, dtype=float)
    except ValueError:  # ragged rows: the option's consumer refuses the shape, naming what it expects
        return
    if (spec.low is not None or spec.high is not None) and not spec.in_range(numbers):
        raise OptionError(f"{key} = {_show(value)} is out of range; allowed: {spec.interval()}")
    if not np.all(np.isfinite(numbers)):
        raise OptionError(f"{key} = {_show(value)} is not finite")


def check_length(key: str, value, n: int):
    """Raise :class:`OptionError` unless ``value`` is one number or ``n`` numbers."""
    if np.ndim(value) and np.shape(value) != (n,):
        raise OptionError(f"{key}: expected a number or {n} numbers, got {np.size(value)}")


def validate_options(obj, where: str) -> None:
    """Check every option field of a dataclass instance (for ``__post_init__``); None passes where
    it is the field's default (an option that is unset)."""
    optional = {f.name for f in dataclasses.fields(obj) if f.default is None}
    for name, spec in specs(obj).items():
        value = getattr(obj, name)
        if value is None and name in optional:
            continue
        check(f"{where}.{name}" if where else name, value, spec)


def check_table(where: str, table, allowed: dict[str, Spec], extra: tuple = ()) -> None:
    """Check a parsed TOML table against ``allowed``: no unknown key, every value of its kind."""
    if not isinstance(table, dict):
        raise OptionError(f"{where}: expected a table")
    names = list(allowed) + list(extra)
    for key, value in table.items():
        if key not in names:
            raise OptionError(f"{where}.{key}: unknown key (allowed: {', '.join(names)})")
        if key in allowed:
            check(f"{where}.{key}", value, allowed[key])


def from_table(cls, table: dict, where: str, **fixed):
    """An instance of the dataclass ``cls`` from a TOML table, every key and value checked.

    ``fixed`` gives fields that are not options (such as a joint count).
    """
    check_table(where, table, specs(cls))
    return cls(**fixed, **table)


def plain(value):
    """Plain data (lists, floats, ints, strings, dicts) for TOML and JSON."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_table(value)
    return value


def to_table(obj) -> dict:
    """The options of a dataclass instance as plain data (None values included)."""
    return {name: plain(getattr(obj, name)) for name in specs(obj)}


def _show(value) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return repr(value)
    if arr.ndim == 0:
        return f"{float(arr):g}"
    return "[" + ", ".join(_show(v) for v in arr.tolist()) + "]" if arr.ndim == 1 else repr(plain(value))
