"""The loop's components by kind, for the TOML tables: ``[sensors] kind``, ``[actuators] kind`` and
each ``[[monitors]]`` table's ``kind``.

A kind is a built-in name (below), the name of a class an installed package declares under the
entry-point group of its table (``exosmc.sensors``, ``exosmc.actuators``, ``exosmc.monitors``), or
``path/to/file.py:ClassName`` / ``package.module:ClassName``. The class's options (dataclass
fields made with :func:`exosmc.schema.option`) are the other keys of its table; it packs its slot
(:mod:`exosmc.sim.slots`) or implements the Python contract of :mod:`exosmc.sim.components` /
:mod:`exosmc.sim.monitors`.
"""

from __future__ import annotations

from exosmc.plugins import PluginError, entry_point_classes, is_reference, load_reference
from exosmc.sim.actuators import DeviceActuator
from exosmc.sim.sensors import EncoderSensor

#: Per table: its entry-point group, its built-in kinds and the kind when none is given.
TABLES = {
    "sensors": ("exosmc.sensors", {"encoder": EncoderSensor}, "encoder"),
    "actuators": ("exosmc.actuators", {"device": DeviceActuator}, "device"),
    "monitors": ("exosmc.monitors", {}, None),
}

_installed: dict[str, dict] = {}


def default_kind(table: str) -> str | None:
    """The kind of ``table`` when its ``kind`` key is left out."""
    return TABLES[table][2]


def kinds(table: str) -> dict[str, type]:
    """The built-in and installed kinds of ``table``, by name."""
    group, builtin, _ = TABLES[table]
    if table not in _installed:
        _installed[table] = entry_point_classes(group)
    return {**builtin, **_installed[table]}


def component_class(table: str, kind: str) -> type:
    """The class of ``kind`` in ``table`` (ValueError naming the key and what is allowed)."""
    where = f"{table}.kind"
    if not isinstance(kind, str):
        raise ValueError(f"{where}: expected a name or path/to/file.py:ClassName, got {kind!r}")
    if is_reference(kind):
        try:
            return load_reference(kind, where)
        except PluginError as error:
            raise ValueError(str(error)) from None
    known = kinds(table)
    if kind not in known:
        allowed = ", ".join(known) or "none built in"
        raise ValueError(f"{where} = {kind!r} is unknown; allowed: {allowed}, or path/to/file.py:ClassName, "
                         "or package.module:ClassName")
    return known[kind]


__all__ = ["TABLES", "component_class", "default_kind", "kinds"]
