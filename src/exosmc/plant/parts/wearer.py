"""The wearer's arm as a load on the exoskeleton links (passive rehabilitation: the arm is relaxed).

Segment masses, centres of mass and radii of gyration come from de Leva (1996), scaled by body mass
and stature (``exosmc/robots/de_leva_1996_male.toml``). Each segment is strapped to the exoskeleton
link that carries it, its joints aligned with the robot's:

- upper arm -> link 3 (frame 3 at the elbow, upper arm along z3 from -d3 to 0),
- forearm   -> link 5 (frame 5 at the wrist, forearm along z5 from -d5 to 0),
- hand      -> link 7 (frame 7 at the wrist, hand along the end-effector offset).

The centre of mass is placed at de Leva's fraction of the robot's link length (the straps force the
arm to the robot's geometry); the inertia uses the wearer's own segment length, from stature.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from typing import ClassVar

import numpy as np

from exosmc.model.parameters import RobotFileError, RobotParameters
from exosmc.plant.contract import PAPER_PLANT, register_part
from exosmc.plant.inertia import combine_bodies
from exosmc.schema import option, validate_options

_TABLE = tomllib.loads((files("exosmc.robots") / "de_leva_1996_male.toml").read_text(encoding="utf-8"))

#: Which link carries each segment (0-based index into the 7 links).
SEGMENT_LINK = {"upper_arm": 2, "forearm": 4, "hand": 6}


@dataclass(frozen=True)
class Segment:
    """One arm segment as attached to its link.

    Attributes
    ----------
    name : str
    link : int
        0-based index of the carrying link.
    mass : float
        kg.
    com : (3,) ndarray
        Centre of mass in the carrying link's frame, m.
    inertia : (3, 3) ndarray
        About the centre of mass, link-frame axes, kg m^2.
    """

    name: str
    link: int
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@register_part
@dataclass(frozen=True)
class WearerArm:
    """A wearer described by body mass and stature.

    Parameters
    ----------
    body_mass : float
        kg, in [30, 150].
    height : float
        Stature, m, in [1.3, 2.1].
    scale : float
        Multiplies the segments' masses and inertias, in [0, 3] (sensitivity studies; 1 = the
        anthropometric arm, 0 = no load).
    """

    part_name: ClassVar[str] = "wearer"
    rank: ClassVar[int] = 1

    body_mass: float = option(75.0, "number", low=30.0, high=150.0, unit="kg", doc="the wearer's body mass")
    height: float = option(1.75, "number", low=1.3, high=2.1, unit="m", doc="the wearer's stature")
    scale: float = option(1.0, "number", low=0.0, high=3.0, doc="multiplies the segments' masses and inertias")

    def __post_init__(self):
        validate_options(self, "wearer")

    @classmethod
    def scenario_fields(cls, scenario: str, n: int) -> dict | None:
        """In "paper": a relaxed 75 kg, 1.75 m adult."""
        return {"body_mass": 75.0, "height": 1.75} if scenario in PAPER_PLANT else None

    @classmethod
    def build(cls, fields: dict, n: int, rng) -> "WearerArm":
        """From checked fields."""
        return cls(**fields)

    def scaled(self, factor: float) -> "WearerArm":
        """The same wearer, its arm's load factor times as large."""
        return dataclasses.replace(self, scale=self.scale * factor)

    def describe(self) -> dict:
        """Plain data for reports, with the arm's mass."""
        return {"body_mass": self.body_mass, "height": self.height, "scale": self.scale,
                "arm_mass_kg": self.total_mass()}

    def segments(self, params: RobotParameters) -> list[Segment]:
        """The three segments placed on the links of ``params`` (a 7-joint ETS-MARSE-like arm)."""
        if params.n != 7:
            raise ValueError("the wearer's arm is defined for a 7-joint arm (links 3, 5 and 7)")
        scale = self.height / _TABLE["reference_stature"]
        out = []
        for name, link_index in SEGMENT_LINK.items():
            row = _TABLE[name]
            mass = row["mass_fraction"] * self.body_mass * self.scale
            length = row["length"] * scale
            if name == "hand":
                reach = float(np.linalg.norm(params.ee_offset))
                if not reach > 0.0:  # the hand is laid along the offset: it needs a direction
                    raise RobotFileError("end_effector.offset = [0, 0, 0]: the wearer's hand lies along it, so a "
                                         "robot with the wearer's arm on it needs an offset of non-zero length")
                axis = params.ee_offset / reach
                com = row["com_fraction"] * length * axis
                # longitudinal axis = hand axis (x7 for the default file); the others take the
                # sagittal and transverse radii in frame order.
                radii = np.array([row["radius_longitudinal"], row["radius_sagittal"], row["radius_transverse"]])
                order = np.argsort(-np.abs(axis))  # the hand axis first
                moments = np.empty(3)
                moments[order] = mass * (radii * length) ** 2
                inertia = np.diag(moments)
            else:
                link_length = params.links[link_index].d
                com = np.array([0.0, 0.0, -(1.0 - row["com_fraction"]) * link_length])
                # x_i points forward at q = 0 (transverse axis), y_i is mediolateral (sagittal
                # plane rotation), z_i is the segment's long axis.
                radii = np.array([row["radius_transverse"], row["radius_sagittal"], row["radius_longitudinal"]])
                inertia = np.diag(mass * (radii * length) ** 2)
            out.append(Segment(name, link_index, mass, com, inertia))
        return out

    def total_mass(self) -> float:
        """Mass of upper arm, forearm and hand, kg."""
        return sum(_TABLE[name]["mass_fraction"] for name in SEGMENT_LINK) * self.body_mass * self.scale

    def attach(self, params: RobotParameters) -> RobotParameters:
        """New parameters with the arm's segments added to their links' inertia."""
        for segment in self.segments(params):
            if segment.mass == 0.0:
                continue
            link = params.links[segment.link]
            mass, com, inertia = combine_bodies(
                link.mass, link.com, link.inertia, segment.mass, segment.com, segment.inertia
            )
            params = params.replace_link(segment.link, mass=mass, com=com, inertia=inertia)
        return params

    apply = attach  # the ParameterPart protocol
