"""Formatting of numbers for report tables."""

from __future__ import annotations

import math
import numbers

import numpy as np

#: |x| in [FIXED_MIN, FIXED_MAX) is written in fixed-point notation by the "auto" style.
FIXED_MIN = 1e-2
FIXED_MAX = 1e4


def _sci(x: float, digits: int) -> str:
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def _fixed(x: float, digits: int) -> str:
    if x == 0:
        return "0"
    rounded = float(f"{x:.{digits - 1}e}")  # round to significant digits first (9.996 -> 10.0)
    if abs(rounded) >= 10 ** (digits - 1):
        return f"{x:.0f}"  # integer part in full: 1234.5 -> "1234", not "1230"
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(rounded))))
    return f"{rounded:.{decimals}f}"


def format_number(x, digits: int = 3, style: str = "auto") -> str:
    """A number as text for a table cell.

    Parameters
    ----------
    x : number, bool, str, None or sequence
        Floats get ``digits`` significant digits; integers are written in full; booleans as
        "yes"/"no"; None as an en dash; NaN as "NaN" and infinities as "inf"/"-inf"; strings are
        returned unchanged; sequences (lists, tuples, arrays) are formatted item by item and joined
        with ", ".
    digits : int
        Significant digits of floats, >= 1.
    style : {"auto", "sci", "fixed"}
        "sci": scientific notation with a short exponent (``2.70e-6``); "fixed": fixed-point
        (``0.0123``, ``123``); "auto": fixed-point when 1e-2 <= |x| < 1e4 (or x == 0), else
        scientific.

    Returns
    -------
    str

    Examples
    --------
    >>> format_number(2.7e-6)
    '2.70e-6'
    >>> format_number(0.123456)
    '0.123'
    >>> format_number(1234.5)
    '1234'
    >>> format_number(7)
    '7'
    """
    if style not in ("auto", "sci", "fixed"):
        raise ValueError(f"style must be 'auto', 'sci' or 'fixed', not {style!r}")
    if digits < 1:
        raise ValueError("digits must be >= 1")
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    if isinstance(x, (list, tuple, np.ndarray)):
        return ", ".join(format_number(item, digits, style) for item in np.asarray(x, dtype=object).ravel())
    if isinstance(x, numbers.Real):
        x = float(x)
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        if style == "sci":
            return _sci(x, digits)
        if style == "fixed" or x == 0 or FIXED_MIN <= abs(float(f"{x:.{digits - 1}e}")) < FIXED_MAX:
            return _fixed(x, digits)
        return _sci(x, digits)
    return str(x)
