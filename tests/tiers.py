"""The two tiers of the suite: ``python -m pytest -m "not slow"`` while working (about 2 min), the
whole suite for CI. A parametrized test keeps one or two cases in the quick tier and the rest slow."""

from __future__ import annotations

import pytest


def slow_but(values, *quick, ids=None) -> list:
    """``values`` for ``pytest.mark.parametrize``, each marked ``slow`` but those in ``quick``
    (compared by ``ids(value)`` if ``ids`` is given, else by value)."""
    name = ids or (lambda value: value)
    return [pytest.param(v, marks=() if name(v) in quick else pytest.mark.slow, id=None if ids is None else name(v))
            for v in values]
