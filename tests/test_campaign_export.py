"""A campaign's export from its columns, against independent references: runs.csv against the
row-by-row writer it replaced, the summary's quantiles, rates, Wilson intervals, Spearman's rho and
failures against oracles written here, the ECDF's vertices against the full staircase, and the
export of a store of 5000 rows (every file written, every figure a PNG)."""

from __future__ import annotations

import csv
import io
import json
import os
import re

import numpy as np
import pytest
from scipy import stats

from exosmc.experiments.campaign import Campaign, CampaignStore, run_seed
from exosmc.experiments.campaign.export import (controller_summary, export_campaign, failure_reasons, flat,
                                                flat_columns, parameter_columns, sensitivity, table_columns)
from exosmc.experiments.campaign.store import DATABASE
from exosmc.experiments.campaign.worker import ROW_COLUMNS
from exosmc.experiments.compare import csv_columns, csv_table
from exosmc.metrics import CampaignColumns, campaign_rates
from exosmc.plots.campaign import MseAgainst, ecdf_steps, plot_mse_against, plot_mse_ecdf

CONTROLLERS = ("ppf-ftsmc", "conventional-smc", "computed-torque", "nftsmc", "sta-tde")


# -- oracles: the row-by-row code the export had ------------------------------------------------------
def old_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool) or isinstance(value, str):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def old_csv(rows: list[dict], columns) -> str:
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([old_cell(row[k]) for k in columns])
    return text.getvalue()


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


# -- a synthetic campaign ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def campaign() -> Campaign:
    return Campaign.create(seed=3, controllers=CONTROLLERS, scenario="paper")


def synthetic_rows(campaign: Campaign, runs: int, seed: int = 0) -> list[dict]:
    """Rows as a campaign's workers make them: most ok with a lognormal MSE, some diverged or stopped
    (no MSE, a stop reason), funnel exits for the controller with a funnel, the runs' own draws."""
    rng = np.random.default_rng(seed)
    rows = []
    for run in range(runs):
        draws = campaign.draws(run)
        for i, name in enumerate(campaign.names):
            u = rng.random()
            status = "diverged" if u < 0.03 * i else "protective-stop" if u < 0.05 * i + 0.01 else "ok"
            row = {c: None for c in ROW_COLUMNS}
            row.update(run=run, controller=name, seed=run_seed(campaign.seed, run), status=status,
                       torque_rms=float(rng.lognormal(2.0, 0.3)), chattering=float(rng.lognormal(6.0, 1.0)),
                       funnel_exits=int(rng.poisson(0.2)) if name == "ppf-ftsmc" else None, params=draws)
            if status == "ok":
                row.update({f"mse_{a}": float(rng.lognormal(-13 + i, 1.0) * draws["plant.wearer.body_mass"])
                            for a in "xyz"}, time_in_band=float(rng.uniform(0, 8)))
            else:
                t = float(rng.uniform(0, 8))
                row.update(stop_time=t, stop_reason=f"the state diverged at t = {t:.4f} s: joint(s) [3], \"fast\""
                           if status == "diverged" else f"joint {rng.integers(1, 8)} error")
            rows.append(row)
    return rows


def stored(tmp_path, campaign: Campaign, rows: list[dict], runs: int):
    out = tmp_path / "campaign"
    out.mkdir()
    with CampaignStore(out / DATABASE) as store:
        store.define(campaign.record(), runs)
        store.add(rows, "test:1", 0.0)
    return out


# -- runs.csv --------------------------------------------------------------------------------------------
def test_csv_of_columns_is_the_row_by_row_csv_for_every_kind_of_cell():
    columns = ["i", "f", "s", "mixed", "empty", "b", "np"]
    one = 0.1 + 0.2
    table = {
        "i": [1, None, -(2 ** 63), 0, 7],
        "f": [one, one, float("inf"), -0.0, None],  # the same object twice in a row, as a run's draws
        "s": ["ok", 'say "hi", then\nleave', "", None, "a,b"],
        "mixed": [1, 2.5, True, "x", None],
        "empty": [None] * 5,
        "b": [True, False, None, True, True],
        "np": [np.float64(1e-7), np.int64(3), np.float32(0.5), 1e16, 12345678901234567.0],
    }
    rows = [{k: table[k][i] for k in columns} for i in range(5)]
    assert csv_columns(table, columns) == old_csv(rows, columns) == csv_table(rows, columns)
    assert csv_columns({"s": ["", "a"]}, ["s"]) == old_csv([{"s": ""}, {"s": "a"}], ["s"])  # one column: ""
    assert csv_columns({k: [] for k in columns}, columns) == old_csv([], columns)


