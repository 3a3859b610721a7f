"""The ``exosmc`` command line, called in-process through ``exosmc.cli.main(argv) -> int``.

User errors end with status 2 and exactly one line on standard error naming the problem; results
equal what the Python API gives for the same setup; the saved config.toml reproduces a run bit for
bit. Runs are 1 s long (the task itself is 8 s; the loop stops at --duration).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import each_task_solved_once

from exosmc.cli import main
from exosmc.files import is_complete
from exosmc.control import builtin_names, controller_class, default_gains
from exosmc.experiments import Config, build
from exosmc.experiments.runs import run_controller
from exosmc.robots import DEFAULT_ROBOT_FILE

HEADER = ",".join(["t"] + [f"{p}{i}" for p in ("q", "dq", "q_d", "tau") for i in range(1, 8)]
                  + ["x", "y", "z", "x_d", "y_d", "z_d"]
                  + [f"{p}{i}" for p in ("q_meas", "dq_meas", "tau_cmd") for i in range(1, 8)])
CONTROLLERS = builtin_names()
DEFAULT_GAINS = {name: default_gains(controller_class(name)) for name in CONTROLLERS}
GAIN_KEYS = list(DEFAULT_GAINS["ppf-ftsmc"])


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


def cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


# -- user errors ------------------------------------------------------------------------------------
def _bad_robot_file(tmp_path: Path) -> Path:
    """The default robot file with joint[2] (0-based, the third [[joint]]) given mass = -1."""
    text = Path(str(DEFAULT_ROBOT_FILE)).read_text(encoding="utf-8")
    masses = list(re.finditer(r"^mass = .*$", text, flags=re.M))
    assert len(masses) == 7
    m = masses[2]
    path = tmp_path / "bad_robot.toml"
    path.write_text(text[: m.start()] + "mass = -1.0" + text[m.end():], encoding="utf-8")
    return path


SIM = ["simulate", "--controller", "ppf-ftsmc", "--duration", "0.01", "--no-progress"]

# (id, argv after the command's common part, config text or None, fragments of the one stderr line)
ERROR_CASES = [
    ("unknown-controller", ["simulate", "--controller", "pid", "--out", "{out}"], None,
     ["controller 'pid' is unknown", "allowed: ppf-ftsmc, conventional-smc, computed-torque",
      "path/to/file.py:ClassName"]),
    ("unknown-scenario", SIM + ["--scenario", "worst", "--out", "{out}"], None,
     ["--scenario", "'worst'", "nominal", "paper"]),
    ("paper-unknown-scenario", ["paper", "--scenario", "worst", "--out", "{out}"], None, ["--scenario", "'worst'"]),
    ("dt-negative", SIM + ["--dt", "-1", "--out", "{out}"], None, ["--dt", "must be > 0", "-1"]),
    ("dt-not-a-number", SIM + ["--dt", "abc", "--out", "{out}"], None, ["--dt", "expected a number", "'abc'"]),
    ("dt-too-large", SIM + ["--dt", "0.1", "--out", "{out}"], None, ["sim.dt = 0.1", "(0, 0.05] s"]),
    ("duration-zero", SIM + ["--duration", "0", "--out", "{out}"], None, ["--duration", "must be > 0"]),
    ("duration-too-long", SIM + ["--duration", "1000", "--out", "{out}"], None, ["sim.duration = 1000", "(0, 600] s"]),
    ("seed-negative", SIM + ["--seed", "-1", "--out", "{out}"], None, ["--seed", "-1", ">= 0"]),
    ("seed-not-an-integer", SIM + ["--seed", "1.5", "--out", "{out}"], None, ["--seed", "'1.5'"]),
    ("missing-out", SIM, None, ["--out", "required"]),
    ("config-missing", SIM + ["--out", "{out}", "--config", "{tmp}/nope.toml"], None,
     ["nope.toml", "config file not found"]),
    ("config-broken-toml", SIM + ["--out", "{out}", "--config", "{cfg}"], "[sim\ndt = 0.001\n",
     ["cfg.toml", "not valid TOML", "line 1"]),
    ("config-not-utf8", SIM + ["--out", "{out}", "--config", "{cfg}"], b"\xff\xfe[sim]\n", ["not valid TOML"]),
    ("unknown-table", SIM + ["--out", "{out}", "--config", "{cfg}"], "[solver]\nmethod = 'rk4'\n",
     ["solver", "unknown table", "robot, sim, task, plant, controller"]),
    ("unknown-gain", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\nkappa = 1\n",
     ["controller.ppf-ftsmc.kappa", "unknown key", "allowed: " + ", ".join(GAIN_KEYS)]),
    ("unknown-controller-table", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.pid]\nkp = 1\n",
     ["controller.pid", "unknown controller"]),
    ("wrong-type", SIM + ["--out", "{out}", "--config", "{cfg}"], '[sim]\ndt = "fast"\n',
     ["sim.dt", "expected a number", "'fast'"]),
    ("delta", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\ndelta = 2\n",
     ["controller.ppf-ftsmc.delta = 2", "out of range", "(0, 1]"]),
    ("gamma_l", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\ngamma_l = 0.7\n",
     ["controller.ppf-ftsmc.gamma_l = 0.7", "(0, 0.5)"]),
    ("nu_2", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\nnu_2 = 1.5\n",
     ["controller.ppf-ftsmc.nu_2 = 1.5", "(0.5, 1)"]),
    ("phi_f-above-phi_0", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\nphi_f = 0.2\n",
     ["phi_f", "phi_0"]),
    ("phi_f-equal-phi_0", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.ppf-ftsmc]\nphi_f = 0.1\n",
     ["phi_f", "phi_0"]),
    ("smc-gain-list", SIM + ["--out", "{out}", "--config", "{cfg}"], "[controller.conventional-smc]\nbeta = [1, 2]\n",
     ["controller.conventional-smc.beta", "7 numbers"]),
    ("body_mass", SIM + ["--out", "{out}", "--config", "{cfg}"], "[plant.wearer]\nbody_mass = 500\n",
     ["plant.wearer.body_mass = 500", "out of range", "[30, 150] kg"]),
    ("sim.dt", SIM + ["--out", "{out}", "--config", "{cfg}"], "[sim]\ndt = 1.0\n",
     ["sim.dt = 1 is out of range", "(0, 0.05] s"]),
    ("task.width", SIM + ["--out", "{out}", "--config", "{cfg}"], "[task]\nwidth = 0.9\n",
     ["task.width = 0.9", "out of range", "(0, 0.5] m"]),
    ("friction-length", SIM + ["--out", "{out}", "--config", "{cfg}"], "[plant.friction]\nviscous = [0.5, 0.5, 0.3]\n",
     ["plant.friction.viscous", "7 numbers", "3"]),
    ("initial-error-outside-funnel", SIM + ["--out", "{out}", "--config", "{cfg}"], "[sim]\ninitial_error = 0.5\n",
     ["sim.initial_error = 0.5", "funnel", "0.1"]),
    ("torque-limit-length", SIM + ["--out", "{out}", "--config", "{cfg}"], "[sim]\ntorque_limit = [10, 10]\n",
     ["sim.torque_limit", "7 numbers"]),
    ("torque-limit-negative", SIM + ["--out", "{out}", "--config", "{cfg}"], "[sim]\ntorque_limit = -5\n",
     ["sim.torque_limit = -5", "(0, 10000] N m"]),
    ("bad-robot-file", SIM + ["--out", "{out}", "--config", "{cfg}"], '[robot]\nfile = "{robot}"\n',
     ["robot.file", "bad_robot.toml", "joint[2].mass", "-1"]),
    ("export-bad-robot", ["export", "urdf", "--robot", "{robot}"], None, ["bad_robot.toml", "joint[2].mass"]),
    ("export-missing-robot", ["export", "mjcf", "--robot", "{tmp}/none.toml"], None, ["none.toml", "cannot read"]),
    ("sweep-scale", ["sweep", "--scales", "5", "--out", "{out}"], None, ["--scales", "5", "[0, 3]"]),
    ("sweep-dt", ["sweep", "--dts", "100", "--out", "{out}"], None, ["--dts", "100 ms", "(0, 50] ms"]),
    ("sweep-empty-dts", ["sweep", "--dts", "", "--out", "{out}"], None, ["--dts", "at least one number"]),
    ("sweep-scales-not-numbers", ["sweep", "--scales", "0,x", "--out", "{out}"], None,
     ["--scales", "comma-separated numbers"]),
    ("sweep-workers", ["sweep", "--workers", "0", "--out", "{out}"], None, ["--workers", "[1, 64]"]),
    ("out-under-a-file", SIM + ["--out", "{file}/sub"], None, ["--out", "cannot create directory", "Not a directory"]),
    ("paper-out-under-a-file", ["paper", "--duration", "0.01", "--out", "{file}/sub"], None,
     ["--out", "cannot create directory"]),
    ("export-out-under-a-file", ["export", "urdf", "--out", "{file}/robot.urdf"], None, ["--out", "cannot write"]),
    ("export-urdf-no-limits", ["export", "urdf", "--no-limits"], None, ["--no-limits", "only for mjcf"]),
    ("no-command", [], None, ["required"]),
]


@pytest.mark.parametrize("argv, config, fragments", [c[1:] for c in ERROR_CASES], ids=[c[0] for c in ERROR_CASES])
def test_user_error_exits_2_with_one_line_naming_the_problem(capsys, tmp_path, argv, config, fragments):
    names = {"out": tmp_path / "out", "tmp": tmp_path, "cfg": tmp_path / "cfg.toml", "file": tmp_path / "a_file",
             "robot": _bad_robot_file(tmp_path)}
    (tmp_path / "a_file").write_text("not a directory\n")
    if config is not None:
        if isinstance(config, bytes):
            names["cfg"].write_bytes(config)
        else:
            names["cfg"].write_text(config.replace("{robot}", str(names["robot"])))
    code, out, err = cli(capsys, *(a.format(**names) for a in argv))
    assert code == 2, err
    assert "Traceback" not in out + err
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("exosmc: error: ")
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    # Refused before anything is written.
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command, config", [
    (["simulate", "--controller", "ppf-ftsmc"], "[sim]\ninitial_error = 0.5\n"),
    (["paper"], "[sim]\ninitial_error = 0.5\n"),
    (["compare"], "[controller.ppf-ftsmc]\nphi_f = 0.2\n"),
], ids=["simulate-initial-error", "paper-initial-error", "compare-gain"])
def test_a_refused_option_is_one_line_on_cold_caches_and_compiles_nothing(tmp_path, command, config):
    """On a first run (no compiled code, no solved task), a bad gain or initial error is refused
    before anything is compiled or solved: one line, no notice of a compilation or of the inverse
    kinematics before it (the in-process tests above run on warm caches)."""
    (tmp_path / "c.toml").write_text(config)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    done = subprocess.run([sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())", *command,
                           "--config", str(tmp_path / "c.toml"), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stdout == "" and len(done.stderr.splitlines()) == 1, done.stderr
    assert done.stderr.startswith("exosmc: error: ")
    assert not list((tmp_path / "numba").rglob("*.nbi"))  # no kernel compiled (nor loaded: none were there)
    assert not (tmp_path / "out").exists()


def test_unknown_gain_message_lists_every_allowed_key(capsys, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[controller.conventional-smc]\nbeta = 5\nK = 1\n")
    code, _, err = cli(capsys, *SIM, "--out", tmp_path / "o", "--config", config)
    assert code == 2
    assert err == "exosmc: error: controller.conventional-smc.K: unknown key (allowed: M, beta)\n"


# -- simulate ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal_api_runs():
    """The Python API's runs of the setup `exosmc simulate --scenario nominal --duration 1` makes."""
    setup = build(Config().replace(scenario="nominal", duration=1.0))
    return {name: run_controller(setup, name) for name in CONTROLLERS}


