"""Figures of ``exosmc compare``: one bar chart per quantity across controllers, and every
controller's joint-error norm over time.

Bar charts take the comparison's rows (plain dicts: ``controller``, ``status`` and the quantity's
value, None for an empty cell). A run that did not go to its end gets no bar, never a zero: an
``x`` marker (``gid`` ``"diverged"``) and where it stopped are written in its place. The y axis is
logarithmic when the drawn values span more than a factor of :data:`LOG_RATIO`.
"""

from __future__ import annotations

import numbers

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.transforms import blended_transform_factory

from exosmc.plots.style import (
    FIG_WIDTH,
    SMALL_FONT_SIZE,
    controller_color,
    display_name,
    new_figure,
    save,
    series,
    style_axes,
    styled,
)
from exosmc.plots.ticks import log_scale
from exosmc.report.formatting import format_number

#: A bar axis is logarithmic when its largest positive value exceeds the smallest by more than this.
LOG_RATIO = 20.0
MSE_KEYS = ("mse_x", "mse_y", "mse_z")
#: Hatch of the X, Y and Z bars of the MSE figure.
AXIS_HATCHES = ("", "////", "....")
#: Label of each quantity's y axis, and the title.
QUANTITIES = {
    "joint_rms_max": ("joint RMS error, worst joint (rad)", "Joint RMS tracking error"),
    "joint_max": ("largest |e_i| (rad)", "Largest joint tracking error"),
    "torque_rms": ("torque RMS, worst joint (N m)", "Torque RMS"),
    "torque_peak": ("largest |τ_i| (N m)", "Torque peak"),
    "chattering": ("total variation of τ per second (N m/s)", "Chattering (sum over the joints)"),
    "time_in_band": ("time (s)", "Time from which every |e_i| ≤ {band:g} rad to the end"),
    "funnel_exits": ("funnel exits", "Funnel exits"),
    "cuff_upper_arm_force_peak": ("largest |F| (N)", "Upper-arm cuff: peak force on the patient"),
    "cuff_forearm_force_peak": ("largest |F| (N)", "Forearm cuff: peak force on the patient"),
    "cuff_hand_force_peak": ("largest |F| (N)", "Hand cuff: peak force on the patient"),
}


def _value(row: dict, key: str):
    value = row.get(key)
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isfinite(value):
        return float(value)
    return None


def _stopped(row: dict) -> bool:
    return row.get("status", "ok") != "ok"


def _use_log(values, log) -> bool:
    positive = [v for v in values if v is not None and v > 0]
    if log is not None:
        return bool(log and positive)
    return len(positive) >= 2 and max(positive) > LOG_RATIO * min(positive)


def _limits(ax, values, log: bool) -> None:
    """y limits leaving room above the bars for their labels and below for the markers."""
    drawn = [v for v in values if v is not None]
    positive = [v for v in drawn if v > 0]
    if log:
        low = 10.0 ** (np.floor(np.log10(min(positive))) - 0.5)
        high = 10.0 ** (np.log10(max(positive)) + 0.25 * max(np.log10(max(positive) / low), 1.0))
        ax.set_ylim(low, high)
    else:
        top = max(drawn) if drawn and max(drawn) > 0 else 1.0
        ax.set_ylim(0.0, 1.22 * top)


def _label(value: float) -> str:
    return format_number(value)  # as the tables show it


def _mark(ax, x: float, row: dict, color: str, missing: str) -> None:
    """The marker of a bar not drawn: where the run stopped, or ``missing`` (e.g. "never")."""
    at = blended_transform_factory(ax.transData, ax.transAxes)
    if _stopped(row):
        mark, = ax.plot([x], [0.06], ls="none", marker="x", ms=8, mew=2.0, color=color, transform=at,
                        clip_on=False, zorder=5)
        mark.set_gid("diverged")
        stop = row.get("stop_time")
        text = f"{row.get('status', 'diverged')}\nat t = {stop:.3g} s" if isinstance(stop, numbers.Real) \
            else str(row.get("status", "diverged"))
        ax.text(x, 0.11, text, transform=at, ha="center", va="bottom", fontsize=SMALL_FONT_SIZE - 0.5,
                color=color, gid="diverged-label")
    else:
        ax.text(x, 0.04, missing, transform=at, ha="center", va="bottom", fontsize=SMALL_FONT_SIZE,
                color="#444444", style="italic", gid="missing-label")


def _controller_axis(ax, names) -> None:
    labels = [display_name(n) for n in names]
    rotate = len(labels) > 4 or sum(len(s) for s in labels) > 60
    ax.set_xticks(range(len(labels)), labels, rotation=20 if rotate else 0, ha="right" if rotate else "center")
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.grid(False, axis="x")


