"""Results that are never corrupt, mixed or silently wrong, and a package that cannot crash the
process: the public API fuzzed with wrong shapes and non-finite numbers; every file whole or not at
all (a full disk injected); one writer per result directory; runs interrupted by signals at random
moments; diverged runs marked; the command line's one-line refusals; import without a cache."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import each_task_solved_once, one_line_error, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

import exosmc
from exosmc import files
from exosmc.files import COMPLETE, INCOMPLETE, OutputBusy, ResultDirectory, is_complete

N = 7
EXOSMC = [sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())"]


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


cli = run_cli


# -- the public API, fuzzed --------------------------------------------------------------------------
def _bad_vectors():
    """Vectors that must be refused: wrong length, a scalar, a matrix, NaN or inf somewhere, text."""
    wrong_length = st.integers(0, 12).filter(lambda k: k != N).map(lambda k: np.zeros(k))
    scalar = st.floats(-1, 1).map(np.float64)
    matrix = st.sampled_from([np.zeros((N, 1)), np.zeros((1, N)), np.zeros((N, N))])
    non_finite = st.tuples(st.integers(0, N - 1), st.sampled_from([np.nan, np.inf, -np.inf])).map(
        lambda p: np.where(np.arange(N) == p[0], p[1], 0.1))
    text = st.just(["a"] * N)
    return st.one_of(wrong_length, scalar, matrix, non_finite, text)


def _controllers(robot):
    # each law is compiled code (with numba): it must never see these
    return [exosmc.PPFTSMC(robot), exosmc.ConventionalSMC(robot), exosmc.ComputedTorquePD(robot)]


@settings(max_examples=60, deadline=None)
@given(bad=_bad_vectors(), position=st.integers(0, 4), which=st.integers(0, 3))
def test_controllers_refuse_every_bad_argument_before_compiled_code(robot, bad, position, which):
    controller = _controllers(robot)[which % len(_controllers(robot))]
    args = [np.full(N, 0.3), np.zeros(N), np.full(N, 0.3), np.zeros(N), np.zeros(N)]
    args[position] = bad
    with pytest.raises(ValueError, match=["q", "dq", "q_d", "dq_d", "ddq_d"][position]):
        controller.torque(0.5, *args)


def test_the_funnel_refuses_a_non_finite_time(robot):
    with pytest.raises(ValueError, match="not finite"):
        exosmc.PPFTSMC(robot).funnel_bound([0.0, np.nan])


@settings(max_examples=60, deadline=None)
@given(bad=_bad_vectors(), method=st.sampled_from(["mass_matrix", "bias", "gravity", "coriolis", "inverse_dynamics",
                                                   "forward_dynamics", "forward_kinematics", "jacobian",
                                                   "kinetic_energy", "potential_energy", "link_poses"]),
       position=st.integers(0, 2))
def test_robot_refuses_every_bad_argument(robot, bad, method, position):
    arity = {"bias": 2, "coriolis": 2, "kinetic_energy": 2, "inverse_dynamics": 3, "forward_dynamics": 3}.get(method, 1)
    args = [np.full(N, 0.2)] * arity
    args[position % arity] = bad
    with pytest.raises(ValueError):
        getattr(robot, method)(*args)


@settings(max_examples=40, deadline=None)
@given(bad=_bad_vectors(), position=st.integers(0, 2))
def test_the_plant_refuses_every_bad_argument(robot, paper_plant, bad, position):
    args = [np.full(N, 0.2), np.zeros(N), np.zeros(N)]
    args[position] = bad
    with pytest.raises(ValueError):
        paper_plant.acceleration(0.1, *args)
    with pytest.raises(ValueError):
        paper_plant.forced_acceleration(*args)


@pytest.mark.parametrize("t", [np.nan, np.inf, "soon", None])
def test_non_finite_or_non_numeric_times_are_refused(robot, task, paper_plant, t):
    with pytest.raises(ValueError):
        exosmc.PPFTSMC(robot).torque(t, *([np.zeros(N)] * 5))
    with pytest.raises(ValueError):
        paper_plant.acceleration(t, np.zeros(N), np.zeros(N), np.zeros(N))
    if not isinstance(t, str) and t is not None:
        with pytest.raises(ValueError, match="not finite"):
            task.reference(np.array([0.0, t]))
        with pytest.raises(ValueError, match="not finite"):
            task.position(t)


def test_good_arguments_in_other_forms_give_the_same_answer(robot, rng):
    """Integers, lists and non-contiguous views are converted, never misread."""
    q = np.round(rng.uniform(-1, 1, N))
    view = np.zeros(2 * N)
    view[::2] = q
    for controller in _controllers(robot):
        expected = controller.torque(0.5, q, q * 0.0, q, q * 0.0, q * 0.0)
        for form in (q.astype(int), q.tolist(), view[::2]):
            np.testing.assert_array_equal(controller.torque(0.5, form, q * 0.0, q, q * 0.0, q * 0.0), expected)
    np.testing.assert_array_equal(robot.mass_matrix(q.astype(int)), robot.mass_matrix(q))


def test_simulate_refuses_a_run_shorter_than_a_sample_and_one_too_large(robot, task, paper_plant):
    controller = exosmc.ComputedTorquePD(robot)
    with pytest.raises(ValueError, match="shorter than one sample"):
        exosmc.simulate(paper_plant, controller, task, dt=1e-3, duration=4e-4)
    with pytest.raises(ValueError, match=r"needs about .* GiB; this machine has .* GiB free"):
        exosmc.simulate(paper_plant, controller, task, dt=1e-7, duration=600.0)
    with pytest.raises(ValueError, match="initial_error"):
        exosmc.simulate(paper_plant, controller, task, initial_error=np.nan)


# -- files whole or not at all -------------------------------------------------------------------------
def _no_temporaries(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if ".tmp-" in p.name]


def test_a_full_disk_leaves_the_old_file_and_no_partial_one(tmp_path, monkeypatch):
    target = tmp_path / "table.csv"
    files.write_text(target, "old,whole\n")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(OSError, match="No space left"):
        files.write_text(target, "new," * 100000)
    assert target.read_text() == "old,whole\n" and not _no_temporaries(tmp_path)


def test_a_full_disk_while_saving_a_result_leaves_nothing_that_passes_for_complete(robot, task, paper_plant,
                                                                                  tmp_path, monkeypatch):
    result = exosmc.simulate(paper_plant, exosmc.ConventionalSMC(robot), task, duration=0.2)
    result.save(tmp_path / "run")
    assert is_complete(tmp_path / "run")
    calls = {"n": 0}
    real = os.fsync

    def fills_up(fd):
        calls["n"] += 1
        if calls["n"] == 3:  # the third file of the rewrite hits a full disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(files.os, "fsync", fills_up)
    with pytest.raises(OSError):
        result.save(tmp_path / "run")
    assert not is_complete(tmp_path / "run") and not _no_temporaries(tmp_path)
    with pytest.raises(ValueError, match="not a complete result"):
        exosmc.Result.load(tmp_path / "run")  # a reader is told, not handed a mix
    monkeypatch.undo()
    result.save(tmp_path / "run")
    assert is_complete(tmp_path / "run")
    np.testing.assert_array_equal(exosmc.Result.load(tmp_path / "run").q, result.q)


def test_the_cli_on_a_full_disk_says_so_in_one_line_and_keeps_the_earlier_result(capsys, tmp_path, monkeypatch):
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--duration", "0.05", "--no-progress",
                       "--scenario", "nominal", "--out", out)
    assert code == 0 and is_complete(out), err
    before = (out / COMPLETE).read_text()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full)
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--duration", "0.05", "--no-progress",
                       "--out", out)
    one_line_error(code, err, "No space left on device")
    assert (out / COMPLETE).read_text() == before and is_complete(out)  # the earlier result, untouched
    assert not (out.parent / "o.incomplete" / COMPLETE).exists()
    assert not list(tmp_path.glob(".o.partial-*"))  # nothing left half-way


# -- one writer at a time --------------------------------------------------------------------------------
def test_a_second_writer_is_refused_with_the_holders_pid(capsys, tmp_path):
    out = tmp_path / "paper"
    with ResultDirectory(out):
        code, _, err = cli(capsys, "paper", "--duration", "0.05", "--no-progress", "--out", out)
        one_line_error(code, err, f"process {os.getpid()} is writing", str(out))
        with pytest.raises(OutputBusy) as busy:
            with ResultDirectory(out):
                pass
        assert busy.value.pid == os.getpid()
    assert is_complete(out)  # the holder finished: an (empty) complete result


def test_a_writer_in_another_process_is_refused_and_the_lock_dies_with_it(capsys, tmp_path):
    out = tmp_path / "sim"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from exosmc.files import ResultDirectory\n"
        f"with ResultDirectory({str(out)!r}):\n    print('held', flush=True); time.sleep(60)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--duration", "0.02",
                           "--no-progress", "--out", out)
        one_line_error(code, err, f"process {holder.pid} is writing")
    finally:
        holder.kill()
        holder.wait()
    # SIGKILL released the lock (flock dies with its process): the next writer goes ahead
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--duration", "0.02",
                       "--no-progress", "--scenario", "nominal", "--out", out)
    assert code == 0 and is_complete(out), err


def test_an_output_that_is_not_a_result_directory_is_never_replaced(capsys, tmp_path):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--duration", "0.02",
                       "--no-progress", "--out", mine)
    one_line_error(code, err, "not an exosmc result directory")
    assert (mine / "chapter1.tex").read_text() == "precious" and sorted(os.listdir(mine)) == ["chapter1.tex"]


# -- interrupted at random moments ------------------------------------------------------------------------
def _consistent(directory: Path) -> bool:
    """A complete paper result whose files all come from the run its marker names."""
    marker = json.loads((directory / COMPLETE).read_text())
    summary = json.loads((directory / "summary.json").read_text())
    runs = {p.parent.name for p in directory.glob("runs/*/run.json")}
    return (is_complete(directory) and marker["seed"] == summary["seed"]
            and runs == set(summary["controllers"]) and all(is_complete(directory / "runs" / r) for r in runs))


@pytest.mark.slow
def test_runs_interrupted_at_random_moments_never_leave_a_result_that_passes_for_complete(tmp_path):
    out = tmp_path / "paper"
    first = subprocess.run([*EXOSMC, "paper", "--duration", "0.3", "--seed", "1", "--no-progress", "--out", str(out)],
                           capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert _consistent(out)
    rng = np.random.default_rng(8)
    outcomes = []
    for trial in range(4):
        # the compiled loop makes a run a small part of the command: the task, the runs and the
        # figures take a second or two after the output is claimed, and the signal lands in them
        child = subprocess.Popen([*EXOSMC, "paper", "--duration", "0.3", "--seed", str(10 + trial), "--no-progress",
                                  "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 60
        while child.poll() is None and not list(tmp_path.glob(".paper.partial-*")) and time.time() < deadline:
            time.sleep(0.05)  # started, its handlers installed, the output claimed
        time.sleep(float(rng.uniform(0.0, 2.0)))
        sig = (signal.SIGINT, signal.SIGTERM)[trial % 2]
        child.send_signal(sig)
        _, err = child.communicate(timeout=60)
        outcomes.append(child.returncode)
        assert "Traceback" not in err, err
        # -SIGTERM: the signal came after main() had returned (the default action ends the
        # interpreter on its way out); then the run had finished and its result is in place
        finished_first = child.returncode == -signal.SIGTERM
        assert child.returncode in (0, 130, 143) or finished_first, err
        # what is in --out is whole and from one run: the earlier one, or this one if it finished
        assert _consistent(out)
        seed = json.loads((out / "summary.json").read_text())["seed"]
        finished = child.returncode == 0 or finished_first
        assert seed == (10 + trial if finished else json.loads((out / COMPLETE).read_text())["seed"])
        kept = out.with_name("paper.incomplete")
        if child.returncode != 0 and kept.exists():
            assert not (kept / COMPLETE).exists() and (kept / INCOMPLETE).exists()
            assert not is_complete(kept)
    assert any(code in (130, 143) for code in outcomes), outcomes  # at least one was really interrupted
    assert not list(tmp_path.glob(".paper.partial-*"))  # staging never left behind


def _processes_mentioning(text: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text in (entry / "cmdline").read_bytes().decode(errors="replace"):
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


@pytest.mark.slow
def test_sigterm_on_a_sweep_keeps_the_finished_points_and_stops_the_workers(tmp_path):
    out = tmp_path / "sweep-under-test"
    # the dt sweep at 50 us (about a second a point, 48 points) is what is still running when the
    # signal comes: it is sent once the progress lines say the scale sweep is done (however long
    # the kernels took to compile)
    child = subprocess.Popen([*EXOSMC, "sweep", "--duration", "4", "--dts", ",".join(["0.05"] * 24), "--workers", "2",
                              "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    kept = out.with_name(out.name + ".incomplete")
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(child.stderr), daemon=True)
    reader.start()
    deadline = time.time() + 180
    while not any(line.startswith("sweep scale: done") for line in list(lines)) and time.time() < deadline:
        assert child.poll() is None, "".join(lines)
        time.sleep(0.2)
    child.send_signal(signal.SIGTERM)
    child.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(lines)
    assert child.returncode == 143, err
    assert "Traceback" not in err
    assert not out.exists() and kept.is_dir() and not (kept / COMPLETE).exists()
    rows = (kept / "sweep_scale.csv").read_text().splitlines()
    assert rows[0].startswith("controller,scale,dt") and len(rows) >= 2  # finished points are there
    time.sleep(0.5)
    assert _processes_mentioning(str(out)) == []  # no worker left running


# -- divergence is a result, marked, exit 1 ---------------------------------------------------------------
def test_a_diverged_run_is_marked_in_every_table_and_exits_1(capsys, tmp_path):
    out = tmp_path / "paper"
    config = tmp_path / "slow.toml"
    config.write_text("[sim]\ndt = 0.02\n")  # the PPF-FTSMC sampled every 20 ms leaves its funnel and diverges
    code, stdout, err = cli(capsys, "paper", "--config", config, "--duration", "1", "--no-progress", "--out", out)
    assert code == 1, err
    assert err.splitlines()[-1].startswith("exosmc: diverged: ppf-ftsmc")
    assert is_complete(out)
    rows = {line.split(",")[0]: line.split(",") for line in (out / "table2.csv").read_text().splitlines()}
    name, mse_x, mse_y, mse_z, status, stop_time = rows["ppf-ftsmc"]
    assert (mse_x, mse_y, mse_z, status) == ("", "", "", "diverged") and 0.0 < float(stop_time) < 1.0
    assert rows["conventional-smc"][4:] == ["ok", ""] and float(rows["conventional-smc"][1]) > 0
    markdown = (out / "table2.md").read_text()
    ppf_row = next(line for line in markdown.splitlines() if line.startswith("| PPF-FTSMC"))
    assert ppf_row.count("diverged at t = ") == 3
    assert "ppf-ftsmc" in stdout and "DIVERGED" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ratio_conventional_over_proposed"] == {"mse_x": None, "mse_y": None, "mse_z": None}


# -- the command line's one-line refusals ------------------------------------------------------------------
@pytest.mark.parametrize("table", [
    "[sim]\ninitial_error = nan\n",
    "[sim]\ndt = inf\n",
    "[plant.wearer]\nbody_mass = nan\n",
    "[controller.ppf-ftsmc]\nk = inf\n",
    "[controller.conventional-smc]\nM = [0.1, 0.1, nan, 0.1, 0.1, 0.1, 0.1]\n",
    "[task]\nwidth = nan\n",
    "[plant.perturbation]\nnoise_rms = inf\n",
])
def test_non_finite_numbers_in_any_key_are_refused(capsys, tmp_path, table):
    config = tmp_path / "c.toml"
    config.write_text(table)
    key = table.split("\n")[1].split(" =")[0]
    code, _, err = cli(capsys, "simulate", "--controller", "ppf-ftsmc", "--config", config, "--duration", "0.05",
                       "--no-progress", "--out", tmp_path / "o")
    one_line_error(code, err, key)


def test_binary_files_and_robot_files_the_dynamics_library_refuses(capsys, tmp_path, monkeypatch):
    binary = tmp_path / "robot.toml"
    binary.write_bytes(bytes(range(256)) * 8)
    code, _, err = cli(capsys, "export", "urdf", "--robot", binary)
    one_line_error(code, err, "robot.toml", "not UTF-8")
    config = tmp_path / "c.toml"
    config.write_bytes(b"\xff\xfe\x00garbage")
    code, _, err = cli(capsys, "simulate", "--controller", "ppf-ftsmc", "--config", config, "--out", tmp_path / "o")
    one_line_error(code, err, "c.toml", "not UTF-8")

    from exosmc.model import robot as robot_module

    def refuses(params):
        raise ValueError("From file: inertia.hpp\nin function: Inertia\nmass must be positive")

    monkeypatch.setattr(robot_module, "build_pinocchio_model", refuses)
    code, _, err = cli(capsys, "export", "mjcf")
    one_line_error(code, err, "the dynamics library refuses this robot", "mass must be positive")


@pytest.mark.slow
def test_a_closed_pipe_is_one_line_and_the_results_are_whole(tmp_path):
    out = tmp_path / "o"
    child = subprocess.Popen([*EXOSMC, "simulate", "--controller", "computed-torque", "--duration", "0.05",
                              "--scenario", "nominal", "--no-progress", "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()  # the reader went away (exosmc ... | head -0)
    err = child.stderr.read().decode()
    child.wait(timeout=60)
    assert child.returncode == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert "broken pipe" in err and is_complete(out)


def test_a_run_too_large_for_memory_is_refused_before_it_starts(capsys, tmp_path):
    started = time.perf_counter()
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--dt", "1e-7", "--duration", "600",
                       "--no-progress", "--out", tmp_path / "o")
    one_line_error(code, err, "needs about", "GiB", "free")
    assert time.perf_counter() - started < 30 and not (tmp_path / "o").exists()


# -- import anywhere ------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_import_and_runs_work_without_a_cache(tmp_path):
    """Numba present but no cache directory it can use (an unwritable HOME and site-packages):
    everything compiles at first use, and gives the numbers of this process's run."""
    code = ("import numba.core.caching as c; c.CacheImpl._locator_classes = []\n"
            "import numpy as np, exosmc\nr = exosmc.load_robot()\nc = exosmc.PPFTSMC(r)\n"
            "z = np.zeros(7)\nassert np.isfinite(c.torque(0.1, z + 0.01, z, z, z, z)).all()\n"
            "x = exosmc.simulate(exosmc.make_plant(r, 'paper'), c, exosmc.RectangleTask(r), dt=0.01, duration=0.3)\n"
            "print(x.info.loop, repr(float(x.q[-1, 0])))\n")
    env = {**os.environ, "HOME": str(tmp_path / "no-such-home")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    ran, q_end = done.stdout.split()
    assert ran == "compiled"
    robot = exosmc.load_robot()
    here = exosmc.simulate(exosmc.make_plant(robot, "paper"), exosmc.PPFTSMC(robot), exosmc.RectangleTask(robot),
                           dt=0.01, duration=0.3)
    assert float(q_end) == here.q[-1, 0]  # the same kernels, compiled afresh: the same bits


def test_devices_and_huge_files_are_refused_before_they_are_read(capsys, tmp_path):
    """/dev/zero as a robot or config file would be read forever: refused at once, in one line."""
    config = tmp_path / "c.toml"
    config.write_text('[robot]\nfile = "/dev/zero"\n')
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--config", config, "--out", tmp_path / "o")
    one_line_error(code, err, "robot.file", "/dev/zero", "not a regular file")
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--config", "/dev/zero",
                       "--out", tmp_path / "o")
    one_line_error(code, err, "/dev/zero", "not a regular file")
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as f:
        f.truncate(5 * 2**20)
    code, _, err = cli(capsys, "export", "urdf", "--robot", huge)
    one_line_error(code, err, "huge.toml", "too large")


