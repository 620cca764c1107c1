"""The report's page skeleton and stylesheet (one self-contained HTML file, printable to PDF).

Kept as a Python module rather than package data, so an installed package needs no data files.
Screen: a readable column with the table of contents fixed at its side (CSS only, no script) on a
wide window. Print (WeasyPrint, or a browser's print): A4, page numbers from the @page counter,
the contents with page numbers (target-counter), every top-level section on a new page, figures
at their drawn size and never wider than the page.
Verdicts carry a word and a symbol, not only a colour, so grey print keeps them apart.
"""
from __future__ import annotations

from html import escape
from string import Template
from typing import Iterable, Sequence

import numpy as np

CSS = """
@page {
  size: A4;
  margin: 15mm 14mm 17mm 14mm;
  @bottom-center { content: "page " counter(page) " of " counter(pages); font-size: 8pt; color: #444; }
  @top-right { content: string(doctitle); font-size: 7.5pt; color: #666; }
}
html { -webkit-print-color-adjust: exact; }
body { font-family: "DejaVu Sans", "Helvetica Neue", Arial, sans-serif; font-size: 10pt; line-height: 1.4;
       color: #111; background: #fff; max-width: 62rem; margin: 1.2rem auto; padding: 0 1rem; }
h1 { font-size: 16pt; margin: 0 0 .2rem; string-set: doctitle content(); }
h2 { font-size: 13.5pt; margin: 1.6rem 0 .5rem; border-bottom: 2px solid #333; break-before: page; }
h3 { font-size: 11.5pt; margin: 1.1rem 0 .35rem; border-bottom: 1px solid #999; break-after: avoid; }
h4 { font-size: 10pt; margin: .8rem 0 .3rem; break-after: avoid; }
p, li { margin: .25rem 0; }
.provenance { font-size: 8.6pt; color: #333; margin: 0 0 .4rem; }
.note { color: #333; font-size: 8.8pt; }
.reconstruction { border-left: 4px solid #777; padding: .3rem .6rem; background: #f4f4f4; }
code, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 8.3pt;
              overflow-wrap: anywhere; }
table { border-collapse: collapse; margin: .35rem 0 .8rem; font-size: 8.4pt; max-width: 100%; }
th, td { border: 1px solid #aaa; padding: 2px 5px; vertical-align: top; text-align: left; }
th { background: #e9e9e9; font-weight: bold; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr { break-inside: avoid; }
thead { display: table-header-group; }
table.kv { width: 100%; }
table.kv th { width: 11rem; }
table.verdicts { width: 100%; border-bottom: 3px solid #332288; margin-bottom: .4rem; }
.verdict { font-weight: bold; white-space: nowrap; padding: 0 .35em; border: 1px solid currentColor;
           border-radius: 3px; }
.holds { color: #0b5d1e; background: #e3f3e6; }
.fails { color: #8d0b0b; background: #fbe2e2; }
.inconclusive { color: #6a4b00; background: #fff2cc; }
.aside td { color: #333; font-style: italic; }
figure { margin: .4rem 0 .8rem; break-inside: avoid; }
figure img { display: block; max-width: 100%; height: auto; }
figcaption { font-size: 8.5pt; color: #222; margin-top: .2rem; }
.findings { font-size: 8.6pt; margin: .1rem 0; padding-left: 1.2rem; }
.findings li { margin: .05rem 0; }
table.verdicts { font-size: 8.2pt; }
.fit { font-size: 8.6pt; margin: .1rem 0 .2rem; }
.family { break-inside: avoid; }
details { margin: .3rem 0 .6rem; }
summary { cursor: pointer; font-weight: bold; font-size: 9.3pt; }
nav.toc { font-size: 8.8pt; }
nav.toc ol { margin: .1rem 0 .3rem; padding-left: 1.1rem; }
nav.toc ol ol { font-size: 8.3pt; padding-left: .9rem; }
nav.toc a { color: #1a3f7a; text-decoration: none; }
@media screen and (min-width: 64rem) {
  body { margin-left: 17rem; max-width: 60rem; }
  nav.toc { position: fixed; top: 0; left: 0; bottom: 0; width: 15.5rem; overflow-y: auto; padding: .6rem .8rem;
            background: #f6f6f6; border-right: 1px solid #ccc; box-sizing: border-box; }
}
@media print {
  body { max-width: none; margin: 0; padding: 0; font-size: 9.3pt; }
  a { color: inherit; text-decoration: none; }
  nav.toc { break-before: page; }
  nav.toc li { break-inside: avoid; }
  /* the run tables: a fixed layout (no pass over every cell for the columns' widths), each column as
     wide as its widest number (sci 1.234e-05, n 1001, steps 1234567, p -1.23, wall 123.45), so that a 3D
     table fits the A4 text width; the points and the regions wrap */
  table.runs { table-layout: fixed; width: 100%; font-size: 7.4pt; }
  table.runs th, table.runs td { padding: 2px 3px; }
  table.runs th { white-space: normal; }
  table.runs col.n { width: 3.4em; } table.runs col.sci { width: 6.6em; } table.runs col.steps { width: 5.2em; }
  table.runs col.p { width: 4.0em; } table.runs col.wall { width: 4.8em; } table.runs col.at { width: 5.8em; }
  table.runs col.regions { width: 7.6em; }
  nav.toc a::after { content: leader(".") target-counter(attr(href), page); }
  summary { font-weight: bold; }
}
"""

