"""The study report: one self-contained HTML file (and a PDF of it) built from the results store.

Data flows one way: ``collect`` reads the study's records through its manifest (never running a
solver), each section of ``build.SECTIONS`` collects what it shows from them and renders it, and
``template`` wraps the sections in the page. Contents: what was run and its provenance; the
claims with their evidence and verdicts (``studies.claims``: every verdict computed from stored
numbers by a written rule); per case a convergence plot, tables and the profile/error plots of
the finest stored field; studies across options (raw vs normalised and κ, explicit vs
Crank–Nicolson, particle disorder, work–precision); failed and missing runs.

"""
from .collect import ReportError, StudyData, load_study

__all__ = ["ReportError", "StudyData", "build_report", "load_study"]


def build_report(*args, **kwargs):
    """``build.build_report`` (its arguments and what it writes are documented there), imported on
    the first call: it brings matplotlib, which the rest of the command line does not need."""
    from .build import build_report as build
    return build(*args, **kwargs)
