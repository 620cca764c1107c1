"""The study report (studies/report/, studies/claims.py): verdicts from stored numbers by the
claims' rule objects, a self-contained and escaped HTML file, a PDF of it, and a browser rendering."""
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest

from sphfdm.studies.claims import CLAIMS, LOW_ORDER, SECOND_ORDER, LosesAccuracy, Metric, SecondOrder
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.orders import asymptotic_fit
from sphfdm.studies.report import ReportError, build_report
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import Study, build_study
from sphfdm.studies.sweep import run_study
from sphfdm.studies.tables import families
from helpers import QuietProgress, sine_slab_toml

ALL_CLAIMS = f"Claims {CLAIMS[0].id}–{CLAIMS[-1].id}"

EVIL = "<script>alert(1)</script>"
NOTE = "note with <b>markup</b> & an ampersand"
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class Collector(HTMLParser):
    """Tags, attributes, text and a check that every non-void element is closed in order."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.tags, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unexpected </{tag}> (open: {self.stack[-3:]})")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse(html_text: str) -> Collector:
    c = Collector()
    c.feed(html_text)
    c.close()
    return c


def verdicts(html_text: str) -> dict[tuple[str, bool], str]:
    """(claim, deciding) → verdict from the claims summary table's data attributes."""
    out = {}
    for tag, attrs in parse(html_text).tags:
        if "data-claim" in attrs:
            out[(attrs["data-claim"], attrs["data-deciding"] == "true")] = attrs["data-verdict"]
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A real tiny study: dirichlet-1d (sph-fdm normalised and raw, sph), a user case with a hostile
    name, robin-2d, and runs that fail; its report as HTML and PDF."""
    root = tmp_path_factory.mktemp("report")
    case = root / "evil.toml"
    case.write_text(sine_slab_toml(EVIL))
    parts = [build_study("tiny", ["dirichlet-1d"], ["sph-fdm", "sph"], [21, 41, 81, 161], []),
             build_study("tiny", ["dirichlet-1d"], ["sph-fdm"], [21, 41, 81, 161], [], {"normalize": [False]}),
             build_study("tiny", [str(case)], ["sph-fdm"], [21, 41], []),
             build_study("tiny", ["robin-2d"], ["sph-fdm"], [], [9, 17, 33]),
             build_study("tiny", ["robin-1d"], ["sph-fdm"], [4, 21], [])]  # n = 4 fails
    study = Study("tiny", tuple(r for p in parts for r in p.runs), (NOTE,))
    store = ResultStore(root / "store")
    keys = run_study(study, store, progress=QuietProgress())
    write_manifest(store, study, keys)
    paths = build_report(store.path, root / "out")
    html_path, pdf_path, claims_path = paths
    assert [c["claim"] for c in json.loads(claims_path.read_text())] == [c.id for c in CLAIMS]
    return {"root": root, "store": store, "keys": keys, "study": study, "html": html_path.read_text("utf-8"),
            "html_path": html_path, "pdf_path": pdf_path}


def test_writes_html_and_pdf_named_after_the_study(tiny):
    assert tiny["html_path"].name == "tiny.html" and tiny["pdf_path"].name == "tiny.pdf"
    assert tiny["pdf_path"].read_bytes()[:5] == b"%PDF-"


def test_claims_table_has_verdicts_from_the_stored_numbers(tiny):
    v = verdicts(tiny["html"])
    assert {c for c, _ in v} == {c.id for c in CLAIMS}
    assert set(v.values()) <= {"holds", "fails", "inconclusive"}
    assert v[("C2", True)] == "holds"          # normalised sph-fdm on dirichlet-1d: second order
    assert v[("C2", False)] == "fails"         # raw Morris at kappa = 1.2: error floor, shown beside it
    assert v[("C1", True)] == "holds"          # truncated sph does not converge at second order
    assert v[("C4", True)] == "inconclusive" and v[("C5", True)] == "inconclusive"  # not run
    assert "not run: none of composite-1d" in tiny["html"]
    assert "raw Morris" in tiny["html"] and "error floor at" in tiny["html"]


def test_changing_a_stored_error_changes_the_verdict(tiny, tmp_path):
    """Rewrite the finest normalised dirichlet-1d record with a stalled error: C2 flips to fails."""
    shutil.copytree(tiny["store"].path, tmp_path / "store")
    store = ResultStore(tmp_path / "store")
    spec = next(s for s in tiny["study"].runs if s.case == "dirichlet-1d" and s.method == "sph-fdm"
                and not s.options and s.n == 161)
    coarser = next(s for s in tiny["study"].runs if s.case == "dirichlet-1d" and s.method == "sph-fdm"
                   and not s.options and s.n == 81)
    rec = store.get(tiny["keys"][spec])
    stalled = store.get(tiny["keys"][coarser])["linf"] * 1.01
    rec.update(linf=stalled, band_linf=stalled)
    store.put(rec)
    (html_path, _) = build_report(store.path, tmp_path / "out", ("html",))
    v = verdicts(html_path.read_text("utf-8"))
    assert v[("C2", True)] == "fails"
    assert "floor" in html_path.read_text("utf-8")


def test_html_parses_and_references_nothing_outside(tiny):
    html_text = tiny["html"]
    doc = parse(html_text)
    assert not doc.errors, doc.errors[:3]
    assert not doc.stack, f"unclosed elements: {doc.stack}"
    assert not re.search(r"(?i)\b(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", html_text.replace("xmlns", ""))
    assert "http://" not in html_text and "https://" not in html_text
    imgs = [a for t, a in doc.tags if t == "img"]
    assert len(imgs) >= 6
    for tag, attrs in doc.tags:
        assert tag not in ("script", "link", "iframe", "object", "embed")
        if "src" in attrs:
            assert attrs["src"].startswith(("data:image/png;base64,", "data:image/svg+xml;base64,")), attrs["src"][:40]
        if "href" in attrs:
            assert attrs["href"].startswith("#"), attrs["href"]
    for section in ("What was run", ALL_CLAIMS, "Cases", "Studies across options", "Failures",
                    "reconstructed", "Provenance"):
        assert section in html_text
    assert "n too small" in html_text  # the failed run and its reason


def test_text_from_records_and_case_files_is_escaped(tiny):
    html_text = tiny["html"]
    assert EVIL not in html_text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html_text
    assert "<b>markup</b>" not in html_text and "&lt;b&gt;markup&lt;/b&gt;" in html_text
    doc = parse(html_text)
    assert EVIL in "".join(doc.text)  # shown as text
    assert not any(t == "script" for t, _ in doc.tags)


def _outline_titles(outline) -> list[str]:
    out = []
    for item in outline:
        out += _outline_titles(item) if isinstance(item, list) else [item.title]
    return out


def test_pdf_has_pages_sections_page_numbers_and_images(tiny):
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(tiny["pdf_path"])
    pages = len(reader.pages)
    assert pages >= 6
    titles = _outline_titles(reader.outline)
    for wanted in ("Appendix E — What was run, and provenance", ALL_CLAIMS,
                   f"Appendix A — {ALL_CLAIMS}: evidence per family", "Cases", "dirichlet-1d", "robin-2d",
                   EVIL, "Appendix D — Studies across options", "Appendix F — Failures"):
        assert wanted in titles, (wanted, titles)
    first = reader.pages[0].extract_text()
    assert "reconstructed" in first and f"page 1 of {pages}" in first
    assert f"page {pages} of {pages}" in reader.pages[-1].extract_text()
    names = set()  # image XObjects referenced by the pages (not decoded: that is slow)
    for page in reader.pages:
        xobjects = page["/Resources"].get_object().get("/XObject", {})
        names |= {str(k) for k, v in xobjects.get_object().items() if v.get_object().get("/Subtype") == "/Image"}
    n_png = tiny["html"].count('<img src="data:image/png')
    assert len(names) >= n_png  # every PNG figure is in the PDF (an SVG one becomes vector drawing)
    box = reader.pages[0].mediabox
    assert abs(float(box.width) - 595.3) < 1 and abs(float(box.height) - 841.9) < 1  # A4


def _screenshot(html_path, tmp_path, height: int):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no chromium or chromium-browser on PATH")
    shot = tmp_path / f"shot{height}.png"
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
           f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", f"--window-size=1280,{height}",
           "--hide-scrollbars", html_path.resolve().as_uri()]
    try:
        subprocess.run(cmd, capture_output=True, timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("chromium did not finish in 90 s (a dialog, e.g. from unescaped script, blocks it)")
    assert shot.exists(), "chromium wrote no screenshot"
    from matplotlib.image import imread
    image = imread(shot)
    assert image.shape[0] == height and image.shape[1] == 1280
    return image[..., :3]


VERDICT_RULE = np.array([0x33, 0x22, 0x88]) / 255  # the verdict table's bottom border (template.CSS)


def test_browser_shows_the_verdict_table_without_scrolling(tiny, tmp_path):
    """At 1280 x 800 the first screen holds the title, the side contents and the whole verdict table
    (its bottom border, a colour used nowhere else, is on screen), with every verdict badge."""
    image = _screenshot(tiny["html_path"], tmp_path, 800)
    grey = image.mean(axis=2)
    assert grey.std() > 0.05 and (grey < 0.5).mean() > 0.01  # text, not a blank page
    rule = np.all(np.abs(image - VERDICT_RULE) < 0.06, axis=2)
    assert rule.sum(axis=1).max() > 400, "the verdict table's bottom edge is not on the first screen"
    bottom = int(np.nonzero(rule.sum(axis=1) > 400)[0].max())
    assert bottom < 800 - 2
    holds = np.all(np.abs(image - np.array([0xE3, 0xF3, 0xE6]) / 255) < 0.02, axis=2)  # a 'holds' badge
    assert holds[:bottom].sum() > 50
    sidebar = grey[:, :200]
    assert (sidebar < 0.6).mean() > 0.005  # the side contents are drawn


def test_bad_stores_studies_and_formats_are_one_line_errors(tiny, tmp_path):
    with pytest.raises(ReportError, match="no results store"):
        build_report(tmp_path / "nowhere", tmp_path / "out")
    ResultStore(tmp_path / "empty")
    with pytest.raises(ReportError, match="no valid records"):
        build_report(tmp_path / "empty", tmp_path / "out")
    with pytest.raises(ReportError, match="no study 'nope'") as err:
        build_report(tiny["store"].path, tmp_path / "out", study="nope")
    assert "\n" not in str(err.value)
    with pytest.raises(ReportError, match="format"):
        build_report(tiny["store"].path, tmp_path / "out", formats=("docx",))
    assert not (tmp_path / "out").exists()


def test_study_selection(tiny, tmp_path):
    # the fixture's report (no study given) took the only manifest: tiny.html
    (path, _) = build_report(tiny["store"].path, tmp_path, "html", study="all")  # every record
    assert path.name == "all.html" and "no manifest" in path.read_text("utf-8")


# the rules on synthetic fits ------------------------------------------------------------------

DX = 1.0 / (np.array([21, 41, 81, 161]) - 1)


def metric(errors, key="linf"):
    return Metric(key, asymptotic_fit(DX[: len(errors)], errors))


def test_second_order_rule():
    rule = SecondOrder()
    clean = metric(3 * DX ** 2)
    assert rule.decide(clean, metric(DX ** 2, "band_linf"))[0] == "holds"
    first = metric(DX ** 1.0, "band_linf")
    verdict, why = rule.decide(clean, first)
    assert verdict == "fails" and "upper bound" in why
    floor = metric(np.array([4e-3, 1e-3, 9.9e-4, 9.9e-4]))
    assert rule.decide(floor, clean)[0] == "fails"
    noisy = metric(DX ** 2 * np.array([1.0, 1.6, 0.7, 1.0]))  # wide CI around 2
    assert rule.decide(noisy, clean)[0] == "inconclusive"
    two = metric(DX[:2] ** 2)
    assert rule.decide(two, two)[0] == "inconclusive"  # CI undefined with two levels
    none = metric(np.array([np.nan] * 4))
    assert rule.decide(none, none)[0] == "inconclusive"


def test_loses_accuracy_rule():
    rule = LosesAccuracy()
    band = metric(DX ** 2, "band_linf")  # shown beside, not judged
    assert rule.decide(metric(DX ** 0.9), band)[0] == "holds"
    assert rule.decide(metric(np.array([1e-2, 1.1e-2, 1.2e-2, 1.3e-2])), band)[0] == "holds"  # diverging
    assert rule.decide(metric(DX ** 2), band)[0] == "fails"
    assert LOW_ORDER < SECOND_ORDER


def test_every_claim_is_a_spec_with_a_rule_object():
    for spec in CLAIMS:
        assert spec.cases, spec.id  # registered cases name it
        assert spec.rule.short(spec) and ", ".join(spec.cases) in spec.rule.text(spec)
    assert {type(s.rule).__name__ for s in CLAIMS} == {"LosesAccuracy", "SecondOrder", "MoreRobust"}
    assert next(s for s in CLAIMS if s.id == "C5").rule.secondary == "front_error"


def test_options_are_read_through_the_declared_defaults():
    """An option a record does not store takes its method's declared default (sph: normalize=False,
    where sph-fdm's is True); a method no longer installed gives the caller's fallback."""
    def family(method, resolved):
        (f,) = families([{"case": "dirichlet-1d", "method": method, "options": {}, "resolved_options": resolved,
                          "n": 21, "dx": 0.05, "linf": 1e-3, "band_linf": 1e-3, "status": "ok"}])
        return f

    assert family("sph", {"kappa": 1.5}).option("normalize") is False
    assert family("sph-fdm", {"kappa": 1.5}).option("normalize") is True
    assert family("sph-fdm", {"kappa": 1.5}).option("kappa") == 1.5
    gone = family("not-installed", {"kappa": 1.5})
    assert gone.option("normalize") is None and gone.option("jitter", 0.0) == 0.0 and gone.option("kappa") == 1.5


def test_the_report_shows_the_claims_it_is_given(tiny, tmp_path):
    given = tuple(s for s in CLAIMS if s.id in ("C2", "C3"))
    html_path, claims_path = build_report(tiny["store"].path, tmp_path / "out", "html", claims=given)
    html_text = html_path.read_text("utf-8")
    assert {c for c, _ in verdicts(html_text)} == {"C2", "C3"}
    assert '<a href="#claims">Claims C2–C3</a>' in html_text and ALL_CLAIMS not in html_text
    assert [c["claim"] for c in json.loads(claims_path.read_text())] == ["C2", "C3"]


def test_verdict_from_records_written_with_put(tmp_path):
    """Records written directly: the verdict follows the stored numbers and nothing else."""
    store = ResultStore(tmp_path / "store")
    text = "name=dirichlet-1d;synthetic"

    def put(n, linf, band):
        dx = 1.0 / (n - 1)
        return store.put({"case": "dirichlet-1d", "case_text": text, "method": "sph-fdm", "n": n,
                          "options": {}, "resolved_options": {"kappa": 1.2, "normalize": True},
                          "dx": dx, "dt": dx * dx, "steps": 10, "dofs": n, "wall_s": 0.01,
                          "linf": linf, "l2": linf, "l2_rel": linf, "band_linf": band, "status": "ok"})

    levels = [21, 41, 81, 161]
    for n in levels:
        put(n, 2.0 / (n - 1) ** 2, 1.0 / (n - 1) ** 2)
    (path, _) = build_report(store.path, tmp_path / "out", "html")
    assert verdicts(path.read_text("utf-8"))[("C2", True)] == "holds"
    put(161, 2.0 / 80 ** 2, 1.0 / 160 ** 2)  # the finest L∞ error stalls
    (path, _) = build_report(store.path, tmp_path / "out", "html")
    assert verdicts(path.read_text("utf-8"))[("C2", True)] == "fails"
    assert json.dumps("error floor")[1:-1] in path.read_text("utf-8")


def test_kappa_scheme_front_and_reference_sections_from_put_records(tmp_path):
    """κ sweep, CN vs explicit, a Stefan case with a front history, a case without exact errors."""
    from sphfdm.references.cases import interface, separable, stefan

    store = ResultStore(tmp_path / "store")
    levels = [21, 41, 81]

    def family(case_text, case, options, resolved, linf, band=None, front=None, field=None, dim=1):
        for n in levels:
            dx = 1.0 / (n - 1)
            e = None if linf is None else linf(dx)
            key = store.put({"case": case, "case_text": case_text, "method": "sph-fdm", "n": n,
                             "options": options, "resolved_options": resolved, "dx": dx, "dt": dx * dx,
                             "steps": n * n, "dofs": n ** dim, "wall_s": 1e-3 * n, "linf": e, "l2": e,
                             "l2_rel": e, "band_linf": None if band is None else band(dx),
                             "front_error": None if front is None else front(dx), "status": "ok"})
        if field is not None:
            store.save_field(key, *field(1.0 / (levels[-1] - 1)))

    robin = separable.robin_1d().describe()
    x = np.linspace(0, 1, levels[-1])[:, None]
    field_1d = lambda dx: (x, np.cos(x[:, 0]) + dx ** 2, np.cos(x[:, 0]), None)  # noqa: E731
    for kappa in (1.0, 1.5):
        for normalize in (True, False):
            err = (lambda dx: 2 * dx ** 2) if normalize else (lambda dx, k=kappa: 1e-3 * k + 0 * dx)
            family(robin, "robin-1d", {"kappa": kappa, "normalize": normalize},
                   {"kappa": kappa, "normalize": normalize, "scheme": "explicit"}, err, err, field=field_1d)
    family(robin, "robin-1d", {"kappa": 1.0, "normalize": True, "scheme": "cn"},
           {"kappa": 1.0, "normalize": True, "scheme": "cn"}, lambda dx: 3 * dx ** 2, lambda dx: 3 * dx ** 2)
    stefan = stefan.stefan_1d()
    t = np.linspace(0.01, 1.01, 50)
    family(stefan.describe(), "stefan-1d", {}, {"kappa": 1.2, "normalize": True, "scheme": "explicit"},
           lambda dx: dx ** 2, lambda dx: dx ** 2, front=lambda dx: 0.5 * dx ** 2,
           field=lambda dx: (np.linspace(0, 2, 81)[:, None], np.zeros(81), np.zeros(81) + dx,
                             {"front_t": t, "front_s": np.array([stefan.exact_front(v) for v in t]) + dx ** 2}))
    g = np.linspace(0, 1, levels[-1])
    xx, yy = np.meshgrid(g, g)
    nodes = np.column_stack([xx.ravel(), yy.ravel()])
    family(interface.composite_2d().describe(), "composite-2d", {}, {"kappa": 1.2, "normalize": True},
           None, field=lambda dx: (nodes, np.sin(nodes[:, 0]), None, None), dim=2)

    (path, _) = build_report(store.path, tmp_path / "out", "html")
    html_text = path.read_text("utf-8")
    v = verdicts(html_text)
    assert v[("C5", True)] == "holds"            # front and T errors both ∝ dx²
    assert v[("C3", True)] == "holds" and v[("C3", False)] == "fails"
    assert v[("C4", True)] == "inconclusive"     # composite-2d has no stored errors
    assert "fitted L∞ order with its 95 % CI" in html_text            # the κ figure
    assert "Front position s(t)" in html_text
    scheme = html_text.split('id="scheme"')[1].split('id="work"')[0]
    assert ">cn<" in scheme and ">explicit<" in scheme and "<img" in scheme
    assert parse(html_text).errors == []


def test_each_field_is_read_once_and_the_html_is_deterministic(tiny, tmp_path, monkeypatch):
    """The case sections and Appendix B share one collection: every stored field is read from the
    store once per report; the same store gives the same HTML, byte for byte, but for the time
    the report was built (Appendix E)."""
    reads = []
    load = ResultStore.load_field
    monkeypatch.setattr(ResultStore, "load_field", lambda self, key: reads.append(key) or load(self, key))
    (path, _) = build_report(tiny["store"].path, tmp_path, "html")
    assert reads and len(reads) == len(set(reads)), sorted(reads)
    built = re.compile(r"report built [0-9T:-]+")
    assert built.sub("", path.read_text("utf-8")) == built.sub("", tiny["html"])