def test_a_node_spacing_that_would_take_minutes_is_refused(capsys, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[task]\nnode_spacing = 1e-300\n")
    code, _, err = cli(capsys, "simulate", "--controller", "computed-torque", "--config", config, "--out", tmp_path / "o")
    one_line_error(code, err, "task.node_spacing = 1e-300", "[1e-05, 0.05] s")


@pytest.mark.parametrize("returned, words", [
    (0.0, ["shape ()", "expected (7,)"]), (np.zeros(9), ["shape (9,)"]), (None, ["NoneType"]),
    (["1.0"] * 7, ["strings", "expected 7 real numbers (N m)"]),  # issue 24, item 13: read as numbers before
    ("1.0", ["strings"]), (np.full(7, 1 + 2j), ["complex numbers"]), ([True] * 7, ["booleans"]),
    ([0.0] * 7, None),  # a list of 7 numbers is taken as it is
])
def test_a_controller_returning_the_wrong_shape_is_stopped_not_broadcast(robot, task, returned, words):
    class Sloppy:
        name = "sloppy"

        def reset(self):
            pass

        def torque(self, t, q, dq, q_d, dq_d, ddq_d):
            return returned

    plant = exosmc.make_plant(robot, "nominal")
    if words is None:
        result = exosmc.simulate(plant, Sloppy(), task, duration=0.01)
        assert result.tau.shape == (11, 7) and not result.tau.any()
        return
    with pytest.raises(exosmc.ComponentError) as error:
        exosmc.simulate(plant, Sloppy(), task, duration=0.01)
    assert isinstance(error.value.cause, ValueError) and error.value.partial.status == "error"
    assert all(w in str(error.value) for w in ["controller 'sloppy' torque() failed", "sloppy.torque returned",
                                               "t = 0.0000 s", *words])


def test_a_full_disk_when_marking_complete_keeps_the_work_and_the_earlier_result(tmp_path, monkeypatch):
    out = tmp_path / "r"
    with ResultDirectory(out) as staging:
        files.write_text(staging / "a.txt", "earlier")
    assert is_complete(out)

    def full(directory, **extra):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files, "mark_complete", full)
    with pytest.raises(OSError, match="No space left"):
        with ResultDirectory(out) as staging:
            files.write_text(staging / "a.txt", "newer")
    assert (out / "a.txt").read_text() == "earlier" and is_complete(out)
    kept = tmp_path / "r.incomplete"
    assert (kept / "a.txt").read_text() == "newer" and not is_complete(kept)
    assert not list(tmp_path.glob(".r.partial-*"))