@pytest.mark.slow
def test_runs_csv_and_the_summary_equal_those_of_the_rows_one_by_one(tmp_path, campaign):
    rows = synthetic_rows(campaign, 40)
    rows[3]["params"] = {k: v for k, v in rows[3]["params"].items() if k != "plant.wearer.height"}  # no draw
    out = stored(tmp_path, campaign, rows, 40)
    with CampaignStore(out / DATABASE) as store:
        one_by_one, columns = store.rows(campaign.names), store.columns(campaign.names)
    assert [dict(zip(columns, values)) for values in zip(*columns.values())] == one_by_one
    params, header = parameter_columns(campaign, campaign.n), table_columns(campaign, campaign.n)
    table = flat_columns(columns, params)
    assert csv_columns(table, header) == old_csv([flat(r, params) for r in one_by_one], header)
    export_campaign(out)
    assert (out / "runs.csv").read_text() == old_csv([flat(r, params) for r in one_by_one], header)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controllers"] == json.loads(json.dumps(controller_summary(one_by_one)))
    assert summary["sensitivity"] == json.loads(json.dumps(sensitivity(one_by_one, params)))
    assert [[f["controller"], f["reason"], f["count"]] for f in summary["failures"]] == [
        list(f) for f in failure_reasons(one_by_one)]


# -- the summary -----------------------------------------------------------------------------------------
def test_rates_and_quantiles_equal_numpy_and_wilson_computed_here(campaign):
    rows = synthetic_rows(campaign, 60, seed=1)
    rows[7]["mse_y"] = None  # a finished run without a Y value
    summary = controller_summary(rows)
    assert [e["controller"] for e in summary] == list(campaign.names)
    assert controller_summary(CampaignColumns.of(rows)) == summary == controller_summary(list(rows))
    for entry in summary:
        mine = [r for r in rows if r["controller"] == entry["controller"]]
        ok = sum(r["status"] == "ok" for r in mine)
        assert (entry["runs"], entry["ok"], entry["success_rate"]) == (len(mine), ok, ok / len(mine))
        assert entry["success_interval"] == pytest.approx(wilson(ok, len(mine)), abs=1e-15)
        funnel = [r["funnel_exits"] for r in mine if r["funnel_exits"] is not None]
        if funnel:
            exits = sum(k > 0 for k in funnel)
            assert (entry["exits"], entry["exit_rate"]) == (exits, exits / len(funnel))
            assert entry["exit_interval"] == pytest.approx(wilson(exits, len(funnel)), abs=1e-15)
        else:
            assert entry["exits"] is entry["exit_rate"] is entry["exit_interval"] is None
        for a in "xyz":
            values = [r[f"mse_{a}"] for r in mine if r["status"] == "ok" and r[f"mse_{a}"] is not None]
            assert entry[f"mse_{a}"] == {f"q{round(100 * q)}": float(np.quantile(values, q)) for q in (0.5, 0.9, 0.99)}
    assert campaign_rates(rows) == [{k: e[k] for k in e if not k.startswith("mse_")} for e in summary]


def test_sensitivity_equals_scipys_spearman_rho_over_every_parameter(campaign):
    rows = synthetic_rows(campaign, 80, seed=2)
    for r in rows[::7]:  # ties: the ranks are averaged as SciPy averages them
        if r["mse_x"] is not None:
            r["mse_x"] = 1e-6
    params = parameter_columns(campaign, campaign.n)
    found = sensitivity(rows, params)
    for entry in found:
        mine = [flat(r, params) for r in rows if r["controller"] == entry["controller"] and r["status"] == "ok"]
        for a in "xyz":
            y = np.array([r[f"mse_{a}"] for r in mine], dtype=float)
            rho = {c: float(stats.spearmanr(np.array([r[c] for r in mine], dtype=float), y)[0]) for c, _, _ in params}
            best = max(rho, key=lambda c: abs(rho[c]))  # the first of equals, as the export keeps it
            assert entry[f"mse_{a}"] == {"parameter": best, "rho": rho[best]}  # the same float
    few = [r for r in rows if r["controller"] == "sta-tde"][:9]
    assert sensitivity(few, params)[0]["mse_x"] is None  # fewer than 10 finished runs


