"""The parts of a campaign, each against an independent reference: the seeds of the runs against
``SeedSequence.spawn``, the distributions against SciPy's and their moments, the Wilson interval
against Newcombe's published values, the store's exactly-once key, and a batch with per-run stages
against the runs one by one."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest
from scipy import stats

import exosmc
from exosmc.experiments.campaign import Campaign, CampaignStore, Distribution, DistributionError, run_seed
from exosmc.experiments.campaign.store import SCHEMA_VERSION
from exosmc.experiments.campaign.definition import SAMPLE_STREAM, key_spec
from exosmc.experiments.campaign.distributions import check_support
from exosmc.experiments.campaign.run import shares
from exosmc.experiments.campaign.worker import ROW_COLUMNS
from exosmc.experiments.config import ConfigError
from exosmc.metrics import campaign_rates, wilson_interval
from exosmc.sim import EncoderSensor

DRAWS = 20_000


def test_each_run_has_the_seed_of_its_spawned_child():
    children = np.random.SeedSequence(2023).spawn(50)
    for r in (0, 1, 17, 49):
        expected = int(children[r].generate_state(1, np.uint64)[0]) >> 1
        assert run_seed(2023, r) == expected
    assert len({run_seed(2023, r) for r in range(50)}) == 50
    assert all(0 <= run_seed(5, r) < 2 ** 63 for r in range(20))  # a TOML integer


def _dist(name, *params, **options):
    from exosmc.experiments.campaign.distributions import DISTRIBUTIONS

    return Distribution.from_table("plant.wearer.body_mass", {"distribution": name,
                                                              **dict(zip(DISTRIBUTIONS[name], params)), **options})


def _many(dist, n=DRAWS):
    rng = np.random.default_rng(99)
    return np.array([dist.draw(rng, 7) for _ in range(n)], dtype=float)


def test_the_truncated_normal_matches_scipys():
    mean, std, low, high = 75.0, 15.0, 45.0, 130.0
    x = _many(_dist("normal", mean, std, low, high))
    oracle = stats.truncnorm((low - mean) / std, (high - mean) / std, loc=mean, scale=std)
    assert x.min() >= low and x.max() <= high
    se = oracle.std() / np.sqrt(DRAWS)
    assert abs(x.mean() - oracle.mean()) < 4 * se
    assert abs(x.std() - oracle.std()) < 0.03 * oracle.std()
    assert stats.kstest(x, oracle.cdf).pvalue > 1e-3


def test_a_normal_whose_mean_lies_far_outside_its_bounds_is_refused():
    """Issue 24, item 13: mean 400 with std 15 in [45, 130] drew 130 every time (the inverse CDF
    rounds the truncated mass away); now refused with the allowed means. Within 5 std it is a
    truncated normal like any other, its draws spread (not all on the bound), against scipy."""
    with pytest.raises(DistributionError, match=r"mean = 400 is out of range: .* allowed: \[-30, 205\]"):
        _dist("normal", 400.0, 15.0, 45.0, 130.0)
    with pytest.raises(DistributionError, match=r"mean = -31 is out of range"):
        _dist("normal", -31.0, 15.0, 45.0, 130.0)
    mean, std, low, high = 200.0, 15.0, 45.0, 130.0  # 4.7 std above the bound: allowed
    x = _many(_dist("normal", mean, std, low, high), n=2000)
    assert x.max() <= high and np.unique(x).size > 1900
    oracle = stats.truncnorm((low - mean) / std, (high - mean) / std, loc=mean, scale=std)
    assert stats.kstest(x, oracle.cdf).pvalue > 1e-3


@pytest.mark.slow
def test_uniform_loguniform_triangular_and_integers_have_their_moments():
    u = _many(_dist("uniform", 40.0, 100.0))
    assert u.min() >= 40 and u.max() <= 100 and abs(u.mean() - 70) < 4 * 60 / np.sqrt(12 * DRAWS)
    g = _many(_dist("loguniform", 40.0, 120.0))
    assert g.min() >= 40 and g.max() <= 120
    assert abs(np.log(g).mean() - 0.5 * (np.log(40) + np.log(120))) < 0.01
    t = _many(_dist("triangular", 40.0, 50.0, 100.0))
    assert abs(t.mean() - (40 + 50 + 100) / 3) < 0.3
    d = Distribution.from_table("actuators.delay_samples", {"distribution": "integers", "low": 0, "high": 3})
    ints = [d.draw(np.random.default_rng(s), 7) for s in range(400)]
    assert set(ints) == {0, 1, 2, 3} and all(isinstance(i, int) for i in ints)


def test_per_joint_draws_are_one_per_joint_and_the_same_for_the_same_generator():
    d = Distribution.from_table("sim.initial_error", {"distribution": "uniform", "low": -0.02, "high": 0.02,
                                                       "joints": True})
    a, b = d.draw(np.random.default_rng(1), 7), d.draw(np.random.default_rng(1), 7)
    assert a == b and len(a) == 7 and len(set(a)) == 7


@pytest.mark.parametrize("table, words", [
    ({"distribution": "gamma", "low": 1, "high": 2}, ["'gamma' is unknown", "allowed: uniform"]),
    ({"distribution": "uniform", "low": 1}, ["needs low, high", "missing high"]),
    ({"distribution": "uniform", "low": 2, "high": 1}, ["low = 2 must be < high = 1"]),
    ({"distribution": "normal", "mean": 1, "std": 0, "low": 0, "high": 2}, ["std = 0 is out of range"]),
    ({"distribution": "uniform", "low": 0, "high": 1, "width": 3}, ["width: unknown key", "allowed: low, high"]),
    ({"distribution": "loguniform", "low": 0, "high": 1}, ["allowed: > 0"]),
    ({"distribution": "uniform", "low": 0, "high": 1, "apply": "add"}, ["apply: 'add' is unknown"]),
])
def test_malformed_distributions_are_refused_naming_the_key(table, words):
    with pytest.raises(DistributionError) as error:
        Distribution.from_table("plant.scale", table)
    assert str(error.value).startswith('campaign.distributions."plant.scale"')
    for w in words:
        assert w in str(error.value)


@pytest.mark.parametrize("key, table, words", [
    ("plant.wearer.body_mass", {"distribution": "uniform", "low": 10, "high": 200},
     ["span [10, 200]", "allowed: [30, 150] kg"]),
    ("task.side", {"distribution": "uniform", "low": 0.1, "high": 0.2}, ["cannot be sampled", "plant.<part>"]),
    ("plant.seed", {"distribution": "uniform", "low": 1, "high": 2}, ["cannot be sampled"]),
    ("sensors.encoder_counts", {"distribution": "uniform", "low": 1000, "high": 2000}, ["use integers"]),
    ("plant.wearer.height", {"distribution": "uniform", "low": 1.6, "high": 1.8, "joints": True},
     ["takes one number"]),
    ("plant.friction.viscous", {"distribution": "uniform", "low": 0.5, "high": 40.0, "apply": "scale"},
     ["values times the draws", "allowed: [0, 10]"]),
])
def test_a_key_that_cannot_take_the_draws_is_refused_before_any_run(key, table, words):
    with pytest.raises(DistributionError) as error:
        dist = Distribution.from_table(key, table)
        check_support(dist, key_spec(key), [0.5, 0.5, 0.3, 0.3, 0.125, 0.05, 0.05], 7)
    for w in words:
        assert w in str(error.value)


def _sampling(tmp_path, key: str, table: str):
    """A config file whose [campaign.distributions] samples ``key`` as ``table`` (TOML inline)."""
    config = tmp_path / "c.toml"
    config.write_text(f'[campaign.distributions]\n"{key}" = {table}\n')
    return config


def test_a_campaign_whose_initial_error_can_leave_the_funnel_is_refused(tmp_path):
    config = _sampling(tmp_path, "sim.initial_error", '{ distribution = "uniform", low = -0.2, high = 0.2, '
                                                      'joints = true }')
    with pytest.raises(ConfigError, match="outside the ppf-ftsmc funnel"):
        Campaign.create(seed=1, controllers=["ppf-ftsmc"], config=config)
    Campaign.create(seed=1, controllers=["computed-torque"], config=config)  # no funnel: allowed


def test_scaling_a_key_whose_part_is_off_is_refused(tmp_path):
    config = _sampling(tmp_path, "plant.hard_stops.stiffness", '{ distribution = "uniform", low = 0.5, high = 2.0, '
                                                               'apply = "scale" }')
    with pytest.raises(DistributionError, match='"scale" needs a value to scale'):
        Campaign.create(seed=1, controllers=["computed-torque"], config=config)


def test_a_run_is_the_base_document_with_its_draws_laid_over():
    campaign = Campaign.create(seed=3, controllers=["ppf-ftsmc"])
    draws = campaign.draws(5)
    rng = np.random.default_rng([run_seed(3, 5), SAMPLE_STREAM])
    oracle = {d.key: d.draw(rng, 7) for d in sorted(campaign.distributions, key=lambda d: d.key)}
    assert draws == oracle
    config = campaign.run_config(5)
    merged = config.merged(7)
    assert config.plant.seed == run_seed(3, 5)
    assert merged["plant"]["wearer"]["body_mass"] == draws["plant.wearer.body_mass"]
    assert list(config.sim.initial_error) == draws["sim.initial_error"]
    base = Campaign.create(seed=3, controllers=["ppf-ftsmc"]).base_values["plant.friction.viscous"]
    assert np.allclose(merged["plant"]["friction"]["viscous"], np.asarray(base) * draws["plant.friction.viscous"],
                       rtol=0, atol=0)  # "scale" keeps the taper of the scenario


def test_shares_cover_the_runs_once_in_order():
    todo = [(r, ["a"]) for r in range(37)]
    for batch, workers in ((None, 2), (1, 2), (5, 1), (None, 64)):
        cut = list(shares(todo, batch, workers))
        assert [item for share in cut for item in share] == todo
        assert all(1 <= len(share) <= (batch or 16) for share in cut)


def test_ten_million_runs_start_without_listing_them(tmp_path):
    """Issue 24, item 13: a 10-million-run campaign held 2.4 GB in the driver before its first share
    (every missing run listed, then every share). The missing runs are now a stream read from the
    store a block at a time: the first shares of a campaign of MAX_RUNS runs, some rows already
    stored, take a few MB, and the stream skips what is stored."""
    import tracemalloc

    from exosmc.experiments.campaign.definition import MAX_RUNS
    from exosmc.experiments.campaign.run import BLOCK, missing

    campaign = Campaign.create(seed=3, controllers=["ppf-ftsmc", "conventional-smc"])
    with CampaignStore(tmp_path / "campaign.sqlite") as store:
        store.define(campaign.record(), MAX_RUNS)
        store.add([_row(r, c) for r in (0, 1, 2) for c in ("ppf-ftsmc", "conventional-smc")] +
                  [_row(3, "ppf-ftsmc"), _row(BLOCK + 1, "conventional-smc")])
        tracemalloc.start()
        try:
            stream = shares(missing(store, campaign, MAX_RUNS), None, 2, count=MAX_RUNS)
            first = [next(stream) for _ in range(2 * BLOCK // 16 + 2)]  # past the first block
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert peak < 8 * 2**20, f"{peak / 2**20:.1f} MB"
    runs = [item for share in first for item in share]
    assert runs[0] == (3, ["conventional-smc"]) and runs[1] == (4, ["ppf-ftsmc", "conventional-smc"])
    assert (BLOCK + 1, ["ppf-ftsmc"]) in runs and all(len(share) == 16 for share in first)


# -- statistics ------------------------------------------------------------------------------------
@pytest.mark.parametrize("successes, trials, low, high", [
    # Newcombe (1998), Stat. Med. 17:857-872, Table I, method 3 (Wilson score, no continuity correction)
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718),
])
def test_the_wilson_interval_matches_newcombes_table(successes, trials, low, high):
    lo, hi = wilson_interval(successes, trials)
    assert abs(lo - low) < 5e-5 and abs(hi - high) < 5e-5


def test_the_wilson_interval_stays_in_the_unit_interval_and_is_symmetric():
    for n in (1, 7, 100):
        for s in range(n + 1):
            lo, hi = wilson_interval(s, n)
            lo2, hi2 = wilson_interval(n - s, n)
            assert 0 <= lo <= s / n <= hi <= 1 and abs(lo - (1 - hi2)) < 1e-12 and abs(hi - (1 - lo2)) < 1e-12
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_rates_count_every_run_and_funnel_exits_only_where_there_is_a_funnel():
    rows = ([{"controller": "a", "status": "ok", "funnel_exits": 0}] * 8
            + [{"controller": "a", "status": "diverged", "funnel_exits": 2}] * 2
            + [{"controller": "b", "status": "ok", "funnel_exits": None}] * 3)
    a, b = campaign_rates(rows)
    assert (a["runs"], a["ok"], a["success_rate"], a["exits"], a["exit_rate"]) == (10, 8, 0.8, 2, 0.2)
    assert a["success_interval"] == wilson_interval(8, 10)
    assert b["exit_rate"] is None and b["success_rate"] == 1.0


# -- the store -------------------------------------------------------------------------------------
def _row(run, controller, **cells):
    row = {c: None for c in ROW_COLUMNS}
    row.update({"run": run, "controller": controller, "seed": run_seed(1, run), "status": "ok",
                "mse_x": 0.1 + 1e-17 * run, "params": {"plant.scale": 1 / 3}, **cells})
    return row


def test_the_store_keeps_each_row_once_exactly_and_in_wal_mode(tmp_path):
    path = tmp_path / "campaign.sqlite"
    with CampaignStore(path) as store:
        store.add([_row(0, "a"), _row(0, "b")], "host:1", 0.5)
        with pytest.raises(sqlite3.IntegrityError):
            store.add([_row(1, "a"), _row(0, "b")])  # one row already in: the whole share is refused
        assert store.done() == {(0, "a"), (0, "b")}
        store.add([_row(1, "a", status="diverged", stop_time=0.25, stop_reason="state diverged")])
        assert store.counts() == (3, 1)
    with CampaignStore(path) as store:  # read back by a new connection: exact floats and seeds
        rows = store.rows(("b", "a"))
        assert [(r["run"], r["controller"]) for r in rows] == [(0, "b"), (0, "a"), (1, "a")]
        assert rows[0]["mse_x"] == 0.1 and rows[2]["params"] == {"plant.scale": 1 / 3}
        assert rows[2]["seed"] == run_seed(1, 1) and rows[2]["stop_reason"] == "state diverged"
        assert [s["rows"] for s in store.shares()] == [2, 1]
    assert sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert json.loads(sqlite3.connect(path).execute(
        "SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]) == SCHEMA_VERSION


def test_a_file_that_is_not_a_campaign_database_is_refused(tmp_path):
    from exosmc.experiments.campaign import StoreError

    path = tmp_path / "campaign.sqlite"
    path.write_bytes(b"not a database" * 100)
    with pytest.raises(StoreError, match="not an exosmc campaign store"):
        CampaignStore(path)


# -- a batch with per-run stages --------------------------------------------------------------------
def test_a_batch_with_per_run_stages_equals_the_runs_one_by_one(robot, task):
    plants = [exosmc.make_plant(robot, "paper", rng=s) for s in (1, 2, 3)]
    options = exosmc.SimOptions(duration=0.3, on_divergence="return")
    per_run = [{"options": exosmc.SimOptions(duration=0.3, on_divergence="return", initial_error=e0),
                "sensor": EncoderSensor(encoder_counts=counts, noise_std=1e-5, velocity="difference")}
               for e0, counts in ((0.01, 100_000), (-0.02, 0), (0.0, 4096))]
    controller = exosmc.make_controller("ppf-ftsmc", robot)
    rngs = lambda: [np.random.default_rng(s) for s in (7, 8, 9)]  # noqa: E731
    batch = exosmc.simulate_batch(plants, controller, task, rngs=rngs(), per_run=per_run, workers=1, options=options)
    for plant, own, rng, result in zip(plants, per_run, rngs(), batch):
        alone = exosmc.simulate(plant, exosmc.make_controller("ppf-ftsmc", robot), task, rng=rng, **own)
        assert np.array_equal(alone.q, result.q) and np.array_equal(alone.tau, result.tau)
    with pytest.raises(ValueError, match="change dt or duration"):
        exosmc.simulate_batch(plants[:1], controller, task, per_run=[{"options": exosmc.SimOptions(duration=0.2)}],
                              options=options)
    with pytest.raises(TypeError, match="allowed: options, sensor"):
        exosmc.simulate_batch(plants[:1], controller, task, per_run=[{"rng": 1}], options=options)


def test_a_store_that_cannot_be_written_keeps_what_it_had_and_says_so(tmp_path):
    from exosmc.experiments.campaign import StoreError

    path = tmp_path / "campaign.sqlite"
    with CampaignStore(path) as store:
        store.add([_row(0, "a")])
        store._db.execute("PRAGMA query_only = ON")  # as a full disk would, every write now fails
        with pytest.raises(StoreError, match="cannot store 1 rows .* continue with --resume"):
            store.add([_row(1, "a")])
    with CampaignStore(path) as store:
        assert store.done() == {(0, "a")}


def test_the_readmes_distributions_are_a_valid_campaign(tmp_path):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("```toml\n  [campaign.distributions]\n", 1)[1].split("```", 1)[0]
    config = tmp_path / "c.toml"
    config.write_text("[campaign.distributions]\n" + "\n".join(line.strip() for line in block.splitlines()))
    campaign = Campaign.create(seed=1, controllers=["ppf-ftsmc"], config=config)
    assert [d.key for d in campaign.distributions] == sorted(["plant.wearer.body_mass", "plant.friction.viscous",
                                                              "sim.initial_error", "sensors.noise_std",
                                                              "actuators.delay_samples"])
    assert campaign.run_config(0).actuators.delay_samples in (0, 1, 2)


# -- the export copes with controllers that never finish ------------------------------------------------
def _rows(statuses, mse):
    """Campaign rows of one controller: one per status, each with ``mse`` (None or a number) on every axis."""
    return [{"controller": "conventional-smc", "status": status, "mse_x": mse, "mse_y": mse, "mse_z": mse,
             "funnel_exits": None, "params": {"plant.wearer.body_mass": 60.0 + i}}
            for i, status in enumerate(statuses)]


@pytest.mark.parametrize("rows", [
    _rows(["protective-stop"] * 3, None),  # a controller that never finishes
    pytest.param(_rows(["ok", "ok"], float("nan")), marks=pytest.mark.slow),  # all NaN
    pytest.param(_rows(["ok"], 1e-6), marks=pytest.mark.slow),                # one row
    pytest.param(_rows(["diverged"], None), marks=pytest.mark.slow),          # one row, not finished
], ids=["never-finishes", "all-nan", "one-row", "one-row-stopped"])
def test_every_campaign_figure_copes_with_rows_without_an_mse(tmp_path, rows):
    from exosmc.plots.campaign import plot_mse_against, plot_mse_ecdf, plot_rates

    for name, draw in (("ecdf", lambda p: plot_mse_ecdf(rows, p)), ("rates", lambda p: plot_rates(rows, p)),
                       ("against", lambda p: plot_mse_against(rows, "plant.wearer.body_mass", p))):
        fig = draw(tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
        finished = any(r["mse_x"] is not None and np.isfinite(r["mse_x"]) for r in rows)
        empty = [t for ax in fig.axes for t in ax.texts if t.get_gid() == "no-mse"]
        assert bool(empty) == (name != "rates" and not finished)


@pytest.mark.slow
def test_a_campaign_none_of_whose_runs_finishes_exports_its_summary_and_report(tmp_path, capsys):
    """The issue's case: the conventional SMC on the device is stopped in every run."""
    from conftest import run_cli

    out = tmp_path / "c"
    code, stdout, err = run_cli(capsys, "campaign", "--runs", "2", "--scenario", "device", "--controllers",
                                "conventional-smc", "--workers", "1", "--no-progress", "--out", out)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    entry = summary["controllers"][0]
    assert entry["ok"] == 0 and entry["mse_z"]["q50"] is None and (out / "report.html").stat().st_size > 1000
    assert "conventional-smc" in stdout and "z -" in stdout
    code, _, err = run_cli(capsys, "campaign", "--export", "--out", out)
    assert code == 0, err
