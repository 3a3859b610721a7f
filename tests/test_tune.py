"""The gain search (``exosmc tune``): every law's declared search ranges; the search space from them
and ``[tune.space]``; the objectives against an oracle written here; trial 0 is the defaults and is
judged on the very runs of a plain campaign (common random numbers); a search killed (SIGKILL) and
resumed equals an uninterrupted one; ``best.toml`` loads in ``simulate``, ``compare`` and
``campaign``; one-line refusals."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import one_line_error, run_cli

pytest.importorskip("optuna")

from exosmc.control import registry  # noqa: E402
from exosmc.experiments.campaign import Campaign, run_campaign  # noqa: E402
from exosmc.experiments.campaign.store import CampaignStore  # noqa: E402
from exosmc.experiments.config import ConfigError  # noqa: E402
from exosmc.experiments.tune import Space, Tune, run_tune, validation_seed  # noqa: E402
from exosmc.experiments.tune.objectives import CHATTERING_PENALTY, MSE_PENALTY, objectives  # noqa: E402
from exosmc.experiments.campaign.definition import run_seed  # noqa: E402
from exosmc.files import COMPLETE, INCOMPLETE, check_complete  # noqa: E402

EXOSMC = [sys.executable, "-c", "import sys; from exosmc.cli import main; sys.exit(main())"]
#: Short runs: the search machinery is under test, not the 8-s task.
CONFIG = "[sim]\nduration = 0.3\n"
TRIALS, RUNS, SEED, HELD_OUT = 5, 3, 5, 2


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("tune") / "tune.toml"
    path.write_text(CONFIG)
    return path


def trials_csv(out: Path) -> list[dict]:
    with open(out / "trials.csv", newline="") as f:
        return list(csv.DictReader(f))


# -- declared search ranges ----------------------------------------------------------------------

@pytest.mark.parametrize("name", registry.builtin_names())
def test_every_declared_search_range_lies_in_the_gains_allowed_range_around_its_default(name):
    gains = registry.controller_class(name).declared_gains
    searched = [g for g in gains if g.search is not None]
    assert searched, f"{name} declares nothing to search"
    for g in searched:
        s = g.search
        assert g.spec.in_range(np.array([s.low, s.high])), (name, g.name)
        assert s.low <= g.default <= s.high, (name, g.name)
        assert (s.low > 0) if s.log else True, (name, g.name)
        assert len(s.why) > 20, (name, g.name)  # a reason, not a placeholder


# -- the space -----------------------------------------------------------------------------------

def test_the_space_ties_the_seven_joints_in_three_groups_and_trial_0_is_the_defaults():
    space = Space("conventional-smc", {}, 7)
    assert [p.name for p in space.parameters] == ["M[1-3]", "M[4-5]", "M[6-7]", "beta[1-3]", "beta[4-5]", "beta[6-7]"]
    assert space.defaults() == {"M[1-3]": 0.1, "M[4-5]": 0.1, "M[6-7]": 0.1, "beta[1-3]": 20.0, "beta[4-5]": 20.0,
                                "beta[6-7]": 20.0}
    point = {**space.defaults(), "M[4-5]": 2.0, "beta[6-7]": 300.0}
    gains = space.document({}, point)["controller"]["conventional-smc"]
    assert gains == {"M": [0.1, 0.1, 0.1, 2.0, 2.0, 0.1, 0.1], "beta": [20.0] * 5 + [300.0, 300.0]}
    assert [p.joints for p in Space("conventional-smc", {}, 3).parameters][:3] == [(0,), (1,), (2,)]


def test_tune_space_narrows_fixes_and_adds_keys_and_the_groups_can_be_mapped():
    table = {"groups": [[1, 2, 3, 4, 5, 6, 7]],
             "space": {"controller.ppf-ftsmc.beta_4": {"low": 0.05, "high": 5.0},
                       "controller.ppf-ftsmc.alpha": {"fixed": 3.0},
                       "controller.ppf-ftsmc.mu": {"low": 0.1, "high": 0.9, "scale": "linear"},
                       "sensors.velocity_cutoff": {"low": 10.0, "high": 200.0}}}
    space = Space("ppf-ftsmc", {"plant": {"scenario": "device"}}, 7, table)
    by_name = {p.name: p for p in space.parameters}
    assert "alpha[1-7]" not in by_name and space.fixed == {"controller.ppf-ftsmc.alpha": 3.0}
    assert (by_name["beta_4[1-7]"].low, by_name["beta_4[1-7]"].high, by_name["beta_4[1-7]"].log) == (0.05, 5.0, True)
    assert (by_name["mu[1-7]"].log, by_name["mu[1-7]"].default) == (False, 0.3)
    assert by_name["sensors.velocity_cutoff"].default == 50.0  # the device scenario's own, trial 0's
    document = space.document({"plant": {"scenario": "device"}}, {**space.defaults(), "sensors.velocity_cutoff": 80.0})
    assert document["sensors"] == {"velocity_cutoff": 80.0}
    assert document["controller"]["ppf-ftsmc"]["alpha"] == 3.0


@pytest.mark.parametrize("table, fragments", [
    ({"space": {"controller.ppf-ftsmc.nope": {"low": 1.0, "high": 2.0}}}, ["has no gain 'nope'"]),
    ({"space": {"plant.friction.viscous": {"low": 1.0, "high": 2.0}}}, ["cannot be searched"]),
    ({"space": {"controller.ppf-ftsmc.beta_4": {"low": 0.0, "high": 2.0}}}, ["log scale needs low > 0"]),
    ({"space": {"controller.ppf-ftsmc.gamma_l": {"low": 0.1, "high": 0.9}}}, ["allowed range", "0.5"]),
    ({"space": {"controller.ppf-ftsmc.k": {"low": 500.0, "high": 900.0}}}, ["trial 0", "150"]),
    ({"space": {"controller.ppf-ftsmc.k": {"low": 5.0, "hi": 900.0}}}, ["unknown key", "hi"]),
    ({"groups": [[1, 2], [2, 3, 4, 5, 6, 7]]}, ["each joint in exactly one"]),
    ({"colour": 1}, ["tune.colour"]),
])
def test_a_bad_space_is_refused_naming_the_key(table, fragments):
    with pytest.raises(ConfigError) as refused:
        Space("ppf-ftsmc", {}, 7, table)
    for fragment in fragments:
        assert fragment in str(refused.value)


def test_a_per_joint_gain_that_differs_within_a_group_is_refused():
    document = {"controller": {"conventional-smc": {"beta": [20.0, 30.0, 20.0, 20.0, 20.0, 20.0, 20.0]}}}
    with pytest.raises(ConfigError, match="differs within the joints 1-3"):
        Space("conventional-smc", document, 7)


# -- objectives ----------------------------------------------------------------------------------

def test_the_objectives_count_a_failed_run_as_its_penalty():
    def row(status, mse, chattering, peak):
        return {"status": status, "mse_x": mse and mse / 3, "mse_y": mse and mse / 3, "mse_z": mse and mse / 3,
                "chattering": chattering, "torque_peak": peak}

    rows = [row("ok", 3e-6, 50.0, 10.0), row("ok", 6e-6, 70.0, 30.0), row("diverged", None, 9.0, 1e9),
            row("protective-stop", None, None, None), row("ok", 9e-6, 60.0, 20.0)]
    found = objectives(rows)
    # the oracle: NumPy's linear 90th percentile over the five runs, the failures at their penalties
    mse = sorted([3e-6, 6e-6, MSE_PENALTY, MSE_PENALTY, 9e-6])
    assert found["failure_rate"] == pytest.approx(0.4)
    assert found["mse90"] == pytest.approx(mse[3] + 0.6 * (mse[4] - mse[3]))
    assert found["chattering90"] == pytest.approx(CHATTERING_PENALTY)  # two penalties among five: the top 40 %
    assert found["torque_peak"] == 1e9 and (found["finished"], found["runs"]) == (3, 5)
    assert found["mse_finished"] == pytest.approx(6e-6) and found["chattering_finished"] == 60.0  # medians of 3
    assert found["success_low"] == pytest.approx(0.2307, abs=1e-4)  # Wilson, 3 of 5: (0.6 + z^2/10 - z sqrt(0.048 + z^2/100)) / (1 + z^2/5), by hand


# -- the search ----------------------------------------------------------------------------------

def _tune(config, controllers=("conventional-smc",), **kw):
    return Tune.create(controllers=list(controllers), seed=SEED, runs=RUNS, config=config, scenario="paper", **kw)


@pytest.fixture(scope="module")
def searched(config, tmp_path_factory):
    out = tmp_path_factory.mktemp("searched") / "tune"
    run_tune(_tune(config), out, trials=TRIALS, validate=HELD_OUT, workers=1)
    return out


@pytest.mark.slow
def test_trial_0_is_the_defaults_judged_on_the_runs_of_a_plain_campaign(searched, config, tmp_path):
    first = trials_csv(searched)[0]
    assert first["trial"] == "0" and float(first["M[1-3]"]) == 0.1 and float(first["beta[6-7]"]) == 20.0
    plain = tmp_path / "plain"
    run_campaign(Campaign.create(seed=SEED, controllers=["conventional-smc"], config=config, scenario="paper"), plain,
                 runs=RUNS, export=False)
    with CampaignStore(plain / "campaign.sqlite") as a, CampaignStore(searched / "trials/conventional-smc/00000/"
                                                                                  "campaign.sqlite") as b:
        assert a.rows() == b.rows()  # the same plants, sensors and noise, the same gains: the same rows
    with CampaignStore(searched / "trials/conventional-smc/00003/campaign.sqlite") as c:
        rows = c.rows()
        assert [r["seed"] for r in rows] == [run_seed(SEED, r) for r in range(RUNS)]  # every trial: those runs


def test_a_search_writes_its_results_and_says_it_is_complete(searched):
    rows = trials_csv(searched)
    assert [r["trial"] for r in rows] == [str(t) for t in range(TRIALS)]
    summary = json.loads((searched / "summary.json").read_text())
    entry = summary["controllers"]["conventional-smc"]
    assert entry["defaults"]["trial"] == 0 and entry["trials"] == TRIALS
    pareto = [int(r["trial"]) for r in csv.DictReader(open(searched / "pareto.csv"))]
    assert pareto == entry["pareto"] and pareto
    assert (searched / COMPLETE).exists() and not (searched / INCOMPLETE).exists()
    check_complete(searched)


def test_trial_0_and_the_pareto_trials_are_judged_again_on_held_out_runs(searched):
    summary = json.loads((searched / "summary.json").read_text())["controllers"]["conventional-smc"]
    rows = list(csv.DictReader(open(searched / "validation.csv")))
    assert [int(r["trial"]) for r in rows] == summary["validated"] and summary["validated"][0] == 0
    assert set(summary["validated"][1:]) <= set(summary["pareto"])
    assert all(r["held_out_runs"] == str(HELD_OUT) for r in rows)
    for trial in summary["validated"]:
        with CampaignStore(searched / f"validation/conventional-smc/{trial:05d}/campaign.sqlite") as store:
            assert [r["seed"] for r in store.rows()] == [run_seed(validation_seed(SEED), r) for r in range(HELD_OUT)]
    best = {float(r["held_out_success_low"]) for r in rows}  # the rule's first key, on the held-out runs
    assert float(next(r for r in rows if int(r["trial"]) == summary["recommended"]["trial"])["held_out_success_low"]) \
        == max(best)
    for name in ("fig_pareto.png", "fig_history.png", "fig_importance.png", "report.html"):
        assert (searched / name).stat().st_size > 1000, name


def test_the_readme_table_shows_the_defaults_and_the_recommended_point_on_the_held_out_runs(searched):
    from exosmc.experiments.tune.table import held_out_table

    lines = held_out_table(searched).splitlines()
    rows = {int(r["trial"]): r for r in csv.DictReader(open(searched / "validation.csv"))}
    picked = json.loads((searched / "summary.json").read_text())["controllers"]["conventional-smc"]["recommended"]
    assert len(lines) == 4 and lines[2].startswith("| conventional-smc | defaults | 0 |")
    assert lines[3].startswith(f"| conventional-smc | tuned | {picked['trial']} |")
    finished = int(rows[picked["trial"]]["held_out_finished"])
    assert f"| {100 * finished / HELD_OUT:.0f} % [" in lines[3]
    assert f"{float(rows[0]['held_out_mse90']):.3g}" in lines[2]


def test_validation_seeds_are_the_searchs_never():
    search = {run_seed(SEED, r) for r in range(10_000)}
    held_out = {run_seed(validation_seed(SEED), r) for r in range(10_000)}
    assert not search & held_out and validation_seed(SEED) != SEED


@pytest.mark.slow
def test_tpe_with_the_failure_rate_a_constraint_gives_the_same_trials_for_the_same_seed(config, tmp_path):
    import optuna

    tune = _tune(config, sampler="tpe", max_failure=0.5)
    for where in ("a", "b"):
        run_tune(tune, tmp_path / where, trials=4, workers=1)
    assert trials_csv(tmp_path / "a") == trials_csv(tmp_path / "b")
    study = optuna.load_study(study_name="conventional-smc", storage=f"sqlite:///{tmp_path / 'a' / 'study.sqlite'}")
    assert len(study.directions) == 2  # the MSE and the chattering; the failure rate is the constraint
    for trial in study.trials:
        rate = trial.user_attrs["judged"]["failure_rate"]
        assert trial.system_attrs["constraints"] == [rate - 0.5]


def _trial_dirs(out: Path) -> int:
    where = out / "trials" / "conventional-smc"
    return len(list(where.iterdir())) if where.exists() else 0


@pytest.mark.slow
def test_a_killed_search_resumes_to_the_trials_of_an_uninterrupted_one(searched, config, capsys, tmp_path):
    out = tmp_path / "killed"
    argv = [*EXOSMC, "tune", "--controller", "conventional-smc", "--trials", TRIALS, "--runs", RUNS, "--seed", SEED,
            "--scenario", "paper", "--config", config, "--validate", HELD_OUT, "--workers", 1, "--out", out,
            "--no-progress"]
    child = subprocess.Popen([str(a) for a in argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    deadline = time.time() + 300
    while _trial_dirs(out) < 3:  # killed in trial 2, its runs part done (or just begun)
        assert child.poll() is None, child.communicate()
        assert time.time() < deadline
        time.sleep(0.01)
    os.killpg(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    assert (out / INCOMPLETE).exists() and not (out / COMPLETE).exists()
    code, _, err = run_cli(capsys, "tune", "--resume", "--out", out, "--no-progress")
    assert code == 0, err
    assert trials_csv(out) == trials_csv(searched)  # the same trials, values and objectives, bit for bit
    assert (out / "validation.csv").read_text() == (searched / "validation.csv").read_text()
    with sqlite3.connect(out / "trials/conventional-smc/00002/campaign.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM rows").fetchone()[0] == RUNS  # no run of it stored twice


@pytest.mark.slow
def test_a_trial_stopped_after_its_runs_is_judged_on_resume_from_its_stored_rows(searched, config, monkeypatch,
                                                                                tmp_path):
    from exosmc.experiments.tune import run as tune_run

    real, calls = tune_run.objectives, []

    def stop_at_trial_2(rows):
        calls.append(len(rows))
        if len(calls) == 3:  # trial 2's runs are stored; the study has not been told
            raise KeyboardInterrupt
        return real(rows)

    out = tmp_path / "stopped"
    monkeypatch.setattr(tune_run, "objectives", stop_at_trial_2)
    with pytest.raises(KeyboardInterrupt):
        run_tune(_tune(config), out, trials=TRIALS, validate=HELD_OUT, workers=1)
    with sqlite3.connect(out / "study.sqlite") as db:
        assert [s for (s,) in db.execute("SELECT state FROM trials ORDER BY number")] == ["COMPLETE", "COMPLETE",
                                                                                           "RUNNING"]
    monkeypatch.setattr(tune_run, "objectives", real)
    real_missing, ran = tune_run.run_missing, []

    def counted(*args, **kwargs):
        ran.append(real_missing(*args, **kwargs))
        return ran[-1]

    monkeypatch.setattr(tune_run, "run_missing", counted)
    run_tune(None, out, resume=True, workers=1)
    assert ran[0] == 0  # trial 2 ran nothing again
    assert trials_csv(out) == trials_csv(searched)


@pytest.mark.slow
def test_best_toml_loads_in_simulate_compare_and_campaign(searched, capsys, tmp_path):
    best = searched / "best.toml"
    code, _, err = run_cli(capsys, "simulate", "--controller", "conventional-smc", "--config", best, "--duration",
                           0.05, "--out", tmp_path / "s", "--no-progress")
    assert code in (0, 1), err  # ran (1: it diverged, which is data)
    chosen = json.loads((tmp_path / "s" / "run.json").read_text())
    pick = json.loads((searched / "summary.json").read_text())["controllers"]["conventional-smc"]["recommended"]
    assert chosen["controller"] == "conventional-smc" and chosen["gains"]["M"][0] == pytest.approx(pick["M[1-3]"])
    code, _, err = run_cli(capsys, "compare", "--controllers", "conventional-smc", "--config", best, "--duration",
                           0.05, "--out", tmp_path / "c", "--no-progress")
    assert code in (0, 1), err
    code, _, err = run_cli(capsys, "campaign", "--runs", 1, "--controllers", "conventional-smc", "--config", best,
                           "--out", tmp_path / "k", "--no-progress")
    assert code == 0, err


@pytest.mark.parametrize("argv, fragments", [
    (["--controller", "conventional-smc", "--runs", 2], ["--trials and --runs"]),
    (["--trials", 2, "--runs", 2], ["--controller or --controllers"]),
    (["--controller", "conventional-smc", "--trials", 2, "--runs", 0], ["--runs", "[1, 100000]"]),
    (["--controller", "nope", "--trials", 2, "--runs", 2], ["'nope' is unknown"]),
    (["--resume", "--controller", "conventional-smc"], ["leave out its options"]),
])
def test_bad_tune_command_lines_are_one_line_errors(argv, fragments, capsys, tmp_path):
    code, _, err = run_cli(capsys, "tune", *argv, "--out", tmp_path / "t", "--no-progress")
    one_line_error(code, err, *fragments)


def test_a_search_resumed_on_other_code_is_refused_naming_it(searched, capsys, tmp_path):
    import shutil

    out = tmp_path / "copied"
    shutil.copytree(searched, out)
    stored = json.loads((out / "tune.json").read_text())
    stored["sources"] = {**stored["sources"], next(iter(stored["sources"])): "0" * 64}  # as if edited since
    (out / "tune.json").write_text(json.dumps(stored))
    code, _, err = run_cli(capsys, "tune", "--resume", "--trials", TRIALS + 1, "--out", out, "--no-progress")
    one_line_error(code, err, "since the search started", "start a new search")


def test_a_search_in_a_directory_that_holds_one_is_refused(searched, capsys):
    code, _, err = run_cli(capsys, "tune", "--controller", "conventional-smc", "--trials", 2, "--runs", 2, "--out",
                           searched, "--no-progress")
    one_line_error(code, err, "holds a search already", "--resume")