@pytest.fixture(scope="module")
def nominal_cli_runs(tmp_path_factory):
    """`exosmc simulate --controller X --scenario nominal --duration 1` for each controller."""
    import contextlib
    import io

    base = tmp_path_factory.mktemp("simulate")
    runs = {}
    for name in CONTROLLERS:
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["simulate", "--controller", name, "--scenario", "nominal", "--duration", "1",
                         "--out", str(base / name)])
        runs[name] = {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue(), "dir": base / name}
    return runs


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_simulate_writes_the_five_files_and_marks_them_complete(nominal_cli_runs, name):
    run = nominal_cli_runs[name]
    assert run["code"] == 0, run["stderr"]
    assert sorted(p.name for p in run["dir"].iterdir()) == ["COMPLETE.json", "arrays.npz", "config.toml",
                                                            "events.csv", "metrics.json", "run.json",
                                                            "timeseries.csv"]
    assert is_complete(run["dir"])
    # Not a terminal: the progress bar says once that the run is done (after the task's inverse
    # kinematics, in the first of these runs to solve it in this session)
    assert re.fullmatch(rf"(inverse kinematics: done in \d+\.\d s\n)?{re.escape(name)}: done in \d+\.\d s\n",
                        run["stderr"])


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_simulate_timeseries_has_the_documented_columns_and_one_row_per_sample(nominal_cli_runs, nominal_api_runs, name):
    path = nominal_cli_runs[name]["dir"] / "timeseries.csv"
    assert path.read_text().splitlines()[0] == HEADER
    header, table = read_csv(path)
    assert table.shape == (1001, 1 + 7 * 7 + 6)
    col = {h: table[:, i] for i, h in enumerate(header)}
    assert np.allclose(col["t"], np.arange(1001) * 1e-3, rtol=0, atol=1e-12)
    result = nominal_api_runs[name]
    # 10 significant digits in the CSV.
    for prefix, array in (("q", result.q), ("dq", result.dq), ("q_d", result.q_d), ("tau", result.tau),
                          ("q_meas", result.q_meas), ("dq_meas", result.dq_meas), ("tau_cmd", result.tau_cmd)):
        for j in range(7):
            assert np.allclose(col[f"{prefix}{j + 1}"], array[:, j], rtol=1e-9, atol=1e-12), (prefix, j)
    assert np.allclose(np.column_stack([col["x"], col["y"], col["z"]]), result.x, rtol=1e-9, atol=1e-12)
    assert np.allclose(np.column_stack([col["x_d"], col["y_d"], col["z_d"]]), result.x_d, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_simulate_metrics_equal_the_python_api_exactly(nominal_cli_runs, nominal_api_runs, name):
    run = nominal_cli_runs[name]
    expected = nominal_api_runs[name].metrics()
    saved = json.loads((run["dir"] / "metrics.json").read_text())
    assert saved == expected
    assert saved["controller"] == name and saved["duration"] == 1.0
    # The printed line is these numbers (funnel exits only for a controller that has a funnel).
    exits = f"  funnel exits {expected['funnel_exits']}" if name == "ppf-ftsmc" else ""
    assert run["stdout"] == (
        f"{name}: mse_x {expected['mse_x']:.3e}  mse_y {expected['mse_y']:.3e}  mse_z {expected['mse_z']:.3e} m^2"
        f"{exits}  -> {run['dir']}\n")
    # On the nominal plant every controller tracks the rectangle closely.
    assert max(expected["mse_x"], expected["mse_y"], expected["mse_z"]) < 1e-8


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_simulate_run_json_and_config_toml(nominal_cli_runs, name):
    directory = nominal_cli_runs[name]["dir"]
    info = json.loads((directory / "run.json").read_text())
    assert info["controller"] == name
    assert (info["dt"], info["substeps"], info["duration"], info["torque_limit"]) == (0.001, 1, 1.0, None)
    # per joint in run.json; a default is one number for all joints or one per joint
    assert info["gains"] == {k: np.broadcast_to(np.asarray(v, dtype=float), 7).tolist()
                             for k, v in DEFAULT_GAINS[name].items()}
    assert info["plant"]["scenario"] == "nominal"
    config = tomllib.loads((directory / "config.toml").read_text())
    assert config["plant"]["scenario"] == "nominal" and config["sim"]["duration"] == 1.0
    assert config["controller"] == DEFAULT_GAINS
    assert all(config["plant"][part] == {"enabled": False} for part in ("uncertainty", "wearer", "friction", "perturbation"))


@pytest.mark.slow
def test_saved_config_reproduces_the_run_bit_for_bit(capsys, tmp_path):
    """config.toml is the whole merged configuration: fed back alone it gives the same bits."""
    config = tmp_path / "mine.toml"
    config.write_text(
        "[controller.ppf-ftsmc]\nk = 120\nbeta_4 = [0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.1]\n"
        "[plant]\nseed = 7\nscale = 0.8\n[plant.wearer]\nbody_mass = 60.0\n[plant.friction]\nenabled = false\n"
        "[task]\nwidth = 0.12\n[sim]\nsubsteps = 2\n")
    first, second = tmp_path / "first", tmp_path / "second"
    code, _, err = cli(capsys, "simulate", "--controller", "ppf-ftsmc", "--config", config, "--duration", "1",
                       "--no-progress", "--out", first)
    assert code == 0, err
    merged = tomllib.loads((first / "config.toml").read_text())
    assert merged["plant"]["seed"] == 7 and merged["plant"]["scale"] == 0.8
    assert merged["plant"]["wearer"]["body_mass"] == 60.0 and merged["plant"]["friction"] == {"enabled": False}
    assert merged["controller"]["ppf-ftsmc"]["k"] == 120 and merged["task"]["width"] == 0.12
    assert merged["sim"]["substeps"] == 2 and merged["sim"]["duration"] == 1.0

    code, _, err = cli(capsys, "simulate", "--controller", "ppf-ftsmc", "--config", first / "config.toml",
                       "--no-progress", "--out", second)
    assert code == 0, err
    assert (second / "timeseries.csv").read_bytes() == (first / "timeseries.csv").read_bytes()
    assert (second / "metrics.json").read_text() == (first / "metrics.json").read_text()
    assert (second / "config.toml").read_text() == (first / "config.toml").read_text()
    # The config took effect (not the defaults): a 0.12 m wide rectangle.
    header, table = read_csv(first / "timeseries.csv")
    y_d = table[:, header.index("y_d")]
    assert 0.0 < np.ptp(y_d) <= 0.12 + 1e-9


@pytest.fixture(scope="module")
def paper_default_smc(tmp_path_factory):
    """`exosmc simulate --controller conventional-smc --duration 1` on the paper scenario, default seed."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("paper_smc")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["simulate", "--controller", "conventional-smc", "--duration", "1", "--no-progress",
                     "--out", str(out)]) == 0
    return out


def test_seed_changes_the_paper_result_and_the_same_seed_reproduces_it(capsys, tmp_path, paper_default_smc):
    paths = {}
    for label, seed in (("a", 11), ("b", 11), ("c", 12)):
        paths[label] = tmp_path / label
        code, _, err = cli(capsys, "simulate", "--controller", "conventional-smc", "--duration", "1", "--seed", seed,
                           "--no-progress", "--out", paths[label])
        assert code == 0, err
    series = {k: (p / "timeseries.csv").read_bytes() for k, p in paths.items()}
    assert series["a"] == series["b"]
    assert series["a"] != series["c"]
    assert series["a"] != (paper_default_smc / "timeseries.csv").read_bytes()  # default seed 2023
    assert tomllib.loads((paths["c"] / "config.toml").read_text())["plant"]["seed"] == 12
    # Only the noise differs: the reference is the same, the result close but not equal.
    header, a = read_csv(paths["a"] / "timeseries.csv")
    _, c = read_csv(paths["c"] / "timeseries.csv")
    q_d = [header.index(f"q_d{j}") for j in range(1, 8)]
    assert np.array_equal(a[:, q_d], c[:, q_d])
    assert not np.array_equal(a[:, 1:8], c[:, 1:8])
    ma = json.loads((paths["a"] / "metrics.json").read_text())
    mc = json.loads((paths["c"] / "metrics.json").read_text())
    assert ma["mse_z"] == pytest.approx(mc["mse_z"], rel=0.2)


def test_seed_does_not_matter_on_the_nominal_plant(capsys, tmp_path):
    for seed in (1, 2):
        code, _, _ = cli(capsys, "simulate", "--controller", "conventional-smc", "--scenario", "nominal",
                         "--duration", "0.2", "--seed", seed, "--no-progress", "--out", tmp_path / str(seed))
        assert code == 0
    assert (tmp_path / "1" / "timeseries.csv").read_bytes() == (tmp_path / "2" / "timeseries.csv").read_bytes()


def test_config_gains_take_effect(capsys, tmp_path, paper_default_smc):
    config = tmp_path / "beta.toml"
    config.write_text("[controller.conventional-smc]\nbeta = 5\n")
    code, _, err = cli(capsys, "simulate", "--controller", "conventional-smc", "--duration", "1", "--config", config,
                       "--no-progress", "--out", tmp_path / "beta5")
    assert code == 0, err
    info = json.loads((tmp_path / "beta5" / "run.json").read_text())
    assert info["gains"]["beta"] == [5.0] * 7
    assert info["gains"]["M"] == [0.1] * 7
    default_info = json.loads((paper_default_smc / "run.json").read_text())
    assert default_info["gains"]["beta"] == [20.0] * 7
    mine = json.loads((tmp_path / "beta5" / "metrics.json").read_text())
    default = json.loads((paper_default_smc / "metrics.json").read_text())
    assert mine != default
    # sigma = de + beta e drifts at about N / beta: a 4x flatter surface tracks worse on every axis.
    for axis in "xyz":
        assert mine[f"mse_{axis}"] > 2 * default[f"mse_{axis}"], axis
    assert tomllib.loads((tmp_path / "beta5" / "config.toml").read_text())["controller"]["conventional-smc"] == {
        "M": 0.1, "beta": 5}


def test_command_line_overrides_the_config(capsys, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text('[plant]\nscenario = "paper"\nseed = 3\n[sim]\ndt = 0.002\nduration = 0.5\n')
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--config", config, "--scenario", "nominal",
                       "--seed", 4, "--dt", 0.004, "--duration", 0.2, "--no-progress", "--out", tmp_path / "o")
    assert code == 0, err
    merged = tomllib.loads((tmp_path / "o" / "config.toml").read_text())
    assert (merged["plant"]["scenario"], merged["plant"]["seed"]) == ("nominal", 4)
    assert (merged["sim"]["dt"], merged["sim"]["duration"]) == (0.004, 0.2)
    _, table = read_csv(tmp_path / "o" / "timeseries.csv")
    assert table.shape[0] == 51 and table[1, 0] == pytest.approx(0.004)


def test_a_diverging_run_saves_what_it_has_and_exits_1(capsys, tmp_path):
    # The PPF-FTSMC sampled every 20 ms leaves its funnel and diverges on the paper plant.
    code, out, err = cli(capsys, "simulate", "--controller", "ppf-ftsmc", "--dt", "0.02", "--duration", "1",
                         "--no-progress", "--out", tmp_path / "o")
    assert code == 1
    assert "Traceback" not in out + err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("exosmc: ") and "ppf-ftsmc" in lines[0], err
    # no partial MSE printed as if it were whole: where it stopped instead
    assert out.startswith("ppf-ftsmc: DIVERGED: diverged at t = ") and "mse_x" not in out
    assert is_complete(tmp_path / "o")  # a diverged run is a finished result, marked as diverged
    _, table = read_csv(tmp_path / "o" / "timeseries.csv")
    assert 1 < table.shape[0] < 51
    assert np.all(np.isfinite(table))
    # run.json says why and when it stopped (its "duration" is the asked length); metrics cover what was run.
    info = json.loads((tmp_path / "o" / "run.json").read_text())
    assert info["status"] == "diverged" and lines[0] == f"exosmc: {info['message']}"
    assert info["duration"] == 1.0
    assert table[-1, 0] < info["stop_time"] <= table[-1, 0] + 0.02 + 1e-12
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["duration"] == pytest.approx(table[-1, 0])


# -- export -----------------------------------------------------------------------------------------
def test_export_urdf_loads_in_pinocchio_with_seven_joints(capsys, tmp_path):
    import pinocchio as pin

    path = tmp_path / "robot.urdf"
    code, out, err = cli(capsys, "export", "urdf", "--out", path)
    assert (code, out, err) == (0, "", "")
    model = pin.buildModelFromXML(path.read_text())
    assert model.nq == model.nv == 7
    assert model.njoints == 8  # the universe and 7 revolute joints
    code, out, _ = cli(capsys, "export", "urdf")  # standard output
    assert code == 0 and out == path.read_text()


def test_export_mjcf_loads_in_mujoco_with_seven_joints(capsys, tmp_path):
    import mujoco

    path = tmp_path / "robot.xml"
    code, out, err = cli(capsys, "export", "mjcf", "--out", path, "--robot", Path(str(DEFAULT_ROBOT_FILE)))
    assert (code, out, err) == (0, "", "")
    model = mujoco.MjModel.from_xml_string(path.read_text())
    assert model.njnt == model.nq == model.nv == 7
    assert model.jnt_limited.all()  # as MuJoCo takes the URDF's limits
    code, out, err = cli(capsys, "export", "mjcf", "--no-limits")
    assert code == 0 and not mujoco.MjModel.from_xml_string(out).jnt_limited.any()


# -- the installed console script -----------------------------------------------------------------
@pytest.mark.slow
def test_console_script_entry_point():
    script = shutil.which("exosmc", path=str(Path(sys.executable).parent)) or shutil.which("exosmc")
    assert script, "the exosmc console script is not installed"
    done = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    for command in ("simulate", "paper", "sweep", "export"):
        assert command in done.stdout
    # The exit status of main() is the process's.
    done = subprocess.run([script, "simulate", "--controller", "pid", "--out", "x"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr.startswith("exosmc: error: controller 'pid' is unknown") and len(done.stderr.splitlines()) == 1


# -- later fixes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["paper", "--help"]])
def test_help_and_version_return_zero_in_process(argv, capsys):
    assert main(argv) == 0
    assert capsys.readouterr().out.strip()


def test_relative_robot_file_is_found_beside_the_config(tmp_path, monkeypatch):
    """[robot] file = "arm.toml" means the file next to the config, from any working directory."""
    from exosmc.experiments import read_config
    from exosmc.robots import DEFAULT_ROBOT_FILE

    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "arm.toml").write_text(DEFAULT_ROBOT_FILE.read_text())
    (folder / "config.toml").write_text('[robot]\nfile = "arm.toml"\n')
    monkeypatch.chdir(tmp_path)
    config = read_config(folder / "config.toml")
    assert config.robot.file == str((folder / "arm.toml").resolve())


@pytest.mark.parametrize(
    "table, pattern",
    [
        ("sine_amplitude = [[1.0, 2.0], [3.0]]", r"perturbation\.sine_amplitude: expected 2 numbers"),
        ("sine_frequency = [1.0, 2.0, 3.0]", r"perturbation\.sine_amplitude: expected 3 numbers"),
        ("noise_rms = [0.1, 0.2]", r"perturbation\.noise_rms: expected a number or 7 numbers"),
    ],
)
def test_perturbation_shapes_refused_with_the_key(tmp_path, capsys, table, pattern):
    config = tmp_path / "bad.toml"
    config.write_text(f"[plant.perturbation]\n{table}\n")
    status = main(["simulate", "--controller", "ppf-ftsmc", "--config", str(config), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1
    assert re.search(pattern, err), err


def test_help_takes_its_defaults_from_the_code(capsys):
    """Issue 25, item 4: the help restates no default by hand."""
    from exosmc.experiments.sweep import DEFAULT_DTS, DEFAULT_SCALES
    from exosmc.plant import DEFAULT_SEED
    from exosmc.sim import SimOptions

    def help_of(*argv):
        assert main([*argv, "--help"]) == 0
        return " ".join(capsys.readouterr().out.split())

    sweep = help_of("sweep")
    assert ",".join(f"{1e3 * v:g}" for v in DEFAULT_DTS) in sweep and ",".join(f"{v:g}" for v in DEFAULT_SCALES) in sweep
    assert "both controllers" not in sweep
    simulate = help_of("simulate")
    assert f"(default {SimOptions().dt:g})" in simulate and f"else {DEFAULT_SEED})" in simulate
    assert "sensors' noise" in simulate  # what --seed seeds
    campaign = help_of("campaign")
    assert "needed for a new campaign" in campaign and f"(default {DEFAULT_SEED})" in campaign


def test_only_on_a_directory_without_a_campaign_is_refused(tmp_path, capsys):
    code = main(["campaign", "--only", "2", "--out", str(tmp_path / "none"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "holds no campaign" in err


def _twice(x):
    return 2.0 * x


def test_a_kernel_compiled_rather_than_loaded_is_announced_once(monkeypatch, capsys):
    """Issue 25, item 2: the first run's compilation is said, once, instead of a silent minute."""
    import numba

    from exosmc import jit
    from exosmc.cli.main import _announce_compilation

    monkeypatch.setattr(jit, "on_compile", None)
    monkeypatch.setattr(jit, "_in_cache", lambda kernel: False)  # as on a fresh install
    _announce_compilation()
    for _ in range(2):
        kernel = jit.compile_kernel(_twice, numba.float64(numba.float64))
        assert jit.ready(kernel)(3.0) == 6.0
    err = capsys.readouterr().err
    assert err.count("compiling the closed loop and the laws, once after an install or an update") == 1


@pytest.mark.slow
def test_paper_says_each_phase_on_a_pipe(tmp_path, capsys):
    code = main(["paper", "--duration", "0.2", "--out", str(tmp_path / "paper")])
    err = capsys.readouterr().err
    assert code == 0, err
    for phase in ("ppf-ftsmc", "conventional-smc", "figures and run files", "3-D viewer", "report"):  # (the task may be cached)
        assert re.search(rf"^{re.escape(phase)}: done in [0-9.]+ s$", err, re.M), (phase, err)


def test_interleaved_phases_are_each_timed_from_their_own_start(monkeypatch):
    """The figures are drawn while the 3-D page is written: each phase says its own time."""
    import io

    from exosmc.cli import progress as progress_module

    now = [0.0]
    monkeypatch.setattr(progress_module.time, "perf_counter", lambda: now[0])
    stream = io.StringIO()
    bar = progress_module.ProgressBar(stream=stream)
    bar("figures", 0, 4)
    now[0] = 0.2
    bar("3-D viewer", 0, 1)
    now[0] = 0.7
    bar("3-D viewer", 1, 1)
    now[0] = 3.0
    bar("figures", 4, 4)
    assert stream.getvalue().splitlines() == ["3-D viewer: done in 0.5 s", "figures: done in 3.0 s"]


def test_a_runs_phase_starts_with_the_run():
    """The compiled loop reports only its end: run_controller says (0, 1) first, so that a run's
    phase is timed from its start, not shown as "done in 0.0 s"."""
    from exosmc.experiments.config import Config, build
    from exosmc.experiments.runs import run_controller

    setup = build(Config.from_dict({"plant": {"scenario": "nominal"}, "sim": {"duration": 0.05}}))
    calls = []
    result = run_controller(setup, "computed-torque", progress=lambda done, total: calls.append((done, total)))
    assert result.status == "ok"
    assert calls[0] == (0, 1) and calls[-1][0] == calls[-1][1] > 1