PAGE = Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>$title</title>
<style>$css</style>
</head>
<body>
$body
</body>
</html>
""")


def page(title: str, body: str) -> str:
    """The whole document: ``title`` is plain text (escaped here), ``body`` is ready HTML."""
    return PAGE.substitute(title=escape(title), css=CSS, body=body)


# ----------------------------------------------------------------------------------------------
# building blocks: text arguments are escaped here; table cells and captions passed in are HTML


def sci(value, digits: int = 3) -> str:
    """A number as '1.234e-05', 'n/a' for None or non-finite."""
    if value is None:
        return "n/a"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return escape(str(value))
    return "n/a" if not np.isfinite(v) else f"{v:.{digits}e}"


def order_cell(value) -> str:
    """A pairwise order as '2.00', empty when undefined."""
    return "" if value is None or not np.isfinite(value) else f"{value:.2f}"


def verdict_badge(v: str, claim: str | None = None, deciding: bool = True) -> str:
    """A verdict badge; ``claim`` adds data-claim/data-deciding attributes (for tests and gates)."""
    mark = {"holds": "✓", "fails": "✗", "inconclusive": "?"}.get(v, "")
    data = (f' data-claim="{escape(claim)}" data-deciding="{str(deciding).lower()}" data-verdict="{escape(v)}"'
            if claim else "")
    return f'<span class="verdict {escape(v)}"{data}>{mark} {escape(v)}</span>'


def figure(pic, alt: str, caption: str, empty: str = "nothing to plot (no stored values)") -> str:
    """A ``figures.Picture`` (or a ``figure_pool`` placeholder) as a data-URI <figure> at its own width (so its text prints at the size
    it was drawn, never wider than the page; ``caption`` is HTML), or a note saying why there is none.
    A placeholder's element is written when its figure is done (``figure_pool.Pending.later``)."""
    later = getattr(pic, "later", None)
    if later is not None:
        return later(lambda done: figure(done, alt, caption, empty))
    if pic is None:
        return f'<p class="note">{escape(alt)}: {escape(empty)}.</p>'
    return (f'<figure><img src="{pic.data_uri()}" alt="{escape(alt)}" style="width:{pic.width_in:.2f}in" '
            f'data-text-pt="{pic.text_attr()}">'
            f"<figcaption>{caption}</figcaption></figure>")


def details(summary: str, body: str, open_: bool = False) -> str:
    """Long evidence folded in the HTML (no script: the browser's own <details>); ``summary`` is HTML.
    A PDF prints it whole."""
    return f"<details{' open' if open_ else ''}><summary>{summary}</summary>{body}</details>"


def table(head: Sequence[str], rows: Iterable[Sequence[str]], num: Sequence[bool] | None = None,
          cls: str = "", cols: Sequence[str] | None = None) -> str:
    """``head`` plain text (escaped); ``rows`` cells already HTML. ``cols``: one class per column
    (a <colgroup>), for a stylesheet that sizes the columns (``CSS``: the run tables in print)."""
    num = num or [False] * len(head)
    h = "".join(f'<th class="num">{escape(c)}</th>' if n else f"<th>{escape(c)}</th>" for c, n in zip(head, num))
    body = []
    for row in rows:
        body.append("<tr>" + "".join(f'<td class="num">{c}</td>' if n else f"<td>{c}</td>"
                                     for c, n in zip(row, num)) + "</tr>")
    group = "<colgroup>" + "".join(f'<col class="{escape(c)}">' for c in cols) + "</colgroup>" if cols else ""
    return f'<table class="{cls}">{group}<thead><tr>{h}</tr></thead><tbody>{"".join(body)}</tbody></table>'
