"""Figures of a robustness campaign: the distribution of workspace MSE per controller (ECDF), the
success and funnel-exit rates with their Wilson intervals, and MSE against each sampled parameter.

Every function takes the campaign's rows (plain dicts: ``controller``, ``status``, ``mse_x``,
``mse_y``, ``mse_z``, ``funnel_exits``, ``params``; or the same as
:class:`~exosmc.metrics.CampaignColumns`) and draws a run that did not go to its end nowhere on an
MSE axis (it has no MSE); the rates count it.

For campaigns of many rows: each figure reads the rows' columns once, whatever the number of
controllers; an ECDF curve of many runs keeps a few thousand of its exact points; the unlabelled
minor ticks of a log axis are one artist (:mod:`exosmc.plots.ticks`); :class:`MseAgainst` draws
one figure against each parameter in turn. The figures are those drawn before, pixel for pixel
(an ECDF of more than :data:`ECDF_POINTS` runs within anti-aliasing).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from exosmc.metrics import CampaignColumns, campaign_rates
from exosmc.plots.style import controller_color, display_name, new_figure, save, style_axes, styled
from exosmc.plots.ticks import light_minor_ticks, log_scale

AXES = ("x", "y", "z")


def _legend(fig, axes, **options) -> None:
    """One legend for the panels, below them (never over a curve)."""
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(4, len(labels)), fontsize="small",
                   frameon=False, **options)


#: The range of an MSE axis on which no run has a value (a log axis needs one).
EMPTY_RANGE = (1e-12, 1.0)


def _mark_empty(ax, axis: str) -> None:
    """An MSE axis without a single value: a fixed range and a word saying why it is empty."""
    (ax.set_xlim if axis == "x" else ax.set_ylim)(*EMPTY_RANGE)
    ax.text(0.5, 0.5, "no run went to its end", transform=ax.transAxes, ha="center", va="center",
            fontsize="small", color="#777777", gid="no-mse")


def _log_axis(ax, axis: str, drawn: bool) -> None:
    """An MSE axis ("x" or "y"): log-scaled, light minor ticks, and marked empty where nothing was drawn."""
    log_scale(ax, axis)
    light_minor_ticks(getattr(ax, f"{axis}axis"))
    if not drawn:
        _mark_empty(ax, axis)


def _positive(values: np.ndarray) -> np.ndarray:
    return values[np.isfinite(values) & (values > 0)]


#: Most vertices of an ECDF curve: beyond, the curve keeps about every ``m/ECDF_POINTS``-th step,
#: each an exact point of the ECDF, so that it is below the full staircase by less than
#: 1/(ECDF_POINTS - 1) of the fraction axis, and ends where the full one does. Its steps are then a
#: tenth of a pixel or less, which matplotlib's path simplification merges as it merges the full
#: staircase's: the curve is drawn as before, within anti-aliasing.
ECDF_POINTS = 5000


def ecdf_steps(values: np.ndarray, runs: int, most: int = ECDF_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """The vertices (x, fraction) of the ECDF of sorted ``values`` over ``runs`` runs, drawn as
    a post-step line from fraction 0: every step, or ``most`` of them (the first and the last among
    them) where there are more."""
    fraction = np.arange(1, values.size + 1) / runs
    if values.size > most:
        keep = np.unique(np.round(np.linspace(0, values.size - 1, most)).astype(int))
        values, fraction = values[keep], fraction[keep]
    return np.concatenate([[values[0]], values]), np.concatenate([[0.0], fraction])


@styled
def plot_mse_ecdf(rows: list[dict], path=None) -> Figure:
    """Empirical CDF of the workspace MSE on X, Y and Z (three log-x panels), one line per
    controller; the curve of a controller whose runs did not all go to the end stops below 1."""
    fig = new_figure(height=3.6)
    axes = fig.subplots(1, 3, sharey=True)
    drawn = set()
    table = CampaignColumns.of(rows)
    for name, index in table.groups:
        for ax, a in zip(axes, AXES):
            values = np.sort(_positive(table.floats(f"mse_{a}")[index]))
            if values.size:
                drawn.add(a)
                ax.step(*ecdf_steps(values, len(index)), where="post", color=controller_color(name),
                        label=display_name(name), linewidth=1.2)
    for ax, a in zip(axes, AXES):
        _log_axis(ax, "x", a in drawn)
        ax.set_xlabel(f"MSE {a.upper()} (m²)")
        ax.set_ylim(0, 1.02)
        style_axes(ax)
    axes[0].set_ylabel("fraction of runs")
    _legend(fig, axes)
    save(fig, path)
    return fig


@styled
def plot_rates(rows: list[dict], path=None) -> Figure:
    """Success rate (runs that went to their end) and funnel-exit rate (runs with an exit, among
    controllers with a funnel) per controller, with 95 % Wilson intervals."""
    table = campaign_rates(rows)
    fig = new_figure(height=3.0)
    axes = fig.subplots(1, 2)
    y = np.arange(len(table))
    for ax, key, title in ((axes[0], "success", "success rate"), (axes[1], "exit", "funnel-exit rate")):
        for i, entry in enumerate(table):
            rate = entry["success_rate" if key == "success" else "exit_rate"]
            interval = entry[f"{key}_interval"]
            if rate is None:
                ax.text(0.5, i, "no funnel", ha="center", va="center", fontsize="small", color="#777777")
                continue
            color = controller_color(entry["controller"])
            ax.errorbar(rate, i, xerr=[[max(rate - interval[0], 0.0)], [max(interval[1] - rate, 0.0)]], fmt="o", color=color,
                        capsize=3)
        ax.set_xlim(-0.02, 1.02)
        ax.set_yticks(y, [display_name(e["controller"]) for e in table])
        ax.set_ylim(len(table) - 0.5, -0.5)
        ax.set_xlabel(f"{title} (95 % Wilson interval)")
        style_axes(ax)
    axes[1].set_yticklabels([])
    save(fig, path)
    return fig


def parameter_values(rows, key: str) -> np.ndarray:
    """The draw of ``key`` in each row; a per-joint draw as its largest magnitude."""
    table = CampaignColumns.of(rows)
    values = table.draw_array(key)
    if values is not None and values.ndim == 1:
        return values
    if values is not None and values.shape[1]:
        return np.max(np.abs(values), axis=1)
    return np.array([np.max(np.abs(v)) if isinstance(v, list) else v for v in table.draws(key)], dtype=float)


class MseAgainst:
    """The figures of :func:`plot_mse_against` for one campaign's rows, one parameter after the
    other: they differ only in the draws along x and the label, so the MSE axes, their ticks, titles
    and legend are made once, and only the points and their x range are made again for each
    parameter (by matplotlib itself, as for a new figure): the same figures, faster."""

    @styled
    def __init__(self, rows):
        self.table = table = CampaignColumns.of(rows)
        self.fig = fig = new_figure(height=3.6)
        self.axes = axes = fig.subplots(1, 3, sharex=True)
        self.series = []  # (axes, colour, name, its rows, which of them have an MSE, that MSE)
        drawn = set()
        for name, index in table.groups:
            for ax, a in zip(axes, AXES):
                mse = table.floats(f"mse_{a}")[index]
                good = np.isfinite(mse) & (mse > 0)
                if np.any(good):
                    drawn.add(a)
                self.series.append((ax, controller_color(name), display_name(name), index, good, mse[good]))
        for ax, a in zip(axes, AXES):
            _log_axis(ax, "y", a in drawn)
            ax.set_title(f"MSE {a.upper()} (m²)")
            style_axes(ax)
        self.legend = False

    @styled
    def plot(self, key: str, path=None, *, label: str | None = None) -> Figure:
        """The figure against the draws of ``key`` (the same Figure each call, now for ``key``),
        its x axis labelled ``label`` (default: the key), saved to ``path`` if given."""
        every = parameter_values(self.table, key)
        for ax in self.axes:
            # as a new Axes: the layout starts from the grid's place, the limits from the points alone
            ax.set_position(ax.get_subplotspec().get_position(self.fig))
            ax.set_in_layout(True)  # (set_position takes an Axes out of the layout)
            for artist in [*ax.collections, *ax.get_lines()]:
                artist.remove()
            ax.dataLim.set_points(Bbox.null().get_points())
            ax.ignore_existing_data_limits = True
        for ax, color, name, index, good, mse in self.series:
            x = every[index]
            ax.scatter(x[good], mse, s=6, color=color, label=name, alpha=0.6, linewidths=0)
            if not np.all(good):
                ax.plot(x[~good], np.zeros(int(np.sum(~good))), "|", color=color, markersize=8,
                        transform=ax.get_xaxis_transform(), gid="not-finished")
        for ax in self.axes:
            ax.set_xlabel(label or key)
        if not self.legend:
            _legend(self.fig, self.axes, markerscale=2)
            self.legend = True
        save(self.fig, path)
        return self.fig


def plot_mse_against(rows: list[dict], key: str, path=None, *, label: str | None = None) -> Figure:
    """Workspace MSE on X, Y and Z (three log-y panels) against the draws of parameter ``key``,
    one colour per controller; runs that did not go to their end are ticks along the bottom
    (for many parameters of the same rows, :class:`MseAgainst` draws them faster)."""
    return MseAgainst(rows).plot(key, path, label=label)
