"""The study report: one self-contained HTML file (and a PDF of it) built from the results store.

``build_report(store_dir, out_dir, formats, study)`` reads the study's records through its
manifest (``studies.manifest``), never runs a solver, and writes ``out_dir/<study>.html`` and
``.pdf``. Contents: what was run and its provenance; the claims C1–C5 with their evidence and
verdicts (``studies.claims``: every verdict computed from stored numbers by a written rule);
per case a convergence plot, tables and the profile/error plots of the finest stored field;
studies across options (raw vs normalised and κ, explicit vs Crank–Nicolson, work–precision);
failed and missing runs.

Every text that comes from a record, a manifest or a case file is escaped (``html.escape``).
Figures are PNG data URIs, the CSS is inline, nothing is fetched: the PDF is rendered by
WeasyPrint with a URL fetcher that only accepts ``data:`` URLs.
"""
from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

from ..core.files import atomic_write
from .claims import evaluate_claims
from .claims_json import study_claims
from .disorder import is_lattice_eq5
from .figures import StyleBook
from .report_data import ReportError, StudyData, disambiguate, load_study
from .report_sections import (
    case_order,
    case_section,
    claims_section,
    disorder_section,
    failures_section,
    header_section,
    kappa_section,
    scheme_section,
    work_section,
)
from .report_template import page
from .tables import Family, failures, families

FORMATS = ("html", "pdf")


def render_html(data: StudyData) -> str:
    """The whole report as one HTML string."""
    records = disambiguate(data.records)
    fams = families(records)
    bad = failures(records)
    book = StyleBook(fams)
    claims = evaluate_claims(fams)
    body = [header_section(data, records), claims_section(claims, fams), '<h2 id="cases">Cases</h2>']
    case_fams: dict[str, list[Family]] = defaultdict(list)
    for f in fams:
        if is_lattice_eq5(f):  # disordered runs and other Laplacians: the disorder section
            case_fams[f.case].append(f)
    case_bad: dict[str, list[dict]] = defaultdict(list)
    for r in bad:
        case_bad[r["case"]].append(r)
    for i, case in enumerate(case_order(list(case_fams) + list(case_bad)), 1):
        body.append(case_section(i, case, case_fams.get(case, []), case_bad.get(case, []), data, book))
    body += ['<h2 id="options">Studies across options</h2>', kappa_section(fams, book),
             scheme_section(fams, book), disorder_section(fams), work_section(fams, book), failures_section(data, bad)]
    return page(f"SPH-FDM verification report — {data.name}", "\n".join(body))


# ----------------------------------------------------------------------------------------------
# output


def _formats(formats) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = [f for f in formats.split(",")]
    out = tuple(dict.fromkeys(f.strip().lower() for f in formats if f.strip()))
    unknown = [f for f in out if f not in FORMATS]
    if unknown or not out:
        raise ReportError(f"unknown report format {unknown[0] if unknown else '(none)'!r} (formats: html, pdf)")
    return out


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "study"


def _data_only_fetcher():
    """A WeasyPrint URL fetcher that refuses everything but data: URLs (nothing is fetched)."""
    try:
        from weasyprint.urls import URLFetcher
        return URLFetcher(allowed_protocols={"data"})
    except (ImportError, TypeError):  # older WeasyPrint: function fetchers
        from weasyprint import default_url_fetcher

        def fetch(url, *args, **kwargs):
            if not url.startswith("data:"):
                raise ValueError(f"report fetches nothing: {url[:40]}")
            return default_url_fetcher(url, *args, **kwargs)
        return fetch


def html_to_pdf(html_text: str) -> bytes:
    try:
        import weasyprint
    except (ImportError, OSError) as err:
        raise ReportError("PDF output needs WeasyPrint (pip install weasyprint) and Debian's libpango-1.0-0 "
                          f"libpangoft2-1.0-0 libharfbuzz-subset0: {str(err).splitlines()[0]}") from None
    return weasyprint.HTML(string=html_text, url_fetcher=_data_only_fetcher()).write_pdf()


def build_report(store_dir: Path, out_dir: Path = Path("reports"), formats=("html", "pdf"),
                 study: str | None = None) -> list[Path]:
    """Write ``out_dir/<study>.html`` and/or ``.pdf``, and ``<study>.claims.json`` (the claims as
    data, ``studies.claims_json``), from the store; returns the paths written.

    ``study``: a manifest name; default "paper" if stored, else the only or most recent
    manifest, else every record ("all"). Raises ReportError (one line) on a missing or empty
    store, an unknown study or format, or a PDF renderer that cannot load.
    """
    fmts = _formats(formats)
    data = load_study(Path(store_dir), study)
    html_text = render_html(data)
    pdf = html_to_pdf(html_text) if "pdf" in fmts else None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = _safe_name(data.name)
    written = []
    if "html" in fmts:
        path = out_dir / f"{stem}.html"
        atomic_write(path, lambda fh: fh.write(html_text.encode("utf-8")))
        written.append(path)
    if pdf is not None:
        path = out_dir / f"{stem}.pdf"
        atomic_write(path, lambda fh: fh.write(pdf))
        written.append(path)
    path = out_dir / f"{stem}.claims.json"
    text = json.dumps(study_claims(data), indent=1, allow_nan=False) + "\n"
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
    written.append(path)
    return written
