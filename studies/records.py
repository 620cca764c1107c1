"""The record of one run, built in one place for ``sphfdm run --json`` and the results store.

A record names its run (``case``, ``case_text`` = ``Problem.describe()``, ``case_tags``,
``method``, ``n``), its options, its resolution (``dx`` m, ``dt`` s, ``steps``, ``dofs``,
``wall_s`` s), its error norms (``norms.problem_norms``, K) and its ``status``/``reason``.
Two keys have one meaning wherever a record is read:

* ``requested_options``: as requested — the flags given to ``sphfdm run``, or a study run's
  options (the study drops those equal to the method's defaults);
* ``resolved_options``: as the method ran, its defaults filled in (``Solution.options``).

``options`` keeps the meaning it has always had in each output, which user scripts read: in the
store the requested options (the store key hashes them and run families are grouped by them), in
``sphfdm run --json`` the resolved ones (``options_as``).

``option_value`` reads one option's value through the method's declared default, so that no
study restates a default.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..core import registry
from ..core.case import CaseTags
from ..core.problem import Problem
from ..core.solution import Solution


def option_value(method: str, options: Mapping[str, Any], name: str, fallback: Any = None) -> Any:
    """The value of option ``name`` in a run of ``method``: as given in ``options`` (requested or
    resolved), else the default ``method`` declares, else ``fallback`` (an option the method does
    not declare or leaves to itself, or a method that is not registered)."""
    value = options.get(name)
    if value is None:
        declared = registry.methods().get(method)
        value = declared.defaults.get(name) if declared is not None else None
    return fallback if value is None else value


def base_record(case: Problem | str, method: str, n: int, requested: Mapping[str, Any]) -> dict:
    """The identifiers of a run. ``case`` is its Problem, or, for a case that did not load, the
    name or path it was asked by (then also its ``case_text``, and no ``case_tags``)."""
    if isinstance(case, str):
        ident = {"case": case, "case_text": case}
    else:
        ident = {"case": case.name, "case_text": case.describe(), "case_tags": CaseTags.of(case).as_record()}
    return {**ident, "method": method, "n": int(n), "options": dict(requested), "requested_options": dict(requested)}


def run_record(problem: Problem, method: str, n: int, requested: Mapping[str, Any], solution: Solution,
               norms: Mapping[str, Any], options_as: str = "requested") -> dict:
    """The record of a solved run: identifiers, both options, resolution, ``norms`` and the status
    ("ok", or "non-finite" when the solution has a non-finite value); ``options`` holds the
    requested options, or with ``options_as="resolved"`` the resolved ones (module doc)."""
    finite = bool(np.all(np.isfinite(solution.values)))
    resolved = dict(solution.options)
    record = base_record(problem, method, n, requested)
    if options_as == "resolved":
        record["options"] = resolved
    return {**record, "resolved_options": resolved,
            "dx": solution.dx, "dt": solution.dt, "steps": solution.steps, "dofs": solution.dofs,
            "wall_s": solution.wall_s, **norms, "status": "ok" if finite else "non-finite",
            "reason": None if finite else "the solution has non-finite values"}


def failed_record(case: Problem | str, method: str, n: int, requested: Mapping[str, Any], reason: str) -> dict:
    """The record of a run that raised or never returned (``reason``: one line)."""
    return {**base_record(case, method, n, requested), "status": "failed", "reason": reason}
