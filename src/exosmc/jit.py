"""Numba (a core dependency): one way to compile a kernel, the finiteness check that guards every
compiled call, and :func:`interpreted`, a kernel's own code run by the Python interpreter."""

from __future__ import annotations

import hashlib
import os
import shutil
import threading
import time
from pathlib import Path

import types
import warnings

import numba
from numba.core.errors import NumbaExperimentalFeatureWarning

#: Numba is a core dependency; kept for the callers that once asked.
AVAILABLE = True

#: A cache directory of another version of the sources is removed when unused for this long, s.
STALE_CACHE_AGE = 7 * 86400


def source_digest() -> str:
    """A digest of every source file of the package (16 hex digits)."""
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: The kinds of :func:`cache_directory` (and the compiled code's, "numba"): only these are cleaned up.
CACHE_KINDS = ("numba", "task")
#: The digest of the package's sources, once (:func:`source_digest`); None where they cannot be read.
_DIGEST: str | None = None


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/exosmc`` (``~/.cache/exosmc`` by default)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "exosmc"


def cache_directory(kind: str) -> Path | None:
    """Where a result that this version's code computes deterministically is kept between
    processes: ``cache_root()/<kind>-<source digest>``, so that an edit of any source file starts
    a new one (None without a home or readable sources). Unused ones go as the compiled code's."""
    try:
        return cache_root() / f"{kind}-{_DIGEST or source_digest()}"
    except (OSError, RuntimeError):
        return None


def _place_cache() -> None:
    """Numba's cache of a compiled function is keyed by its own file only, not by the files of the
    kernels it calls and inlines: after an edit of one kernel, a cached caller would silently run
    the old code. So the cache lives in a directory named after a digest of all the package's
    sources (``~/.cache/exosmc/numba-<digest>``), unless NUMBA_CACHE_DIR is set; the directories of
    other versions (compiled code and :func:`cache_directory`'s) are removed once unused for
    :data:`STALE_CACHE_AGE`."""
    global _DIGEST
    try:
        _DIGEST = source_digest()
        root = cache_root()
        for kind in CACHE_KINDS:
            here = root / f"{kind}-{_DIGEST}"
            if here.is_dir():
                os.utime(here)  # in use: keep it
        if not os.environ.get("NUMBA_CACHE_DIR"):
            numba.config.CACHE_DIR = str(root / f"numba-{_DIGEST}")
        if root.is_dir():
            for other in (d for kind in CACHE_KINDS for d in root.glob(f"{kind}-*")):
                if not other.name.endswith(_DIGEST) and time.time() - other.stat().st_mtime > STALE_CACHE_AGE:
                    shutil.rmtree(other, ignore_errors=True)
    except (OSError, RuntimeError):  # no home, unreadable sources: numba's own places
        pass


_place_cache()


def compile_kernel(function, signature=None, **options):
    """``numba.njit`` with an on-disk cache where numba can place one, without it otherwise: a HOME
    or a site-packages that cannot be written must not stop ``import exosmc`` (it only costs the
    compilation at each start).

    A ``signature`` (a numba signature) is compiled for by :func:`ready`, at first use rather
    than at import, and is then the kernel's only one: that is what lets it be passed to other
    compiled code as a first-class function (the closed loop takes each controller's law so), and
    keeps a cached compiled caller valid whichever law it is given."""
    try:
        kernel = numba.njit(cache=True, **options)(function)
    except (RuntimeError, OSError):  # "cannot cache function ...: no locator available"
        kernel = numba.njit(cache=False, **options)(function)
    if signature is not None:
        kernel._exosmc_signature = signature
    return kernel


_READY = threading.Lock()
#: Called as ``on_compile(name)`` just before a kernel is compiled rather than loaded from the
#: on-disk cache (the first run after an install or an edit of the package): the command line says
#: so on the screen. None: nothing is said.
on_compile = None


def _in_cache(kernel) -> bool:
    """Whether the on-disk cache holds an index for ``kernel`` (then it is loaded, not compiled)."""
    try:
        return Path(kernel._cache._cache_file._index_path).is_file()
    except AttributeError:  # no cache, or another numba's layout: say nothing either way
        return True


def ready(kernel):
    """``kernel`` compiled for the signature given to :func:`compile_kernel` (once, whichever thread
    asks first; from the cache when it is there), with no other compilation allowed; unchanged
    without one or without numba."""
    signature = getattr(kernel, "_exosmc_signature", None)
    if signature is not None and not kernel.signatures:
        with _READY, warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
            if not kernel.signatures:
                if on_compile is not None and not _in_cache(kernel):
                    on_compile(getattr(kernel, "__name__", "kernel"))
                kernel.compile(signature)
                kernel.disable_compile()
    return kernel


def python_function(kernel):
    """The Python function a compiled kernel was made from (``kernel`` itself without numba)."""
    return getattr(kernel, "py_func", kernel)


def interpreted(kernel, **callees):
    """``kernel``'s own code (the same code object, not a copy of its source) run by the Python
    interpreter, with the compiled functions it calls by name replaced by ``callees`` (their
    interpreted versions, say): so a kernel that calls Python callables, such as the adapters of
    components without kernels, runs unchanged."""
    function = python_function(kernel)
    scope = {**function.__globals__, **callees}
    twin = types.FunctionType(function.__code__, scope, function.__name__, function.__defaults__,
                              function.__closure__)
    twin.__doc__, twin.__qualname__ = function.__doc__, function.__qualname__
    return twin


def _all_finite(arrays) -> bool:
    for array in arrays:
        for value in array:
            if not value - value == 0.0:  # NaN and +-inf give NaN
                return False
    return True


#: all_finite(tuple of C-contiguous float64 1-D arrays) -> bool; about 1 microsecond for five 7-vectors with numba.
all_finite = compile_kernel(_all_finite)