def test_failures_are_counted_with_their_times_left_out(campaign):
    rows = synthetic_rows(campaign, 50, seed=3)
    expected: dict = {}
    for r in rows:
        if r["status"] != "ok":
            why = re.sub(r"t = [0-9.]+ s", "t = ... s", r["stop_reason"])
            key = (r["controller"], f"{r['status']}: {why}")
            expected[key] = expected.get(key, 0) + 1
    found = failure_reasons(rows)
    assert sorted(found) == sorted((c, w, k) for (c, w), k in expected.items())
    assert [k for _, _, k in found] == sorted((k for _, _, k in found), reverse=True)


# -- the figures -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("size", [1, 5, 2000, 2001, 50_000])
def test_an_ecdf_curve_keeps_exact_points_of_the_staircase_and_its_ends(size):
    values = np.sort(np.random.default_rng(size).lognormal(size=size))
    runs = size + 3  # three runs without a value: the curve stops below 1
    x, y = ecdf_steps(values, runs, most=2000)
    full_x = np.concatenate([[values[0]], values])
    full_y = np.concatenate([[0.0], np.arange(1, size + 1) / runs])
    if size <= 2000:
        assert np.array_equal(x, full_x) and np.array_equal(y, full_y)
        return
    assert x.size <= 2001 and (x[0], y[0], x[-1], y[-1]) == (values[0], 0.0, values[-1], size / runs)
    index = np.searchsorted(values, x[1:], side="right")  # each vertex is a point of the full ECDF
    assert np.array_equal(y[1:], index / runs)
    # the drawn post-step curve is below the full one by less than 1/2000 of the fraction axis
    probe = np.sort(np.random.default_rng(0).choice(values, 5000))
    drawn = y[np.searchsorted(x, probe, side="right") - 1]
    full = np.searchsorted(values, probe, side="right") / runs
    assert np.all(drawn <= full) and np.max(full - drawn) < 1 / 1999


def test_the_ecdf_figure_draws_each_controllers_curve_from_its_runs(campaign):
    from exosmc.plots.style import display_name

    rows = synthetic_rows(campaign, 30, seed=4)
    fig = plot_mse_ecdf(rows)
    for ax, a in zip(fig.axes, "xyz"):
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert list(lines) == [display_name(n) for n in campaign.names]
        for name in campaign.names:
            values = sorted(r[f"mse_{a}"] for r in rows if r["controller"] == name and r[f"mse_{a}"] is not None)
            x, y = lines[display_name(name)].get_data()
            assert np.array_equal(x, [values[0], *values]) and np.array_equal(y, np.arange(len(values) + 1) / 30)


def pixels(fig, path):
    from PIL import Image

    from exosmc.plots.style import save

    save(fig, path)
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def old_against(rows, key, label):
    """The figure as plot_mse_against drew it: a Figure per parameter, matplotlib's own minor ticks
    (the labels of the log axes as the package writes them)."""
    from exosmc.plots.campaign import AXES, _legend, _mark_empty
    from exosmc.plots.style import controller_color, display_name, new_figure, style_axes, styled
    from exosmc.plots.ticks import log_scale

    @styled
    def draw():
        fig = new_figure(height=3.6)
        axes = fig.subplots(1, 3, sharex=True)
        drawn = set()
        for name in dict.fromkeys(r["controller"] for r in rows):
            mine = [r for r in rows if r["controller"] == name]
            x = np.array([np.max(np.abs(v)) if isinstance(v := r["params"][key], list) else v for r in mine])
            for ax, a in zip(axes, AXES):
                mse = np.array([np.nan if r[f"mse_{a}"] is None else r[f"mse_{a}"] for r in mine], dtype=float)
                good = np.isfinite(mse) & (mse > 0)
                if np.any(good):
                    drawn.add(a)
                ax.scatter(x[good], mse[good], s=6, color=controller_color(name), label=display_name(name),
                           alpha=0.6, linewidths=0)
                if np.any(~good):
                    ax.plot(x[~good], np.zeros(int(np.sum(~good))), "|", color=controller_color(name), markersize=8,
                            transform=ax.get_xaxis_transform(), gid="not-finished")
        for ax, a in zip(axes, AXES):
            log_scale(ax, "y")
            if a not in drawn:
                _mark_empty(ax, "y")
            ax.set_xlabel(label)
            ax.set_title(f"MSE {a.upper()} (m²)")
            style_axes(ax)
        _legend(fig, axes, markerscale=2)
        return fig

    return draw()


