"""Campaigns end to end: the same rows whatever runs them (in this process, local processes, a
local Dask cluster) and however the runs are cut into shares; a campaign killed (SIGKILL) or
interrupted (Ctrl-C) and resumed has every (run, controller) exactly once, with the rows of an
uninterrupted one; ``--only`` and ``exosmc simulate`` on a run's configuration give its row again;
the export; one-line refusals."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import each_task_solved_once, one_line_error, run_cli

import exosmc
from exosmc.experiments import build
from exosmc.experiments.campaign import Campaign, CampaignStore, MissingExtra, open_executor, run_campaign
from exosmc.experiments.campaign.export import table_columns
from exosmc.experiments.campaign.worker import ROW_COLUMNS
from exosmc.experiments.compare import compare_row
from exosmc.experiments.runs import run_controller
from exosmc.experiments.versions import versions
from exosmc import files as output_files
from exosmc.files import COMPLETE, INCOMPLETE, OutputBusy, check_complete, is_complete
from exosmc.model import load_robot

# Ctrl-C's handler installed even where this test runs with SIGINT ignored (a background job)
EXOSMC = [sys.executable, "-c", "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
          "from exosmc.cli import main; sys.exit(main())"]
RUNS = 6
SEED = 11
#: Short runs: the campaign machinery is under test, not the 8-s task.
CONFIG = "[sim]\nduration = 0.4\n"
#: A controller without compiled kernels (the reference loop runs it) and one that fails part-way.
OUTSIDE = '''
import numpy as np


class SlowPD:
    """Computed torque with PD feedback in Python (no compiled kernel)."""

    name = "slow-pd"

    def __init__(self, robot, kp=400.0, kd=40.0):
        self.robot, self.kp, self.kd = robot, kp, kd
        self.gains = {"kp": kp, "kd": kd}

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return self.robot.inverse_dynamics(q, dq, ddq_d - self.kp * (q - q_d) - self.kd * (dq - dq_d))


class Flaky(SlowPD):
    """Fails at t = 0.2 s when the wearer is heavier than 75 kg."""

    name = "flaky"

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        if t >= 0.2 and self.heavy:
            raise RuntimeError("lost its calibration")
        return super().torque(t, q, dq, q_d, dq_d, ddq_d)
'''


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


cli = run_cli


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("campaign")
    (root / "outside.py").write_text(OUTSIDE)
    (root / "fast.toml").write_text(CONFIG)
    return {"root": root, "config": root / "fast.toml", "controllers": ["ppf-ftsmc", "conventional-smc",
                                                                       f"{root / 'outside.py'}:SlowPD"]}


def _campaign(files, **options) -> Campaign:
    return Campaign.create(seed=SEED, controllers=files["controllers"], config=files["config"], **options)


NAMES = ("ppf-ftsmc", "conventional-smc", "slow-pd", "computed-torque", "flaky")


def rows_of(out: Path) -> list[dict]:
    with CampaignStore(out / "campaign.sqlite") as store:
        return store.rows(NAMES)


@pytest.fixture(scope="module")
def serial(files) -> Path:
    """The reference: the campaign in this process, one run per share."""
    out = files["root"] / "serial"
    run_campaign(_campaign(files, batch=1), out, runs=RUNS, workers=1)
    return out


@pytest.mark.slow
def test_the_serial_campaign_has_every_row_and_its_export(serial, files):
    rows = rows_of(serial)
    names = ["ppf-ftsmc", "conventional-smc", "slow-pd"]
    assert [(r["run"], r["controller"]) for r in rows] == [(run, c) for run in range(RUNS) for c in names]
    assert all(r["status"] == "ok" and r["mse_x"] > 0 for r in rows)
    by_run = {}
    for r in rows:  # every controller of a run saw the same plant
        by_run.setdefault(r["run"], set()).add(json.dumps(r["params"], sort_keys=True) + str(r["seed"]))
    assert all(len(v) == 1 for v in by_run.values()) and len({r["seed"] for r in rows}) == RUNS
    check_complete(serial)  # every file whole, its content as marked
    with open(serial / "runs.csv", newline="") as f:
        table = list(csv.DictReader(f))
    header = list(table[0])
    assert header[:7] == ["run", "controller", "seed", "status", "mse_x", "mse_y", "mse_z"]
    assert header == table_columns(_campaign(files), 7) and header[:len(ROW_COLUMNS)] == list(ROW_COLUMNS)
    assert "plant.wearer.body_mass" in header and "sim.initial_error[7]" in header
    for row, stored in zip(table, rows):  # the CSV holds the stored floats exactly
        assert float(row["mse_z"]) == stored["mse_z"] and int(row["seed"]) == stored["seed"]
        assert float(row["plant.wearer.body_mass"]) == stored["params"]["plant.wearer.body_mass"]
    pyarrow = pytest.importorskip("pyarrow.parquet")
    parquet = pyarrow.read_table(serial / "runs.parquet").to_pylist()
    assert [(p["run"], p["controller"], p["mse_y"]) for p in parquet] == [(r["run"], r["controller"], r["mse_y"])
                                                                           for r in rows]
    for name in ("fig_mse_ecdf.png", "fig_rates.png", "fig_mse_vs_plant_wearer_body_mass.png", "report.html",
                 "summary.json", "config.toml"):
        assert (serial / name).stat().st_size > 1000, name
    summary = json.loads((serial / "summary.json").read_text())
    assert summary["complete"] and summary["rows"] == RUNS * 3
    ppf = summary["controllers"][0]
    assert ppf["controller"] == "ppf-ftsmc" and ppf["ok"] == RUNS and ppf["exit_rate"] == 0.0
    assert summary["controllers"][1]["exit_rate"] is None  # no funnel
    assert summary["findings"][0] == f"Every run of every controller went to its end ({RUNS} runs each)."
    assert "Robustness campaign" in (serial / "report.html").read_text()


@pytest.mark.slow
def test_local_processes_and_a_local_dask_cluster_give_the_serial_rows(serial, files):
    pytest.importorskip("distributed")
    expected = rows_of(serial)
    processes = files["root"] / "processes"
    run_campaign(_campaign(files), processes, runs=RUNS, workers=2, export=False)
    assert rows_of(processes) == expected
    dask = files["root"] / "dask"
    summary = run_campaign(_campaign(files, batch=4), dask, runs=RUNS, workers=2, cluster="local", export=False)
    assert "local Dask cluster" in summary["executor"] and "127.0.0.1" in summary["executor"]
    assert summary["executor"].endswith("(2 threads)")  # its size, counted from the scheduler
    assert rows_of(dask) == expected
    with CampaignStore(dask / "campaign.sqlite") as store:
        assert len({s["worker"] for s in store.shares()}) >= 1 and sum(s["rows"] for s in store.shares()) == RUNS * 3


def test_a_run_of_the_campaign_equals_the_plant_run_alone(serial, files):
    campaign = _campaign(files)
    stored = {r["controller"]: r for r in rows_of(serial) if r["run"] == 4}
    config = campaign.run_config(4)
    setup = build(config, controllers=files["controllers"])
    for ref in files["controllers"]:
        result = run_controller(setup, ref)
        alone = compare_row(result.metrics())
        row = stored[alone["controller"]]
        assert {k: alone[k] for k in ROW_COLUMNS[3:]} == {k: row[k] for k in ROW_COLUMNS[3:]}
    assert result.info.loop == "reference"  # SlowPD has no kernel: the reference loop ran it


def test_only_repeats_a_run_and_its_configuration_repeats_it_with_simulate(serial, files, capsys, tmp_path):
    code, out, err = cli(capsys, "campaign", "--only", 2, "--out", serial)
    assert code == 0, err
    assert "the same as the 3 rows stored" in out and out.count("run 2 ") == 3
    toml = serial / "run-2.toml"
    assert toml.exists()
    code, out, err = cli(capsys, "simulate", "--config", toml, "--controller", "ppf-ftsmc", "--out", tmp_path / "sim",
                         "--no-progress")
    assert code == 0, err
    metrics = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    row = next(r for r in rows_of(serial) if r["run"] == 2 and r["controller"] == "ppf-ftsmc")
    assert (metrics["mse_x"], metrics["mse_y"], metrics["mse_z"]) == (row["mse_x"], row["mse_y"], row["mse_z"])


@pytest.mark.slow
def test_a_controller_that_fails_part_way_is_a_row_with_its_error(files, tmp_path):
    source = files["root"] / "flaky.py"
    source.write_text(OUTSIDE.replace("        if t >= 0.2 and self.heavy:",
                                      "        if t >= 0.2 and self.robot.n == 7:"))
    campaign = Campaign.create(seed=SEED, controllers=["computed-torque", f"{source}:Flaky"], config=files["config"])
    summary = run_campaign(campaign, tmp_path / "flaky", runs=3, workers=1)
    rows = rows_of(tmp_path / "flaky")
    assert summary["failed"] == 3 and len(rows) == 6
    for r in rows:
        if r["controller"] == "flaky":
            assert r["status"] == "error" and "RuntimeError: lost its calibration" in r["stop_reason"]
            assert r["mse_x"] is None
        else:
            assert r["status"] == "ok"
    assert "lost its calibration" in (tmp_path / "flaky" / "report.html").read_text()
    findings = json.loads((tmp_path / "flaky" / "summary.json").read_text())["findings"]
    assert findings[0].startswith("Lowest success: flaky, 0 of 3 runs (0.0 %, 95 % interval 0.0-56.1 %); every run "
                                  "went to its end for Computed torque PD"), findings


def _count(out: Path) -> int:
    try:
        db = sqlite3.connect(f"file:{out / 'campaign.sqlite'}?mode=ro", uri=True, timeout=5)
        try:
            return db.execute("SELECT COUNT(*) FROM rows").fetchone()[0]
        finally:
            db.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


def _start(out: Path, files, *options) -> subprocess.Popen:
    argv = [*EXOSMC, "campaign", "--runs", 40, "--seed", SEED, "--controllers", ",".join(files["controllers"]),
            "--config", files["config"], "--out", out, "--no-progress", *options]
    return subprocess.Popen([str(a) for a in argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_rows(child, out: Path, at_least: int) -> None:
    deadline = time.time() + 180
    while _count(out) < at_least:
        assert child.poll() is None, child.communicate()
        assert time.time() < deadline
        time.sleep(0.01)


@pytest.mark.slow
def test_a_killed_campaign_resumes_with_every_row_exactly_once(serial, files, capsys, tmp_path):
    out = tmp_path / "killed"
    for at_least in (6, 40):  # killed twice, at different points, SIGKILL: no handler runs
        child = _start(out, files, "--workers", 1, "--batch", 1, *(["--resume"] if out.exists() else []))
        _wait_for_rows(child, out, at_least)
        os.killpg(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
        assert _count(out) < 120, "the campaign finished before it was killed"
        assert (out / INCOMPLETE).exists() and not (out / COMPLETE).exists()  # it says it is not done
    code, text, err = cli(capsys, "campaign", "--resume", "--out", out, "--no-progress")
    assert code == 0, err
    rows = rows_of(out)
    assert len(rows) == 120 and len({(r["run"], r["controller"]) for r in rows}) == 120
    assert [r for r in rows if r["run"] < RUNS] == rows_of(serial)  # what was killed left nothing corrupt
    with CampaignStore(out / "campaign.sqlite") as store:
        assert sum(s["rows"] for s in store.shares()) == 120  # no share stored twice
    assert is_complete(out) and not (out / INCOMPLETE).exists()


def _children(pid: int) -> list[int]:
    """The pids of the processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
        except (OSError, IndexError, ValueError):
            continue
    return found


