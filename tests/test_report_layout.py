"""The report's layout (docs/report.md): the summary first, one section per claim and per case,
the appendix after; anchors, <details> with summaries, no script, figures that fit the page with
readable text, the summary alone, gate links into the report, and option sets in compact form.

The layout is measured on a synthetic store shaped like part of the paper study (tests/report_store.py:
several claims, 1D/2D/3D families, a κ sweep, time schemes, the disorder grid, a curved domain and a
moving front); ``SPHFDM_PAPER_REPORT`` (the path of a built ``paper.pdf``, with ``paper.html`` beside
it) also checks the real paper report's page count and size.
"""
import base64
import itertools
import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from sphfdm.studies.claims import CLAIMS
from sphfdm.studies.gate import Check
from sphfdm.studies.gate_markdown import format_markdown, gate_anchor
from sphfdm.studies import cli
from sphfdm.studies.report import build_report, write_summary
from sphfdm.studies.report.anchors import case_anchor, family_anchor
from sphfdm.studies.report.compact import compact, expand
from sphfdm.studies.suites import DISORDER_GRID, SUITES, Study
from sphfdm.studies.tables import families
from report_store import synthetic_store

CASES = ("robin-1d", "neumann-2d", "robin-2d", "dirichlet-3d", "stefan-1d", "disk-dirichlet-2d", "mms-kt-1d")
MAIN_PAGES = 40
HTML_LIMIT = 5 * 1024 * 1024


def _ident(o: dict) -> str:
    return json.dumps(o, sort_keys=True)


# option sets in compact form ------------------------------------------------------------------

def test_every_case_of_the_paper_suite_round_trips():
    """For every case of the paper study: the expanded compact text is exactly its stored option sets."""
    by_case: dict[str, list[dict]] = {}
    for run in SUITES["paper"]().runs:
        by_case.setdefault(run.case, []).append(run.options_dict)
    for case, sets in by_case.items():
        lines = compact(sets)
        assert sorted(map(_ident, expand(lines))) == sorted({_ident(s) for s in sets}), case
        assert len(lines) <= 3, (case, lines)  # a product, not the expanded list
    grid = compact(by_case["robin-2d"])
    assert "jitter ∈ {0.05, 0.1, 0.2, 0.3}: kappa ∈ {default, 2.0} × laplacian ∈ {default, eq4, fatehi} × " \
           "seed ∈ {default, 1, 2}" in grid, grid  # the disorder grid (defaults are not stored)


def test_an_irregular_grid_keeps_its_exceptions():
    full = [dict(zip(DISORDER_GRID, c)) for c in itertools.product(*DISORDER_GRID.values())]
    gone = {"jitter": 0.3, "kappa": 2.0, "laplacian": "eq4", "seed": 2}
    sparse = [o for o in full if o != gone]
    lines = compact(sparse)
    assert len(lines) == 1 and lines[0].endswith("; except (jitter=0.3, kappa=2.0, laplacian=eq4, seed=2)")
    assert sorted(map(_ident, expand(lines))) == sorted(map(_ident, sparse))
    # half of a product missing: split on an option instead, still exact
    ragged = [o for o in full if not (o["laplacian"] == "eq4" and o["jitter"] >= 0.2)] + [{"jitter": 0.0, "seed": 0}]
    lines = compact(ragged)
    assert sorted(map(_ident, expand(lines))) == sorted(map(_ident, ragged))
    assert any(line.startswith("jitter = 0.0") for line in lines), lines
    assert compact([{}]) == ["defaults"] and expand(["defaults"]) == [{}]
    assert expand(compact([{"normalize": False}, {"normalize": True}])) == [{"normalize": False}, {"normalize": True}]


# the layout on a representative store ---------------------------------------------------------

