"""What a gain search varies: each law's declared search ranges (:class:`~exosmc.control.gains.Search`),
per-joint gains tied in groups of joints, narrowed, fixed or extended by ``[tune.space]``::

    [tune]
    groups = [[1, 2, 3], [4, 5], [6, 7]]     # the default for 7 joints; one group a joint otherwise

    [tune.space]
    "controller.ppf-ftsmc.beta_4" = { low = 0.05, high = 5.0 }                   # narrows (scale kept)
    "controller.ppf-ftsmc.mu" = { low = 0.1, high = 0.9, scale = "linear" }       # adds an undeclared gain
    "controller.ppf-ftsmc.alpha" = { fixed = 2.0 }                                # holds it
    "sensors.velocity_cutoff" = { low = 20.0, high = 200.0, scale = "log" }       # a device knob

A parameter is one gain over one group of joints (``k[1-3]``), or one device key (the same value
at every joint). Trial 0 is the configuration's own values: a per-joint gain must then hold one
value over each group.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from exosmc.control import registry
from exosmc.experiments.config import TABLE_CLASSES, Config, ConfigError
from exosmc.schema import specs

#: The joints tied together for 7 joints: shoulder 1-3, elbow and forearm 4-5, wrist 6-7 (1-based).
SEVEN_JOINT_GROUPS = ((1, 2, 3), (4, 5), (6, 7))
#: Tables whose numeric keys ``[tune.space]`` may search besides the gains (the wearer and the
#: plant are the population's, the safety monitor the judge's: not design choices).
DEVICE_TABLES = ("sensors", "actuators")
SCALES = ("log", "linear")
ENTRY_KEYS = ("low", "high", "scale", "fixed")


@dataclass(frozen=True)
class Parameter:
    """One searched value.

    Attributes
    ----------
    name : str
        ``gain[joints]`` (``k[1-3]``) or the dotted device key.
    key : str
        The configuration key it sets (``controller.ppf-ftsmc.k``, ``sensors.velocity_cutoff``).
    joints : tuple of int or None
        0-based joints it sets (None: a key with one value).
    low, high : float
    log : bool
    default : float
        Its value in trial 0 (the configuration's).
    """

    name: str
    key: str
    joints: tuple | None
    low: float
    high: float
    log: bool
    default: float


def joint_groups(n: int, groups=None) -> tuple:
    """The groups of 0-based joints: ``groups`` (1-based, each joint exactly once) or the default."""
    if groups is None:
        return tuple(tuple(j - 1 for j in g) for g in SEVEN_JOINT_GROUPS) if n == 7 else tuple((j,) for j in range(n))
    flat = [j for g in groups for j in (g if isinstance(g, list) else [None])]
    if (not isinstance(groups, list) or not groups or any(not isinstance(j, int) or isinstance(j, bool) for j in flat)
            or sorted(flat) != list(range(1, n + 1))):
        raise ConfigError(f"tune.groups = {groups!r}: expected lists of joints 1..{n}, each joint in exactly one")
    return tuple(tuple(j - 1 for j in g) for g in groups)


def _label(joints: tuple) -> str:
    first, last = joints[0] + 1, joints[-1] + 1
    if list(joints) == list(range(joints[0], joints[-1] + 1)):
        return str(first) if first == last else f"{first}-{last}"
    return ",".join(str(j + 1) for j in joints)


def _entry(key: str, entry, spec_low, spec_high, declared=None) -> tuple:
    """(low, high, log, fixed) of a ``[tune.space]`` entry, checked against the key's allowed range."""
    where = f'tune.space."{key}"'
    if not isinstance(entry, dict) or not entry:
        raise ConfigError(f"{where}: expected a table such as {{ low = 1.0, high = 10.0 }} or {{ fixed = 1.0 }}")
    unknown = sorted(set(entry) - set(ENTRY_KEYS))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (allowed: {', '.join(ENTRY_KEYS)})")
    numbers = {k: entry[k] for k in ("low", "high", "fixed") if k in entry}
    for k, v in numbers.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ConfigError(f"{where}.{k} = {v!r}: expected a finite number")
    if "fixed" in entry:
        if set(entry) != {"fixed"}:
            raise ConfigError(f"{where}: fixed holds the key; give it alone")
        return None, None, None, float(entry["fixed"])
    low = entry.get("low", None if declared is None else declared.low)
    high = entry.get("high", None if declared is None else declared.high)
    if low is None or high is None:
        raise ConfigError(f"{where}: needs low and high (it has no declared search range)")
    low, high = float(low), float(high)
    # unless said: the declared range's scale, else log for a positive range, linear where 0 is in it
    scale = entry.get("scale", ("log" if declared.log else "linear") if declared is not None else
                      ("log" if low > 0.0 else "linear"))
    if scale not in SCALES:
        raise ConfigError(f"{where}.scale = {scale!r}: allowed: {', '.join(SCALES)}")
    if not low < high:
        raise ConfigError(f"{where}: low = {low} must be below high = {high}")
    if scale == "log" and low <= 0.0:
        raise ConfigError(f"{where}: a log scale needs low > 0 (use scale = \"linear\" to include 0)")
    if (spec_low is not None and low < spec_low) or (spec_high is not None and high > spec_high):
        raise ConfigError(f"{where}: [{low}, {high}] leaves the key's allowed range "
                          f"[{spec_low if spec_low is not None else '-inf'}, {spec_high if spec_high is not None else 'inf'}]")
    return low, high, scale == "log", None


class Space:
    """The parameters of one controller's search (:class:`Parameter`), and what a point of it
    sets in a configuration document.

    Parameters
    ----------
    controller : str
        The controller's name or ``file.py:Class`` reference.
    document : dict
        The base configuration document (its ``[controller.<name>]`` gains and device keys are
        trial 0's values).
    n : int
        Joints.
    table : dict
        The ``[tune]`` table (``groups``, ``space``), as read from the config file.
    """

    def __init__(self, controller: str, document: dict, n: int, table: dict | None = None):
        table = dict(table or {})
        unknown = sorted(set(table) - {"groups", "space"})
        if unknown:
            raise ConfigError(f"tune.{unknown[0]}: unknown key (allowed: groups, space)")
        cls = registry.controller_class(controller)
        self.controller, self.name, self.n = controller, cls.name, n
        self.groups = joint_groups(n, table.get("groups"))
        space = table.get("space", {})
        if not isinstance(space, dict):
            raise ConfigError("tune.space: expected a table [tune.space]")
        declared = {g.name: g for g in cls.declared_gains}
        merged = Config.from_dict(document).merged(n, [controller])  # the values in force: trial 0's
        given = merged.get("controller", {}).get(self.name, {})
        fixed, parameters = {}, []
        mine = f"controller.{self.name}."
        for key in space:
            if key.startswith("controller.") and not key.startswith(mine):
                raise ConfigError(f'tune.space."{key}": not a gain of {self.name} (its keys: {mine}<gain>)')
        for g in cls.declared_gains:
            key = mine + g.name
            low, high, log, hold = (g.search.low, g.search.high, g.search.log, None) if g.search else (None,) * 4
            if key in space:
                low, high, log, hold = _entry(key, space[key], g.spec.low, g.spec.high, g.search)
            if hold is not None:
                fixed[key] = hold
            if low is None:
                continue
            values = np.broadcast_to(np.asarray(given.get(g.name, g.default), dtype=float), (n,))
            for joints in self.groups:
                if np.any(values[list(joints)] != values[joints[0]]):
                    raise ConfigError(f"controller.{self.name}.{g.name}: differs within the joints "
                                      f"{_label(joints)} that tune ties together; give one value per group, or "
                                      "map the groups in [tune] groups")
                parameters.append(Parameter(f"{g.name}[{_label(joints)}]", key, joints, low, high, log,
                                            float(values[joints[0]])))
        for key, entry in space.items():
            if key.startswith(mine):
                if key[len(mine):] not in declared:
                    raise ConfigError(f'tune.space."{key}": {self.name} has no gain {key[len(mine):]!r} '
                                      f"(its gains: {', '.join(declared)})")
                continue
            parts = key.split(".")
            field_spec = specs(TABLE_CLASSES[parts[0]]).get(parts[1]) if (
                len(parts) == 2 and parts[0] in DEVICE_TABLES) else None
            if field_spec is None or field_spec.kind not in ("number", "numbers"):
                raise ConfigError(f'tune.space."{key}": cannot be searched (allowed: controller.{self.name}.<gain>, '
                                  f"{', '.join(t + '.<numeric field>' for t in DEVICE_TABLES)})")
            low, high, log, hold = _entry(key, entry, field_spec.low, field_spec.high)
            if hold is not None:
                fixed[key] = hold
                continue
            value = merged.get(parts[0], {}).get(parts[1])
            default = np.asarray(value if value is not None else np.nan, dtype=float)
            if default.size == 0 or np.any(default != default.flat[0]):
                raise ConfigError(f"{key}: tune searches one value for every joint; the configuration's "
                                  f"{value!r} has several")
            parameters.append(Parameter(key, key, None, low, high, log, float(default.flat[0])))
        for p in parameters:
            if not p.low <= p.default <= p.high:
                raise ConfigError(f'{p.key}: trial 0 (the configuration\'s {p.default:g}) lies outside the search '
                                  f"range [{p.low:g}, {p.high:g}] of {p.name}; widen it in [tune.space]")
        self.parameters = tuple(parameters)
        self.fixed = fixed

    def defaults(self) -> dict:
        """Trial 0: every parameter at the configuration's value, ``{name: value}``."""
        return {p.name: p.default for p in self.parameters}

    def document(self, base: dict, point: dict) -> dict:
        """``base`` with the point's values (``{name: value}``) and the fixed keys laid over: a
        per-joint gain as n numbers, a device key as one."""
        out = copy.deepcopy(base)
        gains = out.setdefault("controller", {}).setdefault(self.name, {})
        declared = {g.name: g for g in registry.controller_class(self.controller).declared_gains}
        per_joint: dict = {}
        for key, value in self.fixed.items():
            table, field = key.rsplit(".", 1)
            if key.startswith("controller."):
                gains[field] = value
            else:
                out.setdefault(table, {})[field] = value
        for p in self.parameters:
            value = float(point[p.name])
            if p.joints is None:
                table, field = p.key.split(".")
                out.setdefault(table, {})[field] = value
                continue
            gain = p.key.rsplit(".", 1)[1]
            if gain not in per_joint:
                start = gains.get(gain, declared[gain].default)
                per_joint[gain] = np.broadcast_to(np.asarray(start, dtype=float), (self.n,)).copy()
            per_joint[gain][list(p.joints)] = value
        for gain, values in per_joint.items():
            gains[gain] = values.tolist()
        return out

    def describe(self) -> list[dict]:
        """Plain data of every parameter (for summaries and reports)."""
        return [{"name": p.name, "key": p.key, "joints": None if p.joints is None else [j + 1 for j in p.joints],
                 "low": p.low, "high": p.high, "scale": "log" if p.log else "linear", "default": p.default}
                for p in self.parameters]
