"""``exosmc paper``: the paper's experiment, run once (full 8 s, default scenario) for this module.

Checks what is written, that the numbers agree with each other and with the time series they come
from, the issue's acceptance criterion (PPF-FTSMC MSE <= 1e-5 m^2 on each axis and >= 10x below the
conventional SMC), the figures, the self-contained report, and the summary.
"""

from __future__ import annotations

import base64
import contextlib
import csv
import io
import json
import re
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from exosmc.cli import main
from exosmc.control import builtin_names, controller_class, default_gains
from exosmc.experiments import PAPER_TABLE_II

#: Default gains of every built-in controller, by name.
DEFAULT_GAINS = {name: default_gains(controller_class(name)) for name in builtin_names()}

CONTROLLERS = ("ppf-ftsmc", "conventional-smc")
FIGURES = ("fig2_workspace.png", "fig3_joints.png", "fig4_errors.png", "fig5_torques.png")
FILES = ("table2.csv", "table2.md", *FIGURES, "summary.json", "report.html", "config.toml",
         "runs/ppf-ftsmc/timeseries.csv", "runs/conventional-smc/timeseries.csv")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
AXES = ("x", "y", "z")
NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _run(argv) -> dict:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """`exosmc paper --out DIR`: the full 8-s run of both controllers under the "paper" scenario."""
    out = tmp_path_factory.mktemp("paper")
    run = _run(["paper", "--out", out])
    assert run["code"] == 0, run["stderr"]
    run["dir"] = out
    run["summary"] = json.loads((out / "summary.json").read_text())
    return run


@pytest.fixture(scope="module")
def table2(paper) -> dict:
    with open(paper["dir"] / "table2.csv", newline="") as f:
        rows = list(csv.reader(f))
    return {"header": rows[0], "rows": {row[0]: [float(v) for v in row[1:4]] for row in rows[1:]},
            "status": {row[0]: row[4:] for row in rows[1:]}, "order": [row[0] for row in rows[1:]]}


def _timeseries(path: Path) -> dict[str, np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: table[:, i] for i, name in enumerate(header)}


def test_every_file_is_written(paper):
    out = paper["dir"]
    for name in FILES:
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    for name in CONTROLLERS:
        for file in ("metrics.json", "run.json"):
            assert (out / "runs" / name / file).is_file()
    # summary.json lists exactly what is there.
    on_disk = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert sorted(paper["summary"]["files"]) == on_disk
    assert set(FILES) <= set(on_disk)


def test_stdout_reports_both_controllers_and_where_the_files_are(paper):
    lines = paper["stdout"].splitlines()
    metrics = {name: paper["summary"]["controllers"][name]["metrics"] for name in CONTROLLERS}
    for name, line in zip(CONTROLLERS, lines):
        assert line.startswith(name)
        assert f"mse_x {metrics[name]['mse_x']:.3e}" in line and f"mse_z {metrics[name]['mse_z']:.3e}" in line
        assert "DIVERGED" not in line
    assert lines[2].startswith("ratio conventional/proposed:")
    assert lines[3] == f"wrote {len(paper['summary']['files'])} files to {paper['dir']} (open {paper['dir'] / 'report.html'})"
    assert "Traceback" not in paper["stderr"]


def test_table2_csv_columns_and_rows(table2):
    assert table2["header"] == ["controller", "mse_x", "mse_y", "mse_z", "status", "stop_time"]
    assert table2["order"] == list(CONTROLLERS)
    assert all(table2["status"][name] == ["ok", ""] for name in CONTROLLERS)


def test_table2_equals_summary_and_the_metrics_files(paper, table2):
    for name in CONTROLLERS:
        metrics = paper["summary"]["controllers"][name]["metrics"]
        assert table2["rows"][name] == [metrics[f"mse_{a}"] for a in AXES]
        assert json.loads((paper["dir"] / "runs" / name / "metrics.json").read_text()) == metrics


@pytest.mark.parametrize("name", CONTROLLERS)
def test_table2_recomputed_from_the_time_series(paper, table2, name):
    series = _timeseries(paper["dir"] / "runs" / name / "timeseries.csv")
    assert len(series["t"]) == 8001
    assert series["t"][-1] == pytest.approx(8.0)
    for axis, value in zip(AXES, table2["rows"][name]):
        recomputed = np.mean((series[axis] - series[f"{axis}_d"]) ** 2)
        assert recomputed == pytest.approx(value, rel=1e-6), axis


#: Table II of the default scenario (seed 2023) as the reference loop on Pinocchio's aba and rnea
#: gave it before the compiled kernels: the kernels agree with Pinocchio to rounding, and the
#: closed loop may not amplify that beyond 1e-9 relative.
TABLE_II_BEFORE_THE_KERNELS = {
    "ppf-ftsmc": (4.3565573103239625e-08, 1.0606145392890731e-07, 1.1343397813284447e-06),
    "conventional-smc": (0.09031190008014603, 0.027777859647106228, 0.35926625979124993),
}


