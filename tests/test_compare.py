"""``exosmc compare`` / ``run_compare``: every registered controller on one plant, 1-s runs.

Checks what is written (and marked complete), that the table equals each run's metrics and the
time series they come from, that a diverged run is kept as data (empty MSE, status, stop time,
exit 0), the figures, the self-contained report, and the pointer from ``exosmc paper``.
"""

from __future__ import annotations

import base64
import contextlib
import csv
import html
import io
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import each_task_solved_once

from exosmc.cli import main
from exosmc.control import controller_class, default_gains, registry
from exosmc.files import COMPLETE, check_complete, is_complete
from exosmc.report import format_number

COLUMNS = ["controller", "status", "mse_x", "mse_y", "mse_z", "joint_rms_max", "joint_max", "torque_rms",
           "torque_peak", "chattering", "time_in_band", "funnel_exits", "stop_time", "stop_reason"]
FIGURES = ("fig_mse.png", "fig_joint_max.png", "fig_torque_peak.png", "fig_chattering.png", "fig_time_in_band.png",
           "fig_errors.png")
FILES = ("compare.csv", "compare.md", "config.toml", "summary.json", "report.html", COMPLETE, *FIGURES)
RUN_FILES = ("timeseries.csv", "arrays.npz", "metrics.json", "run.json", COMPLETE)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
AXES = ("x", "y", "z")
DURATION = 1.0

#: A controller from a file that commands 1e7 N m on every joint: it diverges at the first sample.
HUGE_TORQUE = '''
import numpy as np


class HugeTorque:
    name = "huge-torque"
    display_name = "Huge torque"

    def __init__(self, robot):
        self.n = robot.n

    def reset(self):
        pass

    def torque(self, t, q, dq, q_d, dq_d, ddq_d):
        return np.full(self.n, 1e7)
'''


@pytest.fixture(scope="module", autouse=True)
def _each_task_solved_once():
    with each_task_solved_once():
        yield


def _run(argv) -> dict:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


def _read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames), list(reader)


def _finish(run: dict, out: Path) -> dict:
    run["dir"] = out
    run["header"], run["rows"] = _read_csv(out / "compare.csv")
    run["by_name"] = {row["controller"]: row for row in run["rows"]}
    run["summary"] = json.loads((out / "summary.json").read_text())
    run["md"] = (out / "compare.md").read_text(encoding="utf-8")
    run["report"] = (out / "report.html").read_text(encoding="utf-8")
    return run


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """`exosmc compare --duration 1 --no-progress --out DIR`: every registered controller."""
    out = tmp_path_factory.mktemp("compare") / "out"
    expected = list(registry.names())
    run = _run(["compare", "--duration", DURATION, "--no-progress", "--out", out])
    assert run["code"] == 0, run["stderr"]
    run["expected"] = expected
    return _finish(run, out)


@pytest.fixture(scope="module")
def diverged(tmp_path_factory):
    """20-ms sampling (the PPF-FTSMC leaves its funnel and diverges; the conventional SMC holds) and a
    controller from a file that commands huge torques."""
    base = tmp_path_factory.mktemp("compare_diverged")
    (base / "huge.py").write_text(HUGE_TORQUE)
    (base / "dt.toml").write_text("[sim]\ndt = 0.02\n")
    out = base / "out"
    ref = f"{base / 'huge.py'}:HugeTorque"
    try:
        run = _run(["compare", "--controllers", f"conventional-smc,ppf-ftsmc,{ref}", "--config", base / "dt.toml",
                    "--duration", DURATION, "--no-progress", "--out", out])
        assert run["code"] == 0, run["stderr"]
        yield _finish(run, out)
    finally:
        # leave the registry as the other test modules expect it
        registry._loaded_refs.pop("huge-torque", None)
        registry._by_reference.pop(ref, None)


def _timeseries(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: table[:, i] for i, name in enumerate(header)}


def _metrics(run, name) -> dict:
    return json.loads((run["dir"] / "runs" / name / "metrics.json").read_text())


def _number(cell: str):
    return None if cell == "" else float(cell)


# -- files ------------------------------------------------------------------------------------------
def test_every_file_is_written_and_the_directory_is_complete(compared):
    out = compared["dir"]
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in compared["expected"]:
        for file in RUN_FILES:
            assert (out / "runs" / name / file).is_file(), (name, file)
        check_complete(out / "runs" / name)  # every file there, its content as marked (SHA-256)
    check_complete(out)
    assert json.loads((out / COMPLETE).read_text())["kind"] == "compare"
    on_disk = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert sorted(compared["summary"]["files"]) == on_disk
    assert not list(out.parent.glob(".out.partial-*")) and not out.with_name("out.incomplete").exists()