@pytest.mark.parametrize("change, fragments", [
    (("offset = [0.08, 0.0, 0.0]", "offset = [0.0, 0.0, 0.0]"), ["end_effector.offset = [0, 0, 0]", "wearer"]),
    (("d = 0.26 ", "d = 1e300 "), ["joint[2].d = 1e+300 m is out of range", "[-100, 100] m"]),
], ids=["zero end-effector offset", "d = 1e300"])
def test_a_robot_file_the_paper_scenario_cannot_wear_is_a_user_error(capsys, tmp_path, change, fragments):
    """Issue 24, item 11: under the ``paper`` scenario such a robot file gave Pinocchio's "The 3d
    inertia should be symmetric" traceback (the wearer's hand placed along a zero offset, or a link
    of 1e300 m); now exit 2 and one line naming the key."""
    from exosmc.robots import DEFAULT_ROBOT_FILE

    text = Path(DEFAULT_ROBOT_FILE).read_text()
    old, new = change
    assert old in text
    (tmp_path / "robot.toml").write_text(text.replace(old, new, 1))
    (tmp_path / "config.toml").write_text('[plant]\nscenario = "paper"\n[robot]\nfile = "robot.toml"\n')
    code, _, err = run_cli(capsys, "simulate", "--config", tmp_path / "config.toml", "--controller", "ppf-ftsmc",
                           "--out", tmp_path / "out", "--no-progress")
    one_line_error(code, err, *fragments)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("toml", [
    "[sim]\ninitial_error = [0.01, 0.02]\n",
    "[sim]\ninitial_error = [" + ", ".join(["0.001"] * 1000) + "]\n",
    "[plant.friction]\nviscous = []\n",
    "[plant.perturbation]\nsine_frequency = [" + ", ".join(["1.0"] * 5000) + "]\n",
], ids=["initial_error of 2", "initial_error of 1000", "viscous = []", "5000 tau_p frequencies"])
def test_a_campaign_checks_its_configuration_as_simulate_does(capsys, tmp_path, toml):
    """Issue 24, item 3: these gave a broadcast traceback, or "a worker failed ... continue with
    --resume" (which could never work) and a directory refused for a new campaign. Now the same one
    line as ``simulate``, exit 2, before the directory is made."""
    config = tmp_path / "config.toml"
    config.write_text(toml)
    code, _, simulate_err = run_cli(capsys, "simulate", "--config", config, "--controller", "ppf-ftsmc", "--out",
                                    tmp_path / "sim", "--no-progress")
    one_line_error(code, simulate_err)
    out = tmp_path / "campaign"
    code, _, err = run_cli(capsys, "campaign", "--config", config, "--runs", 2, "--controllers", "ppf-ftsmc",
                           "--workers", 1, "--out", out, "--no-progress")
    one_line_error(code, err)
    assert err == simulate_err
    assert not out.exists()


