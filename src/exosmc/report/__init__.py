"""Self-contained HTML reports: headings, text, tables and embedded PNG figures in one file.

Example
-------
>>> from exosmc.report import Figure, Heading, Paragraph, Table, write_report
>>> write_report("report.html", title="Table II", sections=[  # doctest: +SKIP
...     Heading("Workspace error"),
...     Paragraph("MSE of x - x_d per axis."),
...     Table("MSE (m^2)", ["controller", "X", "Y", "Z"], [["PPF-FTSMC", 2.7e-6, 3.7e-6, 5.1e-6]]),
...     Figure("Figure 2. Workspace path.", "fig2.png"),
... ])
"""

from exosmc.report.html import png_data_uri, render_html, write_report
from exosmc.report.formatting import format_number
from exosmc.report.sections import BulletList, Figure, Heading, Link, Paragraph, Preformatted, Table, as_section

__all__ = [
    "BulletList", "Figure", "Heading", "Link", "Paragraph", "Preformatted", "Table", "as_section", "format_number",
    "png_data_uri", "render_html", "write_report",
]
