"""Versions of the package and what it runs on, for summaries."""

from __future__ import annotations

import functools
import platform
from importlib import metadata


def versions() -> dict[str, str]:
    """Python, exosmc and its main dependencies' versions (a fresh dict)."""
    return dict(_versions())


@functools.cache  # a process runs on one set of installed packages; looking them up costs ~40 ms
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("exosmc", "numpy", "scipy", "matplotlib", "pin", "mujoco"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out