@pytest.mark.parametrize("toml, fragment", [
    ('[[faults]]\nkind = "actuator-loss"\njoint = 2\nstart = 9.0\nsize = 0.5\n',
     "faults[0].start = 9 s is out of range: the run ends at 8 s; allowed: [0, 8) s"),
    ('[sim]\nduration = 2.0\n[[faults]]\nkind = "encoder-bias"\njoint = 1\nstart = 2.0\nsize = 0.01\n',
     "faults[0].start = 2 s is out of range: the run ends at 2 s"),
    ('[plant]\nscenario = "device"\n[actuators]\njitter = 0.002\n',
     "actuators.jitter = 0.002 s is out of range: an update lands within its sample; allowed: [0, dt = 0.001] s"),
], ids=["fault after the end", "fault at the end", "jitter above dt"])
def test_a_fault_that_never_acts_and_a_jitter_longer_than_a_sample_are_refused(capsys, tmp_path, toml, fragment):
    """Issue 24, item 13: a fault starting after the run's end was accepted without a word, and a
    drive jitter above dt silently capped at one sample; both are now one line, exit 2, in
    ``simulate`` and in a campaign (before its directory is made)."""
    config = tmp_path / "config.toml"
    config.write_text(toml)
    code, _, err = run_cli(capsys, "simulate", "--config", config, "--controller", "computed-torque", "--out",
                           tmp_path / "sim", "--no-progress")
    one_line_error(code, err, fragment)
    code, _, err = run_cli(capsys, "campaign", "--config", config, "--runs", 2, "--controllers", "computed-torque",
                           "--workers", 1, "--out", tmp_path / "campaign", "--no-progress")
    one_line_error(code, err, fragment)
    assert not (tmp_path / "campaign").exists()


