"""``exosmc sweep`` / ``run_sweep`` on a tiny grid: each controller's MSE against the uncertainty
scale and the sampling time, 1-s runs."""

from __future__ import annotations

import contextlib
import csv
import io
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import each_task_solved_once

import exosmc
from exosmc.cli import main
from exosmc.experiments import Config, build, run_sweep
from exosmc.experiments import config as config_module
from exosmc.experiments import sweep as sweep_module

CONTROLLERS = ("ppf-ftsmc", "conventional-smc")
SCALES = (0.0, 0.5, 1.0)
DTS_MS = (1.0, 20.0)  # 20 ms: the PPF-FTSMC leaves its funnel and diverges; the conventional SMC does not
DTS = tuple(d * 1e-3 for d in DTS_MS)  # as the command line converts them
FILES = ("sweep_scale.csv", "sweep_dt.csv", "fig_sweep_scale.png", "fig_sweep_dt.png", "config.toml",
         "sweep_settings.toml")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_TASKS: dict = {}


@pytest.fixture(scope="module")
def task_solved_once():
    """build() spends ~0.5 s in the task's inverse kinematics: solve each distinct task once here.

    Not used by the process-pool test, whose workers build everything themselves.
    """
    with each_task_solved_once(_TASKS):
        yield


def _read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


@pytest.fixture(scope="module")
def swept(tmp_path_factory, task_solved_once):
    """`exosmc sweep --scales 0,0.5,1 --dts 1,20 --duration 1 --workers 1`."""
    out = tmp_path_factory.mktemp("sweep")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["sweep", "--scales", ",".join(f"{k:g}" for k in SCALES), "--dts", ",".join(f"{d:g}" for d in DTS_MS),
                     "--duration", "1", "--workers", "1", "--no-progress", "--out", str(out)])
    assert code == 0, stderr.getvalue()
    return {"dir": out, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(),
            "scale": _read(out / "sweep_scale.csv"), "dt": _read(out / "sweep_dt.csv")}


def _row(rows, controller, **where):
    found = [r for r in rows if r["controller"] == controller and all(float(r[k]) == v for k, v in where.items())]
    assert len(found) == 1, (controller, where)
    return found[0]


def _mse(row) -> np.ndarray:
    return np.array([float(row[f"mse_{a}"]) for a in "xyz"])


