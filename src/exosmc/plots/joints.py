"""Per-joint comparison figures (the paper's Figures 3-5): a 4 x 2 grid, one joint per panel.

The eighth cell holds the legend (and any note on the axis scale), so no legend covers data.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from exosmc.plots.ticks import plain_log_labels
from exosmc.plots.style import (
    DESIRED_COLOR,
    FIG_WIDTH,
    FUNNEL_COLOR,
    SMALL_FONT_SIZE,
    new_figure,
    robust_peak,
    save,
    series,
    style_axes,
    styled,
    symlog_threshold,
)


def joint_grid(n: int, height: float = 7.6) -> tuple[Figure, list, object]:
    """A figure with one axes per joint in two columns, sharing the time axis, plus a legend cell.

    Parameters
    ----------
    n : int
        Number of joints (7 for the ETS-MARSE; the grid has ceil((n + 1) / 2) rows).
    height : float
        Figure height, in.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : list of Axes
        ``axes[j]`` shows joint j + 1.
    legend_ax : Axes
        The spare cell, axis turned off, for the legend.
    """
    rows = (n + 2) // 2
    fig = new_figure(FIG_WIDTH, height)
    grid = fig.add_gridspec(rows, 2)
    axes = []
    for j in range(n):
        ax = fig.add_subplot(grid[j // 2, j % 2], sharex=axes[0] if axes else None)
        style_axes(ax)
        axes.append(ax)
    legend_ax = fig.add_subplot(grid[n // 2, n % 2])
    legend_ax.set_axis_off()
    # The time label goes under the lowest panel of each column; the others hide their tick labels.
    for j, ax in enumerate(axes):
        if j + 2 < n:
            ax.tick_params(labelbottom=False)
        else:
            ax.set_xlabel("t (s)")
    return fig, axes, legend_ax


def _finish_legend(legend_ax, axes, note: str | None = None, order: list[str] | None = None) -> None:
    """The legend (entries in ``order`` first, then the rest) and an optional note, in the spare cell."""
    found = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            found.setdefault(label, handle)
    labels = [label for label in (order or []) if label in found]
    labels += [label for label in found if label not in labels]
    handles = [found[label] for label in labels]
    if note:
        place = {"loc": "upper center", "bbox_to_anchor": (0.5, 0.95)}
    else:
        place = {"loc": "center"}
    legend_ax.legend(handles, labels, frameon=False, fontsize=SMALL_FONT_SIZE + 0.5, **place)
    if note:
        legend_ax.text(0.5, 0.02, note, transform=legend_ax.transAxes, ha="center", va="bottom",
                       fontsize=SMALL_FONT_SIZE - 0.5, color="#444444", wrap=True)


def _by_size(entries, values):
    """Entries ordered largest signal first, so that the smaller ones are drawn on top."""
    return sorted(entries, key=lambda entry: -robust_peak(values(entry[2])))


def _check_n(results) -> int:
    ns = {r.q.shape[1] for r in results.values()}
    if len(ns) != 1:
        raise ValueError(f"results have different numbers of joints: {sorted(ns)}")
    return ns.pop()


@styled
def fig3_joints(results: dict, path=None) -> Figure:
    """Figure 3: desired and actual joint angles of each controller, one panel per joint.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
        Runs of the same task, keyed by controller name (the key becomes the legend label).
    path : path-like, optional
        Where to save the figure (PNG by the suffix).

    Returns
    -------
    matplotlib.figure.Figure
    """
    entries = series(results)
    n = _check_n(results)
    fig, axes, legend_ax = joint_grid(n)
    reference = entries[0][2]
    for j, ax in enumerate(axes):
        for label, color, result in entries:
            ax.plot(result.t, result.q[:, j], color=color, lw=1.0, label=label)
        ax.plot(reference.t, reference.q_d[:, j], color=DESIRED_COLOR, lw=1.0, ls=(0, (4, 3)),
                label="Desired", zorder=5)
        ax.set_ylabel(f"$q_{j + 1}$ (rad)")
    _finish_legend(legend_ax, axes, order=[label for label, _, _ in entries])
    save(fig, path)
    return fig


@styled
def fig4_errors(results: dict, path=None, *, scale: str = "auto") -> Figure:
    """Figure 4: joint tracking errors e = q - q_d of each controller, with the funnel +-delta phi(t).

    The funnel is drawn from every run that has one (:meth:`Result.funnel`). Because a
    conventional SMC's error can exceed the proposed controller's by three orders of magnitude, the
    y axis is symmetric-logarithmic (linear within a small band around zero, logarithmic outside)
    when the runs' error magnitudes differ by more than a factor of 20, so both stay legible.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
    path : path-like, optional
    scale : {"auto", "linear", "symlog"}
        The y axis; "auto" chooses as described above.

    Returns
    -------
    matplotlib.figure.Figure
        The funnel lines carry ``gid`` ``"funnel-upper"`` and ``"funnel-lower"``.
    """
    if scale not in ("auto", "linear", "symlog"):
        raise ValueError(f"scale must be 'auto', 'linear' or 'symlog', not {scale!r}")
    entries = series(results)
    n = _check_n(results)
    funnels = [(label, color, r, r.funnel()) for label, color, r in entries if r.funnel() is not None]
    fig, axes, legend_ax = joint_grid(n)

    # symlog when the smallest error would be a flat line at the scale of the largest signal drawn
    peaks = [robust_peak(r.e) for _, _, r in entries]
    peaks += [float(np.nanmax(np.abs(r.e))) for _, _, r in entries]
    peaks += [float(np.nanmax(f)) for *_, f in funnels]
    threshold = symlog_threshold(peaks)
    if scale == "symlog" and threshold is None:
        threshold = float(10.0 ** np.floor(np.log10(max(min(p for p in peaks if p > 0), 1e-12))))
    if scale == "linear":
        threshold = None

    for j, ax in enumerate(axes):
        top = 0.0
        for label, color, result in _by_size(entries, lambda r: r.e[:, j]):
            e = result.e[:, j]
            ax.plot(result.t, e, color=color, lw=0.9, label=label)
            top = max(top, float(np.nanmax(np.abs(e))))
        for label, color, result, funnel in funnels:
            flabel = "Funnel ±δφ(t)" if len(funnels) == 1 else f"Funnel ±δφ(t), {label}"
            fcolor = FUNNEL_COLOR if len(funnels) == 1 else color
            upper, = ax.plot(result.t, funnel[:, j], color=fcolor, lw=0.9, ls=(0, (2, 1.5)), label=flabel,
                             zorder=6)
            lower, = ax.plot(result.t, -funnel[:, j], color=fcolor, lw=0.9, ls=(0, (2, 1.5)), zorder=6)
            upper.set_gid("funnel-upper")
            lower.set_gid("funnel-lower")
            top = max(top, float(np.nanmax(np.abs(funnel[:, j]))))
        if threshold is not None:
            ax.set_yscale("symlog", linthresh=threshold, linscale=1.0)
            plain_log_labels(ax.yaxis)
            top = max(top, threshold)
            # whole decades above the data keep the symlog ticks tidy
            ax.set_ylim(-10 ** np.ceil(np.log10(top * 1.05)), 10 ** np.ceil(np.log10(top * 1.05)))
            ax.axhspan(-threshold, threshold, color="#f2f2f2", zorder=0, lw=0)
        else:
            ax.set_ylim(-1.1 * top if top > 0 else -1, 1.1 * top if top > 0 else 1)
        ax.set_ylabel(f"$e_{j + 1}$ (rad)")
    note = None
    if threshold is not None:
        note = (f"Symmetric-log y axis:\nlinear within ±{threshold:.0e} rad (shaded),\n"
                "logarithmic beyond.")
    _finish_legend(legend_ax, axes, note, [label for label, _, _ in entries])
    save(fig, path)
    return fig


@styled
def fig5_torques(results: dict, path=None) -> Figure:
    """Figure 5: control torques of each controller, one panel per joint, N m.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
    path : path-like, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    entries = series(results)
    n = _check_n(results)
    fig, axes, legend_ax = joint_grid(n)
    for j, ax in enumerate(axes):
        for label, color, result in _by_size(entries, lambda r: r.tau[:, j]):
            ax.plot(result.t, result.tau[:, j], color=color, lw=0.7, label=label, alpha=0.9)
        ax.set_ylabel(f"$\\tau_{j + 1}$ (N m)")
    _finish_legend(legend_ax, axes, order=[label for label, _, _ in entries])
    save(fig, path)
    return fig
