"""Figures (exosmc.plots) and the self-contained HTML report (exosmc.report)."""

from __future__ import annotations

import base64
import re
import sys

import matplotlib
import matplotlib.colors
import matplotlib.image
import numpy as np
import pytest

import exosmc
from exosmc import plots
from exosmc.plots.style import DPI
from exosmc.report import (
    BulletList,
    Figure,
    Heading,
    Paragraph,
    Preformatted,
    Table,
    format_number,
    render_html,
    write_report,
)
from exosmc.sim import Result, RunInfo

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
N = 7
M = 300
DELTA = np.full(N, 1.0)
PHI_0, PHI_F, ALPHA = 0.1, 0.01, 2.0


def synthetic_result(controller: str, error_scale: float, funnel: bool, seed: int = 0) -> Result:
    """A Result with a smooth reference, an error of size ``error_scale`` rad and a rectangle-ish path."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0, M)
    phase = rng.uniform(0, 2 * np.pi, N)
    q_d = 0.3 * np.sin(np.outer(t, np.arange(1, N + 1)) * 0.5 + phase)
    dq_d = np.gradient(q_d, t, axis=0)
    ddq_d = np.gradient(dq_d, t, axis=0)
    e = error_scale * np.sin(3 * np.outer(t, np.ones(N)) + phase) * (1 - np.exp(-3 * t))[:, None]
    q = q_d + e
    dq = np.gradient(q, t, axis=0)
    tau = np.cumsum(rng.normal(0, 0.3, (M, N)), axis=0) + np.arange(N)
    s = np.linspace(0, 4, M)  # perimeter coordinate of a 0.1 m x 0.05 m rectangle in the y-z plane
    y = np.interp(s % 4, [0, 1, 2, 3, 4], [0.15, 0.25, 0.25, 0.15, 0.15])
    z = np.interp(s % 4, [0, 1, 2, 3, 4], [-0.05, -0.05, -0.10, -0.10, -0.05])
    x_d = np.column_stack([np.full(M, 0.4), y, z])
    x = x_d + error_scale * 0.3 * np.column_stack([np.sin(t), np.cos(2 * t) - 1, t / t[-1]])
    signals, gains, funnel_bound = {}, {}, None
    if funnel:
        phi = (PHI_0 - PHI_F) * np.exp(-ALPHA * t) + PHI_F
        signals["phi"] = np.tile(phi[:, None], (1, N))
        gains["delta"] = DELTA.tolist()
        funnel_bound = DELTA * signals["phi"]  # delta phi(t_k), (M, N)
    info = RunInfo(controller, gains=gains, plant={"scenario": "synthetic"})
    return Result(t=t, q=q, dq=dq, q_d=q_d, dq_d=dq_d, ddq_d=ddq_d, tau=tau, x=x, x_d=x_d,
                  signals=signals, funnel_bound=funnel_bound, info=info)


@pytest.fixture(scope="module")
def results():
    return {
        "ppf-ftsmc": synthetic_result("ppf-ftsmc", 1e-3, funnel=True, seed=1),
        "conventional-smc": synthetic_result("conventional-smc", 0.8, funnel=False, seed=2),
    }


SWEEP_ROWS = [
    {"controller": "ppf-ftsmc", "scale": 0.5, "mse_x": 1e-6, "mse_y": 2e-6, "mse_z": 3e-6, "funnel_exits": 0,
     "diverged": False},
    {"controller": "ppf-ftsmc", "scale": 2.0, "mse_x": 4e-6, "mse_y": 8e-6, "mse_z": 1e-5, "funnel_exits": 5,
     "diverged": False},
    {"controller": "ppf-ftsmc", "scale": 8.0, "mse_x": 2e-5, "mse_y": 3e-5, "mse_z": 4e-5, "funnel_exits": 12,
     "diverged": False},
    {"controller": "conventional-smc", "scale": 0.5, "mse_x": 1e-4, "mse_y": 3e-4, "mse_z": 2e-4,
     "funnel_exits": 0, "diverged": False},
    {"controller": "conventional-smc", "scale": 2.0, "mse_x": 1e-3, "mse_y": 2e-3, "mse_z": 3e-3,
     "funnel_exits": 0, "diverged": False},
    {"controller": "conventional-smc", "scale": 8.0, "mse_x": float("nan"), "mse_y": None, "mse_z": None,
     "funnel_exits": 0, "diverged": True},
]


def read_png(path, size_in):
    """Check the file is a PNG of the figure's size in pixels with real content; return the pixels."""
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    image = matplotlib.image.imread(path)
    width, height = size_in
    assert image.shape[:2] == (round(height * DPI), round(width * DPI))
    assert image.shape[2] in (3, 4)
    rgb = np.round(image[..., :3] * 255).astype(np.uint32)
    colours = np.unique((rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2])
    assert len(colours) > 10, "the image is (almost) blank"
    return image


