"""End-effector paths in the 3-D workspace (the paper's Figure 2)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from exosmc.plots.style import (
    DESIRED_COLOR,
    DPI,
    FIG_WIDTH,
    SMALL_FONT_SIZE,
    save,
    series,
    styled,
)

#: Show a second, zoomed panel when the paths span more than this multiple of the desired path.
ZOOM_RATIO = 2.0


def _extent(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    finite = points[np.all(np.isfinite(points), axis=1)]
    return finite.min(axis=0), finite.max(axis=0)


def _box(lo: np.ndarray, hi: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """A cube-like box around [lo, hi]: every side at least 30 % of the longest, plus a margin."""
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    half = np.maximum(half, 0.3 * half.max(initial=0.0))
    half = np.where(half > 0, half, 0.01) * (1 + margin)
    return centre - half, centre + half


def _clip(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The points with those outside the box replaced by NaN (3-D axes do not clip lines)."""
    out = np.array(points, dtype=float)
    out[~np.all((out >= lo) & (out <= hi), axis=1)] = np.nan
    return out


def draw_paths(ax, entries, desired: np.ndarray, box=None, *, linewidth: float = 1.0) -> None:
    """Draw the desired path and each run's actual path on a 3-D axes.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    entries : list of (label, colour, Result)
    desired : (m, 3) array, m
    box : (lo, hi) of (3,) arrays, optional
        Axis limits; parts of paths outside are not drawn. Default: everything drawn fits.
    linewidth : float
    """
    if box is None:
        lo, hi = _extent(np.vstack([desired] + [r.x for *_, r in entries]))
        box = _box(lo, hi, 0.05)
    lo, hi = box
    for label, color, result in entries:
        x = _clip(result.x, lo, hi)
        ax.plot(x[:, 0], x[:, 1], x[:, 2], color=color, lw=linewidth, label=label)
    d = _clip(desired, lo, hi)
    ax.plot(d[:, 0], d[:, 1], d[:, 2], color=DESIRED_COLOR, lw=linewidth, ls=(0, (4, 3)), label="Desired",
            zorder=5)
    ax.scatter(*desired[0], color=DESIRED_COLOR, s=14, marker="o", depthshade=False, label="Start")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=0.9)
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(3))
        axis.set_label_text(f"{name} (m)", fontsize=SMALL_FONT_SIZE)
    ax.tick_params(labelsize=SMALL_FONT_SIZE - 1, pad=6)
    for axis, pad in ((ax.xaxis, 10), (ax.yaxis, 10), (ax.zaxis, 16)):
        axis.labelpad = pad


@styled
def fig2_workspace(results: dict, path=None, *, zoom: bool | None = None) -> Figure:
    """Figure 2: the desired rectangle and each controller's end-effector path in 3-D, base frame.

    When some path wanders far from the rectangle (a conventional SMC under strong uncertainty),
    a second panel zooms onto the rectangle, so the proposed controller's tracking stays visible.

    Parameters
    ----------
    results : dict of str to exosmc.sim.Result
        Runs of the same task (the desired path is taken from the first), keyed by controller.
    path : path-like, optional
    zoom : bool, optional
        Force the zoomed panel on or off; default: shown when the paths span more than
        :data:`ZOOM_RATIO` times the desired path.

    Returns
    -------
    matplotlib.figure.Figure
    """
    entries = series(results)
    desired = entries[0][2].x_d
    d_lo, d_hi = _extent(desired)
    a_lo, a_hi = _extent(np.vstack([desired] + [r.x for *_, r in entries]))
    if zoom is None:
        zoom = bool(np.max(a_hi - a_lo) > ZOOM_RATIO * np.max(d_hi - d_lo))
    # 3-D axes do not take part in constrained layout well: place them by hand
    fig = Figure(figsize=(FIG_WIDTH, 4.2 if zoom else 4.8), dpi=DPI)
    if zoom:
        ax_all = fig.add_axes((0.0, 0.15, 0.46, 0.79), projection="3d")
        ax_zoom = fig.add_axes((0.5, 0.15, 0.46, 0.79), projection="3d")
        draw_paths(ax_all, entries, desired, _box(a_lo, a_hi, 0.05))
        draw_paths(ax_zoom, entries, desired, _box(d_lo, d_hi, 0.15), linewidth=1.1)
        fig.text(0.25, 0.97, "(a) All paths", ha="center", va="top", fontsize=SMALL_FONT_SIZE + 1)
        fig.text(0.75, 0.97, "(b) Around the desired rectangle", ha="center", va="top",
                 fontsize=SMALL_FONT_SIZE + 1)
        axes = [ax_all, ax_zoom]
    else:
        ax = fig.add_axes((0.1, 0.13, 0.8, 0.85), projection="3d")
        draw_paths(ax, entries, desired)
        axes = [ax]
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=len(labels), frameon=False,
               fontsize=SMALL_FONT_SIZE + 0.5)
    save(fig, path)
    return fig