class Tags(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags, self.ids, self.details, self.last = [], set(), [], None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append((tag, attrs))
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if self.last == "details":
            self.details.append(tag)  # the first child of every <details>
        self.last = tag


def _kept(options: dict) -> bool:
    """The disorder grid thinned (one jitter, two seeds, both κ and every Laplacian), to keep the test short."""
    return "jitter" not in options or (options["jitter"] == 0.3 and options.get("seed", 0) <= 1)


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    root = tmp_path_factory.mktemp("layout")
    runs = tuple(r for r in SUITES["paper"]().runs if r.case in CASES and _kept(r.options_dict))
    store = synthetic_store(root / "store", Study("paper", runs), field_cap=33)
    html_path, pdf_path, _ = build_report(store.path, root / "out")
    summary = write_summary(store.path, root / "out")
    html_text = html_path.read_text("utf-8")
    doc = Tags()
    doc.feed(html_text)
    return {"store": store, "html": html_text, "html_path": html_path, "pdf": pdf_path, "doc": doc,
            "summary": summary, "root": root}


def _outline(reader, items=None, depth=0, out=None):
    out = [] if out is None else out
    for item in reader.outline if items is None else items:
        if isinstance(item, list):
            _outline(reader, item, depth + 1, out)
        else:
            out.append((depth, item.title, reader.get_destination_page_number(item) + 1))
    return out


def main_pages(pdf_path: Path) -> tuple[int, list[tuple[int, str, int]], int]:
    """(pages before the appendix, the bookmarks, all pages), from the PDF's bookmarks."""
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(pdf_path)
    marks = _outline(reader)
    appendix = min(page for _, title, page in marks if title.startswith("Appendix"))
    return appendix - 1, marks, len(reader.pages)


def test_anchors_for_every_claim_case_and_family(layout):
    ids = layout["doc"].ids
    assert {c.id for c in CLAIMS} <= ids and {"summary", "claims", "cases", "evidence", "levels", "failures"} <= ids
    fams = families(layout["store"].walk()[0])
    for case in CASES:
        assert case_anchor(case) in ids, case
    lattice = [f for f in fams if not f.options.get("jitter") and f.options.get("laplacian", "eq5") == "eq5"]
    missing = [f.label for f in lattice if family_anchor(f.case, f.method, f.options) not in ids]
    assert not missing, missing[:5]
    hrefs = [a["href"][1:] for t, a in layout["doc"].tags if t == "a" and a.get("href", "").startswith("#")]
    assert set(hrefs) <= ids, sorted(set(hrefs) - ids)[:5]  # every internal link lands


def test_the_extensions_judge_every_nonlinear_family(layout):
    """The paper suite's nonlinear cases (no claim) are in the extensions section, one table row
    per family, each with the verdict of C2's rule."""
    nonlinear = [f for f in families(layout["store"].walk()[0]) if f.nonlinear]
    section = layout["html"].split('id="extensions"')[1].split('id="cases"')[0]
    assert nonlinear and section.count("<tr>") - 1 == len(nonlinear)
    assert all(f'href="#{case_anchor(c)}"' in section for c in {f.case for f in nonlinear})
    assert section.count('class="verdict ') == len(nonlinear)


def test_no_script_and_every_details_has_a_summary(layout):
    doc = layout["doc"]
    assert not any(t == "script" for t, _ in doc.tags) and "<script" not in layout["html"].lower()
    n_details = sum(t == "details" for t, _ in doc.tags)
    assert n_details >= len(CASES) and doc.details == ["summary"] * n_details
    assert not any(k.startswith("on") for _, a in doc.tags for k in a)  # no inline handlers either


def test_the_order_is_summary_claims_cases_appendix(layout):
    html_text = layout["html"]
    at = [html_text.index(f'id="{a}"') for a in ("summary", "claims", "C1", "C7", "extensions", "cases", "evidence",
                                                 "levels", "run", "failures")]
    assert at == sorted(at)
    assert html_text.index('class="verdicts"') < html_text.index('<nav class="toc"')  # the table before the contents


def test_figures_fit_the_page_with_readable_text(layout):
    doc = layout["doc"]
    imgs = [a for t, a in doc.tags if t == "img"]
    assert imgs
    for a in imgs:
        width = float(re.fullmatch(r"width:([0-9.]+)in", a["style"]).group(1))
        assert width <= 7.05, (a["alt"], width)  # A4 between the margins is 7.17 in: printed at ≥ 100 %
        assert float(a["data-text-pt"]) >= 7.0, (a["alt"], a["data-text-pt"])  # the smallest text, in pt
        mime, data = a["src"][5:].split(";base64,")
        raw = base64.b64decode(data)
        if mime == "image/svg+xml":
            sizes = [float(s) for s in re.findall(r"font(?:-size)?:\s*([0-9.]+)px", raw.decode("utf-8"))]
            assert sizes and min(sizes) >= 7.0, (a["alt"], min(sizes or [0]))
        else:
            assert mime == "image/png"
            pixels = int.from_bytes(raw[16:20], "big")  # the IHDR width
            assert abs(pixels / width - 110) < 2, (a["alt"], pixels / width)  # drawn at the stated width, 110 dpi


def test_pdf_main_part_summary_page_and_bookmarks(layout):
    main, marks, pages = main_pages(layout["pdf"])
    print(f"representative store: main part {main} pages of {pages}; HTML {len(layout['html']) / 1e6:.2f} MB")
    assert main <= MAIN_PAGES
    titles = [t for _, t, _ in marks]
    assert "Claims C1–C7" in titles and "Cases" in titles and all(c in titles for c in CASES)
    assert any(t.startswith("C1") for t in titles) or "C1" in "".join(titles)
    starts = [page for _, t, page in marks if t in CASES and page <= main]
    assert len(starts) == len(CASES) and all(b - a <= 1 for a, b in zip(starts, starts[1:])), starts
    assert main - starts[-1] <= 1  # a case takes a page or less (they flow: a new page only when one is full)
    import pypdf
    first = pypdf.PdfReader(layout["pdf"]).pages[0].extract_text()
    assert "deciding evidence" in first and all(c.id in first for c in CLAIMS)  # the verdict table on page 1
    assert "page 1 of" in first
    assert len(layout["html"].encode("utf-8")) < HTML_LIMIT


def test_the_summary_alone(layout):
    html_path, pdf_path = layout["summary"]
    assert html_path.name == "paper.summary.html" and pdf_path.name == "paper.summary.pdf"
    text = html_path.read_text("utf-8")
    assert 'class="verdicts"' in text and '<nav class="toc"' not in text and "<script" not in text
    assert 'href="paper.html#C1"' in text and 'id="case-' not in text
    pypdf = pytest.importorskip("pypdf")
    assert len(pypdf.PdfReader(pdf_path).pages) == 1
    (url_html,) = write_summary(layout["store"].path, layout["root"] / "other", "html",
                                report_href="https://ci.example/r/paper.html")
    assert 'href="https://ci.example/r/paper.html#C2"' in url_html.read_text("utf-8")


def test_the_summary_from_the_command_line(layout, capsys):
    """``sphfdm report --summary [--report-url]`` writes the summary alone; --report-url without
    --summary (and gate --report-url without --format markdown) is bad usage, exit 2."""
    out = layout["root"] / "cli"
    assert cli.main(["report", "--store", str(layout["store"].path), "--out", str(out), "--summary",
                     "--format", "html", "--report-url", "https://ci.example/paper.html"]) == 0
    assert capsys.readouterr().out.strip() == str(out / "paper.summary.html")
    assert 'href="https://ci.example/paper.html#C1"' in (out / "paper.summary.html").read_text("utf-8")
    for argv in (["report", "--store", str(layout["store"].path), "--out", str(out), "--report-url", "x"],
                 ["gate", "--store", str(layout["store"].path), "--report-url", "x"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("sphfdm: error: --report-url goes with") and err.count("\n") == 1


def test_gate_markdown_links_to_the_report_anchors(layout):
    fams = families(layout["store"].walk()[0])
    picked = [f for f in fams if f.case in ("robin-1d", "neumann-2d") and f.method == "sph-fdm"
              and not f.options.get("jitter")][:4]
    names = [f"{f.case}/{f.method}" + (f"[{','.join(f'{k}={v}' for k, v in sorted(f.options.items()))}]"
                                       if f.options else "") for f in picked]
    checks = [Check(name, "order", ">= 1.8", 2.0, 0.2, i % 2 == 0, "detail") for i, name in enumerate(names)]
    url = "https://ci.example/paper.html"
    text = format_markdown(checks, report_url=url)
    links = re.findall(re.escape(url) + r"#([A-Za-z0-9._-]+)\)", text)
    assert len(links) >= len(checks) and set(links) <= layout["doc"].ids, set(links) - layout["doc"].ids
    assert {gate_anchor(n) for n in names} == {family_anchor(f.case, f.method, f.options) for f in picked}
    assert url not in format_markdown(checks)  # no link without --report-url


# the real paper report, when the lead has built it ----------------------------------------------

@pytest.mark.skipif(not os.environ.get("SPHFDM_PAPER_REPORT"), reason="set SPHFDM_PAPER_REPORT to a built paper.pdf")
def test_the_paper_report_main_part_and_size():
    pdf = Path(os.environ["SPHFDM_PAPER_REPORT"])
    main, _, pages = main_pages(pdf)
    html_size = pdf.with_suffix(".html").stat().st_size
    print(f"paper report: main part {main} pages of {pages}; HTML {html_size / 1e6:.2f} MB")
    assert main <= MAIN_PAGES and html_size < HTML_LIMIT


def _run_tables_page(html_text: str) -> tuple[str, int]:
    """One family table of every distinct header in ``html_text``, on a page of the report's own
    stylesheet, and how many distinct headers there are."""
    from sphfdm.studies.report.template import page
    picked = {}
    for m in re.finditer(r'<table class="runs">.*?</table>', html_text, re.S):
        picked.setdefault(re.search(r"<thead>.*?</thead>", m.group(0), re.S).group(0), m.group(0))
    return page("run tables", "".join(picked.values())), len(picked)


def test_run_tables_fit_the_pdf_page(layout):
    """Every family table of Appendix B (1D, 1D with a front, 2D and 3D with the largest-error point and the
    regions) lays out within the A4 text width, and no cell's text runs past its cell: their columns are
    sized for the widest stored number in print (``table.runs``, a fixed layout). Tolerance 0.5 px."""
    weasyprint = pytest.importorskip("weasyprint")
    from weasyprint.formatting_structure import boxes
    text, kinds = _run_tables_page(layout["html"])
    assert kinds >= 5, kinds  # 1D, 1D with a front, 2D and 3D with the regions, a curved domain (no regions)
    doc = weasyprint.HTML(string=text).render()
    widest, cells = 0.0, 0
    for pg in doc.pages:
        root = pg._page_box.children[0]           # the <html> box: its width is the page's text width
        right = root.content_box_x() + root.width
        for box in pg._page_box.descendants():
            if isinstance(box, boxes.TableBox):
                widest = max(widest, box.position_x + box.margin_width())
                assert box.position_x + box.margin_width() <= right + 0.5, (box.position_x + box.margin_width(), right)
            if isinstance(box, boxes.TableCellBox):
                cells += 1
                edge = box.content_box_x() + box.width
                for inner in box.descendants():
                    if isinstance(inner, boxes.TextBox):
                        assert inner.position_x + inner.width <= edge + 0.5, (inner.text, inner.position_x + inner.width, edge)
    assert cells > 100, cells
