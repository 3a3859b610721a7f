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

:func:`one_thread` keeps a pool's worker process (one a core) to one BLAS thread: OpenBLAS starts
a thread a core in every process, and the NumPy products a worker makes between runs (building
plants, metrics) then wake threads that spin on the core the other worker computes on. On two cores a
``device`` campaign's shares each took 38 % longer on two workers than on one; with one BLAS
thread a worker, about 10 % longer.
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


def one_thread() -> None:
    """Limit this process's BLAS and OpenMP pools to one thread: those loaded (threadpoolctl) and,
    through the environment, those loaded later."""
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"
    from threadpoolctl import threadpool_limits  # deferred: only pool workers need it

    threadpool_limits(1)


#: What :func:`pin_openblas_kernels` found or set when exosmc was imported.
PINNED = pin_openblas_kernels()
