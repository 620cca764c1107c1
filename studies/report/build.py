"""Build the report: collect the study from the store, render its sections into the page
template, and write ``<study>.html``, ``.pdf`` and ``<study>.claims.json``.

The sections are ``SECTIONS`` in order: the main part (the summary, one section per claim, the
extensions (nonlinear cases, when the study has them), one per case), then the appendix
(``APPENDIX``, every section titled "Appendix …"); the table of contents
is their list. ``write_summary`` writes the summary alone. The PDF is rendered by WeasyPrint with a
URL fetcher that only accepts ``data:`` URLs (figures are SVG or PNG data URIs, the CSS is inline,
nothing is fetched). docs/report.md describes the structure.
"""
from __future__ import annotations

import re
from pathlib import Path

from ...core.files import OutputError, atomic_write
from ..claims import CLAIMS, ClaimSpec
from .. import strict_json
from ..claims_json import claim_objects
from .cases import CasesSection, LevelsSection
from .collect import ReportError, StudyData, load_study
from .domains import DomainsSection
from .extensions import ExtensionsSection
from .figure_pool import WORKERS, rendering
from .options import OptionsSection
from .runs import FailuresSection, RunSection
from .sections import Section, StudyView, study_view, toc
from .summary import SummarySection
from .template import page
from .verdicts import ClaimsSection, EvidenceSection

FORMATS = ("html", "pdf")
MAIN: tuple[Section, ...] = (SummarySection(), ClaimsSection(), ExtensionsSection(), CasesSection())
APPENDIX: tuple[Section, ...] = (EvidenceSection(), LevelsSection(), DomainsSection(), OptionsSection(), RunSection(),
                                 FailuresSection())
SECTIONS: tuple[Section, ...] = MAIN + APPENDIX


def render_html(view: StudyView, sections: tuple[Section, ...] = SECTIONS, workers: int = WORKERS) -> str:
    """The whole report as one HTML string: the first section (the summary), the table of
    contents, the other sections; with one section (the summary alone) no contents. Its figures
    are encoded by ``workers`` processes while the sections are written (``figure_pool``; 0: serial)."""
    shown = [s for s in sections if s.shown(view)]
    with rendering(workers) as figures:
        body = [shown[0].html(view), *([toc(shown, view)] if len(shown) > 1 else []),
                *(s.html(view) for s in shown[1:])]
        return figures.resolve(page(f"SPH-FDM verification report — {view.data.name}", "\n".join(body)))


def report_formats(formats) -> tuple[str, ...]:
    """The formats asked for ("html,pdf" or a sequence), checked: a ReportError on an unknown one."""
    if isinstance(formats, str):
        formats = [f for f in formats.split(",")]
    out = tuple(dict.fromkeys(f.strip().lower() for f in formats if f.strip()))
    unknown = [f for f in out if f not in FORMATS]
    if unknown or not out:
        raise ReportError(f"unknown report format {unknown[0] if unknown else '(none)'!r} (formats: html, pdf)")
    return out


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "study"


def report_paths(out_dir: Path, study: str, formats: tuple[str, ...]) -> dict[str, Path]:
    """The files the report of ``study`` writes into ``out_dir`` by kind: each format asked for,
    then "claims.json"."""
    stem = _safe_name(study)
    return {kind: Path(out_dir) / f"{stem}.{kind}" for kind in (*(f for f in FORMATS if f in formats), "claims.json")}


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


def check_renderer(formats: tuple[str, ...]):
    """WeasyPrint when "pdf" is among ``formats`` (else None); a ReportError when it cannot load,
    so that a long command can refuse before its work."""
    if "pdf" not in formats:
        return None
    try:
        import weasyprint
    except (ImportError, OSError) as err:
        raise ReportError("PDF output needs WeasyPrint (pip install weasyprint) and Debian's libpango-1.0-0 "
                          f"libpangoft2-1.0-0 libharfbuzz-subset0: {str(err).splitlines()[0]}") from None
    return weasyprint


def html_to_pdf(html_text: str) -> bytes:
    weasyprint = check_renderer(("pdf",))
    return weasyprint.HTML(string=html_text, url_fetcher=_data_only_fetcher()).write_pdf()


def build_report(store_dir: Path, out_dir: Path = Path("reports"), formats=("html", "pdf"),
                 study: str | None = None, claims: tuple[ClaimSpec, ...] = CLAIMS) -> list[Path]:
    """Write ``out_dir/<study>.html`` and/or ``.pdf``, and ``<study>.claims.json`` (the claims as
    data, ``studies.claims_json``), from the store; returns the paths written.

    ``study``: a manifest name; default "paper" if stored, else the only or most recent
    manifest, else every record ("all"). ``claims``: the claims judged and shown. Raises
    ReportError (one line) on a missing or empty store, an unknown study or format, or a PDF
    renderer that cannot load.
    """
    fmts = report_formats(formats)
    data: StudyData = load_study(Path(store_dir), study)
    view = study_view(data, claims)
    html_text = render_html(view)
    contents = {"html": html_text.encode("utf-8"), "pdf": html_to_pdf(html_text) if "pdf" in fmts else None,
                "claims.json": (strict_json.dumps(claim_objects(view.claims), indent=1) + "\n").encode("utf-8")}
    return _write(Path(out_dir), report_paths(Path(out_dir), data.name, fmts), contents)


def _write(out_dir: Path, paths: dict[str, Path], contents: dict[str, bytes | None]) -> list[Path]:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{out_dir}: cannot create the report directory: {err.strerror or err}") from None
    for kind, path in paths.items():
        atomic_write(path, lambda fh, kind=kind: fh.write(contents[kind]))
    return list(paths.values())


def summary_paths(out_dir: Path, study: str, formats: tuple[str, ...]) -> dict[str, Path]:
    """The files ``write_summary`` writes: ``<study>.summary.html`` and/or ``.pdf``."""
    stem = _safe_name(study)
    return {kind: Path(out_dir) / f"{stem}.summary.{kind}" for kind in FORMATS if kind in formats}


def write_summary(store_dir: Path, out_dir: Path = Path("reports"), formats=("html", "pdf"),
                  study: str | None = None, claims: tuple[ClaimSpec, ...] = CLAIMS,
                  report_href: str | None = None) -> list[Path]:
    """Write the one-page summary alone (``sphfdm report --summary``): ``out_dir/<study>.summary.html``
    and/or ``.pdf``, for a pull-request comment or an e-mail; returns the paths written. Its links
    to claims and sections point into the full report at ``report_href`` (default
    ``<study>.html``, beside it; give a URL when the report is published elsewhere). Errors as
    ``build_report``."""
    fmts = report_formats(formats)
    data: StudyData = load_study(Path(store_dir), study)
    href = report_href if report_href is not None else f"{_safe_name(data.name)}.html"
    html_text = render_html(study_view(data, claims, href), MAIN[:1])
    contents = {"html": html_text.encode("utf-8"), "pdf": html_to_pdf(html_text) if "pdf" in fmts else None}
    return _write(Path(out_dir), summary_paths(Path(out_dir), data.name, fmts), contents)
