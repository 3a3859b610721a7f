"""Every built-in law as C (``exosmc export c``), compiled with the machine's ``cc``, against its own
kernel: bit for bit on random states and along recorded closed-loop runs, the harness included.

Skipped where there is no C compiler (``.ci/run`` installs one where it is missing).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import re
import shutil
import subprocess

import numpy as np
import pytest

from exosmc.cli import main
from exosmc.control import registry
from exosmc.control.export_c import CFLAGS, export_c, export_files
from exosmc.experiments import Config, build
from exosmc.experiments.runs import run_controller
from exosmc.model import load_robot

from conftest import each_task_solved_once

ROBOT = load_robot()
NAMES = tuple(registry.builtin_names())
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on PATH; .ci/run installs one")
DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


class Compiled:
    """One law's C, built as a shared library with ``flags``, called through ctypes."""

    def __init__(self, controller, directory, flags=CFLAGS):
        self.controller = controller
        self.export = export_c(controller)
        for name, text in self.export.files.items():
            (directory / name).write_text(text)
        library = directory / f"lib{self.export.ident}.so"
        source = directory / f"exosmc_{self.export.ident}.c"
        run = subprocess.run([CC, *flags.split(), "-shared", "-fPIC", str(source), "-o", str(library), "-lm"],
                             capture_output=True, text=True)
        assert run.returncode == 0 and run.stderr == "", run.stderr  # not a warning
        self.lib = ctypes.CDLL(str(library))
        p = f"exosmc_{self.export.ident}"
        size = getattr(self.lib, f"{p}_state_size")
        size.restype = ctypes.c_size_t
        self.state = ctypes.create_string_buffer(size())
        self._init = getattr(self.lib, f"{p}_init")
        self._reset = getattr(self.lib, f"{p}_reset")
        self._torque = getattr(self.lib, f"{p}_torque")
        self._torque.restype = ctypes.c_int
        self._torque.argtypes = [ctypes.c_void_p, ctypes.c_double] + [DOUBLE_P] * 6
        self._init(self.state)

    def reset(self):
        self._reset(self.state)

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = np.zeros(self.export.n)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, dq, q_d, dq_d, ddq_d)] + [tau]
        status = self._torque(self.state, float(t), *(a.ctypes.data_as(DOUBLE_P) for a in arrays))
        return status, tau


class Kernel:
    """The same law's kernel on arrays of its own, as one run of the closed loop holds them."""

    def __init__(self, controller):
        self.k = controller.law_kernel
        self.initial = controller.initial_state(ROBOT.n)
        self.reset()

    def reset(self):
        self.state, self.signals, self.applied, self.work = self.k.run_arrays(self.initial)

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = np.zeros(ROBOT.n)
        status = self.k.function(self.k.model, float(t), q, dq, q_d, dq_d, ddq_d, self.applied, self.k.gains,
                                 self.state, self.signals, tau, self.work)
        self.applied[:] = tau
        return status, tau


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    out = {}
    for name in NAMES:
        directory = tmp_path_factory.mktemp(name)
        out[name] = Compiled(registry.make_controller(name, ROBOT), directory)
    return out


def _random_states(rng, count):
    """``count`` states within the joint limits; every third with e = 0 and de = 0 exactly (so s = 0)."""
    lo, hi = ROBOT.joint_limits
    n = ROBOT.n
    for j in range(count):
        q = rng.uniform(lo, hi)
        dq = rng.normal(0.0, 1.0, n)
        exact = j % 3 == 0
        q_d = q.copy() if exact else np.clip(q + rng.normal(0.0, 0.02, n), lo, hi)
        dq_d = dq.copy() if exact else dq + rng.normal(0.0, 0.1, n)
        yield rng.uniform(0.0, 8.0), q, dq, q_d, dq_d, rng.normal(0.0, 2.0, n)


def _bits(a):
    return np.asarray(a, dtype=float).view(np.int64)


@pytest.mark.parametrize("name", NAMES)
def test_the_c_equals_the_kernel_bit_for_bit_on_10000_random_states(compiled, name):
    c, kernel = compiled[name], Kernel(compiled[name].controller)
    rng = np.random.default_rng(2023)
    for sample in _random_states(rng, 10000):
        c.reset()
        kernel.reset()
        status_c, tau_c = c.torque(*sample)
        status_k, tau_k = kernel.torque(*sample)
        assert status_c == status_k and np.array_equal(_bits(tau_c), _bits(tau_k)), (name, sample)


