"""The parts a report is made of.

A report is a list of sections, each one of the dataclasses below, or an equivalent dict with a
``"type"`` key (``{"type": "table", "caption": ..., "header": [...], "rows": [...]}``), or a plain
string (a paragraph).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable, Sequence, Union


@dataclass(frozen=True)
class Heading:
    """A section heading; ``level`` 2 (section) to 4 (the report title is level 1)."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """Running text; a blank line starts a new paragraph. Shown verbatim (HTML-escaped)."""

    text: str


@dataclass(frozen=True)
class BulletList:
    """An unordered list of short text items."""

    items: Sequence[str]


@dataclass(frozen=True)
class Preformatted:
    """Monospaced text kept as written (settings, command lines, logs)."""

    text: str


@dataclass(frozen=True)
class Table:
    """A table with a caption, a header row and data rows.

    Attributes
    ----------
    caption : str
    header : list of str
    rows : list of list
        Cells are numbers (formatted by :func:`exosmc.report.format_number`), strings, booleans,
        None or sequences.
    formats : list, optional
        Per column: None (``format_number`` "auto"), "sci", "fixed", a :func:`format` spec such as
        ``".2f"``, or a callable taking the cell and returning text.
    digits : int
        Significant digits of float cells.
    notes : str
        Text shown under the table.
    """

    caption: str
    header: Sequence[str]
    rows: Sequence[Sequence[Any]]
    formats: Sequence[Union[None, str, Callable[[Any], str]]] | None = None
    digits: int = 3
    notes: str = ""


@dataclass(frozen=True)
class Figure:
    """A PNG image embedded in the page, with a caption.

    Attributes
    ----------
    caption : str
    png_path : path-like
        A PNG file; its bytes are embedded as a ``data:`` URI, so the page needs no other file.
    alt : str
        Alternative text; default the caption.
    """

    caption: str
    png_path: Union[str, Path]
    alt: str = ""


@dataclass(frozen=True)
class Link:
    """A link to a file beside the report (``href`` relative, e.g. ``animation.html``), with a caption.

    Reports open offline: an ``href`` with a scheme (``http:``, ``file:``) or an absolute path is refused.
    """

    text: str
    href: str
    caption: str = ""

    def __post_init__(self):
        if ":" in self.href or self.href.startswith(("/", "\\")) or not self.href:
            raise ValueError(f"link href {self.href!r}: must be a relative path to a file beside the report")


Section = Union[Heading, Paragraph, BulletList, Preformatted, Table, Figure, Link]

_TYPES = {
    "heading": Heading,
    "paragraph": Paragraph,
    "text": Paragraph,
    "list": BulletList,
    "bullets": BulletList,
    "pre": Preformatted,
    "preformatted": Preformatted,
    "table": Table,
    "figure": Figure,
    "link": Link,
}


def as_section(item) -> Section:
    """A section from a section object, a dict with a ``"type"`` key, or a string (a paragraph).

    Raises
    ------
    TypeError
        For anything else, or a dict with unknown keys.
    ValueError
        For a dict of unknown ``type``.
    """
    if isinstance(item, (Heading, Paragraph, BulletList, Preformatted, Table, Figure, Link)):
        return item
    if isinstance(item, str):
        return Paragraph(item)
    if isinstance(item, dict):
        kind = str(item.get("type", "")).lower()
        if kind not in _TYPES:
            raise ValueError(f"unknown section type {item.get('type')!r}; expected one of {sorted(_TYPES)}")
        cls = _TYPES[kind]
        names = {f.name for f in fields(cls)}
        extra = set(item) - names - {"type"}
        if extra:
            raise TypeError(f"{kind} section has unknown keys {sorted(extra)}; allowed: {sorted(names)}")
        return cls(**{k: v for k, v in item.items() if k != "type"})
    raise TypeError(f"a report section must be a section object, a dict or a str, not {type(item).__name__}")


__all__ = ["BulletList", "Figure", "Heading", "Link", "Paragraph", "Preformatted", "Section", "Table", "as_section"]