def test_table2_is_what_it_was_before_the_compiled_kernels(table2):
    for name, before in TABLE_II_BEFORE_THE_KERNELS.items():
        np.testing.assert_allclose(table2["rows"][name], before, rtol=1e-9, atol=0, err_msg=name)


def test_acceptance_criterion_proposed_below_1e5_and_10x_below_conventional(table2):
    proposed, conventional = table2["rows"]["ppf-ftsmc"], table2["rows"]["conventional-smc"]
    for axis, p, c in zip(AXES, proposed, conventional):
        assert 0.0 < p <= 1e-5, axis
        assert c >= 10.0 * p, axis


def test_summary_ratio_is_conventional_over_proposed(paper, table2):
    ratio = paper["summary"]["ratio_conventional_over_proposed"]
    for i, axis in enumerate(AXES):
        assert ratio[f"mse_{axis}"] == pytest.approx(table2["rows"]["conventional-smc"][i] / table2["rows"]["ppf-ftsmc"][i],
                                                     rel=1e-12)


def test_proposed_controller_stays_in_its_funnel(paper):
    m = paper["summary"]["controllers"]["ppf-ftsmc"]["metrics"]
    assert m["funnel_exits"] == 0
    assert max(m["steady_joint_max"]) < DEFAULT_GAINS["ppf-ftsmc"]["phi_f"]
    assert all(paper["summary"]["controllers"][name]["diverged"] is None for name in CONTROLLERS)


@pytest.mark.parametrize("figure", FIGURES)
def test_figures_are_real_images(paper, figure):
    import matplotlib.image

    path = paper["dir"] / figure
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.any(image != image[0, 0])  # more than one colour
    # Mostly a white page with something drawn on it: neither blank nor a solid block.
    dark = np.mean(image[..., :3], axis=2) < 0.5
    assert 0.001 < dark.mean() < 0.5


@pytest.fixture(scope="module")
def report(paper) -> str:
    return (paper["dir"] / "report.html").read_text(encoding="utf-8")


def test_report_embeds_each_figure_as_the_png_file(paper, report):
    embedded = [base64.b64decode(data) for data in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', report)]
    files = [(paper["dir"] / figure).read_bytes() for figure in FIGURES]
    assert embedded == files  # all four, in the paper's order, byte for byte


def test_report_is_self_contained(report, paper):
    """Everything is embedded, but for the link to the 3-D viewer written beside the report."""
    assert not re.search(r"https?://", report)
    for attribute in re.findall(r'(?:src|href)="([^"]*)"', report):
        assert attribute.startswith(("data:", "#")) or attribute == "animation.html", attribute
    assert 'href="animation.html"' in report and (paper["dir"] / "animation.html").is_file()
    assert "<script src" not in report and "<link" not in report


def _table_rows(html: str, first_cell: str) -> list[list[str]]:
    """The cells of each HTML table row whose first cell starts with ``first_cell``."""
    rows = []
    for row in re.findall(r"<tr>(.*?)</tr>", html, flags=re.S):
        cells = [re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row, flags=re.S)]
        if cells and cells[0].startswith(first_cell):
            rows.append(cells)
    return rows


def test_report_contains_the_table2_numbers(paper, report):
    for name, display in (("ppf-ftsmc", "PPF-FTSMC"), ("conventional-smc", "Conventional SMC")):
        rows = _table_rows(report, display)
        assert rows, display
        cells = [float(c) for c in rows[0][1:7]]
        metrics = paper["summary"]["controllers"][name]["metrics"]
        # Ours to the 3 significant digits shown, then the paper's exactly.
        assert cells[:3] == pytest.approx([metrics[f"mse_{a}"] for a in AXES], rel=5e-3)
        assert cells[3:] == pytest.approx(list(PAPER_TABLE_II[name]), rel=1e-12)
    ratio = _table_rows(report, "ratio")[0]
    ours = paper["summary"]["ratio_conventional_over_proposed"]
    assert [float(c) for c in ratio[1:4]] == pytest.approx([ours[f"mse_{a}"] for a in AXES], rel=5e-3)