@pytest.mark.slow
def test_one_figure_drawn_against_each_parameter_in_turn_is_each_figure_as_before(tmp_path, campaign):
    rows = synthetic_rows(campaign, 60, seed=6)
    keys = ["plant.wearer.height", "sim.initial_error", "plant.friction.viscous"]
    drawer = MseAgainst(rows)
    for i, key in enumerate(keys):  # a wider label in between: the layout starts again from the grid
        again = pixels(drawer.plot(key, label=f"{key} {'(a long label for the layout) ' * i}"), tmp_path / "a.png")
        before = pixels(old_against(rows, key, f"{key} {'(a long label for the layout) ' * i}"), tmp_path / "b.png")
        assert np.array_equal(again, before), key
    fig = plot_mse_against(rows, keys[0])
    marks = [line for ax in fig.axes for line in ax.get_lines() if line.get_gid() == "not-finished"]
    assert sum(len(line.get_xdata()) for line in marks) == sum(r[f"mse_{a}"] is None for r in rows for a in "xyz")


@pytest.mark.slow
def test_light_minor_ticks_are_matplotlibs_own_marks(tmp_path):
    from exosmc.plots.style import new_figure
    from exosmc.plots.ticks import light_minor_ticks

    def figure(light, low, high):
        fig = new_figure(height=3.0)
        axes = fig.subplots(1, 2)
        axes[0].plot([1, 2], [low, high])
        axes[1].plot([low, high], [1, 2])
        axes[0].set_yscale("log")
        axes[1].set_xscale("log")
        if light:
            light_minor_ticks(axes[0].yaxis)
            light_minor_ticks(axes[1].xaxis)
        return fig

    for low, high in ((3e-9, 2e-4), (2e-6, 7e-6), (1e-3, 1e3)):  # six decades; labelled minor ticks; a grid
        light, plain = figure(True, low, high), figure(False, low, high)
        if low == 1e-3:
            for fig in (light, plain):
                fig.axes[0].grid(True, which="minor")
        assert np.array_equal(pixels(light, tmp_path / "l.png"), pixels(plain, tmp_path / "p.png")), (low, high)
        counted = len(light.axes[0].yaxis.get_minorticklocs())
        assert (counted == 0) == (low == 3e-9)  # the axis keeps minor ticks where they are labelled or gridded


# -- the whole export --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_export_of_5000_rows_writes_every_file(tmp_path, campaign):
    from PIL import Image

    out = stored(tmp_path, campaign, synthetic_rows(campaign, 1000, seed=5), 1000)
    timings: dict = {}
    files = export_campaign(out, timings=timings)
    figures = [f for f in files if f.endswith(".png")]
    assert len(figures) == 2 + len(campaign.distributions)
    for name in figures:
        with Image.open(out / name) as image:
            image.verify()
            assert image.format == "PNG"
    for name in ("runs.csv", "summary.json", "config.toml", "report.html", "COMPLETE.json"):
        assert (out / name).stat().st_size > 500, name
    assert sum(1 for _ in open(out / "runs.csv")) == 5001
    assert {"read rows", "runs.csv", "fig_mse_ecdf.png", "summary.json", "report.html"} <= set(timings)
    assert json.loads((out / "summary.json").read_text())["rows"] == 5000
    assert not list(out.glob(".*tmp*"))  # every file written whole: no temporary left


@pytest.mark.slow
def test_figures_drawn_in_two_processes_are_the_same_files_as_in_one(tmp_path, campaign, monkeypatch):
    """The export draws every other figure in a forked process (two cores): the same bytes as all
    of them drawn here, one after the other."""
    from exosmc.plots import parallel

    rows = synthetic_rows(campaign, 300, seed=9)
    outs = {}
    for way, threshold in (("serial", 10**6), ("parallel", 1)):
        monkeypatch.setattr(parallel, "PARALLEL_FIGURES", threshold)
        monkeypatch.setattr(parallel.os, "cpu_count", lambda: 2)
        (tmp_path / way).mkdir()
        outs[way] = stored(tmp_path / way, campaign, rows, 300)
        export_campaign(outs[way])
    figures = sorted(p.name for p in outs["serial"].glob("*.png"))
    assert len(figures) == 2 + len(campaign.distributions)
    for name in figures:
        assert (outs["parallel"] / name).read_bytes() == (outs["serial"] / name).read_bytes(), name