def test_the_api_refuses_a_fault_after_the_run_and_a_jitter_above_dt(robot, task):
    from exosmc.schema import OptionError
    from exosmc.sim import DeviceActuator, Fault

    plant = exosmc.make_plant(robot, "nominal")
    controller = exosmc.make_controller("computed-torque", robot)
    with pytest.raises(OptionError, match=r"faults\[0\]\.start = 0\.5 s is out of range"):
        exosmc.simulate(plant, controller, task, duration=0.5, faults=[Fault("actuator-loss", 1, 0.5, 0.1, 0.5)])
    with pytest.raises(OptionError, match=r"actuators\.jitter = 0\.003 s"):
        exosmc.simulate(plant, controller, task, duration=0.1, dt=2e-3, actuator=DeviceActuator(jitter=0.003),
                        rng=np.random.default_rng(0))
    # a jitter of exactly dt is allowed
    exosmc.simulate(plant, controller, task, duration=0.1, dt=2e-3, actuator=DeviceActuator(jitter=0.002),
                    rng=np.random.default_rng(0))


@pytest.mark.parametrize("returned, words", [
    (["0.5"] * 7, ["Strings.joint_torque returned strings"]), (np.full(7, 1j), ["returned complex numbers"]),
    (None, ["returned NoneType"]), (np.zeros(3), ["returned shape (3,)"]),
])
def test_a_plant_part_returning_strings_or_complex_numbers_is_stopped(robot, task, returned, words):
    """Issue 24, item 13: a Python torque part's strings were read as numbers and its complex
    numbers lost their imaginary part; now the run stops with a ValueError naming the part."""
    from exosmc.plant import Plant

    class Strings:
        part_name = "strings"

        def joint_torque(self, t, q, dq):
            return returned

        def describe(self):
            return {}

    plant = Plant.from_parts(robot, {"strings": Strings()})
    with pytest.raises(exosmc.ComponentError) as error, pytest.warns(exosmc.sim.loop.ReferenceLoopWarning):
        exosmc.simulate(plant, exosmc.make_controller("computed-torque", robot), task, duration=0.01)
    assert isinstance(error.value.cause, ValueError) and "plant part Strings joint_torque() failed" in str(error.value)
    assert all(w in str(error.value) for w in words), str(error.value)


