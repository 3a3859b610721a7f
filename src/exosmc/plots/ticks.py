"""Log axes drawn for less: their labels as plain text, their unlabelled minor ticks by one artist.

:func:`log_scale` sets an axis's log scale with its labels written as plain text with Unicode
superscripts (:class:`PlainLogFormatter`: ``10⁻⁶`` rather than the mathtext ``10^{-6}``, which
matplotlib parses again for every label of every figure it draws).

Matplotlib keeps one :class:`~matplotlib.axis.Tick` (two lines, two texts) per minor tick and
updates each on every layout pass and draw: on a log axis over six decades, 48 of them per axis,
most of the time a figure of three such panels takes. :func:`light_minor_ticks` leaves the axis
its locator and formatter but, whenever the formatter gives every minor tick an empty label (as it
does once the axis spans more than a decade or so) and draws no minor grid, the axis gets no minor tick and one artist
draws the same marks, with the axis's own minor tick as the stamp: the same positions (those the
axis would draw) and the same lines. Where the formatter labels minor ticks (a narrow axis), the
axis draws them itself, as before.
"""

from __future__ import annotations

import re

import matplotlib as mpl
import numpy as np
from matplotlib import artist as martist
from matplotlib.ticker import Locator, LogFormatterSciNotation


class _Unlabelled(Locator):
    """The axis's minor locator, giving the axis no location where every label would be empty."""

    def __init__(self, real: Locator, axis):
        self.real, self.axis, self.every = real, axis, False
        self._known: tuple = (None, False)  # (the view and locations last judged, the judgement)

    def set_axis(self, axis):
        self.axis = axis
        self.real.set_axis(axis)

    def tick_values(self, vmin, vmax):
        return self.real.tick_values(vmin, vmax)

    def unlabelled(self, locs) -> bool:
        """Whether the axis would draw ``locs`` as bare marks: no label, no grid line."""
        if not len(locs) or self.axis.get_minor_ticks(1)[0].gridline.get_visible():
            return False
        seen = (tuple(self.axis.get_view_interval()), np.asarray(locs, dtype=float).tobytes())
        if self._known[0] != seen:  # the labels depend on the view and the locations only
            labels = self.axis.get_minor_formatter().format_ticks(locs)
            self._known = (seen, all(label == "" for label in labels))
        return self._known[1]

    def __call__(self):
        locs = self.real()
        return locs if self.every or not self.unlabelled(locs) else []

    def marks(self) -> np.ndarray:
        """Where the axis would draw its minor ticks: none on a major tick (``get_minorticklocs``)
        and none outside the view, with the tolerance of ``Axis._update_ticks``; none where the axis
        draws them itself."""
        self.every = True
        try:
            locs = np.asarray(self.axis.get_minorticklocs(), dtype=float)
        finally:
            self.every = False
        if not self.unlabelled(locs):
            return locs[:0]
        transform = self.axis.get_transform()
        low, high = sorted(transform.transform(self.axis.get_view_interval()))
        tolerance = (high - low) * 1e-10
        at = transform.transform(locs)
        return locs[(at >= low - tolerance) & (at <= high + tolerance)]


class _MinorMarks(martist.Artist):
    """The axis's unlabelled minor ticks, each its first minor tick's lines moved there."""

    def __init__(self, axis, locator: _Unlabelled):
        super().__init__()
        self.axis, self.locator = axis, locator
        self.set_in_layout(False)  # as tick lines: the layout does not see them
        self.set_zorder(axis.get_zorder())

    @martist.allow_rasterization
    def draw(self, renderer):
        if not (self.get_visible() and self.axis.get_visible()):
            return
        locs = self.locator.marks()
        if not locs.size:
            return
        tick = self.axis.get_minor_ticks(1)[0]
        along = np.zeros(locs.size)
        for line in (tick.tick1line, tick.tick2line):
            if line.get_visible():
                kept = line.get_data()
                line.set_data((locs, along) if self.axis.axis_name == "x" else (along, locs))
                try:
                    line.draw(renderer)
                finally:
                    line.set_data(*kept)
        self.stale = False


def light_minor_ticks(axis) -> None:
    """Let one artist draw the unlabelled minor ticks of ``axis`` (an ``ax.xaxis`` or ``ax.yaxis``,
    after its scale is set), the same marks at the same places; see the module docstring."""
    locator = _Unlabelled(axis.get_minor_locator(), axis)
    axis.set_minor_locator(locator)
    axis.axes.add_artist(_MinorMarks(axis, locator))


#: Unicode superscripts of the characters of an integer exponent.
_SUPERSCRIPT = str.maketrans("-0123456789", "\N{SUPERSCRIPT MINUS}⁰¹²³⁴⁵⁶⁷⁸⁹")
_MATHTEXT = re.compile(r"\$\\mathdefault\{(.*)\}\$")
_POWER = re.compile(r"\^\{(-?\d+)\}")


class PlainLogFormatter(LogFormatterSciNotation):
    """The labels of :class:`~matplotlib.ticker.LogFormatterSciNotation` (``10^{-6}``,
    ``2\\times10^{-6}``) as plain text with Unicode superscripts (``10⁻⁶``, ``2×10⁻⁶``): the same
    labels, without a mathtext parse of each one at each draw (a log axis's labels were most of
    the text time of a campaign's figures); on a symlog axis, ``−10⁻³`` with mathtext's minus sign.
    A label it cannot write so (a fractional exponent) is left as mathtext."""

    def __call__(self, x, pos=None):
        label = super().__call__(x, pos)
        math = _MATHTEXT.fullmatch(label)
        if math is None:
            return label
        text = _POWER.sub(lambda power: power.group(1).translate(_SUPERSCRIPT), math.group(1)).replace(r"\times", "×")
        if any(c in text for c in "\\{}^$"):
            return label
        # mathtext draws a hyphen as a minus sign; plain text does so only where asked
        return text.replace("-", "\N{MINUS SIGN}") if mpl.rcParams["axes.unicode_minus"] else text


def plain_log_labels(axis) -> None:
    """Give a log-scaled ``axis`` (an :class:`~matplotlib.axis.Axis`) the labels of its own
    formatters as plain text (:class:`PlainLogFormatter`), major and minor, with the same settings."""
    for which in ("major", "minor"):
        own = getattr(axis, f"get_{which}_formatter")()
        if type(own) is LogFormatterSciNotation:
            plain = PlainLogFormatter(own._base, labelOnlyBase=own.labelOnlyBase, minor_thresholds=own.minor_thresholds,
                                      linthresh=own._linthresh)
            getattr(axis, f"set_{which}_formatter")(plain)


def log_scale(ax, which: str) -> None:
    """Log-scale the ``which`` axis ("x" or "y") of ``ax``, its labels as plain text."""
    getattr(ax, f"set_{which}scale")("log")
    plain_log_labels(getattr(ax, f"{which}axis"))
