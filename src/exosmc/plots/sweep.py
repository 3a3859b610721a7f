"""Workspace MSE against a swept parameter (robustness studies beyond the paper)."""

from __future__ import annotations

import numbers

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from exosmc.plots.style import (
    FIG_WIDTH,
    SMALL_FONT_SIZE,
    controller_color,
    display_name,
    new_figure,
    save,
    style_axes,
    styled,
)
from exosmc.plots.ticks import log_scale

MSE_KEYS = ("mse_x", "mse_y", "mse_z")
#: Height, in axes fraction, at which diverged runs are marked (one row per controller below it).
DIVERGED_Y = 0.95
DIVERGED_STEP = 0.05


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _finite_positive(value) -> bool:
    return _is_number(value) and np.isfinite(value) and value > 0


@styled
def plot_sweep(rows: list[dict], path=None, x_key: str = "value", x_label: str | None = None, *,
               x_log: bool | None = None, references: dict | None = None) -> Figure:
    """Workspace MSE per axis (three log-scale panels) against a swept parameter, per controller.

    Parameters
    ----------
    rows : list of dict
        One per run: ``controller`` (str), ``x_key`` (the swept value: a number, or any label for a
        categorical sweep), ``mse_x``, ``mse_y``, ``mse_z`` (m^2), and optionally ``funnel_exits``
        (int) and ``diverged`` (bool).
    path : path-like, optional
        Where to save the figure.
    x_key : str
        The key of the swept value in each row.
    x_label : str, optional
        Label of the x axis, with units; default ``x_key``.
    x_log : bool, optional
        Logarithmic x axis; default: when the positive values span a factor >= 20 (symmetric-log,
        linear near 0, when 0 is among them).
    references : dict, optional
        ``{controller: {"mse_x": v, "mse_y": v, "mse_z": v}}``: levels drawn as dashed lines in
        the controller's colour (e.g. the paper's Table II).

    Returns
    -------
    matplotlib.figure.Figure
        Finite MSEs are joined by lines, filled markers for runs without funnel exits, hollow ones
        for runs with ``funnel_exits > 0``. A diverged run (``diverged`` true, or no finite MSE) has
        no MSE and is marked by an ``x`` at the top of each panel, at its x; these markers carry
        ``gid`` ``"diverged"``; a run the safety monitor stopped (``status`` "protective-stop") an
        open square there, ``gid`` ``"protective-stop"``.
    """
    if not rows:
        raise ValueError("no rows to plot")
    missing = [i for i, row in enumerate(rows) if "controller" not in row or x_key not in row]
    if missing:
        raise KeyError(f"rows {missing[:5]} lack 'controller' or {x_key!r}")
    values = [row[x_key] for row in rows]
    numeric = all(_is_number(v) for v in values)
    if numeric:
        position = {v: float(v) for v in values}
    else:
        categories = list(dict.fromkeys(str(v) for v in values))
        position = {v: float(categories.index(str(v))) for v in values}
    xs = np.array([position[v] for v in values])
    positive = xs[xs > 0]
    if x_log is None:
        x_log = bool(numeric and np.all(xs >= 0) and positive.size and positive.max() >= 20 * positive.min())
    symlog = bool(x_log and numeric and np.any(xs == 0))

    controllers = list(dict.fromkeys(str(row["controller"]) for row in rows))
    fig = new_figure(FIG_WIDTH, 2.9)
    axes = fig.subplots(1, 3, sharey=True, sharex=True)
    any_diverged = any_exits = any_held = False
    low, high = np.inf, -np.inf
    for ax, key in zip(axes, MSE_KEYS):
        style_axes(ax)
        marks = blended_transform_factory(ax.transData, ax.transAxes)
        for c, controller in enumerate(controllers):
            color = controller_color(controller)
            mine = sorted((row for row in rows if str(row["controller"]) == controller),
                          key=lambda row: position[row[x_key]])
            good, bad, held = [], [], []
            for row in mine:
                if row.get("status") == "protective-stop":
                    held.append(row)
                    continue
                diverged = bool(row.get("diverged", False)) or not all(_finite_positive(row.get(m)) for m in MSE_KEYS)
                (bad if diverged else good).append(row)
            if good:
                x = np.array([position[row[x_key]] for row in good])
                y = np.array([float(row[key]) for row in good])
                exits = np.array([int(row.get("funnel_exits", 0) or 0) > 0 for row in good])
                ax.plot(x, y, color=color, lw=1.0, zorder=2, label=display_name(controller))
                ax.plot(x[~exits], y[~exits], ls="none", marker="o", ms=4.5, color=color, zorder=3)
                if exits.any():
                    any_exits = True
                    ax.plot(x[exits], y[exits], ls="none", marker="o", ms=4.5, color=color, mfc="white",
                            mew=1.2, zorder=3)
                low, high = min(low, y.min()), max(high, y.max())
            else:
                ax.plot([], [], color=color, lw=1.0, label=display_name(controller))
            if bad:
                any_diverged = True
                x = [position[row[x_key]] for row in bad]
                mark, = ax.plot(x, [DIVERGED_Y - c * DIVERGED_STEP] * len(x), ls="none", marker="x", ms=6,
                                mew=1.5, color=color, transform=marks, clip_on=False, zorder=4)
                mark.set_gid("diverged")
            if held:
                any_held = True
                x = [position[row[x_key]] for row in held]
                mark, = ax.plot(x, [DIVERGED_Y - c * DIVERGED_STEP] * len(x), ls="none", marker="s", ms=5,
                                mew=1.2, color=color, mfc="white", transform=marks, clip_on=False, zorder=4)
                mark.set_gid("protective-stop")
        for controller, levels in (references or {}).items():
            if key in levels:
                ax.axhline(levels[key], color=controller_color(controller), ls="--", lw=0.8, zorder=1,
                           label=f"{display_name(controller)}: paper's Table II")
                low, high = min(low, levels[key]), max(high, levels[key])
        log_scale(ax, "y")
        if symlog:
            ax.set_xscale("symlog", linthresh=float(positive.min()), linscale=0.5)
        elif x_log:
            log_scale(ax, "x")
        ax.set_title(f"MSE of {key[-1].upper()}", fontsize=SMALL_FONT_SIZE + 1)
        ax.set_xlabel(x_label or x_key)
    if np.isfinite(low):
        # the data fill the axes up to a fraction ``fill``, leaving room for the diverged markers
        bottom = np.log10(low) - 0.25
        span = max(np.log10(high) - bottom, 1.0)
        fill = DIVERGED_Y - DIVERGED_STEP * (len(controllers) + 1) if (any_diverged or any_held) else 0.92
        axes[0].set_ylim(10 ** bottom, 10 ** (bottom + span / fill))
    else:
        axes[0].set_ylim(1e-8, 1.0)
    if not numeric:
        axes[0].set_xticks(range(len(categories)), categories)
        pad = 0.4
        axes[0].set_xlim(-pad, len(categories) - 1 + pad)
    axes[0].set_ylabel("MSE (m²)")

    handles, labels = axes[0].get_legend_handles_labels()
    if any_exits:
        handles.append(Line2D([], [], ls="none", marker="o", ms=4.5, color="#555555", mfc="white", mew=1.2))
        labels.append("funnel exits > 0")
    if any_diverged:
        handles.append(Line2D([], [], ls="none", marker="x", ms=6, mew=1.5, color="#555555"))
        labels.append("diverged (no MSE; marked at top)")
    if any_held:
        handles.append(Line2D([], [], ls="none", marker="s", ms=5, mew=1.2, color="#555555", mfc="white"))
        labels.append("stopped by the safety monitor (no MSE; marked at top)")
    fig.legend(handles, labels, loc="outside upper center", ncol=2 if len(labels) > 3 else len(labels), frameon=False,
               fontsize=SMALL_FONT_SIZE)
    save(fig, path)
    return fig