def test_one_controller_file_under_two_references_is_one_line_not_a_database_error(capsys, tmp_path, monkeypatch):
    """Issue 24, item 13: ``my_pd.py:MyPD`` and ``./my_pd.py:MyPD`` together ended in SQLite's
    "UNIQUE constraint failed" traceback (two references, one controller name); now one line."""
    (tmp_path / "my_pd.py").write_text(
        "import numpy as np\n\n\nclass MyPD:\n    name = 'twice-referenced'\n\n    def __init__(self, robot):\n"
        "        self.robot = robot\n\n    def reset(self):\n        pass\n\n"
        "    def torque(self, t, q, dq, q_d, dq_d, ddq_d):\n        return np.zeros(self.robot.n)\n")
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "campaign", "--controllers", "my_pd.py:MyPD,./my_pd.py:MyPD", "--runs", 1,
                           "--workers", 1, "--out", tmp_path / "c", "--no-progress")
    # (a name of its own: the registry is the process's, and other tests load other classes named my-pd)
    one_line_error(code, err, "'my_pd.py:MyPD' and './my_pd.py:MyPD' are both controller 'twice-referenced'",
                   "list it once")
    assert not (tmp_path / "c").exists()


def test_a_full_disk_during_a_campaigns_export_says_the_rows_are_stored_and_how_to_finish(capsys, tmp_path,
                                                                                        monkeypatch):
    """Issue 24, item 13: it said only "No space left on device"; every row is in the store, and
    ``--export`` finishes the export once the disk has room (tested: it then writes the files)."""
    from exosmc.experiments.campaign import run as campaign_run

    real = campaign_run.export_campaign

    def full(out, progress=None):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "runs.csv"))

    monkeypatch.setattr(campaign_run, "export_campaign", full)
    out = tmp_path / "c"
    code, _, err = run_cli(capsys, "campaign", "--controllers", "computed-torque", "--scenario", "nominal", "--runs", 2,
                           "--workers", 1, "--out", out, "--no-progress")
    one_line_error(code, err, "the export failed", "No space left on device", "every row is stored",
                   f"exosmc campaign --export --out {out}")
    monkeypatch.setattr(campaign_run, "export_campaign", real)
    code, _, err = run_cli(capsys, "campaign", "--export", "--out", out, "--no-progress")
    assert code == 0, err
    assert (out / "runs.csv").read_text().count("\n") == 3 and is_complete(out)


def _foreign_database(path: Path) -> None:
    import sqlite3

    db = sqlite3.connect(path)
    db.execute("CREATE TABLE patients (name TEXT, visits INTEGER)")
    db.execute("INSERT INTO patients VALUES ('A. N.', 3)")
    db.commit()
    db.close()


@pytest.mark.parametrize("kind", ["another program's database", "not a database"])
def test_a_foreign_campaign_store_is_refused_and_left_exactly_as_it_was(capsys, tmp_path, kind):
    """Issue 24, item 4: a database from another program in --out gave tracebacks and was altered
    in place (put in WAL mode, given the campaign's tables); now every command refuses it in one
    line and not a byte of the directory changes."""
    out = tmp_path / "c"
    out.mkdir()
    store = out / "campaign.sqlite"
    if kind == "not a database":
        store.write_bytes(np.random.default_rng(3).bytes(5000))
    else:
        _foreign_database(store)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for argv in (["--resume"], ["--export"], ["--only", "0"], ["--runs", "1", "--controllers", "computed-torque"]):
        code, _, err = run_cli(capsys, "campaign", *argv, "--out", out, "--no-progress")
        one_line_error(code, err, str(store), "not an exosmc campaign store", "left as it is")
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before, argv


@pytest.mark.parametrize("left", ["an empty file", "tables without a definition"])
@pytest.mark.slow
def test_a_store_killed_before_its_definition_is_recovered(capsys, tmp_path, left):
    """Issue 24, item 4: a kill between creating the store and writing its definition left an
    empty file that stuck the directory (tracebacks; "holds a campaign already"). --resume now says
    there is nothing to resume, and a new campaign starts there."""
    from exosmc.experiments.campaign import CampaignStore

    out = tmp_path / "c"
    out.mkdir()
    if left == "an empty file":
        (out / "campaign.sqlite").write_bytes(b"")
    else:
        CampaignStore(out / "campaign.sqlite").close()  # its tables and schema version, no campaign
    for argv in (["--resume"], ["--export"]):
        code, _, err = run_cli(capsys, "campaign", *argv, "--out", out, "--no-progress")
        one_line_error(code, err, "holds no campaign", "stopped before writing it")
    code, _, err = run_cli(capsys, "campaign", "--controllers", "computed-torque", "--scenario", "nominal", "--runs", 2,
                           "--workers", 1, "--out", out, "--no-progress")
    assert code == 0, err
    assert (out / "runs.csv").read_text().count("\n") == 3 and is_complete(out)


def _same_size_edit(path: Path, old: bytes, new: bytes) -> None:
    data = path.read_bytes()
    assert len(old) == len(new) and old in data, (path.name, old)
    path.write_bytes(data.replace(old, new, 1))


