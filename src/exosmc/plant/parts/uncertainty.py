"""Internal uncertainty: the true link parameters differ from the nominal ones (D_u, C_u, G_u)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from exosmc.checks import check_range
from exosmc.model.parameters import RobotParameters
from exosmc.plant.contract import PAPER_PLANT, register_part
from exosmc.schema import check_length, option, validate_options


def _frozen(value) -> np.ndarray:
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


@register_part
@dataclass(frozen=True)
class ParameterUncertainty:
    """How the true links differ from the nominal model.

    Parameters
    ----------
    mass_scale : float or (n,) array
        True mass = nominal mass * mass_scale, in [0.5, 2].
    inertia_scale : float or (n,) array
        True inertia about the centre of mass = nominal * inertia_scale, in [0.5, 2].
    com_shift : (3,) or (n, 3) array
        Added to each link's centre of mass, link-frame axes, m; each component in [-0.05, 0.05].
    """

    part_name: ClassVar[str] = "uncertainty"
    rank: ClassVar[int] = 0

    mass_scale: np.ndarray = option(kind="numbers", low=0.5, high=2.0, factory=lambda: _frozen(1.0),
                                    doc="true mass / nominal mass, per link")
    inertia_scale: np.ndarray = option(kind="numbers", low=0.5, high=2.0, factory=lambda: _frozen(1.0),
                                       doc="true inertia / nominal inertia, per link")
    com_shift: np.ndarray = option(kind="table", low=-0.05, high=0.05, unit="m",
                                   factory=lambda: _frozen([0.0, 0.0, 0.0]),
                                   doc="added to each centre of mass, link axes (3 or n rows of 3)")

    def __post_init__(self):
        for name in ("mass_scale", "inertia_scale", "com_shift"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        validate_options(self, "uncertainty")
        if self.com_shift.shape[-1:] != (3,) or self.com_shift.ndim > 2:
            raise ValueError("uncertainty.com_shift: expected 3 numbers or one row of 3 per link")

    @classmethod
    def random(cls, rng: np.random.Generator, n: int, spread: float = 0.2, com_spread: float = 0.01):
        """Independent uniform errors per link: scales in 1 +- spread, shifts in +- com_spread m."""
        check_range("spread", spread, 0.0, 0.5)
        check_range("com_spread", com_spread, 0.0, 0.05)
        return cls(
            mass_scale=1.0 + rng.uniform(-spread, spread, n),
            inertia_scale=1.0 + rng.uniform(-spread, spread, n),
            com_shift=rng.uniform(-com_spread, com_spread, (n, 3)),
        )

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """In "paper": links 15 % heavier, 15 % more inertia, centres of mass 5 mm off on each axis."""
        if scenario not in PAPER_PLANT:
            return None
        return {"mass_scale": 1.15, "inertia_scale": 1.15, "com_shift": [0.005, 0.005, 0.005]}

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "ParameterUncertainty":
        """From checked fields; per-link values must have n entries."""
        part = cls(**fields)
        for key in ("mass_scale", "inertia_scale"):
            check_length(f"uncertainty.{key}", getattr(part, key), n)
        if part.com_shift.ndim == 2 and part.com_shift.shape[0] != n:
            raise ValueError(f"uncertainty.com_shift: expected 3 numbers or {n} rows of 3")
        return part

    def describe(self) -> dict:
        """Plain data for reports."""
        return {"mass_scale": self.mass_scale.tolist(), "inertia_scale": self.inertia_scale.tolist(),
                "com_shift": self.com_shift.tolist()}

    def scaled(self, factor: float) -> "ParameterUncertainty":
        """The same error pattern, factor times as large (0 gives the nominal parameters)."""
        return ParameterUncertainty(
            mass_scale=1.0 + factor * (self.mass_scale - 1.0),
            inertia_scale=1.0 + factor * (self.inertia_scale - 1.0),
            com_shift=factor * self.com_shift,
        )

    def apply(self, params: RobotParameters) -> RobotParameters:
        """New parameters with the errors applied; ``params`` is unchanged."""
        n = params.n
        mass = np.broadcast_to(self.mass_scale, (n,))
        inertia = np.broadcast_to(self.inertia_scale, (n,))
        shift = np.broadcast_to(self.com_shift, (n, 3))
        for i, link in enumerate(params.links):
            params = params.replace_link(
                i, mass=link.mass * mass[i], inertia=link.inertia * inertia[i], com=link.com + shift[i]
            )
        return params