# -- figures ---------------------------------------------------------------------------------------

FIGURES = {
    "fig2": plots.fig2_workspace,
    "fig3": plots.fig3_joints,
    "fig4": plots.fig4_errors,
    "fig5": plots.fig5_torques,
}


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_comparison_figure_writes_png(name, results, tmp_path):
    path = tmp_path / "sub" / f"{name}.png"
    fig = FIGURES[name](results, path)
    read_png(path, fig.get_size_inches())


@pytest.mark.slow
def test_plot_result_writes_png_via_result_plot(results, tmp_path):
    path = tmp_path / "one.png"
    fig = results["ppf-ftsmc"].plot(path)
    read_png(path, fig.get_size_inches())
    assert plots.plot_result(results["conventional-smc"]) is not None  # no path: nothing written


def funnel_lines(ax):
    return ({line.get_gid(): line for line in ax.get_lines() if line.get_gid() in ("funnel-upper", "funnel-lower")})


def test_fig4_draws_the_funnel_of_the_run_that_has_one(results):
    fig = plots.fig4_errors(results)
    funnel = results["ppf-ftsmc"].funnel()
    t = results["ppf-ftsmc"].t
    joint_axes = [ax for ax in fig.axes if ax.axison]
    assert len(joint_axes) == N
    for j, ax in enumerate(joint_axes):
        lines = funnel_lines(ax)
        assert set(lines) == {"funnel-upper", "funnel-lower"}
        np.testing.assert_array_equal(lines["funnel-upper"].get_xdata(), t)
        np.testing.assert_allclose(lines["funnel-upper"].get_ydata(), funnel[:, j])
        np.testing.assert_allclose(lines["funnel-lower"].get_ydata(), -funnel[:, j])
        # both error signals are drawn, and the axis keeps the 1e-3 rad error visible next to 0.8 rad
        assert len(ax.get_lines()) == 4
        assert ax.get_yscale() == "symlog"
        assert ax.get_ylim()[1] >= np.abs(results["conventional-smc"].e[:, j]).max()
        # its labels as plain text (no mathtext to parse at each draw), 0 and minus signs included
        fig.canvas.draw()
        labels = [label.get_text() for label in ax.get_yticklabels() if label.get_text()]
        assert "0" in labels and any(label.startswith("\N{MINUS SIGN}10") for label in labels)
        assert not any("$" in label for label in labels)


def test_fig4_linear_scale_on_request_and_without_funnel(results):
    fig = plots.fig4_errors({"conventional-smc": results["conventional-smc"]}, scale="linear")
    for ax in (ax for ax in fig.axes if ax.axison):
        assert ax.get_yscale() == "linear"
        assert not funnel_lines(ax)
    with pytest.raises(ValueError):
        plots.fig4_errors(results, scale="log")


def test_plot_result_funnel_only_when_there_is_one(results):
    fig = plots.plot_result(results["ppf-ftsmc"])
    lines = funnel_lines(fig.axes[0])
    np.testing.assert_allclose(lines["funnel-upper"].get_ydata(), results["ppf-ftsmc"].funnel()[:, 0])
    np.testing.assert_allclose(lines["funnel-lower"].get_ydata(), -results["ppf-ftsmc"].funnel()[:, 0])
    assert not funnel_lines(plots.plot_result(results["conventional-smc"]).axes[0])


def test_controller_colours_and_names_are_consistent(results):
    colours = {}
    for make in (plots.fig3_joints, plots.fig5_torques):
        fig = make(results)
        ax = fig.axes[0]
        for line in ax.get_lines():
            colours.setdefault(line.get_label(), set()).add(matplotlib.colors.to_hex(line.get_color()))
    assert colours["PPF-FTSMC (proposed)"] == {plots.controller_color("ppf-ftsmc")}
    assert colours["Conventional SMC"] == {plots.controller_color("conventional-smc")}
    assert plots.display_name("computed-torque") == "Computed torque PD"
    assert plots.display_name("something-else") == "something-else"
    assert plots.controller_color("something-else") == plots.controller_color("something-else")