def test_csv_has_the_columns_and_one_row_per_registered_controller_in_registry_order(compared):
    assert compared["header"] == COLUMNS
    assert [row["controller"] for row in compared["rows"]] == compared["expected"]
    assert len(compared["expected"]) >= 3  # the built-in ones at least
    assert all(row["status"] == "ok" and row["stop_time"] == "" for row in compared["rows"])


def test_csv_numbers_equal_each_runs_metrics_json(compared):
    for row in compared["rows"]:
        m = _metrics(compared, row["controller"])
        assert m["controller"] == row["controller"] and m["status"] == row["status"]
        for axis in AXES:
            assert float(row[f"mse_{axis}"]) == m[f"mse_{axis}"]
        assert float(row["joint_rms_max"]) == max(m["joint_rms"])
        assert float(row["joint_max"]) == max(m["joint_max"])
        assert float(row["torque_rms"]) == max(m["torque_rms"])
        assert float(row["torque_peak"]) == max(m["torque_peak"])
        assert float(row["chattering"]) == m["chattering_total"]
        assert _number(row["time_in_band"]) == m["time_in_band_all"]
        assert row["funnel_exits"] == (str(m["funnel_exits"]) if m["has_funnel"] else "")


def test_csv_numbers_recomputed_from_each_runs_time_series(compared):
    n = 7
    for row in compared["rows"]:
        series = _timeseries(compared["dir"] / "runs" / row["controller"] / "timeseries.csv")
        assert len(series["t"]) == round(DURATION / 1e-3) + 1
        for axis in AXES:
            recomputed = np.mean((series[axis] - series[f"{axis}_d"]) ** 2)
            assert recomputed == pytest.approx(float(row[f"mse_{axis}"]), rel=1e-6), (row["controller"], axis)
        e = np.column_stack([series[f"q{i}"] - series[f"q_d{i}"] for i in range(1, n + 1)])
        tau = np.column_stack([series[f"tau{i}"] for i in range(1, n + 1)])
        assert np.abs(e).max() == pytest.approx(float(row["joint_max"]), rel=1e-5, abs=1e-9)
        assert np.abs(tau).max() == pytest.approx(float(row["torque_peak"]), rel=1e-8)
        chatter = np.abs(np.diff(tau, axis=0)).sum() / (series["t"][-1] - series["t"][0])
        assert chatter == pytest.approx(float(row["chattering"]), rel=1e-6)


def test_summary_holds_the_rows_scenario_seed_gains_and_versions(compared):
    summary = compared["summary"]
    assert summary["columns"] == COLUMNS
    assert [r["controller"] for r in summary["rows"]] == compared["expected"]
    for row, written in zip(summary["rows"], compared["rows"]):
        assert [("" if row[k] is None else row[k]) for k in COLUMNS[2:]] == [_number(written[k]) if written[k] else ""
                                                                             for k in COLUMNS[2:]]
    assert summary["scenario"]["scenario"] == "paper" and summary["seed"] == 2023
    assert set(summary["gains"]) == set(compared["expected"])
    assert summary["versions"]["numpy"] == np.__version__
    assert summary["findings"] and all(isinstance(text, str) for text in summary["findings"])


def test_config_toml_is_the_merged_configuration_of_every_controller(compared):
    config = tomllib.loads((compared["dir"] / "config.toml").read_text())
    assert config["plant"]["scenario"] == "paper" and config["plant"]["seed"] == 2023
    assert config["sim"]["duration"] == DURATION and config["sim"]["dt"] == 0.001
    for name in compared["expected"]:
        assert config["controller"][name] == default_gains(controller_class(name)), name


def test_stdout_prints_the_table_and_where_the_files_are(compared):
    lines = compared["stdout"].splitlines()
    out = compared["dir"]
    assert lines[0].split()[:2] == ["controller", "status"]
    assert [line.split()[0] for line in lines[1:-1]] == compared["expected"]
    assert lines[-1] == f"wrote {len(compared['summary']['files'])} files to {out} (open {out / 'report.html'})"
    assert compared["stderr"] == ""  # --no-progress


# -- the Markdown table and the report ---------------------------------------------------------------
def _shown(row: dict, key: str) -> str:
    """A cell as the tables show it: the display name, 3 significant digits, "never" or an en dash."""
    if key == "controller":
        return registry.display_name(row[key])
    if key == "status":
        return row[key]
    if row[key] == "":
        return "never" if key == "time_in_band" and row["status"] == "ok" else "–"
    return format_number(int(row[key]) if key == "funnel_exits" else float(row[key]))