def _note(fig, rows, log: bool) -> None:
    notes = []
    if any(_stopped(r) for r in rows):
        notes.append("x: the run diverged or was stopped by the safety monitor (no bar)")
    if log:
        notes.append("logarithmic axis")
    if notes:
        # a figure-level label, so that the layout keeps it clear of the tick labels
        fig.supxlabel("; ".join(notes), x=0.99, ha="right", fontsize=SMALL_FONT_SIZE - 0.5, color="#444444")


@styled
def plot_compare_bars(rows: list[dict], key: str, path=None, *, log: bool | None = None, band: float = 0.01,
                      duration: float | None = None, ylabel: str | None = None, title: str | None = None) -> Figure:
    """One bar per controller of quantity ``key`` (a key of each row, e.g. ``"torque_peak"``).

    Parameters
    ----------
    rows : list of dict
        One per controller, in the order to draw: ``controller``, ``status`` ("ok" or why it
        stopped), ``stop_time`` and ``key`` (a number, or None for an empty cell).
    key : str
        The quantity (labels for those of :data:`QUANTITIES` are built in).
    path : path-like, optional
        Where to save the figure.
    log : bool, optional
        Logarithmic y axis; default when the drawn values span more than :data:`LOG_RATIO`.
    band : float
        rad, named in the title of ``"time_in_band"``.
    duration : float, optional
        s, the run's length: drawn as a dotted line on the ``"time_in_band"`` figure.
    ylabel, title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Bars carry ``gid`` ``"bar-<controller>"``; a stopped run has none but an ``x`` (``gid``
        ``"diverged"``); a finished run without a value is labelled "never" (time in band) or "–".
    """
    if not rows:
        raise ValueError("no rows to plot")
    default_label, default_title = QUANTITIES.get(key, (key, key))
    names = [str(r["controller"]) for r in rows]
    values = [None if _stopped(r) else _value(r, key) for r in rows]
    use_log = _use_log(values, log)
    fig = new_figure(FIG_WIDTH, 3.4)
    ax = fig.add_subplot()
    style_axes(ax)
    if use_log:
        log_scale(ax, "y")
    missing = "never" if key == "time_in_band" else "–"
    for i, (row, value) in enumerate(zip(rows, values)):
        color = controller_color(names[i])
        if value is None:
            _mark(ax, i, row, color, missing)
            continue
        if use_log and value <= 0:
            ax.text(i, 0.04, _label(value), transform=blended_transform_factory(ax.transData, ax.transAxes),
                    ha="center", va="bottom", fontsize=SMALL_FONT_SIZE, color=color)
            continue
        bar = ax.bar([i], [value], width=0.6, color=color, edgecolor="white", zorder=3)
        bar.patches[0].set_gid(f"bar-{names[i]}")
        ax.annotate(_label(value), (i, value), xytext=(0, 2), textcoords="offset points", ha="center",
                    va="bottom", fontsize=SMALL_FONT_SIZE)
    if any(v is not None for v in values):
        _limits(ax, values, use_log)
    else:
        ax.set_ylim(0.0, 1.0)
        ax.set_yticks([])
    if key == "time_in_band" and duration:
        ax.axhline(duration, color="#555555", ls=":", lw=0.9, zorder=2)
        ax.annotate(f"end of run, {duration:g} s", (1.0, duration), xycoords=("axes fraction", "data"),
                    xytext=(-2, 2), textcoords="offset points", ha="right", va="bottom", fontsize=SMALL_FONT_SIZE - 0.5,
                    color="#555555")
        low, high = ax.get_ylim()
        if not use_log:
            ax.set_ylim(low, max(high, 1.12 * duration))
    _controller_axis(ax, names)
    ax.set_ylabel(ylabel or default_label)
    ax.set_title(title or default_title.format(band=band))
    _note(fig, rows, use_log)
    save(fig, path)
    return fig