@pytest.mark.parametrize("change", ["q replaced", "status xx", "MSE changed", "byte flipped", "no digests"])
def test_result_load_refuses_a_file_changed_since_it_was_saved(robot, task, tmp_path, change):
    """Issue 24, item 9: a same-size ``arrays.npz`` with ``q`` replaced, ``run.json`` with
    ``"status": "xx"`` and ``metrics.json`` with a changed MSE loaded as complete (COMPLETE.json
    held sizes only), and a flipped byte gave a raw BadZipFile. COMPLETE.json now holds each file's
    SHA-256; a mismatch is a ValueError naming the file."""
    plant = exosmc.make_plant(robot, "nominal")
    result = exosmc.simulate(plant, exosmc.make_controller("computed-torque", robot), task, duration=0.05)
    out = result.save(tmp_path / "run")
    assert exosmc.Result.load(out).q.tobytes() == result.q.tobytes()  # unchanged: loads, bit for bit
    if change == "q replaced":
        arrays = dict(np.load(out / "arrays.npz"))
        arrays["q"] = arrays["q"] + 0.01
        size = (out / "arrays.npz").stat().st_size
        np.savez(out / "arrays.npz", **arrays)
        assert (out / "arrays.npz").stat().st_size == size
        named = "arrays.npz"
    elif change == "status xx":
        _same_size_edit(out / "run.json", b'"status": "ok"', b'"status": "xx"')
        named = "run.json"
    elif change == "MSE changed":
        text = (out / "metrics.json").read_text()
        digit = text.index('"mse_x": ') + len('"mse_x": ') + 2
        (out / "metrics.json").write_text(text[:digit] + str((int(text[digit]) + 1) % 10) + text[digit + 1:])
        named = "metrics.json"
    elif change == "byte flipped":
        data = bytearray((out / "arrays.npz").read_bytes())
        data[len(data) // 2] ^= 0xFF
        (out / "arrays.npz").write_bytes(bytes(data))
        named = "arrays.npz"
    else:  # a marker of an earlier version: sizes only
        marker = json.loads((out / COMPLETE).read_text())
        del marker["sha256"]
        (out / COMPLETE).write_text(json.dumps(marker))
        named = "no content digests"
    assert files.is_complete(out)  # the sizes alone cannot tell
    with pytest.raises(ValueError, match=named.replace(".", r"\.")) as error:
        exosmc.Result.load(out)
    assert str(out) in str(error.value)


def test_result_load_without_the_check_still_refuses_what_is_not_a_result(robot, task, tmp_path):
    plant = exosmc.make_plant(robot, "nominal")
    out = exosmc.simulate(plant, exosmc.make_controller("computed-torque", robot), task, duration=0.05).save(
        tmp_path / "run")
    _same_size_edit(out / "run.json", b'"status": "ok"', b'"status": "xx"')
    with pytest.raises(ValueError, match=r"run\.json: status 'xx' is unknown \(allowed: ok, diverged"):
        exosmc.Result.load(out, require_complete=False)
    _same_size_edit(out / "run.json", b'"status": "xx"', b'"status": "ok"')
    data = bytearray((out / "arrays.npz").read_bytes())
    data[:4] = b"XXXX"  # the archive's first header: no longer a zip file
    (out / "arrays.npz").write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"arrays\.npz: not the arrays of a result"):
        exosmc.Result.load(out, require_complete=False)


_ITEM5_PD = ("import numpy as np\n\n\nclass Item5PD:\n    name = 'NAME'\n\n    def __init__(self, robot):\n"
             "        self.robot = robot\n\n    def reset(self):\n        pass\n\n"
             "    def torque(self, t, q, dq, q_d, dq_d, ddq_d):\n        return np.zeros(self.robot.n)\n")


@pytest.fixture
def named_files_campaign(capsys, tmp_path, monkeypatch):
    """A 2-run campaign started in ``tmp_path/start`` naming a controller file and a robot file by
    relative paths; the test then works from ``tmp_path/elsewhere``."""
    start, elsewhere = tmp_path / "start", tmp_path / "elsewhere"
    start.mkdir()
    elsewhere.mkdir()
    # a name of its own in each test: the registry is the process's (one class per name)
    (start / "item5_pd.py").write_text(_ITEM5_PD.replace("NAME", f"item5-pd-{tmp_path.name}"))
    (start / "arm.toml").write_text((Path(exosmc.__file__).parent / "robots" / "ets_marse.toml").read_text())
    (start / "fast.toml").write_text('[robot]\nfile = "arm.toml"\n\n[sim]\nduration = 0.2\n')
    monkeypatch.chdir(start)
    code, _, err = run_cli(capsys, "campaign", "--controllers", "item5_pd.py:Item5PD,computed-torque", "--config",
                           "fast.toml", "--scenario", "nominal", "--runs", 2, "--workers", 1, "--out", "../c",
                           "--no-progress")
    assert code == 0, err
    monkeypatch.chdir(elsewhere)  # resumed, exported and checked from another directory
    return {"start": start, "out": tmp_path / "c"}


def _resume(capsys, out, *more):
    return run_cli(capsys, "campaign", "--resume", "--runs", 3, "--workers", 1, "--out", out, "--no-progress", *more)


@pytest.mark.slow
def test_a_resumed_campaign_works_from_any_directory_and_takes_its_own_options_repeated(capsys, named_files_campaign):
    """Issue 24, item 5: relative file references only worked from where the campaign started,
    and --resume with the campaign's own --seed or --controllers was "another campaign"."""
    out, start = named_files_campaign["out"], named_files_campaign["start"]
    code, _, err = _resume(capsys, out, "--seed", 2023, "--controllers", f"{start / 'item5_pd.py'}:Item5PD,computed-torque")
    assert code == 0, err
    code, _, err = run_cli(capsys, "campaign", "--export", "--out", out)
    assert code == 0 and (out / "runs.csv").read_text().count("\n") == 7, err
    code, _, err = run_cli(capsys, "campaign", "--only", 2, "--out", out, "--no-progress")
    assert code == 0, err
    code, _, err = _resume(capsys, out, "--seed", 7)
    one_line_error(code, err, "holds another campaign (different --seed)")


@pytest.mark.parametrize("edited", ["controller file", "robot file", "exosmc source"])
@pytest.mark.slow
def test_a_campaign_refuses_to_resume_on_changed_files_unless_told_and_records_it(capsys, named_files_campaign,
                                                                               monkeypatch, edited):
    """Issue 24, item 5: editing the controller or the robot file between runs was not noticed
    (resumed rows silently mixed code versions). Each named file and exosmc's own source are
    stored by SHA-256; a change is refused naming it, or, with --accept-changes, recorded."""
    import sqlite3

    from exosmc.experiments.campaign import sources

    out, start = named_files_campaign["out"], named_files_campaign["start"]
    if edited == "exosmc source":  # as an edited editable install: the version is the same, the code is not
        monkeypatch.setattr(sources, "package_digest", lambda: "0" * 64)
        named = "exosmc's own source changed"
    else:
        path = start / ("item5_pd.py" if edited == "controller file" else "arm.toml")
        path.write_text(path.read_text() + "# edited\n")
        named = f"{path} changed"
    code, _, err = _resume(capsys, out)
    one_line_error(code, err, named, "--accept-changes")
    code, _, err = _resume(capsys, out, "--accept-changes")
    assert code == 0, err
    meta = dict(sqlite3.connect(out / "campaign.sqlite").execute("SELECT key, value FROM meta"))
    (accepted,) = json.loads(meta["accepted_changes"])
    assert accepted["changes"] == [named.replace("exosmc's own source changed",
                                                 "exosmc's own source changed (another version, or an edited install)")]
    assert accepted["rows_before"] == 4 and json.loads(meta["sources"]) == accepted["sources"]
    code, _, err = run_cli(capsys, "campaign", "--resume", "--runs", 4, "--workers", 1, "--out", out, "--no-progress")
    assert code == 0, err  # the change accepted once: the campaign now goes on from the new files