def test_a_second_figure_process_that_fails_leaves_its_figures_to_this_one(tmp_path, monkeypatch):
    from exosmc.plots.parallel import draw_figures

    parent = os.getpid()

    def job(i):
        def draw():
            if os.getpid() != parent:
                raise RuntimeError("the second process fails")
            (tmp_path / f"{i}.txt").write_text(str(i))
        return f"{i}.txt", draw

    timings: dict = {}
    draw_figures([job(i) for i in range(6)], timings)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{i}.txt" for i in range(6)]
    assert "figures of the second process (waited for)" in timings


def test_the_work_alongside_runs_here_once_while_the_other_figures_are_drawn(tmp_path, monkeypatch):
    from exosmc.plots import parallel

    parent, done = os.getpid(), []
    monkeypatch.setattr(parallel.os, "cpu_count", lambda: 2)

    def job(i):
        def draw():
            (tmp_path / f"{i}.txt").write_text(str(os.getpid() == parent))
        return f"{i}.txt", draw

    for jobs in (6, 1):  # in two processes, and all here
        for p in tmp_path.iterdir():
            p.unlink()
        parallel.draw_figures([job(i) for i in range(jobs)], alongside=lambda: done.append(os.getpid()))
        here = [(tmp_path / f"{i}.txt").read_text() == "True" for i in range(jobs)]
        assert here == ([True, False] * 3 if jobs == 6 else [True])
    assert done == [parent, parent]


def test_plain_log_labels_are_matplotlibs_labels_as_text():
    """Every label PlainLogFormatter writes is matplotlib's own mathtext label with its powers as
    superscripts, read back by an independent rewrite (here, character by character); major and
    minor, on wide and narrow axes."""
    from matplotlib.ticker import LogFormatterSciNotation

    from exosmc.plots.style import new_figure
    from exosmc.plots.ticks import PlainLogFormatter, log_scale, plain_log_labels

    superscript = dict(zip("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789"))

    def as_mathtext(text):  # 2×10⁻⁶ -> $\mathdefault{2\times10^{-6}}$, −10⁻³ -> $\mathdefault{-10^{-3}}$
        if text == "":
            return ""
        head = "".join(c for c in text if c not in superscript).replace("\N{MINUS SIGN}", "-")
        power = "".join(superscript[c] for c in text if c in superscript)
        return "$\\mathdefault{" + head.replace("×", "\\times") + (f"^{{{power}}}" if power else "") + "}$"

    for low, high in ((1e-9, 1e-1), (2e-6, 9e-6), (0.3, 30.0), (-0.5, 0.2)):
        fig = new_figure(height=2.0)
        plain, own = fig.subplots(1, 2)
        for ax in (plain, own):
            ax.plot([0, 1], [low, high])
        if low < 0:  # a symlog axis (fig 4's): negative labels and a linear band
            for ax in (plain, own):
                ax.set_yscale("symlog", linthresh=1e-3)
            plain_log_labels(plain.yaxis)
        else:
            log_scale(plain, "y")
            own.set_yscale("log")
        fig.canvas.draw()
        for which in ("major",) if low < 0 else ("major", "minor"):  # symlog's minor ticks have no labels
            ours = getattr(plain.yaxis, f"get_{which}_formatter")()
            theirs = getattr(own.yaxis, f"get_{which}_formatter")()
            assert type(ours) is PlainLogFormatter and type(theirs) is LogFormatterSciNotation
            locs = getattr(own.yaxis, f"get_{which}_locator")()()
            written, expected = ours.format_ticks(locs), theirs.format_ticks(locs)
            if which == "major" or 0 < high / low < 10:  # minor labels only on a narrow log axis
                assert any(expected), (low, high, which)
            assert [as_mathtext(w) for w in written] == expected, (low, high, which)
            assert not any("$" in w for w in written)