def test_table2_md_has_the_papers_numbers_and_a_ratio_row(paper):
    text = (paper["dir"] / "table2.md").read_text()
    numbers = [float(v) for v in re.findall(NUMBER, text)]
    for name, values in PAPER_TABLE_II.items():
        for value in values:
            assert any(v == pytest.approx(value, rel=1e-12) for v in numbers), (name, value)
    for name in CONTROLLERS:
        metrics = paper["summary"]["controllers"][name]["metrics"]
        for axis in AXES:
            assert any(v == pytest.approx(metrics[f"mse_{axis}"], rel=5e-3) for v in numbers), (name, axis)
    ratio_lines = [line for line in text.splitlines() if line.startswith("|") and "ratio" in line]
    assert len(ratio_lines) == 1
    values = [float(v) for v in re.findall(NUMBER, ratio_lines[0])]
    ours = paper["summary"]["ratio_conventional_over_proposed"]
    paper_ratio = [c / p for c, p in zip(PAPER_TABLE_II["conventional-smc"], PAPER_TABLE_II["ppf-ftsmc"])]
    assert values == pytest.approx([ours[f"mse_{a}"] for a in AXES] + paper_ratio, rel=5e-3)
    assert paper_ratio == pytest.approx([30.7, 217, 82.4], rel=5e-3)  # the paper's own Table II ratios


def test_summary_holds_scenario_gains_seed_versions_and_wall_time(paper):
    summary = paper["summary"]
    scenario = summary["scenario"]
    assert scenario["scenario"] == "paper"
    for part in ("uncertainty", "wearer", "friction", "perturbation"):
        assert scenario[part] is not None, part
    assert scenario["wearer"]["body_mass"] == 75.0 and scenario["uncertainty"]["mass_scale"] == 1.15
    for name in CONTROLLERS:
        assert summary["gains"][name] == {k: [float(v)] * 7 for k, v in DEFAULT_GAINS[name].items()}
    assert summary["seed"] == 2023
    assert summary["versions"]["numpy"] == np.__version__
    assert summary["versions"]["pin"] == metadata.version("pin")
    assert summary["versions"]["exosmc"] == metadata.version("exosmc")
    wall = summary["wall_time_s"]
    assert 0.0 < wall["simulation"] <= wall["total"]
    assert summary["sim"]["dt"] == 0.001 and summary["task"]["duration"] == 8.0
    assert summary["paper_table_ii"] == {name: dict(zip(("mse_x", "mse_y", "mse_z"), v))
                                         for name, v in PAPER_TABLE_II.items()}


def test_summary_stability_condition_26(paper):
    block = paper["summary"]["stability_condition_26"]
    n_bar = np.asarray(block["n_bar_measured"])
    beta_4 = np.asarray(block["beta_4"])
    required = np.asarray(block["required_beta_4"])
    covered = np.asarray(block["max_n_bar_covered"])
    held = np.asarray(block["fraction_of_samples_held"])
    for array in (n_bar, beta_4, required, covered, held):
        assert array.shape == (7,)
    assert np.all(n_bar > 0) and np.all(np.isfinite(n_bar))
    assert np.array_equal(beta_4, np.full(7, DEFAULT_GAINS["ppf-ftsmc"]["beta_4"]))
    assert np.all((0.0 <= held) & (held <= 1.0))
    # required = N_bar max|r phi| and covered = beta_4 / max|r phi|: their product is N_bar beta_4.
    assert required * covered == pytest.approx(n_bar * beta_4, rel=1e-9)
    # Documented: with the paper's beta_4 = 0.3 the condition does not hold along this run.
    assert np.all(required > beta_4) and np.all(covered < n_bar)


def test_config_toml_is_the_merged_configuration(paper):
    config = tomllib.loads((paper["dir"] / "config.toml").read_text())
    assert config["plant"]["scenario"] == "paper" and config["plant"]["seed"] == 2023
    assert config["controller"] == DEFAULT_GAINS
    assert config["sim"]["dt"] == 0.001


@pytest.fixture(scope="module")
def nominal(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_nominal")
    run = _run(["paper", "--scenario", "nominal", "--duration", "2", "--no-progress", "--out", out])
    assert run["code"] == 0, run["stderr"]
    run["dir"] = out
    run["summary"] = json.loads((out / "summary.json").read_text())
    return run


def test_nominal_paper_run(nominal, paper):
    summary = nominal["summary"]
    assert nominal["stderr"] == ""  # --no-progress
    assert summary["scenario"]["scenario"] == "nominal"
    assert all(summary["scenario"][part] is None for part in ("uncertainty", "wearer", "friction", "perturbation"))
    assert summary["sim"]["duration"] == 2.0
    assert len(_timeseries(nominal["dir"] / "runs" / "conventional-smc" / "timeseries.csv")["t"]) == 2001
    for name in CONTROLLERS:
        assert summary["controllers"][name]["diverged"] is None
    nominal_smc = summary["controllers"]["conventional-smc"]["metrics"]
    paper_smc = paper["summary"]["controllers"]["conventional-smc"]["metrics"]
    for axis in AXES:
        # Without the uncertainty the conventional SMC tracks: many orders of magnitude better.
        assert nominal_smc[f"mse_{axis}"] < 1e-4 * paper_smc[f"mse_{axis}"], axis
        assert nominal_smc[f"mse_{axis}"] < 1e-8, axis
    for filename in FILES:
        assert (nominal["dir"] / filename).is_file(), filename
