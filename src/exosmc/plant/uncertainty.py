"""Internal uncertainty: the true link parameters differ from the nominal ones (D_u, C_u, G_u)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exosmc.checks import check_range
from exosmc.model.parameters import RobotParameters


def _frozen(value) -> np.ndarray:
    arr = np.array(value, dtype=float)
    arr.setflags(write=False)
    return arr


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

    mass_scale: np.ndarray = field(default_factory=lambda: _frozen(1.0))
    inertia_scale: np.ndarray = field(default_factory=lambda: _frozen(1.0))
    com_shift: np.ndarray = field(default_factory=lambda: _frozen([0.0, 0.0, 0.0]))

    def __post_init__(self):
        for name in ("mass_scale", "inertia_scale", "com_shift"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        check_range("uncertainty.mass_scale", self.mass_scale, 0.5, 2.0)
        check_range("uncertainty.inertia_scale", self.inertia_scale, 0.5, 2.0)
        check_range("uncertainty.com_shift", self.com_shift, -0.05, 0.05)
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
