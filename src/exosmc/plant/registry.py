"""Every plant part by name, found by scanning :mod:`exosmc.plant.parts`, and the parts installed
packages declare under the entry-point group ``exosmc.plant_parts`` (each a class with its
``part_name``, registered like a built-in one; its ``[plant.<part_name>]`` table then works as
theirs). A part from a file is named in its table instead (``kind = "path/to/file.py:Class"``)."""

from __future__ import annotations

import importlib
import pkgutil

from exosmc.plant import parts
from exosmc.plant.contract import PART_TYPES, register_part
from exosmc.plugins import entry_point_classes

#: Entry-point group of pip-installed plant parts.
ENTRY_POINT_GROUP = "exosmc.plant_parts"

_scanned = False


def part_types() -> dict[str, type]:
    """Part classes by ``part_name``, ordered by their ``rank`` (the order of reports and TOML)."""
    global _scanned
    if not _scanned:
        for module in sorted(pkgutil.iter_modules(parts.__path__), key=lambda m: m.name):
            importlib.import_module(f"{parts.__name__}.{module.name}")
        for cls in entry_point_classes(ENTRY_POINT_GROUP).values():
            if getattr(cls, "part_name", None) not in PART_TYPES:
                register_part(cls)
        _scanned = True
    ordered = sorted(PART_TYPES.values(), key=lambda cls: (getattr(cls, "rank", 100), cls.part_name))
    return {cls.part_name: cls for cls in ordered}


def rescan() -> None:
    """Look again for modules in :mod:`exosmc.plant.parts`."""
    global _scanned
    _scanned = False
    part_types()
