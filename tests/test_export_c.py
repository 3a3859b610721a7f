"""Every built-in law as C (``exosmc export c``), compiled with the machine's ``cc``, against its own
kernel: bit for bit on random states and along recorded closed-loop runs, the harness included.

Skipped where there is no C compiler (``.ci/run`` installs one where it is missing).
"""

from __future__ import annotations

import contextlib
import io
import re
import shutil
import subprocess

import numpy as np
import pytest

from exosmc.cli import main
from exosmc.control import registry
from exosmc.jit import ready
from exosmc.control.c_law import CLibrary, compile_library
from exosmc.control.export_c import CFLAGS, export_c, export_files
from exosmc.experiments import Config, build
from exosmc.experiments.runs import run_controller
from exosmc.model import load_robot

from conftest import each_task_solved_once
from tiers import slow_but

ROBOT = load_robot()
NAMES = tuple(registry.builtin_names())
CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on PATH; .ci/run installs one")


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


class Compiled:
    """One law's C, built as a shared library with ``flags`` (no warning allowed), called through
    ctypes by the package's own :class:`~exosmc.control.c_law.CLibrary`."""

    def __init__(self, controller, directory, flags=CFLAGS):
        self.controller = controller
        self.export = export_c(controller)
        self.c = CLibrary(compile_library(self.export, directory, flags), self.export.ident)

    def reset(self):
        self.c.reset()

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = np.zeros(self.export.n)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (q, dq, q_d, dq_d, ddq_d)]
        return self.c.torque(float(t), *arrays, tau), tau


class Kernel:
    """The same law's kernel on arrays of its own, as one run of the closed loop holds them."""

    def __init__(self, controller):
        self.k = controller.law_kernel
        self.n = controller.robot.n
        self.initial = controller.initial_state(self.n)
        self.reset()

    def reset(self):
        self.state, self.signals, self.applied, self.work = self.k.run_arrays(self.initial)

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        tau = np.zeros(self.n)
        status = ready(self.k.function)(self.k.model, float(t), q, dq, q_d, dq_d, ddq_d, self.applied, self.k.gains,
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


@pytest.mark.parametrize("name", slow_but(NAMES, "ppf-ftsmc"))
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


@pytest.mark.parametrize("name", ["ppf-ftsmc", "sta-tde"])
@pytest.mark.slow
def test_implementation_c_runs_the_exported_law_in_the_closed_loop_as_the_kernel(name):
    """``[controller] implementation = "c"``: the closed loop calls the compiled C through ctypes
    (its reference mode), and the run is the kernel's (to 1e-9 rad; it is the same to the bit)."""
    setup = build(Config.from_toml(None).replace(duration=2.0))
    kernel = run_controller(setup, name)
    c_setup = build(Config.from_toml(None).replace(duration=2.0, law="c"))
    with pytest.warns(Warning, match="reference loop"):
        exported = run_controller(c_setup, name)
    assert type(c_setup.controller(name)).__name__ == "CLaw" and exported.info.loop == "reference"
    assert np.abs(exported.q - kernel.q).max() <= 1e-9
    assert np.array_equal(exported.tau_cmd, kernel.tau_cmd)
    assert exported.counters.get("funnel_exits") == kernel.counters.get("funnel_exits")
    for signal, values in kernel.signals.items():
        np.testing.assert_array_equal(exported.signals[signal], values)


def test_implementation_is_checked_and_written_into_the_merged_configuration(tmp_path):
    from exosmc.experiments.config import ConfigError

    path = tmp_path / "c.toml"
    path.write_text('[controller]\nimplementation = "c"\n\n[controller.ppf-ftsmc]\nbeta_4 = 0.5\n')
    config = Config.from_toml(path)
    assert config.law == "c" and config.controller_gains("ppf-ftsmc") == {"beta_4": 0.5}
    assert config.merged(7)["controller"]["implementation"] == "c"
    assert "implementation" not in Config.from_toml(None).merged(7)["controller"]  # as before
    assert Config.from_dict(config.merged(7)).law == "c"  # the saved configuration reads back
    path.write_text('[controller]\nimplementation = "fortran"\n')
    with pytest.raises(ConfigError, match=r"controller.implementation: 'fortran' is unknown \(allowed: kernel, c\)"):
        Config.from_toml(path)


@pytest.mark.parametrize("name", ["ppf-ftsmc", "sta-tde"])
def test_another_robot_file_gives_its_own_model_in_the_c(tmp_path, name):
    """A four-joint arm of other masses and lengths: the C's model is that file's, its law the
    same kernel's, equal to the bit."""
    import tomllib

    from exosmc.robots import DEFAULT_ROBOT_FILE
    from test_robot_file import _write_toml

    document = tomllib.loads(DEFAULT_ROBOT_FILE.read_text())
    document["joint"] = document["joint"][:4]
    for joint in document["joint"]:
        joint["mass"] *= 1.7
        joint["d"] *= 1.3
    path = tmp_path / "arm4.toml"
    _write_toml(path, document)
    robot = load_robot(path)
    assert robot.n == 4
    from exosmc.control.laws.sta_tde import m_bar_rule

    gains = {"M_bar": m_bar_rule(robot)} if name == "sta-tde" else {}  # its default is for 7 joints
    controller = registry.make_controller(name, robot, **gains)
    c = Compiled(controller, tmp_path)
    assert "#define EXOSMC_" + c.export.ident.upper() + "_JOINTS 4" in c.export.header
    kernel = Kernel(controller)
    rng = np.random.default_rng(4)
    lo, hi = robot.joint_limits
    for _ in range(2000):  # one state through the sequence: the stateful law's memory too
        q, dq = rng.uniform(lo, hi), rng.normal(0.0, 1.0, 4)
        sample = (rng.uniform(0, 8), q, dq, np.clip(q + rng.normal(0, 0.02, 4), lo, hi), dq + rng.normal(0, 0.1, 4),
                  rng.normal(0, 2.0, 4))
        status_c, tau_c = c.torque(*sample)
        status_k, tau_k = kernel.torque(*sample)
        assert status_c == status_k and np.array_equal(_bits(tau_c), _bits(tau_k))


def _loops_while(x):
    y = 0.0
    while y < x:
        y += 1.0
    return y


def _cubes(x):
    return x ** 3


def test_a_construct_outside_the_kernels_subset_is_refused_naming_the_function_and_line():
    from exosmc.cgen import TranslationError, Unit

    with pytest.raises(TranslationError, match=r"test_export_c\._loops_while \(line \d+\): While is not supported"):
        Unit("t").function(_loops_while, ("double",))
    with pytest.raises(TranslationError, match=r"_cubes \(line \d+\): an integer power other than x \*\* 2"):
        Unit("t").function(_cubes, ("long",))
    with pytest.raises(TranslationError, match=r"_cubes \(line \d+\): an integer power") as caught:
        Unit("t").function(_cubes, ("double",))
    line = int(re.search(r"line (\d+)", str(caught.value))[1])
    assert "x ** 3" in open(__file__).read().splitlines()[line - 1]
