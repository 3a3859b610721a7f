"""One set of OpenBLAS kernels on every x86-64 CPU, so that a run is the same bits on each.

NumPy's and SciPy's OpenBLAS choose their kernels as they are loaded, by the CPU: Haswell's on
AVX2 CPUs (AMD's included), SkylakeX's on Intel's AVX-512 ones, and the two round a matrix
product or a factorisation differently in the last bits. The task's fit goes through them (the
inverse kinematics' products and inverse, SciPy's banded spline solve) and a sliding-mode law
on the noisy device turns those bits into visible digits: with SkylakeX's kernels the ``device``
table's STA-TDE had another MSE in its second digit. :func:`pin_openblas_kernels` asks OpenBLAS
for Haswell's kernels (``OPENBLAS_CORETYPE``) on every CPU that has their instructions (AVX2
and FMA), before NumPy is loaded: ``import exosmc`` does it first thing, so every command, its
worker processes (which inherit the environment) and a script that imports exosmc before NumPy
compute the same fit. A user's own ``OPENBLAS_CORETYPE`` is left as it is; once NumPy is loaded
its kernels are chosen and nothing is changed.
"""

from __future__ import annotations

import os
import platform
import sys

#: The kernels asked for, and the instructions they need (``/proc/cpuinfo`` flags).
KERNELS = "Haswell"
NEEDS = frozenset({"avx2", "fma"})


def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags from ``/proc/cpuinfo`` (empty where there is none)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return frozenset(line.partition(":")[2].split())
    except OSError:
        pass
    return frozenset()


def pin_openblas_kernels() -> str | None:
    """Set ``OPENBLAS_CORETYPE`` to :data:`KERNELS` if nothing has chosen yet and the CPU can run
    them; the kernels in force (None: OpenBLAS's own choice)."""
    if "OPENBLAS_CORETYPE" in os.environ:
        return os.environ["OPENBLAS_CORETYPE"]
    if "numpy" in sys.modules or platform.machine().lower() not in ("x86_64", "amd64"):
        return None
    if not NEEDS <= cpu_flags():
        return None
    os.environ["OPENBLAS_CORETYPE"] = KERNELS
    return KERNELS


#: What :func:`pin_openblas_kernels` found or set when exosmc was imported.
PINNED = pin_openblas_kernels()
