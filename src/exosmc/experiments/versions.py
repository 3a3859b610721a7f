"""Versions of the package and what it runs on, for summaries."""

from __future__ import annotations

import platform
from importlib import metadata


def versions() -> dict[str, str]:
    """Python, exosmc and its main dependencies' versions."""
    out = {"python": platform.python_version()}
    for dist in ("exosmc", "numpy", "scipy", "matplotlib", "pin", "mujoco"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out