def _alive(pids: list[int], within: float) -> list[int]:
    """Those of ``pids`` still running (not zombies) after at most ``within`` s."""
    deadline = time.time() + within
    while True:
        alive = []
        for pid in pids:
            with contextlib.suppress(OSError):
                if (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.append(pid)
        if not alive or time.time() > deadline:
            return alive
        time.sleep(0.1)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table in /proc")
def test_a_driver_killed_with_sigkill_leaves_no_worker_and_no_lock_behind(serial, files, capsys, tmp_path):
    # Issue 24, item 1: the pool's workers inherited the directory's lock and outlived their
    # driver, so --resume was refused ("process <dead pid> is writing") until they were killed by hand.
    out = tmp_path / "orphaned"
    child = _start(out, files, "--workers", 2, "--batch", 1)
    _wait_for_rows(child, out, 3)
    workers = _children(child.pid)
    assert len(workers) >= 2, workers
    os.kill(child.pid, signal.SIGKILL)  # the driver alone, as the OOM killer would
    child.wait(timeout=30)
    assert _alive(workers, 5.0) == []  # the workers saw their driver go, and went
    assert _count(out) < 120, "the campaign finished before it was killed"
    code, text, err = cli(capsys, "campaign", "--resume", "--out", out, "--no-progress", "--workers", 2)
    assert code == 0, err
    rows = rows_of(out)
    assert len(rows) == 120 and len({(r["run"], r["controller"]) for r in rows}) == 120
    assert [r for r in rows if r["run"] < RUNS] == rows_of(serial)


def test_a_forked_child_does_not_hold_its_parents_directory_lock(tmp_path):
    out = tmp_path / "held"
    fd = output_files.claim(out)
    try:
        pid = os.fork()
        if pid == 0:  # the child: its copy of the lock is closed; it must not be able to release the parent's
            code = 0 if output_files._HELD == set() else 3
            try:
                os.fstat(fd)
                code = 4
            except OSError:
                pass
            os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        with pytest.raises(OutputBusy):  # still this process's
            output_files.claim(out)
    finally:
        output_files.release(fd)
    output_files.release(output_files.claim(out))  # released: free again


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_keeps_every_finished_share_and_resume_completes(files, capsys, tmp_path):
    out = tmp_path / "interrupted"
    child = _start(out, files, "--workers", 2)
    _wait_for_rows(child, out, 3)
    os.killpg(child.pid, signal.SIGINT)
    text, err = child.communicate(timeout=60)
    assert child.returncode == 130, err
    assert "Traceback" not in err and "continue with exosmc campaign --resume" in err
    kept = _count(out)
    assert 3 <= kept < 120 and not (out / COMPLETE).exists()
    assert _gone(child.pid, 5)  # no worker left
    code, text, err = cli(capsys, "campaign", "--resume", "--out", out, "--no-progress", "--workers", 2)
    assert code == 0, err
    assert _count(out) == 120 and is_complete(out)
    assert f"{120 - kept} run now" in text


def _gone(group: int, within: float) -> bool:
    """Whether no process of the process group ``group`` is left after at most ``within`` s."""
    deadline = time.time() + within
    while subprocess.run(["pgrep", "-g", str(group)], capture_output=True).stdout:
        if time.time() > deadline:
            return False
        time.sleep(0.2)
    return True


@pytest.mark.slow
def test_ctrl_c_on_a_local_dask_cluster_stops_it_quietly(files, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "dask-interrupted"
    child = _start(out, files, "--cluster", "local", "--workers", 2)
    _wait_for_rows(child, out, 3)
    os.killpg(child.pid, signal.SIGINT)  # as a Ctrl-C at the terminal: every process of the group
    text, err = child.communicate(timeout=60)
    assert child.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err  # the workers left it to the campaign
    assert 3 <= _count(out) < 120
    assert _gone(child.pid, 15)


@pytest.mark.slow
def test_resuming_grows_a_campaign_and_refuses_another_one(serial, files, capsys, tmp_path):
    out = tmp_path / "grown"
    run_campaign(_campaign(files), out, runs=2, workers=1, export=False)
    with CampaignStore(out / "campaign.sqlite") as store:
        assert store.meta("versions")["exosmc"] == exosmc.__version__
        store.set_meta("versions", {**store.meta("versions"), "numpy": "1.0.0"})  # as if started elsewhere
    with pytest.warns(UserWarning, match=r"other versions \(numpy 1.0.0 -> "):
        run_campaign(None, out, runs=RUNS, resume=True, workers=1)
    assert rows_of(out) == rows_of(serial)
    with CampaignStore(out / "campaign.sqlite") as store:
        store.set_meta("versions", versions())
    code, _, err = cli(capsys, "campaign", "--resume", "--seed", SEED + 1, "--controllers",
                       ",".join(files["controllers"]), "--config", files["config"], "--out", out)
    one_line_error(code, err, "holds another campaign", "--seed")
    code, _, err = cli(capsys, "campaign", "--resume", "--runs", 3, "--out", out)
    one_line_error(code, err, "--runs: 3 is fewer than the campaign's 6")
    code, _, err = cli(capsys, "campaign", "--runs", 3, "--out", out)
    one_line_error(code, err, "holds a campaign already", "--resume")
    code, text, err = cli(capsys, "campaign", "--export", "--out", out)
    assert code == 0 and "wrote" in text, err
    for phase in ("reading the rows", "runs.csv and runs.parquet", r"\d+ figures", "summary and report"):
        assert re.search(rf"^export: {phase}: done in [0-9.]+ s$", err, re.M), (phase, err)  # on a pipe


@pytest.mark.parametrize("argv, words", [
    (["--resume"], ["holds no campaign"]),
    (["--export"], ["holds no campaign"]),
    ([], ["--runs: a new campaign needs"]),
    (["--runs", "0"], ["--runs: 0 is out of range"]),
    (["--runs", "2", "--workers", "0"], ["--workers: 0 is out of range; allowed: [1, 64]"]),
    (["--runs", "2", "--controllers", "nope"], ["'nope' is unknown"]),
    (["--runs", "2", "--scheduler", "tcp://127.0.0.1:1", "--cluster", "local"], ["not allowed with"]),
])
def test_bad_campaign_command_lines_are_one_line(capsys, tmp_path, argv, words):
    code, _, err = cli(capsys, "campaign", *argv, "--out", tmp_path / "c")
    one_line_error(code, err, *words)


@pytest.mark.parametrize("text, words", [
    ('[campaign.distributions]\n"plant.wearer.body_mass" = { distribution = "uniform", low = 10, high = 200 }\n',
     ['"plant.wearer.body_mass"', "allowed: [30, 150] kg"]),
    ('[campaign.distributions]\n"task.side" = { distribution = "uniform", low = 0.1, high = 0.2 }\n',
     ["cannot be sampled"]),
    ("[campaign]\nrepeat = 3\n", ["campaign.repeat: unknown key", "allowed: distributions, batch"]),
    ("[campaign]\nbatch = 0\n", ["campaign.batch = 0 is out of range"]),
    ("[sim]\nspeed = 3\n", ["sim.speed"]),
])
def test_bad_campaign_configs_are_one_line(capsys, tmp_path, text, words):
    config = tmp_path / "c.toml"
    config.write_text(text)
    code, _, err = cli(capsys, "campaign", "--runs", 2, "--config", config, "--out", tmp_path / "c")
    one_line_error(code, err, *words)


def test_without_dask_the_cluster_options_say_what_to_install(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if it were not installed
    with pytest.raises(MissingExtra, match=r"pip install 'exosmc\[cluster\]'"):
        with open_executor(2, cluster="local"):
            pass
    code, _, err = cli(capsys, "campaign", "--runs", 2, "--controllers", "computed-torque", "--cluster", "local",
                       "--out", tmp_path / "c", "--no-progress")
    one_line_error(code, err, "exosmc[cluster]")


@pytest.mark.slow
def test_one_process_writes_a_campaign_directory_at_a_time(serial, capsys):
    from exosmc.experiments.campaign.run import claimed

    lock = serial.parent / f".{serial.name}.lock"
    with claimed(serial):
        code, _, err = cli(capsys, "campaign", "--export", "--out", serial)
        one_line_error(code, err, f"process {os.getpid()} is writing")
        assert lock.read_text().strip() == str(os.getpid())  # the refused writer left the holder's pid
    code, _, err = cli(capsys, "campaign", "--export", "--out", serial)
    assert code == 0, err


def test_a_plant_that_cannot_be_built_is_a_row_per_controller(tmp_path):
    config = tmp_path / "stops.toml"
    config.write_text(CONFIG + '[campaign.distributions]\n"plant.hard_stops.lower" = '
                               '{ distribution = "uniform", low = -1.0, high = 5.0 }\n')
    campaign = Campaign.create(seed=1, controllers=["computed-torque", "ppf-ftsmc"], config=config)
    summary = run_campaign(campaign, tmp_path / "stops", runs=4, workers=1, export=False)
    rows = rows_of(tmp_path / "stops")
    assert len(rows) == 8 and summary["failed"] == 6
    upper = min(load_robot().joint_limits[1])  # the stops' default upper ends: Table I's limits
    for r in rows:  # draws above a joint's upper stop cannot make a plant: both controllers' rows say so
        if r["params"]["plant.hard_stops.lower"] >= upper:
            assert r["status"] == "error" and "must be below hard_stops.upper" in r["stop_reason"]
        else:
            assert r["status"] == "ok"


@pytest.mark.slow
def test_only_with_animate_draws_the_run_of_every_controller(serial, capsys, tmp_path, monkeypatch):
    """``--only 2 --animate``: run 2 again, its runs saved, its page (and, with OpenGL, its video) in
    run-2/; the runs drawn are the ones that made the printed rows."""
    import shutil

    from exosmc.sim import Result

    held = tmp_path / "campaign"
    shutil.copytree(serial, held)  # the module's campaign is left as it is
    monkeypatch.setenv("MUJOCO_GL", "glfw")  # no display: the page only, and the one line saying why
    monkeypatch.delenv("DISPLAY", raising=False)
    code, out, err = cli(capsys, "campaign", "--only", 2, "--animate", "--out", held, "--no-progress")
    assert code == 0, err
    where = held / "run-2"
    check_complete(where)
    rows = {r["controller"]: r for r in rows_of(serial) if r["run"] == 2}
    page = (where / "animation.html").read_text()
    for name, row in rows.items():
        result = Result.load(where / "runs" / name)
        assert compare_row(result.metrics())["mse_x"] == row["mse_x"]
    assert page.count('"label":') == len(rows) and (where / "config.toml").read_text() == (held / "run-2.toml").read_text()
    assert "the run in 3-D: " in out and err.strip().splitlines()[-1].startswith("exosmc: no video: no working OpenGL")
    code, _, err = cli(capsys, "campaign", "--animate", "--out", held, "--no-progress")
    assert code == 2 and "--animate: only with --only RUN" in err


@pytest.mark.slow
def test_resume_on_a_finished_campaign_says_so_and_exports_only_when_asked(serial, capsys, tmp_path):
    """Issue 25, item 1: nothing to run is said, and the export (and its marker) is left as it is."""
    import shutil

    held = tmp_path / "campaign"
    shutil.copytree(serial, held)
    before = {p.name: p.stat().st_mtime_ns for p in held.iterdir() if p.is_file()}
    code, out, err = cli(capsys, "campaign", "--resume", "--out", held, "--no-progress")
    assert code == 0, err
    assert f"the campaign in {held} is finished" in out and "nothing to run" in out
    assert {p.name: p.stat().st_mtime_ns for p in held.iterdir() if p.is_file()} == before
    check_complete(held)
    code, out, err = cli(capsys, "campaign", "--resume", "--export", "--out", held, "--no-progress")
    assert code == 0, err
    assert (held / "runs.csv").stat().st_mtime_ns > before["runs.csv"] and "wrote" in out
    check_complete(held)
