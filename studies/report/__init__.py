"""The study report: one self-contained HTML file (and a PDF of it) built from the results store.

Data flows one way: ``collect`` reads the study's records through its manifest (never running a
solver), each section of ``build.SECTIONS`` collects what it shows from them and renders it, and
``template`` wraps the sections in the page. Contents (docs/report.md): page 1, the
summary (verdicts, a figure of the fitted orders against the thresholds, the findings); one
section per claim (``studies.claims``: every verdict computed from stored numbers by a written
rule); one page or less per case; then the appendix: every family's evidence and every level,
curved domains, studies across options, what was run (option sets in compact form), provenance,
failed and missing runs.

"""
from .collect import ReportError, StudyData, load_study

__all__ = ["ReportError", "StudyData", "build_report", "load_study", "write_summary"]


def build_report(*args, **kwargs):
    """``build.build_report`` (its arguments and what it writes are documented there), imported on
    the first call: it brings matplotlib, which the rest of the command line does not need."""
    from .build import build_report as build
    return build(*args, **kwargs)


def write_summary(*args, **kwargs):
    """``build.write_summary`` (the one-page summary alone), imported on the first call, as ``build_report``."""
    from .build import write_summary as write
    return write(*args, **kwargs)
