"""Every controller by name: the built-in ones (one module each in :mod:`exosmc.control.laws`,
found by scanning that package), pip-installed plugins (entry-point group ``exosmc.controllers``),
and classes from outside the package named as ``path/to/file.py:ClassName`` or
``package.module:ClassName``.

The command line's choices, the TOML schema of ``[controller.<name>]`` with its defaults, the plot
styles and the experiments' controller lists all come from here.
"""

from __future__ import annotations

import importlib
import pkgutil
import warnings
import zlib
from importlib import metadata

from exosmc.control import laws
from exosmc.control.contract import REGISTERED
from exosmc.control.gains import GainError, gain_defaults
from exosmc.plugins import PluginError, load_reference

#: Entry-point group of pip-installed controller plugins: ``name = "package.module:Class"``.
ENTRY_POINT_GROUP = "exosmc.controllers"

#: Colours for controllers that declare none (colour-blind-safe Okabe-Ito hues), by a hash of the name.
FALLBACK_COLORS = ("#cc79a7", "#e69f00", "#56b4e9", "#8c564b", "#7f7f7f", "#bcbd22")


class ControllerError(ValueError):
    """A controller cannot be found, loaded or built; the message names it and the reason."""


_plugins: dict[str, type] = {}
_loaded_refs: dict[str, type] = {}  # by controller name
_by_reference: dict[str, type] = {}  # by "file.py:Class" as given
_scanned = False


def _scan() -> None:
    """Import every module of :mod:`exosmc.control.laws` (each registers itself) and load plugins."""
    global _scanned
    if _scanned:
        return
    for module in sorted(pkgutil.iter_modules(laws.__path__), key=lambda m: m.name):
        importlib.import_module(f"{laws.__name__}.{module.name}")
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = entry.load()
            _check_class(cls, f"plugin {entry.name!r} ({entry.value})")
        except Exception as error:  # a broken plugin must not stop the built-in controllers
            warnings.warn(f"exosmc: controller plugin {entry.name!r} ({entry.value}) not loaded: {error}",
                          stacklevel=2)
            continue
        if cls.name not in REGISTERED:
            _plugins[cls.name] = cls
    _scanned = True


def rescan() -> None:
    """Look again for modules in :mod:`exosmc.control.laws` and for installed plugins."""
    global _scanned
    _scanned = False
    _plugins.clear()
    _scan()


def _builtin() -> list[type]:
    """The registered classes in their documented order (``rank``, then name)."""
    _scan()
    return sorted(REGISTERED.values(), key=lambda cls: (getattr(cls, "rank", 100), cls.name))


def _known() -> dict[str, type]:
    return {cls.name: cls for cls in _builtin()} | _plugins | _loaded_refs


def names() -> tuple[str, ...]:
    """Names of the built-in and plugin controllers (and of any class loaded by reference so far)."""
    return tuple(_known())


def builtin_names() -> tuple[str, ...]:
    """Names of the controllers that come with the package, in their documented order."""
    return tuple(cls.name for cls in _builtin())


def is_reference(text: str) -> bool:
    """True for ``file.py:Class`` or ``package.module:Class`` (not a registered name)."""
    return ":" in text


def _check_class(cls, where: str) -> type:
    if not isinstance(cls, type):
        raise ControllerError(f"{where}: not a class")
    if not isinstance(getattr(cls, "name", None), str) or not cls.name:
        raise ControllerError(f"{where}: the class has no 'name' string attribute")
    for method in ("torque", "reset"):
        if not callable(getattr(cls, method, None)):
            raise ControllerError(f"{where}: the class has no {method}() method")
    return cls


def _load_reference(ref: str) -> type:
    try:
        cls = load_reference(ref, "controller")
    except PluginError as error:
        raise ControllerError(str(error)) from None
    return _check_class(cls, f"controller {ref!r}")


def controller_class(ref: str) -> type:
    """The class of a controller given by name or by ``file.py:Class`` / ``module:Class``.

    Raises
    ------
    ControllerError
        If it is unknown or cannot be loaded; the message says why.
    """
    if not isinstance(ref, str):
        raise ControllerError(f"controller: expected a name or file.py:Class, got {ref!r}")
    if is_reference(ref):
        if ref not in _by_reference:
            cls = _load_reference(ref)
            known = _known()
            if cls.name in known and known[cls.name] is not cls:
                raise ControllerError(f"controller {ref!r}: its name {cls.name!r} is taken by another controller")
            _by_reference[ref] = _loaded_refs[cls.name] = cls
        return _by_reference[ref]
    known = _known()
    if ref not in known:
        raise ControllerError(f"controller {ref!r} is unknown; allowed: {', '.join(known)}, "
                              "or path/to/file.py:ClassName, or package.module:ClassName")
    return known[ref]


def declared_gains(cls) -> tuple | None:
    """The gains ``cls`` declares, or None when it declares none (its gains are passed as given)."""
    declared = getattr(cls, "declared_gains", None)
    return None if declared is None else tuple(declared)


def default_gains(cls) -> dict:
    """Default of each declared gain ({} for a class that declares none)."""
    declared = declared_gains(cls)
    return {} if declared is None else gain_defaults(declared)


def make_controller(ref: str, robot, **gains):
    """A controller by name (``ppf-ftsmc``, ...) or by ``file.py:Class`` / ``module:Class``.

    Raises
    ------
    GainError
        A declared gain is unknown or out of range (the message names it).
    ControllerError
        The controller is unknown, does not load, or its constructor raised.
    """
    cls = controller_class(ref)
    try:
        return cls(robot, **gains)
    except GainError:
        raise
    except Exception as error:
        if declared_gains(cls) is None and isinstance(error, TypeError):
            raise ControllerError(f"controller {ref!r}: constructor refused the gains "
                                  f"{sorted(gains)} ({error})") from None
        raise ControllerError(f"controller {ref!r}: constructor raised {type(error).__name__}: {error}") from None


def display_name(name: str) -> str:
    """How figures and tables show a controller (its ``display_name``, else its name)."""
    cls = _known().get(name)
    return getattr(cls, "display_name", name) if cls is not None else name


def color(name: str) -> str:
    """The colour of a controller in every figure (its ``color``, else a stable hashed one)."""
    cls = _known().get(name)
    declared = getattr(cls, "color", None) if cls is not None else None
    if isinstance(declared, str):
        return declared
    return FALLBACK_COLORS[zlib.crc32(name.encode()) % len(FALLBACK_COLORS)]