def test_joint_axes_are_labelled_with_units(results):
    for make, unit in ((plots.fig3_joints, "(rad)"), (plots.fig4_errors, "(rad)"), (plots.fig5_torques, "(N m)")):
        axes = [ax for ax in make(results).axes if ax.axison]
        assert all(ax.get_ylabel().endswith(unit) for ax in axes)
        assert axes[-1].get_xlabel() == "t (s)"


def test_plot_sweep_marks_diverged_and_funnel_exit_points(tmp_path):
    path = tmp_path / "sweep.png"
    fig = plots.plot_sweep(SWEEP_ROWS, path, "scale", "perturbation scale (-)")
    read_png(path, fig.get_size_inches())
    panels = fig.axes
    assert len(panels) == 3
    for ax in panels:
        assert ax.get_yscale() == "log"
        assert ax.get_xlabel() == "perturbation scale (-)"
        marks = [line for line in ax.get_lines() if line.get_gid() == "diverged"]
        assert len(marks) == 1
        np.testing.assert_array_equal(marks[0].get_xdata(), [8.0])
        assert marks[0].get_marker() == "x"
        assert matplotlib.colors.to_hex(marks[0].get_color()) == plots.controller_color("conventional-smc")
        hollow = [line for line in ax.get_lines() if line.get_markerfacecolor() in ("white", "w", "none")
                  and line.get_gid() != "diverged"]
        assert len(hollow) == 1
        np.testing.assert_array_equal(hollow[0].get_xdata(), [2.0, 8.0])
        # the diverged mark sits above all data (axes coordinates near the top)
        assert marks[0].get_ydata()[0] > 0.8
    legend_texts = [text.get_text() for text in fig.legends[0].get_texts()]
    assert "PPF-FTSMC (proposed)" in legend_texts
    assert any("diverged" in text for text in legend_texts)
    assert any("funnel exits" in text for text in legend_texts)


def test_plot_sweep_categorical_x_and_errors():
    rows = [dict(row, scale=label) for row, label in zip(SWEEP_ROWS, ["a", "b", "c"] * 2)]
    fig = plots.plot_sweep(rows, None, "scale", "scenario")
    assert [tick.get_text() for tick in fig.axes[0].get_xticklabels()] == ["a", "b", "c"]
    with pytest.raises(ValueError):
        plots.plot_sweep([], None, "scale", "x")
    with pytest.raises(KeyError):
        plots.plot_sweep([{"controller": "ppf-ftsmc"}], None, "scale", "x")


def raw_rc_params() -> dict:
    """rcParams without resolving the "auto" backend (reading it the usual way imports pyplot)."""
    return {key: dict.__getitem__(matplotlib.rcParams, key) for key in matplotlib.rcParams}


def test_figures_leave_global_matplotlib_state_alone(results):
    before = raw_rc_params()
    plots.fig4_errors(results)
    plots.plot_sweep(SWEEP_ROWS, None, "scale", "s")
    assert raw_rc_params() == before


def test_plots_never_import_pyplot(results, tmp_path):
    if "matplotlib.pyplot" in sys.modules:
        pytest.skip("pyplot was imported elsewhere in this session")
    plots.fig2_workspace(results, tmp_path / "a.png")  # 3-D axes
    plots.plot_sweep(SWEEP_ROWS, tmp_path / "b.png", "scale", "s")  # 2-D axes
    assert "matplotlib.pyplot" not in sys.modules


@pytest.mark.slow
def test_figures_of_a_short_real_run(tmp_path):
    robot = exosmc.load_robot()
    task = exosmc.RectangleTask(robot)
    plant = exosmc.make_plant(robot, "paper")
    runs = {
        "ppf-ftsmc": exosmc.simulate(plant, exosmc.PPFTSMC(robot), task, duration=1.0),
        "conventional-smc": exosmc.simulate(plant, exosmc.ConventionalSMC(robot), task, duration=1.0),
    }
    fig = plots.fig4_errors(runs, tmp_path / "fig4.png")
    read_png(tmp_path / "fig4.png", fig.get_size_inches())
    ax = fig.axes[0]
    np.testing.assert_allclose(funnel_lines(ax)["funnel-upper"].get_ydata(), runs["ppf-ftsmc"].funnel()[:, 0])
    fig = runs["ppf-ftsmc"].plot(tmp_path / "one.png")
    read_png(tmp_path / "one.png", fig.get_size_inches())


