"""Shared look of every figure: controller names and colours, fonts, figure creation and saving.

Figures are built with :class:`matplotlib.figure.Figure` directly, never through ``pyplot``, so no
global backend is chosen, no window can open and no figure is kept alive by a global registry.
Fonts are given explicitly (and through a local :func:`matplotlib.rc_context` while a figure is
built and saved), so the global ``rcParams`` are never modified.
"""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from exosmc.control import registry
from exosmc.files import atomic_path

#: The reference (desired) signal.
DESIRED_COLOR = "black"
#: The prescribed funnel +-delta phi(t).
FUNNEL_COLOR = "#555555"

#: Default page-width figure, in.
FIG_WIDTH = 7.0
#: Resolution of saved PNGs, dots per inch.
DPI = 150
#: Font sizes, pt.
FONT_SIZE = 9
SMALL_FONT_SIZE = 8

#: rcParams applied locally while a figure is built and saved.
STYLE = {
    "font.size": FONT_SIZE,
    "axes.titlesize": FONT_SIZE,
    "axes.labelsize": FONT_SIZE,
    "xtick.labelsize": SMALL_FONT_SIZE,
    "ytick.labelsize": SMALL_FONT_SIZE,
    "legend.fontsize": SMALL_FONT_SIZE,
    "figure.titlesize": FONT_SIZE + 1,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.0,
    "axes.linewidth": 0.6,
    "savefig.dpi": DPI,
    "mathtext.default": "regular",
}


def display_name(controller: str) -> str:
    """The name of ``controller`` as shown in figures and tables (its class's ``display_name``).

    Parameters
    ----------
    controller : str
        A controller name such as ``"ppf-ftsmc"``; unknown names are returned unchanged.

    Returns
    -------
    str
    """
    return registry.display_name(controller)


def controller_color(controller: str) -> str:
    """The colour of ``controller``, identical in every figure (its class's ``color``, else a
    stable colour picked by a hash of the name).

    Returns
    -------
    str
        A matplotlib colour.
    """
    return registry.color(controller)


def styled(function):
    """Decorator: run a figure-building function inside a local ``rc_context(STYLE)``."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return function(*args, **kwargs)

    return wrapper


def new_figure(width: float = FIG_WIDTH, height: float = 5.0) -> Figure:
    """A fresh figure with constrained layout and no pyplot state.

    Parameters
    ----------
    width, height : float
        in.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return Figure(figsize=(width, height), dpi=DPI, layout="constrained")


def save(fig: Figure, path) -> None:
    """Save ``fig`` to ``path`` (format from the suffix, PNG at :data:`DPI` by default) if given.

    Parent directories are created.
    """
    if path is None:
        return
    path = Path(path)
    with matplotlib.rc_context(STYLE), atomic_path(path) as tmp:  # whole or not at all
        fig.savefig(tmp, dpi=DPI, facecolor="white", format=path.suffix[1:] or "png")


def series(results: dict) -> list[tuple[str, str, object]]:
    """(label, colour, result) for each entry of a ``{name: Result}`` mapping, in its order.

    The label is the display name of the key (keys are normally controller names; any other key is
    used verbatim). The colour is that of the key if it names a known controller, else that of the
    run's controller; a colour already taken by an earlier entry is replaced by an unused one.
    """
    if not results:
        raise ValueError("no results to plot")
    out, used = [], set()
    known = registry.names()
    spare = [*registry.FALLBACK_COLORS, *(controller_color(name) for name in known)]
    for key, result in results.items():
        key = str(key)
        name = key if key in known else getattr(result, "controller", key)
        color = controller_color(name)
        if color in used:
            color = next((c for c in spare if c not in used), color)
        used.add(color)
        out.append((display_name(key), color, result))
    return out


def style_axes(ax) -> None:
    """Tick-label size and grid, set on the axes so they persist outside the rc context."""
    ax.tick_params(labelsize=SMALL_FONT_SIZE, width=0.6, length=3)
    ax.grid(True, alpha=0.3, linewidth=0.5)


def symlog_threshold(peaks, ratio: float = 20.0) -> float | None:
    """Linear threshold for a symmetric-log axis, or None when a linear axis shows everything.

    Parameters
    ----------
    peaks : sequence of float
        The typical magnitude of each series to be drawn on one axis (e.g. the 99th percentile of
        |e| of each controller, and the funnel's smallest width).
    ratio : float
        Use a symmetric-log axis when the largest peak exceeds the smallest by more than this.

    Returns
    -------
    float or None
        A power of ten at or below the smallest peak, or None.
    """
    peaks = np.asarray([p for p in peaks if np.isfinite(p) and p > 0], dtype=float)
    if peaks.size < 2 or peaks.max() <= ratio * peaks.min():
        return None
    return float(10.0 ** np.floor(np.log10(peaks.min())))


def robust_peak(values: np.ndarray, q: float = 99.0) -> float:
    """The ``q``-th percentile of |values| over finite entries (0 if there are none)."""
    values = np.abs(np.asarray(values, dtype=float))
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q)) if values.size else 0.0