_FAILING = '''import numpy as np


class Failing:
    name = "failing-MODE"

    def __init__(self, robot):
        self.robot = robot

    def reset(self):
        if "MODE" == "reset-raises":
            raise RuntimeError("no calibration")

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        if t >= 0.05:
            if "MODE" == "wrong-shape":
                return np.zeros(3)
            if "MODE" == "none":
                return None
            if "MODE" == "raises":
                raise RuntimeError("lost its calibration")
            if "MODE" == "system-exit":
                raise SystemExit(0)
        v = ddq_d + 100.0 * (q_d - q) + 20.0 * (dq_d - dq)  # computed torque on the nominal model
        return self.robot.mass_matrix(q) @ v + self.robot.bias(q, dq)

    def signals(self):
        return ["not", "a", "dict"] if "MODE" == "signals-wrong-type" else {}

    def funnel_bound(self, t):
        if "MODE" == "funnel-wrong-type":
            return "wide"
        return np.full((len(t), 7), 1.0) if np.ndim(t) else np.full(7, 1.0)
'''


@pytest.mark.parametrize("mode, method, at", [
    ("wrong-shape", "torque()", 0.05), ("none", "torque()", 0.05), ("raises", "torque()", 0.05),
    ("system-exit", "torque()", 0.05), ("signals-wrong-type", "signals()", 0.0),
    ("reset-raises", "reset()", None), ("funnel-wrong-type", "funnel_bound()", None),
])
def test_a_failing_controller_is_a_run_with_status_error_and_one_line(capsys, tmp_path, mode, method, at):
    """Issue 24, item 6: a torque of the wrong shape or None, an exception in torque() part way, in
    reset(), or signals() or funnel_bound() of the wrong type ended in a raw traceback with exit 1
    (the code for "diverged") and the run was lost; SystemExit(0) in torque() exited 0 with nothing
    written. Now: exit 1, one line naming the component, and the run up to then written with status
    "error"."""
    (tmp_path / "failing.py").write_text(_FAILING.replace("MODE", mode))
    out = tmp_path / "o"
    code, _, err = run_cli(capsys, "simulate", "--controller", f"{tmp_path / 'failing.py'}:Failing", "--duration", 0.1,
                           "--scenario", "nominal", "--out", out, "--no-progress")
    assert code == 1 and "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"exosmc: controller 'failing-{mode}' {method} failed"), err
    if at is None:  # nothing was run: nothing to keep
        assert "before the run" in last and not out.exists()
        return
    assert f"at t = {at:.4f} s" in last
    files.check_complete(out)
    result = exosmc.Result.load(out)
    assert result.status == "error" and result.stop_time == at and len(result.t) == round(at / 1e-3)
    assert result.message == last[len("exosmc: "):]
    assert np.isfinite(result.q).all() and np.abs(result.q - result.q_d).max(initial=0.0) < 0.05  # it tracked


def test_a_controller_raising_system_exit_in_a_campaign_is_a_row_with_status_error(capsys, tmp_path):
    """Issue 24, item 6: SystemExit(0) raised inside torque() ended a campaign with status 0 and 0 rows."""
    (tmp_path / "failing.py").write_text(_FAILING.replace("MODE", "system-exit").replace("failing-system-exit",
                                                                                       "failing-in-a-campaign"))
    (tmp_path / "fast.toml").write_text("[sim]\nduration = 0.1\n")
    out = tmp_path / "c"
    code, _, err = run_cli(capsys, "campaign", "--controllers", f"{tmp_path / 'failing.py'}:Failing,computed-torque",
                           "--config", tmp_path / "fast.toml", "--scenario", "nominal", "--runs", 2, "--workers", 1,
                           "--out", out, "--no-progress")
    assert code == 0, err  # a campaign's failures are rows: it goes on
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 5
    failing = [r for r in rows[1:] if r.split(",")[1] == "failing-in-a-campaign"]
    assert len(failing) == 2 and all(",error," in r and "torque() failed at t = 0.0500 s: SystemExit" in r
                                     for r in failing), failing


_CREATE_STORES = """
import sys
from pathlib import Path
from exosmc.experiments.campaign.store import CampaignStore
where = Path(sys.argv[1])
print("ready", flush=True)
for i in range(100000):
    CampaignStore(where / f"{i}.sqlite").close()
"""


@pytest.mark.slow
def test_a_store_killed_while_it_is_made_is_empty_or_whole(tmp_path):
    """SIGKILL at any moment of a store's creation leaves a file a campaign can start in again:
    its tables and schema version are made in one transaction (they were three commits, and a kill
    between them left a store inspect() refused as another program's)."""
    from exosmc.experiments.campaign.store import NONE, inspect

    for attempt in range(12):
        where = tmp_path / str(attempt)
        where.mkdir()
        child = subprocess.Popen([sys.executable, "-c", _CREATE_STORES, str(where)], stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == "ready"
        time.sleep(0.05 + 0.013 * attempt)  # killed at a different point of some creation each time
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        made = sorted(where.glob("*.sqlite"), key=lambda p: int(p.stem))
        assert made, "no store was made before the kill"
        for path in made:
            assert inspect(path) == NONE  # no definition yet, and nothing refused
