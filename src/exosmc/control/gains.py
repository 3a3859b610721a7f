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
class Search:
    """Where a gain search (``exosmc tune``) looks for a gain: [low, high] in the gain's unit, on a
    log scale (positive rates and gains) or a linear one (where 0 is allowed), and why those bounds.

    Attributes
    ----------
    low, high : float
        Inside the gain's allowed range; the default lies in [low, high].
    log : bool
        Searched uniformly in log(gain) (low > 0) or in the gain itself.
    why : str
        The reasoning behind the bounds, one sentence.
    """

    low: float
    high: float
    log: bool
    why: str

    def __post_init__(self):
        if not self.low < self.high or (self.log and self.low <= 0.0):
            raise ValueError(f"search range [{self.low}, {self.high}] (log={self.log}) is empty or not positive")


#: Why a surface slope (or an error dynamics' rate) is searched in [5, 1000] 1/s.
SLOPE = ("a rate of the error dynamics: from 5 1/s (a 0.2-s time constant, slow beside an 8-s lap) to 1/Ts = "
         "1000 1/s at 1 kHz sampling, beyond which the sampled loop cannot follow")
#: Why a reaching (sign) gain on an acceleration level is searched in [0, 10] rad/s^2.
REACHING = "0 (no reaching term) to 10 rad/s^2, where the switching term alone saturates the drives"


def search(low: float, high: float, why: str, *, log: bool = True) -> Search:
    """Declare a gain's search range (:class:`Search`): log scale unless ``log=False``."""
    return Search(float(low), float(high), log, why)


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
    search : Search or None
        Where a gain search looks for it; None: the gain is held at its value in a search (a
        structural exponent, a scale another gain already sets) unless ``[tune.space]`` adds it.
    """

    name: str
    default: float
    spec: Spec
    search: Search | None = None


def gain(name: str, default: float, *, low: float | None = 0.0, high: float | None = None, low_open: bool = True,
         high_open: bool = True, unit: str = "", doc: str = "", search: Search | None = None) -> Gain:
    """Declare a gain; by default it must be > 0. ``search``: its range in a gain search."""
    return Gain(name, float(default), Spec("numbers", low, high, low_open, high_open, unit, doc), search)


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
