"""Gain handling shared by the controllers: defaults from ``defaults.toml``, per-joint arrays, ranges."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib.resources import files

import numpy as np

from exosmc.checks import per_joint

DEFAULT_GAINS: dict[str, dict[str, float]] = tomllib.loads(
    (files("exosmc.control") / "defaults.toml").read_text(encoding="utf-8")
)


@dataclass(frozen=True)
class GainRule:
    """An allowed interval for a gain; None means unbounded on that side."""

    low: float | None = None
    high: float | None = None
    low_open: bool = True
    high_open: bool = True

    def describe(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return f"{'(' if self.low_open or self.low is None else '['}{lo}, {hi}{')' if self.high_open or self.high is None else ']'}"

    def holds(self, value: np.ndarray) -> bool:
        ok = np.isfinite(value)
        if self.low is not None:
            ok &= value > self.low if self.low_open else value >= self.low
        if self.high is not None:
            ok &= value < self.high if self.high_open else value <= self.high
        return bool(np.all(ok))


class GainError(ValueError):
    """A gain is unknown, of the wrong shape, or out of its allowed range."""


def resolve_gains(controller: str, rules: dict[str, GainRule], n: int, overrides: dict) -> dict[str, np.ndarray]:
    """Defaults of ``controller`` updated by ``overrides``, each as an (n,) array, range-checked.

    Raises
    ------
    GainError
        Naming the gain, with its allowed range.
    """
    overrides = {("lambda" if key == "lambda_" else key): value for key, value in overrides.items()}
    unknown = sorted(set(overrides) - set(rules))
    if unknown:
        raise GainError(f"{controller}: unknown gain {unknown[0]!r} (allowed: {', '.join(rules)})")
    gains = {}
    for name, rule in rules.items():
        value = overrides.get(name, DEFAULT_GAINS[controller][name])
        if isinstance(value, bool):
            raise GainError(f"{controller}.{name}: expected a number or {n} numbers, got {value!r}")
        try:
            arr = per_joint(f"{controller}.{name}", value, n)
        except (TypeError, ValueError) as error:
            raise GainError(str(error)) from None
        if not rule.holds(arr):
            raise GainError(f"{controller}.{name} = {_show(value)} is out of range; allowed: {rule.describe()}")
        arr.setflags(write=False)
        gains[name] = arr
    return gains


def _show(value) -> str:
    arr = np.asarray(value, dtype=float)
    return f"{float(arr):g}" if arr.ndim == 0 else "[" + ", ".join(f"{v:g}" for v in arr) + "]"