def _md_rows(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in text.splitlines()
            if line.startswith("| ") and not line.startswith("| controller")]


def test_compare_md_shows_every_row_with_display_names_and_three_digits(compared):
    rows = _md_rows(compared["md"])
    assert rows == [[_shown(row, k) for k in COLUMNS] for row in compared["rows"]]
    for md_row, row in zip(rows, compared["rows"]):  # and the digits are those of the csv
        for cell, key in zip(md_row[2:5], ("mse_x", "mse_y", "mse_z")):
            assert float(cell) == pytest.approx(float(row[key]), rel=5e-3)


def _html_rows(report: str) -> dict[str, list[str]]:
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", report, flags=re.S):
        cells = [html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
                 for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row, flags=re.S)]
        if len(cells) == len(COLUMNS):
            rows.setdefault(cells[0], cells)
    return rows


def test_report_is_self_contained(compared):
    """Everything is embedded, but for the link to the 3-D viewer written beside the report."""
    report = compared["report"]
    assert not re.search(r"https?://", report)
    for attribute in re.findall(r'(?:src|href)="([^"]*)"', report):
        assert attribute.startswith(("data:", "#")) or attribute == "animation.html", attribute
    assert 'href="animation.html"' in report and (compared["dir"] / "animation.html").is_file()
    assert "<script" not in report and "<link" not in report


def test_report_embeds_each_figure_as_its_png_file(compared):
    embedded = [base64.b64decode(d) for d in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"',
                                                        compared["report"])]
    assert embedded == [(compared["dir"] / name).read_bytes() for name in FIGURES]


def test_report_has_every_controller_and_each_number_of_the_table_as_formatted(compared):
    rows = _html_rows(compared["report"])
    for row in compared["rows"]:
        display = registry.display_name(row["controller"])
        assert display in rows, display
        assert rows[display] == [_shown(row, k) for k in COLUMNS]
    assert "0.01 rad" in html.unescape(compared["report"])  # the band, stated


def _findings(report: str) -> list[str]:
    section = report.split('id="findings"')[1].split("<h2")[0]
    return [html.unescape(p) for p in re.findall(r"<p>(.*?)</p>", section, flags=re.S)]


def test_report_findings_are_worked_out_from_the_numbers(compared):
    found = _findings(compared["report"])
    assert found == compared["summary"]["findings"]
    ok = [r for r in compared["rows"] if r["status"] == "ok"]
    mse = next(text for text in found if text.startswith("Lowest workspace MSE"))
    for axis in AXES:
        best = min(ok, key=lambda r: float(r[f"mse_{axis}"]))
        assert registry.display_name(best["controller"]) in mse
        assert format_number(float(best[f"mse_{axis}"])) in mse
    chatter = next(text for text in found if text.startswith("Chattering"))
    least = min(ok, key=lambda r: float(r["chattering"]))
    assert f"lowest {registry.display_name(least['controller'])}, {format_number(float(least['chattering']))}" in chatter
    assert any("none of the" in text and "diverged" in text for text in found)
    funnel = [r for r in compared["rows"] if r["funnel_exits"] != ""]
    if funnel:
        assert any(text.startswith(("No funnel exits", "Funnel exits")) for text in found)
    # the gains of every controller are in the report
    for name in compared["expected"]:
        assert f"({name})" in compared["report"] or f"({name}," in compared["report"]


@pytest.mark.parametrize("figure", FIGURES)
def test_figures_are_real_images(compared, figure):
    import matplotlib.image

    path = compared["dir"] / figure
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.any(image != image[0, 0])
    dark = np.mean(image[..., :3], axis=2) < 0.5
    assert 0.001 < dark.mean() < 0.5


# -- a run that diverges --------------------------------------------------------------------------------
@pytest.mark.slow
def test_a_diverged_controller_is_kept_as_data_and_the_command_exits_0(diverged):
    assert [row["controller"] for row in diverged["rows"]] == ["conventional-smc", "ppf-ftsmc", "huge-torque"]
    assert is_complete(diverged["dir"])
    smc = diverged["by_name"]["conventional-smc"]
    assert smc["status"] == "ok" and all(float(smc[f"mse_{a}"]) > 0 for a in AXES) and smc["stop_time"] == ""
    for name in ("ppf-ftsmc", "huge-torque"):
        row = diverged["by_name"][name]
        record = json.loads((diverged["dir"] / "runs" / name / "run.json").read_text())
        assert row["status"] == "diverged" == record["status"]
        assert [row[f"mse_{a}"] for a in AXES] == ["", "", ""]
        assert row["time_in_band"] == ""
        assert float(row["stop_time"]) == record["stop_time"] and 0.0 < record["stop_time"] <= DURATION
        assert len(_timeseries(diverged["dir"] / "runs" / name / "timeseries.csv")["t"]) < round(DURATION / 0.02) + 1
        # the other numbers are those of the part that was run
        assert float(row["torque_peak"]) == max(_metrics(diverged, name)["torque_peak"])
    assert diverged["by_name"]["ppf-ftsmc"]["funnel_exits"] != ""  # it has a funnel (and left it)
    assert diverged["by_name"]["huge-torque"]["funnel_exits"] == ""
    assert diverged["summary"]["sim"]["dt"] == 0.02


