"""One self-contained HTML page: text, tables and PNG figures embedded as data URIs.

The page loads nothing: no scripts, no remote fonts, style sheets or images. Figures are embedded
as base64 ``data:image/png`` URIs and the style sheet is inline, so the file can be mailed, archived
or opened offline in any browser. Every piece of text is HTML-escaped.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import numbers
import re
from pathlib import Path

from exosmc.files import write_text

from exosmc.report.formatting import format_number
from exosmc.report.sections import BulletList, Figure, Heading, Link, Paragraph, Preformatted, Table, as_section

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

CSS = """
:root { color-scheme: light; }
body { margin: 0; background: #fff; color: #1a1a1a;
  font: 16px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif; }
main { max-width: 64rem; margin: 0 auto; padding: 1.5rem 1.25rem 3rem; }
h1 { font-size: 1.7rem; margin: 0 0 .25rem; line-height: 1.25; }
h2 { font-size: 1.3rem; margin: 2rem 0 .5rem; padding-bottom: .2rem; border-bottom: 1px solid #ddd; }
h3 { font-size: 1.1rem; margin: 1.5rem 0 .4rem; }
h4 { font-size: 1rem; margin: 1.2rem 0 .3rem; }
p.subtitle { color: #555; margin: 0 0 1rem; }
nav.toc { background: #f6f7f9; border: 1px solid #e2e4e8; padding: .5rem 1rem; margin: 1rem 0; }
nav.toc ul { margin: .25rem 0; padding-left: 1.25rem; }
table { border-collapse: collapse; margin: .5rem 0; font-size: .92rem; }
caption { caption-side: top; text-align: left; font-weight: 600; padding: .3rem 0; }
th, td { border-bottom: 1px solid #ddd; padding: .3rem .7rem; text-align: left; vertical-align: top; }
thead th { border-bottom: 2px solid #888; background: #f6f7f9; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
div.table-wrap { overflow-x: auto; margin: 1rem 0; }
p.notes { font-size: .88rem; color: #555; margin: .2rem 0 1rem; }
figure { margin: 1.5rem 0; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .92rem; color: #333; margin-top: .4rem; }
pre { background: #f6f7f9; border: 1px solid #e2e4e8; padding: .6rem .8rem; overflow-x: auto;
  font: .85rem/1.4 ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; }
footer { margin-top: 3rem; font-size: .8rem; color: #777; }
@media print {
  main { max-width: none; padding: 0; }
  figure, table, pre { break-inside: avoid; }
  nav.toc { display: none; }
}
""".strip()


def _escape(text) -> str:
    return html.escape(str(text), quote=True)


def _slug(text: str, taken: set) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "section"
    slug, k = base, 2
    while slug in taken:
        slug, k = f"{base}-{k}", k + 1
    taken.add(slug)
    return slug


def png_data_uri(png_path) -> str:
    """The PNG file at ``png_path`` as a ``data:image/png;base64,...`` URI.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ValueError
        If the file is not a PNG.
    """
    data = Path(png_path).read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise ValueError(f"{png_path} is not a PNG file")
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _cell(value, fmt, digits: int) -> tuple[str, bool]:
    """Formatted text of a table cell and whether it is numeric (right-aligned)."""
    numeric = isinstance(value, numbers.Number) and not isinstance(value, bool)
    if callable(fmt):
        text = fmt(value)
    elif fmt in (None, "auto", "sci", "fixed"):
        text = format_number(value, digits, fmt or "auto")
    elif numeric:
        text = format(value, fmt)
    else:
        text = format_number(value, digits)
    return str(text), numeric


def _table(table: Table) -> str:
    header = list(table.header)
    formats = list(table.formats) if table.formats is not None else []
    out = ['<div class="table-wrap"><table>']
    if table.caption:
        out.append(f"<caption>{_escape(table.caption)}</caption>")
    if header:
        out.append("<thead><tr>" + "".join(f'<th scope="col">{_escape(h)}</th>' for h in header) + "</tr></thead>")
    out.append("<tbody>")
    for row in table.rows:
        cells = []
        for j, value in enumerate(row):
            text, numeric = _cell(value, formats[j] if j < len(formats) else None, table.digits)
            cls = ' class="num"' if numeric else ""
            cells.append(f"<td{cls}>{_escape(text)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    if table.notes:
        out.append(f'<p class="notes">{_escape(table.notes)}</p>')
    return "\n".join(out)


def _paragraphs(text: str) -> str:
    blocks = [b.strip() for b in re.split(r"\n\s*\n", str(text)) if b.strip()]
    return "\n".join(f"<p>{_escape(' '.join(b.split()))}</p>" for b in blocks)


def render_html(title: str, sections, *, subtitle: str | None = None, toc: bool = False,
                footer: str | None = None) -> str:
    """The report as one HTML string (see :func:`write_report`)."""
    sections = [as_section(s) for s in sections]
    taken: set = set()
    body, contents = [], []
    for section in sections:
        if isinstance(section, Heading):
            level = min(max(int(section.level), 2), 4)
            anchor = _slug(section.text, taken)
            if level == 2:
                contents.append((anchor, section.text))
            body.append(f'<h{level} id="{anchor}">{_escape(section.text)}</h{level}>')
        elif isinstance(section, Paragraph):
            body.append(_paragraphs(section.text))
        elif isinstance(section, BulletList):
            body.append("<ul>" + "".join(f"<li>{_escape(item)}</li>" for item in section.items) + "</ul>")
        elif isinstance(section, Preformatted):
            body.append(f"<pre>{_escape(section.text)}</pre>")
        elif isinstance(section, Table):
            body.append(_table(section))
        elif isinstance(section, Figure):
            alt = section.alt or section.caption
            body.append(f'<figure><img src="{png_data_uri(section.png_path)}" alt="{_escape(alt)}">'
                        f"<figcaption>{_escape(section.caption)}</figcaption></figure>")
        elif isinstance(section, Link):
            caption = f" {_escape(section.caption)}" if section.caption else ""
            body.append(f'<p class="link"><a href="{_escape(section.href)}">{_escape(section.text)}</a>{caption}</p>')
    head = [f"<h1>{_escape(title)}</h1>"]
    if subtitle:
        head.append(f'<p class="subtitle">{_escape(subtitle)}</p>')
    if toc and contents:
        items = "".join(f'<li><a href="#{anchor}">{_escape(text)}</a></li>' for anchor, text in contents)
        head.append(f'<nav class="toc"><strong>Contents</strong><ul>{items}</ul></nav>')
    if footer is None:
        footer = f"Generated {_dt.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z').strip()} by exosmc."
    tail = f"<footer>{_escape(footer)}</footer>" if footer else ""
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_escape(title)}</title>",
        f"<style>\n{CSS}\n</style>",
        "</head>",
        "<body>",
        "<main>",
        *head,
        *body,
        tail,
        "</main>",
        "</body>",
        "</html>",
        "",
    ])


def write_report(path, *, title: str, sections, subtitle: str | None = None, toc: bool = False,
                 footer: str | None = None) -> Path:
    """Write one self-contained HTML page.

    Parameters
    ----------
    path : path-like
        The HTML file to write (parent directories are created).
    title : str
        Page title and top heading.
    sections : iterable
        In order: :class:`Heading`, :class:`Paragraph`, :class:`BulletList`, :class:`Preformatted`,
        :class:`Table`, :class:`Figure` objects, equivalent dicts with a ``"type"`` key
        (``"heading"``, ``"paragraph"``, ``"list"``, ``"pre"``, ``"table"``, ``"figure"``), or
        strings (paragraphs).
    subtitle : str, optional
        A line under the title.
    toc : bool
        Add a table of contents of the level-2 headings.
    footer : str, optional
        Footer text; default a generation time stamp; "" for none.

    Returns
    -------
    pathlib.Path
        ``path``.

    Notes
    -----
    All text is HTML-escaped, so it cannot inject markup. Figures are embedded as base64 PNG data
    URIs read from the given files; there are no scripts and no links to anything outside the page
    (text that happens to contain a URL is shown as text, nothing is fetched).
    """
    path = Path(path)
    page = render_html(title, sections, subtitle=subtitle, toc=toc, footer=footer)
    return write_text(path, page)  # whole or not at all
