"""Every plant part by name, found by scanning :mod:`exosmc.plant.parts`."""

from __future__ import annotations

import importlib
import pkgutil

from exosmc.plant import parts
from exosmc.plant.contract import PART_TYPES

_scanned = False


def part_types() -> dict[str, type]:
    """Part classes by ``part_name``, ordered by their ``rank`` (the order of reports and TOML)."""
    global _scanned
    if not _scanned:
        for module in sorted(pkgutil.iter_modules(parts.__path__), key=lambda m: m.name):
            importlib.import_module(f"{parts.__name__}.{module.name}")
        _scanned = True
    ordered = sorted(PART_TYPES.values(), key=lambda cls: (getattr(cls, "rank", 100), cls.part_name))
    return {cls.part_name: cls for cls in ordered}


def rescan() -> None:
    """Look again for modules in :mod:`exosmc.plant.parts`."""
    global _scanned
    _scanned = False
    part_types()