@styled
def plot_compare_mse(rows: list[dict], path=None, *, log: bool | None = None) -> Figure:
    """Workspace MSE of each controller: three bars (X, Y, Z, told apart by their hatch) per
    controller, in its colour.

    Parameters
    ----------
    rows : list of dict
        ``controller``, ``status``, ``stop_time``, ``mse_x``, ``mse_y``, ``mse_z`` (m^2 or None).
    path : path-like, optional
    log : bool, optional
        Default: when the MSEs span more than :data:`LOG_RATIO`.

    Returns
    -------
    matplotlib.figure.Figure
        A stopped run has no bars but an ``x`` (``gid`` ``"diverged"``).
    """
    if not rows:
        raise ValueError("no rows to plot")
    names = [str(r["controller"]) for r in rows]
    values = [[None if _stopped(r) else _value(r, k) for k in MSE_KEYS] for r in rows]
    flat = [v for group in values for v in group]
    use_log = _use_log(flat, log)
    fig = new_figure(FIG_WIDTH, 3.6)
    ax = fig.add_subplot()
    style_axes(ax)
    if use_log:
        log_scale(ax, "y")
    width = 0.26
    for i, (row, group) in enumerate(zip(rows, values)):
        color = controller_color(names[i])
        if all(v is None for v in group):
            _mark(ax, i, row, color, "–")
            continue
        for j, (value, hatch) in enumerate(zip(group, AXIS_HATCHES)):
            if value is None or (use_log and value <= 0):
                continue
            x = i + (j - 1) * width
            bar = ax.bar([x], [value], width=width * 0.95, color=color, edgecolor="white", hatch=hatch, lw=0.0,
                         zorder=3)
            bar.patches[0].set_gid(f"bar-{names[i]}-{MSE_KEYS[j]}")
            ax.annotate(_label(value), (x, value), xytext=(0, 2), textcoords="offset points", ha="center",
                        va="bottom", fontsize=SMALL_FONT_SIZE - 1.5, rotation=90)
    if any(v is not None for v in flat):
        _limits(ax, flat, use_log)
        if use_log:  # room for the rotated labels
            low, high = ax.get_ylim()
            ax.set_ylim(low, high * 10.0 ** (0.15 * np.log10(high / low)))
        else:
            low, high = ax.get_ylim()
            ax.set_ylim(low, high * 1.15)
    else:
        ax.set_ylim(0.0, 1.0)
        ax.set_yticks([])
    _controller_axis(ax, names)
    ax.set_ylabel("MSE (m²)")
    ax.set_title("Workspace mean square error per axis")
    ax.legend([Patch(facecolor="#888888", edgecolor="white", hatch=h, lw=0.0) for h in AXIS_HATCHES],
              ["X", "Y", "Z"], loc="upper right", ncol=3, frameon=False, fontsize=SMALL_FONT_SIZE)
    _note(fig, rows, use_log)
    save(fig, path)
    return fig


@styled
def plot_error_norms(results: dict, path=None) -> Figure:
    """Every controller's joint-error norm |e(t)| = sqrt(sum_i e_i^2), rad, over time, log axis.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
        Runs of the same task, keyed by controller name.
    path : path-like, optional

    Returns
    -------
    matplotlib.figure.Figure
        Samples where |e| = 0 are not drawn (no log of zero). A run that stopped early ends with an
        ``x`` (``gid`` ``"diverged"``) and says so in the legend.
    """
    entries = series(results)
    longest = max(len(label) + (32 if not result.ok else 0) for label, _, result in entries)
    ncol = max(1, min(len(entries), 3, 120 // (longest + 4)))
    fig = new_figure(FIG_WIDTH, 3.2 + 0.17 * -(-len(entries) // ncol))
    ax = fig.add_subplot()
    style_axes(ax)
    positive = []
    for label, color, result in entries:
        norm = np.linalg.norm(np.asarray(result.e, dtype=float), axis=1)
        shown = np.where(np.isfinite(norm) & (norm > 0), norm, np.nan)
        if not result.ok and result.stop_time is not None:
            label = f"{label} ({result.status} at t = {result.stop_time:.3g} s)"
        ax.plot(result.t, shown, color=color, lw=0.9, label=label)
        good = shown[np.isfinite(shown)]
        positive.append(good)
        if not result.ok and len(result.t):
            last = np.flatnonzero(np.isfinite(shown))
            if last.size:
                mark, = ax.plot([result.t[last[-1]]], [shown[last[-1]]], ls="none", marker="x", ms=8, mew=2.0,
                                color=color, zorder=5)
                mark.set_gid("diverged")
    log_scale(ax, "y")
    values = np.concatenate(positive) if positive else np.array([])
    if values.size:
        # every run's bulk in view (its 1st percentile), start-up samples near zero below it
        floor = min(np.percentile(v, 1.0) for v in positive if v.size)
        low = 10.0 ** np.floor(np.log10(max(floor, values.max() * 1e-12)))
        high = 10.0 ** np.ceil(np.log10(values.max() * 1.05))
        ax.set_ylim(low, high)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|e(t)| (rad)")
    ax.set_title("Norm of the joint tracking error")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False, fontsize=SMALL_FONT_SIZE)
    save(fig, path)
    return fig
