"""Declared gains: each controller module lists its gains (name, default, allowed range, unit, meaning)
once, and everything else (defaults, the TOML schema, range checks, documentation) comes from that."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exosmc.checks import per_joint
from exosmc.schema import Spec, _show


class GainError(ValueError):
    """A gain is unknown, of the wrong shape, or out of its allowed range."""


@dataclass(frozen=True)
class Gain:
    """One declared gain of a controller.

    Attributes
    ----------
    name : str
        Key in ``[controller.<name>]`` and in ``controller.gains``.
    default : float
        The same for every joint.
    spec : Spec
        Allowed range (open at both ends unless said), unit and one-line meaning.
    """

    name: str
    default: float
    spec: Spec


def gain(name: str, default: float, *, low: float | None = 0.0, high: float | None = None, low_open: bool = True,
         high_open: bool = True, unit: str = "", doc: str = "") -> Gain:
    """Declare a gain; by default it must be > 0."""
    return Gain(name, float(default), Spec("numbers", low, high, low_open, high_open, unit, doc))


def gain_defaults(declared) -> dict[str, float]:
    """Default of each declared gain, by name."""
    return {g.name: g.default for g in declared}


def resolve_gains(controller: str, declared, n: int, overrides: dict) -> dict[str, np.ndarray]:
    """Defaults of ``declared`` updated by ``overrides``, each as a read-only (n,) array, range-checked.

    Parameters
    ----------
    controller : str
        Name for messages.
    declared : sequence of Gain
    n : int
        Number of joints.
    overrides : dict
        Gain values by name (``lambda_`` is accepted for ``lambda``, a Python keyword).

    Raises
    ------
    GainError
        Naming the gain, with its allowed range.
    """
    overrides = {("lambda" if key == "lambda_" else key): value for key, value in overrides.items()}
    by_name = {g.name: g for g in declared}
    unknown = sorted(set(overrides) - set(by_name))
    if unknown:
        raise GainError(f"{controller}: unknown gain {unknown[0]!r} (allowed: {', '.join(by_name)})")
    gains = {}
    for name, g in by_name.items():
        value = overrides.get(name, g.default)
        if isinstance(value, (bool, str)) or value is None:
            raise GainError(f"{controller}.{name}: expected a number or {n} numbers, got {value!r}")
        try:
            arr = per_joint(f"{controller}.{name}", value, n)
        except (TypeError, ValueError) as error:
            raise GainError(str(error)) from None
        if not g.spec.in_range(arr):
            bare = Spec("numbers", g.spec.low, g.spec.high, g.spec.low_open, g.spec.high_open)
            raise GainError(f"{controller}.{name} = {_show(value)} is out of range; allowed: {bare.interval()}"
                            + (f" {g.spec.unit}" if g.spec.unit else ""))
        arr.setflags(write=False)
        gains[name] = arr
    return gains
