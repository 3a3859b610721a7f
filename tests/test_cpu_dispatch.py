"""A run's numbers do not depend on which SIMD loops NumPy, or which kernels OpenBLAS, picks for this CPU.

NumPy chooses its ``exp``, ``log`` and ``power`` loops at import by the CPU's features (AVX2,
AVX-512), and on AVX-512 they differ from the C library's in the last bit; the task's time law and
the funnel once went through them, and a sliding-mode law turned that bit into a README digit
(:mod:`exosmc.libm`). Here the same script runs twice in fresh processes, once as NumPy finds the
CPU and once with every dispatched feature it found turned off (``NPY_DISABLE_CPU_FEATURES``):
the task solved afresh, the PPF-FTSMC's funnel, Levant's gains and a second of the FTSMC (whose
switching amplifies any difference in its input) must be the same bits. OpenBLAS's kernels are
pinned by ``import exosmc`` (:mod:`exosmc.blas`): checked by what OpenBLAS says it loaded.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from exosmc import blas, libm

SCRIPT = """
import hashlib
import numpy as np
import exosmc
from exosmc.experiments import Config, build
from exosmc.experiments.runs import run_controller
from exosmc.sim.estimators import levant

setup = build(Config().replace(seed=2023, scenario="paper"), controllers=["ppf-ftsmc", "ftsmc"])
t = np.linspace(0.0, setup.task.duration, 4001)
parts = [*setup.task.reference(t), setup.task.position(t)]
parts.append(setup.controller("ppf-ftsmc").funnel_bound(t))
parts.append(levant.coefficients(2, np.array([1.0, 37.5, 1e4])))
run = run_controller(setup, "ftsmc", duration=1.0)
parts += [run.q, run.tau]
print(hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest())
"""


def _dispatched_features() -> list[str]:
    umath = np._core._multiarray_umath if hasattr(np, "_core") else np.core._multiarray_umath
    return [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]


def _digest(**env) -> str:
    environment = {**os.environ, "EXOSMC_TASK_CACHE": "0", **env}  # the task solved afresh, both times
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=environment, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().splitlines()[-1]


def test_libm_is_the_c_library_bit_for_bit():
    x = np.random.default_rng(5).uniform(-30.0, 30.0, 20000)
    assert libm.exp(x).tobytes() == np.array([math.exp(v) for v in x]).tobytes()
    base = np.abs(x)
    for p in (3.0, 0.5, 1 / 3, 2.7):
        assert libm.power(base, p).tobytes() == np.array([math.pow(v, p) for v in base]).tobytes()
    assert libm.exp(0.5) == math.exp(0.5) and isinstance(libm.exp(0.5), float)
    assert libm.power(base.reshape(100, 200), 3).shape == (100, 200)


def test_libm_raises_where_numpy_would_return_inf_or_nan():
    with np.errstate(all="ignore"):
        assert np.isinf(np.exp(np.array([1000.0])))[0] and np.isnan(np.power(np.array([-8.0]), 1 / 3))[0]
    with pytest.raises(OverflowError):
        libm.exp(np.array([0.0, 1000.0]))
    with pytest.raises(ValueError):
        libm.power(np.array([8.0, -8.0]), 1 / 3)


@pytest.mark.slow
def test_a_run_is_the_same_bits_whatever_simd_loops_numpy_picks():
    features = _dispatched_features()
    if not features:
        pytest.skip("NumPy dispatches no SIMD loops on this CPU beyond its baseline: nothing to turn off")
    assert _digest() == _digest(NPY_DISABLE_CPU_FEATURES=" ".join(features))


def _loaded_kernels(code: str, **env) -> str:
    environment = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    done = subprocess.run([sys.executable, "-c", code], env={**environment, "OPENBLAS_VERBOSE": "2", **env},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout + done.stderr


def test_import_exosmc_pins_openblas_kernels_before_numpy_loads():
    runs_them = blas.NEEDS <= blas.cpu_flags() and sys.platform.startswith("linux")
    if not runs_them:
        pytest.skip("no AVX2 and FMA here (or no /proc/cpuinfo): OpenBLAS keeps its own choice")
    first = _loaded_kernels("import exosmc, os, numpy\n"
                            "print('pinned', os.environ['OPENBLAS_CORETYPE'], exosmc.blas.PINNED)")
    assert "Core: Haswell" in first and "pinned Haswell Haswell" in first
    late = _loaded_kernels("import numpy, os, exosmc\n"
                           "print('pinned', exosmc.blas.PINNED, 'OPENBLAS_CORETYPE' in os.environ)")
    assert "pinned None False" in late  # NumPy first: its kernels are chosen, nothing is changed
    own = _loaded_kernels("import exosmc; print('pinned', exosmc.blas.PINNED)", OPENBLAS_CORETYPE="Prescott")
    assert "pinned Prescott" in own and "Core: Haswell" not in own