def test_a_diverged_run_is_said_in_stdout_the_tables_and_the_findings(diverged):
    lines = diverged["stdout"].splitlines()
    assert lines[-2].startswith("diverged: ppf-ftsmc at t = ") and "huge-torque at t = " in lines[-2]
    assert lines[-1].startswith("wrote ")
    md = {row[0]: row for row in _md_rows(diverged["md"])}
    assert md["Huge torque"][1:5] == ["diverged", "–", "–", "–"]
    assert _html_rows(diverged["report"])["Huge torque"] == [_shown(diverged["by_name"]["huge-torque"], k)
                                                            for k in COLUMNS]
    stopped = next(text for text in _findings(diverged["report"]) if text.startswith("Did not go to the end"))
    assert "PPF-FTSMC" in stopped and "Huge torque" in stopped
    mse = next(text for text in _findings(diverged["report"]) if "workspace MSE" in text)
    assert "Huge torque" not in mse and "PPF-FTSMC" not in mse  # a partial run is no contender


def test_diverged_runs_are_marked_not_drawn_as_zero(diverged):
    from matplotlib.lines import Line2D

    from exosmc.plots import plot_compare_bars, plot_compare_mse

    rows = diverged["summary"]["rows"]
    for fig in (plot_compare_bars(rows, "torque_peak"), plot_compare_mse(rows)):
        ax = fig.axes[0]
        bars = {p.get_gid() for p in ax.patches if p.get_gid()}
        assert any(g.startswith("bar-conventional-smc") for g in bars)
        assert not any(g.startswith(("bar-ppf-ftsmc", "bar-huge-torque")) for g in bars)
        marks = [line for line in ax.get_lines() if isinstance(line, Line2D) and line.get_gid() == "diverged"]
        assert len(marks) == 2
    for figure in FIGURES:
        assert (diverged["dir"] / figure).read_bytes()[:8] == PNG_SIGNATURE


# -- the command line -------------------------------------------------------------------------------
def test_an_unknown_controller_exits_2_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    run = _run(["compare", "--controllers", "ppf-ftsmc,pid", "--duration", "0.1", "--no-progress", "--out", out])
    assert run["code"] == 2
    assert run["stdout"] == ""
    lines = run["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith("exosmc: error: ") and "'pid'" in lines[0], run["stderr"]
    assert "Traceback" not in run["stderr"]
    assert not out.exists()


def test_all_means_every_registered_controller_and_may_be_combined():
    from exosmc.experiments.compare import compare_controllers

    assert compare_controllers(None) == list(registry.names())
    assert compare_controllers(["all"]) == list(registry.names())
    assert compare_controllers(["ppf-ftsmc", "all"])[0] == "ppf-ftsmc"
    assert sorted(compare_controllers(["ppf-ftsmc", "all"])) == sorted(registry.names())
    assert compare_controllers(["all", "x.py:C"]) == [*registry.names(), "x.py:C"]
    with pytest.raises(ValueError):
        compare_controllers([])


@pytest.mark.slow
def test_paper_keeps_table_ii_and_points_to_compare(tmp_path):
    out = tmp_path / "paper"
    run = _run(["paper", "--duration", "0.2", "--no-progress", "--out", out])
    assert run["code"] == 0, run["stderr"]
    pointer = [line for line in run["stdout"].splitlines() if "exosmc compare" in line]
    # the follow-up writes beside the user's own --out
    assert pointer == [f"Every registered controller on this plant: exosmc compare --duration 0.2 --out {tmp_path / 'compare'}"]
    table2 = (out / "table2.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in table2[1:]] == ["ppf-ftsmc", "conventional-smc"]
    report = html.unescape((out / "report.html").read_text(encoding="utf-8"))
    assert "Every registered controller on this plant: exosmc compare --duration 0.2 --out results/compare." in report
