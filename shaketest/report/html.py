"""The report as one self-contained HTML file.

Everything is inline: the style sheet, and every figure as a ``data:image/png;base64`` URI. The
page loads no script, font, style sheet or image from anywhere, so it opens the same with no
network. Text taken from artifacts (paths, provenance) is HTML-escaped and any ``://`` in it is
written as an entity so no viewer turns it into a link.
"""

from __future__ import annotations

import base64
import html

from .content import ReportContent, Section, provenance_text
from .tables import Table

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.3em; border-bottom: 1px solid #ccc; margin-top: 2em; }
h3 { font-size: 1.05em; margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
th { background: #f2f2f2; }
tr.flag td { background: #fde8e8; font-weight: bold; }
p.note { font-size: 0.85em; color: #555; margin-top: -0.6em; }
ul.findings li.alert { color: #a00; font-weight: bold; }
ul.findings li { margin: 0.2em 0; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #333; margin-top: 0.3em; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.8em; }
.facts { color: #555; font-size: 0.9em; }
.banner { font-size: 1.4em; font-weight: bold; padding: 0.4em 0.7em; margin: 0.5em 0 1em 0;
          border-radius: 4px; }
.banner.pass { background: #e3f4e3; color: #135e13; border: 2px solid #2e8b2e; }
.banner.fail { background: #fde8e8; color: #8b0000; border: 2px solid #c22; }
section.summary { page-break-after: always; }
"""


def esc(text) -> str:
    """HTML-escaped text with ``://`` neutralised (no accidental links)."""
    return html.escape(str(text), quote=True).replace("://", ":&#47;&#47;")


def table_html(table: Table) -> str:
    """One table with its title and note."""
    head = "".join(f"<th>{esc(h)}</th>" for h in table.header)
    flags = table.flags or [False] * len(table.rows)
    body = "".join(
        ('<tr class="flag">' if flag else "<tr>")
        + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>"
        for row, flag in zip(table.rows, flags, strict=True))
    note = f'<p class="note">{esc(table.note)}</p>' if table.note else ""
    return (f"<h3>{esc(table.title)}</h3><table><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>{note}")


def figure_html(fig) -> str:
    """One figure, embedded as base64 PNG, with its numbered caption."""
    data = base64.b64encode(fig.png).decode("ascii")
    return (f'<figure id="fig{fig.number}"><img alt="{esc(fig.caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption><b>Fig. {fig.number}.</b> '
            f"{esc(fig.caption)}</figcaption></figure>")


def section_html(section: Section) -> str:
    """Heading, findings, tables, figures and the provenance of one section."""
    parts = [f"<h2>{esc(section.heading)}</h2>"]
    if section.lines:
        items = "".join(
            ('<li class="alert">' if line in section.alerts else "<li>") + f"{esc(line)}</li>"
            for line in section.lines)
        parts.append(f'<ul class="findings">{items}</ul>')
    parts += [table_html(t) for t in section.tables]
    parts += [figure_html(f) for f in section.figures]
    if section.provenance:
        parts.append("<details><summary>Parameters and provenance</summary>"
                     f"<pre>{esc(provenance_text(section.provenance))}</pre></details>")
    return "\n".join(parts)


def render_html(content: ReportContent) -> str:
    """The complete HTML document."""
    facts = "<br>".join(esc(f) for f in content.facts)
    summary = "\n".join(table_html(t) for t in content.summary)
    sections = "\n".join(section_html(s) for s in content.sections)
    banner = ""
    if content.banner:
        kind = "pass" if content.banner.startswith("PASS") else "fail"
        banner = f'<div class="banner {kind}" id="verdict">{esc(content.banner)}</div>'
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{esc(content.title)}</title><style>{CSS}</style></head>\n<body>\n"
            f'<section class="summary"><h1>{esc(content.title)}</h1>{banner}\n'
            f"{summary}\n<p class=\"facts\">{facts}</p></section>\n"
            f"{sections}\n</body></html>\n")
