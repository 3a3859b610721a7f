"""Classes from outside the package: ``path/to/file.py:ClassName`` or ``package.module:ClassName``
references, and the classes pip-installed packages declare under an entry-point group.

Every registry (controllers, sensors, actuators, monitors, plant parts) loads outside classes
through :func:`load_reference` and :func:`entry_point_classes`.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings
import zlib
from importlib import metadata
from pathlib import Path


class PluginError(ValueError):
    """An outside class cannot be found or loaded; the message names it and the reason."""


def is_reference(text: str) -> bool:
    """True for ``file.py:Class`` or ``package.module:Class`` (not a registered name)."""
    return isinstance(text, str) and ":" in text


def load_reference(ref: str, what: str) -> type:
    """The class ``ref`` names; ``what`` (``"controller"``, ``"sensors.kind"``, ...) starts every message.

    A file is loaded as a module named after its resolved path (the same in every process, so its
    classes pickle); a module is imported.
    """
    source, _, attr = ref.rpartition(":")
    if not source or not attr.isidentifier():
        raise PluginError(f"{what} {ref!r}: expected path/to/file.py:ClassName or package.module:ClassName")
    if source.endswith(".py") or "/" in source or "\\" in source:
        path = Path(source).expanduser()
        if not path.is_file():
            raise PluginError(f"{what} {ref!r}: file {source} not found")
        module_name = f"exosmc_user_{zlib.crc32(str(path.resolve()).encode()):08x}"
        if module_name in sys.modules:
            module = sys.modules[module_name]
        else:
            try:
                spec = importlib.util.spec_from_file_location(module_name, path)
                module = importlib.util.module_from_spec(spec)
                sys.modules[module_name] = module  # dataclasses and pickling look the module up
                spec.loader.exec_module(module)
            except Exception as error:
                sys.modules.pop(module_name, None)
                raise PluginError(f"{what} {ref!r}: {source} does not load ({type(error).__name__}: {error})") from None
    else:
        try:
            module = importlib.import_module(source)
        except Exception as error:
            raise PluginError(f"{what} {ref!r}: module {source} does not load "
                              f"({type(error).__name__}: {error})") from None
    cls = getattr(module, attr, None)
    if cls is None:
        raise PluginError(f"{what} {ref!r}: {source} has no {attr}")
    return cls


def entry_point_classes(group: str) -> dict[str, type]:
    """The classes installed packages declare under ``group`` (``name = "module:Class"``), by name;
    one that does not load is skipped with a warning (it must not stop the built-in ones)."""
    found = {}
    for entry in metadata.entry_points(group=group):
        try:
            found[entry.name] = entry.load()
        except Exception as error:
            warnings.warn(f"exosmc: plugin {entry.name!r} ({entry.value}) of {group} not loaded: {error}", stacklevel=2)
    return found


__all__ = ["PluginError", "entry_point_classes", "is_reference", "load_reference"]
