"""Write plain nested data (tables of numbers, strings, booleans and lists) as TOML."""

from __future__ import annotations

import math
import re


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _string(v: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    return '"' + "".join(_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                         for c in v) + '"'


def _key(k: str) -> str:
    """A bare key if it can be one, else a quoted key."""
    return k if _BARE_KEY.fullmatch(k) else _string(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _array_of_tables(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def dumps(data: dict) -> str:
    """TOML text for ``data``; None values are left out (TOML has no null)."""
    lines: list[str] = []

    def table(prefix: str, d: dict):
        arrays = {k: v for k, v in d.items() if _array_of_tables(v)}
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and v is not None and k not in arrays}
        tables = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and (scalars or not (tables or arrays)):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in tables.items():
            table(f"{prefix}.{_key(k)}" if prefix else _key(k), v)
        for k, rows in arrays.items():
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            for row in rows:  # [[name]]: one table per element, scalars only
                lines.append(f"\n[[{name}]]")
                lines.extend(f"{_key(key)} = {_value(v)}" for key, v in row.items() if v is not None)

    table("", data)
    return "\n".join(lines).lstrip("\n") + "\n"
