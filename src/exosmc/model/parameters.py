"""Robot parameters as immutable data, read from and checked against a TOML robot file.

A robot file lists, per joint, one modified (Craig) Denavit-Hartenberg row, the joint limits and the
inertial parameters of the link that the joint moves. See ``exosmc/robots/ets_marse.toml``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exosmc.checks import read_small_text


class RobotFileError(ValueError):
    """A robot file is missing a key, has a value of the wrong kind, or is physically impossible."""


def _freeze(obj, fields) -> None:
    """Store read-only float copies of the named array fields of a frozen dataclass."""
    for field in fields:
        value = np.array(getattr(obj, field), dtype=float)
        value.setflags(write=False)
        object.__setattr__(obj, field, value)


@dataclass(frozen=True)
class LinkParameters:
    """One joint and the link it moves.

    Attributes
    ----------
    name : str
        Joint name.
    alpha, a, d, theta_offset : float
        Modified DH row: alpha(i-1) rad, a(i-1) m, d(i) m, offset added to q_i rad.
    lower, upper : float
        Joint limits, rad.
    effort : float
        Actuator torque limit, N m.
    armature : float
        Reflected rotor inertia of the actuator (rotor inertia times gear ratio squared), added to
        D(q)'s diagonal, kg m^2.
    mass : float
        Link mass, kg.
    com : (3,) ndarray
        Centre of mass in link frame i, m.
    inertia : (3, 3) ndarray
        Rotational inertia about the centre of mass, frame-i axes, kg m^2.
    """

    name: str
    alpha: float
    a: float
    d: float
    theta_offset: float
    lower: float
    upper: float
    effort: float
    armature: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        _freeze(self, ("com", "inertia"))


@dataclass(frozen=True)
class RobotParameters:
    """All the numbers that define a serial robot with revolute joints.

    Attributes
    ----------
    name : str
    links : tuple of LinkParameters
        One per joint, base to tip.
    gravity : (3,) ndarray
        Gravitational acceleration in the base frame, m/s^2.
    ee_offset : (3,) ndarray
        End-effector point in the last link frame, m.
    """

    name: str
    links: tuple[LinkParameters, ...]
    gravity: np.ndarray
    ee_offset: np.ndarray

    def __post_init__(self):
        _freeze(self, ("gravity", "ee_offset"))
        object.__setattr__(self, "links", tuple(self.links))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, (n,) rad."""
        return np.array([link.lower for link in self.links])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, (n,) rad."""
        return np.array([link.upper for link in self.links])

    @property
    def total_mass(self) -> float:
        """Sum of link masses, kg."""
        return float(sum(link.mass for link in self.links))

    def replace_link(self, index: int, **changes) -> "RobotParameters":
        """Return new parameters with link ``index`` (0-based) changed; this object is unchanged."""
        links = list(self.links)
        links[index] = dataclasses.replace(links[index], **changes)
        return dataclasses.replace(self, links=tuple(links))


_LINK_KEYS = {
    "name": str,
    "alpha": float,
    "a": float,
    "d": float,
    "theta_offset": float,
    "lower": float,
    "upper": float,
    "effort": float,
    "armature": float,
    "mass": float,
    "com": (3,),
    "inertia": (6,),
}
_TOP_KEYS = {"name", "gravity", "end_effector", "joint"}


def _number(value, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RobotFileError(f"{key}: expected a number, got {value!r}")
    if not np.isfinite(value):
        raise RobotFileError(f"{key}: must be finite, got {value!r}")
    return float(value)


def _vector(value, length: int, key: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != length:
        raise RobotFileError(f"{key}: expected a list of {length} numbers, got {value!r}")
    return np.array([_number(v, f"{key}[{i}]") for i, v in enumerate(value)])


#: Largest length a robot file may give (a link, an offset, a centre of mass), m: a wearable robot's
#: links are tens of centimetres; a length beyond this is a typo or a unit error, and its products
#: (a link's inertia about a joint, the wearer's segments placed on it) overflow.
MAX_LENGTH = 100.0


def _within_reach(value: float, key: str) -> None:
    if abs(value) > MAX_LENGTH:
        raise RobotFileError(f"{key} = {value:g} m is out of range; allowed: [-{MAX_LENGTH:g}, {MAX_LENGTH:g}] m")


def _refuse_unknown(table: dict, allowed, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise RobotFileError(f"{where}{unknown[0]}: unknown key (allowed: {', '.join(sorted(allowed))})")


def check_inertia(inertia: np.ndarray, key: str) -> None:
    """Refuse an inertia tensor that is not symmetric positive definite or breaks the triangle
    inequality of its principal moments (no real body has, say, Izz > Ixx + Iyy)."""
    inertia = np.asarray(inertia, dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12):
        raise RobotFileError(f"{key}: inertia must be symmetric")
    principal = np.linalg.eigvalsh(inertia)
    if principal[0] <= 0:
        raise RobotFileError(f"{key}: inertia must be positive definite (principal moments {principal})")
    tol = 1e-12 * principal.sum()
    if principal[2] > principal[0] + principal[1] + tol:
        raise RobotFileError(
            f"{key}: principal moments {principal} break the triangle inequality "
            "(largest must not exceed the sum of the other two)"
        )


def inertia_from_six(values) -> np.ndarray:
    """[Ixx, Iyy, Izz, Ixy, Ixz, Iyz] -> (3, 3) symmetric tensor."""
    ixx, iyy, izz, ixy, ixz, iyz = values
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def _link_from_table(table, index: int) -> LinkParameters:
    where = f"joint[{index}]."
    if not isinstance(table, dict):
        raise RobotFileError(f"joint[{index}]: expected a table")
    _refuse_unknown(table, _LINK_KEYS, where)
    values = {}
    for key, kind in _LINK_KEYS.items():
        if key not in table:
            raise RobotFileError(f"{where}{key}: missing key")
        raw = table[key]
        if kind is str:
            if not isinstance(raw, str) or not raw:
                raise RobotFileError(f"{where}{key}: expected a non-empty string")
            values[key] = raw
        elif kind is float:
            values[key] = _number(raw, where + key)
        else:
            values[key] = _vector(raw, kind[0], where + key)
    for key in ("a", "d"):
        _within_reach(values[key], where + key)
    for i, value in enumerate(values["com"]):
        _within_reach(value, f"{where}com[{i}]")
    if values["mass"] <= 0:
        raise RobotFileError(f"{where}mass: must be > 0 kg, got {values['mass']}")
    if values["effort"] <= 0:
        raise RobotFileError(f"{where}effort: must be > 0 N m, got {values['effort']}")
    if values["armature"] < 0:
        raise RobotFileError(f"{where}armature: must be >= 0 kg m^2, got {values['armature']}")
    if values["lower"] >= values["upper"]:
        raise RobotFileError(
            f"{where}lower: must be < upper ({values['lower']} >= {values['upper']})"
        )
    values["inertia"] = inertia_from_six(values["inertia"])
    check_inertia(values["inertia"], where + "inertia")
    return LinkParameters(**values)


def parse_robot(document: dict) -> RobotParameters:
    """Check a parsed robot file and turn it into :class:`RobotParameters`.

    Raises
    ------
    RobotFileError
        Naming the first offending key.
    """
    _refuse_unknown(document, _TOP_KEYS, "")
    for key in ("name", "gravity", "end_effector", "joint"):
        if key not in document:
            raise RobotFileError(f"{key}: missing key")
    name = document["name"]
    if not isinstance(name, str) or not name:
        raise RobotFileError("name: expected a non-empty string")
    gravity = _vector(document["gravity"], 3, "gravity")
    ee = document["end_effector"]
    if not isinstance(ee, dict):
        raise RobotFileError("end_effector: expected a table")
    _refuse_unknown(ee, {"offset"}, "end_effector.")
    if "offset" not in ee:
        raise RobotFileError("end_effector.offset: missing key")
    ee_offset = _vector(ee["offset"], 3, "end_effector.offset")
    for i, value in enumerate(ee_offset):
        _within_reach(value, f"end_effector.offset[{i}]")
    joints = document["joint"]
    if not isinstance(joints, list) or len(joints) == 0:
        raise RobotFileError("joint: expected one or more [[joint]] tables")
    links = tuple(_link_from_table(table, i) for i, table in enumerate(joints))
    names = [link.name for link in links]
    if len(set(names)) != len(names):
        raise RobotFileError("joint.name: joint names must be unique")
    return RobotParameters(name=name, links=links, gravity=gravity, ee_offset=ee_offset)


def read_robot_file(path: str | Path) -> RobotParameters:
    """Read and check a TOML robot file.

    Raises
    ------
    RobotFileError
        If the file is missing, is not TOML, or any key is missing or wrong; the message names it.
    """
    path = Path(path)
    try:
        text = read_small_text(path)
    except OSError as error:
        raise RobotFileError(f"{path}: cannot read robot file ({error.strerror})") from None
    except ValueError as error:
        raise RobotFileError(f"{path}: not a robot file ({error})") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise RobotFileError(f"{path}: not valid TOML ({error})") from None
    try:
        return parse_robot(document)
    except RobotFileError as error:
        raise RobotFileError(f"{path.name}: {error}") from None