def test_sweep_writes_every_file(swept):
    for name in FILES:
        assert (swept["dir"] / name).is_file(), name
    for name in ("fig_sweep_scale.png", "fig_sweep_dt.png"):
        data = (swept["dir"] / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE and len(data) > 5000
    assert swept["stderr"] == ""
    assert "Traceback" not in swept["stdout"]
    assert swept["stdout"].splitlines()[-1] == f"wrote sweep results to {swept['dir']}"


def test_sweep_rows_cover_the_grid(swept):
    assert list(swept["scale"][0]) == list(sweep_module.COLUMNS)
    assert sorted((r["controller"], float(r["scale"])) for r in swept["scale"]) == sorted(
        (c, k) for c in CONTROLLERS for k in SCALES)
    assert all(float(r["dt"]) == 1e-3 for r in swept["scale"])
    assert sorted((r["controller"], float(r["dt"])) for r in swept["dt"]) == sorted(
        (c, d) for c in CONTROLLERS for d in DTS)
    assert all(float(r["scale"]) == 1.0 for r in swept["dt"])
    # One printed line per point, then the closing line.
    assert len(swept["stdout"].splitlines()) == len(swept["scale"]) + len(swept["dt"]) + 1


def test_at_scale_zero_both_controllers_track_the_nominal_plant(swept):
    for controller in CONTROLLERS:
        row = _row(swept["scale"], controller, scale=0.0)
        assert row["diverged"] == "False"
        assert np.all(_mse(row) < 1e-8), controller
        assert float(row["joint_max"]) < 1e-4


def test_conventional_smc_error_grows_with_the_uncertainty(swept):
    mse = np.array([_mse(_row(swept["scale"], "conventional-smc", scale=k)) for k in SCALES])
    assert np.all(np.diff(mse, axis=0) > 0), mse
    assert np.all(mse[-1] > 1e3 * mse[0])
    # The proposed controller holds at every scale of the grid, within its funnel.
    for k in SCALES:
        row = _row(swept["scale"], "ppf-ftsmc", scale=k)
        assert np.all(_mse(row) <= 1e-5) and row["funnel_exits"] == "0" and row["diverged"] == "False"
        assert np.all(_mse(row) < _mse(_row(swept["scale"], "conventional-smc", scale=k)) + 1e-15)


def test_the_scale_one_row_and_the_one_ms_row_are_the_same_run(swept):
    for controller in CONTROLLERS:
        a = _row(swept["scale"], controller, scale=1.0)
        b = _row(swept["dt"], controller, dt=1e-3)
        assert _without_wall([a]) == _without_wall([b])


def test_a_diverging_point_is_recorded_not_raised(swept):
    row = _row(swept["dt"], "ppf-ftsmc", dt=0.02)
    assert row["diverged"] == "True"
    assert 0.0 < float(row["diverged_at"]) < 1.0
    assert int(row["funnel_exits"]) > 0  # it left its funnel before diverging
    other = _row(swept["dt"], "conventional-smc", dt=0.02)
    assert other["diverged"] == "False" and other["diverged_at"] == ""
    lines = [line for line in swept["stdout"].splitlines() if line.startswith("dt") and "ppf-ftsmc" in line]
    assert [("DIVERGED" in line) for line in lines] == [False, True]


def test_sweep_config_and_settings(swept):
    config = tomllib.loads((swept["dir"] / "config.toml").read_text())
    assert config == build(Config()).merged  # the configuration at scale 1
    assert config["plant"]["scale"] == 1.0 and config["plant"]["scenario"] == "paper"
    settings = tomllib.loads((swept["dir"] / "sweep_settings.toml").read_text())["sweep"]
    assert settings == {"scales": list(SCALES), "dts": list(DTS), "controllers": list(CONTROLLERS), "duration": 1.0}


@pytest.mark.slow
def test_two_worker_processes_give_the_same_rows(swept, tmp_path, monkeypatch):
    # Workers build their own setups from scratch: no cached setup or task is inherited.
    monkeypatch.setattr(sweep_module, "_SETUPS", {})
    monkeypatch.setattr(config_module, "RectangleTask", exosmc.RectangleTask)
    rows = run_sweep(Config(), tmp_path, scales=[0.0, 1.0], dts=[DTS[1]], duration=1.0, workers=2)
    assert sweep_module._SETUPS == {}  # the points ran in the workers, not here
    assert [r["wall_s"] > 0 for r in rows["scale"] + rows["dt"]] == [True] * 6
    pooled = {"scale": _read(tmp_path / "sweep_scale.csv"), "dt": _read(tmp_path / "sweep_dt.csv")}
    expected_scale = [r for r in swept["scale"] if float(r["scale"]) in (0.0, 1.0)]
    expected_dt = [r for r in swept["dt"] if float(r["dt"]) == DTS[1]]
    assert _without_wall(pooled["scale"]) == _without_wall(expected_scale)
    assert _without_wall(pooled["dt"]) == _without_wall(expected_dt)
    assert any(r["diverged"] for r in rows["dt"])  # the divergence crossed the process boundary as data


def test_returned_rows_are_what_the_csv_holds(tmp_path, task_solved_once):
    rows = run_sweep(Config().replace(scenario="nominal"), tmp_path, scales=[1.0], dts=[2e-3], duration=0.2,
                     workers=1)
    for kind in ("scale", "dt"):
        saved = _read(tmp_path / f"sweep_{kind}.csv")
        assert len(saved) == len(rows[kind]) == 2
        for row, text in zip(rows[kind], saved):
            for key in ("mse_x", "mse_y", "mse_z", "joint_max", "dt", "scale"):
                assert float(text[key]) == row[key]
            assert text["diverged"] == str(row["diverged"]) and int(text["funnel_exits"]) == row["funnel_exits"]


def test_setups_are_not_reused_across_sweeps_of_another_config(monkeypatch, task_solved_once):
    """One process, several sweeps (workers=1): each point runs on its own sweep's scenario, seed and
    gains, not on a setup cached by an earlier sweep at the same scale."""
    monkeypatch.setattr(sweep_module, "_SETUPS", {})

    def smc_mse(document=None, scenario="paper", seed=2023):
        config = Config.from_dict(document or {}).replace(scenario=scenario, seed=seed)
        row, = sweep_module.run_point({"config": config, "scale": 1.0, "dt": 1e-3, "controller": "conventional-smc",
                                       "duration": 0.2, "controllers": list(CONTROLLERS)})
        return _mse(row)

    paper = smc_mse()
    nominal = smc_mse(scenario="nominal")
    seed = smc_mse(seed=99)
    gains = smc_mse({"controller": {"conventional-smc": {"beta": 5}}})
    assert np.all(nominal < 1e-8) and np.all(paper > 1e3 * nominal)
    assert not np.array_equal(seed, paper)
    assert np.all(gains > paper)
    assert np.array_equal(smc_mse(), paper)  # and the same sweep again reuses its own setup
    assert len(sweep_module._SETUPS) == 4


class _NaNController:
    """Returns a non-finite torque from the first sample."""

    name = "nan"
    gains: dict = {}
    diagnostics: dict = {}

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return np.full(7, np.nan)

    def signals(self):
        return {}


@pytest.mark.slow
def test_a_point_diverging_at_the_first_sample_is_a_nan_row(tmp_path, monkeypatch, task_solved_once):
    monkeypatch.setattr(sweep_module, "_SETUPS", {})
    real = config_module.Setup.controller
    monkeypatch.setattr(config_module.Setup, "controller",
                        lambda self, ref: _NaNController() if ref == "ppf-ftsmc" else real(self, ref))
    rows = run_sweep(Config(), tmp_path, scales=[1.0], dts=[1e-3], duration=0.1, workers=1)
    bad = next(r for r in rows["scale"] if r["controller"] == "ppf-ftsmc")
    assert bad["diverged"] is True and bad["diverged_at"] == 0.0  # stopped at the first sample
    assert all(np.isnan(bad[k]) for k in ("mse_x", "mse_y", "mse_z", "joint_max"))
    good = next(r for r in rows["scale"] if r["controller"] == "conventional-smc")
    assert good["diverged"] is False and np.isfinite(good["mse_z"])
    saved = _row(_read(tmp_path / "sweep_scale.csv"), "ppf-ftsmc", scale=1.0)
    assert saved["diverged"] == "True" and saved["diverged_at"] == "0.0" and saved["mse_x"] == "nan"
    assert (tmp_path / "fig_sweep_scale.png").read_bytes()[:8] == PNG_SIGNATURE


def test_the_scale_batch_gives_the_rows_of_points_run_one_by_one(monkeypatch, task_solved_once):
    """The scale sweep runs each controller's plants in one simulate_batch: its rows equal those of
    the same points run alone, to the bit."""
    monkeypatch.setattr(sweep_module, "_SETUPS", {})
    common = {"config": Config.from_dict({}), "dt": 2e-3, "controller": "ppf-ftsmc", "duration": 0.3,
              "controllers": list(CONTROLLERS)}
    batch = sweep_module.run_scales({**common, "scales": [0.0, 1.0, 2.5]})
    for row in batch:
        alone, = sweep_module.run_point({**common, "scale": row["scale"]})
        np.testing.assert_array_equal(_mse(row), _mse(alone))
        assert (row["funnel_exits"], row["diverged"]) == (alone["funnel_exits"], alone["diverged"])
    assert [row["scale"] for row in batch] == [0.0, 1.0, 2.5] and _mse(batch[0]).max() < _mse(batch[2]).min()