# -- report ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pngs(results, tmp_path_factory):
    directory = tmp_path_factory.mktemp("pngs")
    paths = [directory / "fig2.png", directory / "sweep.png"]
    plots.fig2_workspace(results, paths[0])
    plots.plot_sweep(SWEEP_ROWS, paths[1], "scale", "scale (-)")
    return paths


def test_write_report_is_self_contained(pngs, tmp_path):
    evil = "<script>alert('x')</script> & co"
    out = write_report(tmp_path / "out" / "report.html", title=f"Report {evil}", toc=True, sections=[
        Heading("Results"),
        Paragraph(f"First paragraph {evil}.\n\nSecond paragraph."),
        Table("Table II. MSE (m²)", ["controller", "X", "Y", "Z", "exits", "diverged"],
              [["PPF-FTSMC", 2.7e-6, 3.7e-6, 5.1e-6, 0, False], [evil, 8.3e-5, 8.03e-4, 4.2e-4, 3, True]],
              notes=evil),
        Figure(f"Figure 2 {evil}", pngs[0]),
        {"type": "figure", "caption": "Sweep", "png_path": str(pngs[1])},
        {"type": "heading", "text": "Settings", "level": 3},
        Preformatted(evil),
        BulletList([evil, "two"]),
        "A plain string is a paragraph.",
    ])
    page = out.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    uris = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(uris) == 2
    for uri, png in zip(uris, pngs):
        assert base64.b64decode(uri) == png.read_bytes()
    assert "<script" not in page.lower()
    assert "&lt;script&gt;" in page
    assert not re.search(r"https?://", page)
    assert not re.search(r"<(link|script|iframe|object|embed)\b", page)
    assert "2.70e-6" in page and "8.03e-4" in page
    assert "A plain string is a paragraph." in page
    assert '<a href="#results">' in page


def test_report_section_errors(tmp_path):
    bad = tmp_path / "not.png"
    bad.write_bytes(b"GIF89a....")
    with pytest.raises(ValueError):
        render_html("t", [Figure("x", bad)])
    with pytest.raises(FileNotFoundError):
        render_html("t", [Figure("x", tmp_path / "missing.png")])
    with pytest.raises(ValueError):
        render_html("t", [{"type": "video", "text": "x"}])
    with pytest.raises(TypeError):
        render_html("t", [{"type": "paragraph", "txt": "x"}])
    with pytest.raises(TypeError):
        render_html("t", [42])


def test_table_formats_per_column():
    page = render_html("t", [Table("c", ["a", "b", "c"], [[0.5, 0.123456, 3.14159]],
                                   formats=["sci", ".1f", lambda v: f"<{v:.0f}>"])], footer="")
    assert "5.00e-1" in page and ">0.1<" in page and "&lt;3&gt;" in page
    assert "<footer>" not in page


@pytest.mark.parametrize("value, text", [
    (2.7e-6, "2.70e-6"), (8.03e-4, "8.03e-4"), (-3.2e-5, "-3.20e-5"), (0.123456, "0.123"),
    (0.0123456, "0.0123"), (9.996, "10.0"), (123.456, "123"), (1234.5, "1234"), (1e5, "1.00e5"),
    (0.0, "0"), (7, "7"), (np.int64(12), "12"), (np.float64(0.5), "0.500"), (True, "yes"), (False, "no"),
    (None, "–"), ("text", "text"), (float("nan"), "NaN"), (float("inf"), "inf"), ([1e-3, 2.0], "1.00e-3, 2.00"),
])
def test_format_number(value, text):
    assert format_number(value) == text


def test_format_number_styles():
    assert format_number(0.5, style="sci") == "5.00e-1"
    assert format_number(2.7e-6, style="fixed") == "0.00000270"
    assert format_number(2.7e-6, digits=2) == "2.7e-6"
    with pytest.raises(ValueError):
        format_number(1.0, style="eng")