@pytest.fixture(scope="module")
def recorded():
    """Each law's closed-loop run of the paper's experiment (8 s), as the loop recorded it."""
    setup = build(Config.from_toml(None))
    return {name: run_controller(setup, name) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_the_c_reproduces_the_commands_of_a_recorded_run_sample_by_sample(compiled, recorded, name):
    """Fed what the controller measured and the reference, one state through the run, the C
    commands what the closed loop's kernel commanded, at every sample, to the bit (the stateful
    laws keep their memory and the torque they commanded)."""
    c, result = compiled[name], recorded[name]
    c.reset()
    commanded = np.array([c.torque(t, *row)[1] for t, *row in zip(result.t, result.q_meas, result.dq_meas,
                                                                   result.q_d, result.dq_d, result.ddq_d)])
    assert len(commanded) == len(result.t) > 1000
    assert np.array_equal(_bits(commanded), _bits(result.tau_cmd)), name


def test_with_contraction_the_c_stays_within_1e_12(tmp_path, recorded):
    """-ffp-contract=fast with the machine's FMA: the last bits may move, the torque stays within
    1e-12 of the kernel's, relative to the largest torque of the run."""
    name = "ppf-ftsmc"
    c = Compiled(registry.make_controller(name, ROBOT), tmp_path, flags=CFLAGS + " -ffp-contract=fast -march=native")
    result = recorded[name]
    commanded = np.array([c.torque(t, *row)[1] for t, *row in zip(result.t, result.q_meas, result.dq_meas,
                                                                   result.q_d, result.dq_d, result.ddq_d)])
    scale = np.abs(result.tau_cmd).max()
    assert np.abs(commanded - result.tau_cmd).max() <= 1e-12 * scale


def test_a_non_finite_input_is_refused_with_zero_torque(compiled):
    c = compiled["ppf-ftsmc"]
    c.reset()
    q = np.full(ROBOT.n, 0.3)
    for bad in (np.nan, np.inf):
        x = q.copy()
        x[3] = bad
        status, tau = c.torque(1.0, x, q * 0, q, q * 0, q * 0)
        assert status == -1 and not tau.any()
    status, tau = c.torque(float("nan"), q, q * 0, q, q * 0, q * 0)
    assert status == -1 and not tau.any()
    assert c.torque(1.0, q, q * 0, q, q * 0, q * 0)[0] == 0


def test_the_source_needs_only_math_h_and_the_header_says_joints_units_and_gains():
    controller = registry.make_controller("ppf-ftsmc", ROBOT, beta_4=0.7)
    export = export_c(controller)
    includes = re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", export.source)
    assert includes == ["math.h", "exosmc_ppf_ftsmc.h"]
    assert re.findall(r"#include\s*<([^>]+)>", export.header) == ["stddef.h"]
    assert "#define EXOSMC_PPF_FTSMC_JOINTS 7" in export.header
    for i, link in enumerate(ROBOT.params.links, start=1):
        assert f" *   {i}. {link.name}" in export.header
    assert "q: rad" in export.header and "tau: N m" in export.header
    assert " *   beta_4 = 0.70000000000000007" in export.header or " *   beta_4 = 0.69999999999999996" in export.header
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", export.source)  # no dynamic memory
    mutable = re.findall(r"^(?:static )?(?!const)(?:double|long|int) \w+\s*[=;\[]", export.source, re.M)
    assert mutable == []  # no mutable global: the tables are static const, all else in the state


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def test_export_c_writes_a_directory_whose_harness_builds_and_reproduces_a_run(tmp_path, recorded):
    (tmp_path / "gains.toml").write_text("[controller.sta-tde]\n")
    code, out, err = _cli(["export", "c", "--controller", "sta-tde", "--out", tmp_path / "c"])
    assert code == 0, err
    files = {p.name for p in (tmp_path / "c").iterdir()}
    assert {"exosmc_sta_tde.c", "exosmc_sta_tde.h", "main.c", "Makefile", "README"} <= files
    make = shutil.which("make")
    if make:
        build_run = subprocess.run([make, "-C", str(tmp_path / "c")], capture_output=True, text=True)
    else:
        build_run = subprocess.run([CC, *CFLAGS.split(), "-o", "harness", "main.c", "exosmc_sta_tde.c", "-lm"],
                                   cwd=tmp_path / "c", capture_output=True, text=True)
    assert build_run.returncode == 0 and "warning" not in build_run.stderr, build_run.stderr
    result = recorded["sta-tde"]
    samples = np.column_stack([result.t, result.q_meas, result.dq_meas, result.q_d, result.dq_d, result.ddq_d])
    np.savetxt(tmp_path / "samples.csv", samples, delimiter=",", fmt="%.17g", header="t,q..", comments="")
    run = subprocess.run([str(tmp_path / "c" / "harness"), str(tmp_path / "samples.csv"), str(tmp_path / "tau.csv")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    torques = np.loadtxt(tmp_path / "tau.csv", delimiter=",", skiprows=1)
    assert np.array_equal(_bits(torques[:, 1:8]), _bits(result.tau_cmd)) and not torques[:, 8].any()
    timing = re.fullmatch(r"exosmc_sta_tde_torque: median ([0-9.]+) us, worst ([0-9.]+) us per call \(100000 calls\)\n",
                          run.stderr)
    assert timing and 0 < float(timing[1]) <= float(timing[2])


def test_export_c_takes_the_configs_gains(tmp_path):
    (tmp_path / "gains.toml").write_text("[controller.ppf-ftsmc]\nbeta_4 = 0.9\n")
    code, _, err = _cli(["export", "c", "--controller", "ppf-ftsmc", "--config", tmp_path / "gains.toml",
                         "--out", tmp_path / "c"])
    assert code == 0, err
    controller = registry.make_controller("ppf-ftsmc", ROBOT, beta_4=0.9)
    assert (tmp_path / "c" / "exosmc_ppf_ftsmc.c").read_text() == export_files(controller)["exosmc_ppf_ftsmc.c"]


@pytest.mark.parametrize("argv, message", [
    (["export", "c", "--out", "x"], "c: needs --controller NAME and --out DIR"),
    (["export", "c", "--controller", "nope", "--out", "x"], "controller 'nope' is unknown"),
    (["export", "c", "--controller", "ppf-ftsmc", "--robot", "r.toml", "--out", "x"], "--robot/--no-limits: not for c"),
    (["export", "urdf", "--controller", "ppf-ftsmc"], "--controller: only for c"),
])
def test_export_c_refuses_bad_options_in_one_line(tmp_path, argv, message):
    argv = [a if a != "x" else tmp_path / "x" for a in argv]
    code, _, err = _cli(argv)
    assert code == 2 and err.count("\n") == 1 and message in err, err
