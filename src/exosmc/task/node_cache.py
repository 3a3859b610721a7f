"""The task's inverse-kinematics nodes kept on disk between processes.

Solving the nodes is about a second of every command's start (a few thousand damped least-squares
iterations in NumPy) and gives the same bits every time for the same robot, task and code: so the
solved nodes are kept in :func:`exosmc.jit.cache_directory` ``("task")``, a directory named after
the digest of the package's sources, one ``.npy`` file a task keyed by the SHA-256 of everything
the solution depends on (the robot's parameters, the inverse kinematics' settings, the nodes'
times and targets, the NumPy, SciPy and Pinocchio versions). A file that is missing, unreadable or
not what its key says is solved afresh and written again (whole or not at all); ``EXOSMC_TASK_CACHE=0``
turns the cache off.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np

from exosmc import jit
from exosmc.files import atomic_path

#: Environment variable: "0" turns the cache off.
SWITCH = "EXOSMC_TASK_CACHE"


def enabled() -> bool:
    return os.environ.get(SWITCH, "1") != "0"


def _versions() -> bytes:
    import pinocchio
    import scipy

    return f"{np.__version__}|{scipy.__version__}|{pinocchio.__version__}".encode()


def _update(digest, value) -> None:
    if isinstance(value, np.ndarray):
        digest.update(f"{value.dtype.str}{value.shape}".encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value):
        for field in dataclasses.fields(value):
            digest.update(field.name.encode())
            _update(digest, getattr(value, field.name))
    elif isinstance(value, (tuple, list)):
        digest.update(f"[{len(value)}".encode())
        for item in value:
            _update(digest, item)
    else:
        digest.update(repr(value).encode())


def key(robot_parameters, ik_settings: dict, nodes: list, targets: list) -> str:
    """The SHA-256 (hex) of what the solved nodes depend on."""
    digest = hashlib.sha256(_versions())
    _update(digest, robot_parameters)
    _update(digest, sorted(ik_settings.items()))
    _update(digest, [np.asarray(t, dtype=float) for t in nodes])
    _update(digest, [np.asarray(x, dtype=float) for x in targets])
    return digest.hexdigest()


def _path(name: str) -> Path | None:
    directory = jit.cache_directory("task")
    return None if directory is None else directory / f"{name}.npy"


def load(name: str, shape: tuple) -> np.ndarray | None:
    """The nodes stored under ``name``, (total nodes, n) rad, or None (not there, unreadable, not
    that shape, not finite)."""
    path = _path(name) if enabled() else None
    if path is None or not path.is_file():
        return None
    try:
        nodes = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    if nodes.shape != shape or nodes.dtype != np.float64 or not np.all(np.isfinite(nodes)):
        return None
    return nodes


def store(name: str, nodes: np.ndarray) -> None:
    """Keep ``nodes`` under ``name``, whole or not at all; quietly nothing where the cache cannot
    be written (it only costs the solution at the next start)."""
    path = _path(name) if enabled() else None
    if path is None:
        return
    try:
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.save(f, nodes, allow_pickle=False)
    except OSError:
        pass
