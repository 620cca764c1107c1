"""The builtin methods and cases by family, read from the registries: what a test parametrises over
when it means "every particle method" or "every eigen case", so that a new method or case is
tested the moment it registers. Plugins are left out (they are their distribution's to test)."""
from __future__ import annotations

from sphfdm.core import registry
from sphfdm.core.method import KINDS
from sphfdm.studies.suites import builtin_cases, builtin_methods


def methods_of(*kinds: str, moving_front: bool | None = None) -> list[str]:
    """The builtin methods of ``kinds`` (every kind if none); with ``moving_front``, only those
    that have (True) or lack (False) a moving-front strategy."""
    return [name for name in builtin_methods(*(kinds or KINDS))
            if moving_front is None or (registry.get_method(name).moving_front is not None) == moving_front]


def eigen_cases(dim: int | None = None) -> list[str]:
    """The separable eigenfunction cases (of ``dim``): the fixed-boundary builtin cases that are
    evidence for claim C1 on the box, as the paper suite selects them."""
    tags = {"fixed_boundary": True, "shape": "box"}
    if dim is not None:
        tags["dim"] = dim
    return [name for name in builtin_cases(**tags) if "C1" in registry.cases()[name].claims]


def curved_cases(smooth: bool) -> list[str]:
    """The builtin cases of claim C7 (curved walls): with a smooth solution, or with a declared
    lower order (a corner singularity)."""
    return [name for name, case in registry.cases().items()
            if case.origin == "builtin" and "C7" in case.claims and (case.expected_order is None) == smooth]


def phase_change_cases() -> dict:
    """The builtin moving-front (Stefan) cases: name -> a builder of a fresh Problem."""
    return {name: registry.cases()[name].problem for name in builtin_cases(phase_change=True)}


def steady_cases(dim: int | None = None) -> list[str]:
    """The builtin linear steady cases (``Problem.steady``, not ``Problem.nonlinear``), of ``dim``
    if given (the nonlinear ones are tested by tests/test_nonlinear_*.py)."""
    tags = {"steady": True, "nonlinear": ()} if dim is None else {"steady": True, "nonlinear": (), "dim": dim}
    return builtin_cases(**tags)


def nonlinear_cases(steady: bool | None = None) -> list[str]:
    """The builtin nonlinear cases (radiating walls, k(T), rho_c(T)), steady or transient if given."""
    return [c for c in builtin_cases(**({} if steady is None else {"steady": steady}))
            if registry.cases()[c].tags.nonlinear]


def case_fields(keep) -> list[tuple]:
    """(case, field name, Field) of every registered case's source and wall data (value, flux_in,
    h, T_inf) for which ``keep(field)`` is true: the installed plugins' cases too, since a plugin's
    fields go through the same evaluation."""
    out = []
    for name in registry.cases():
        problem = registry.get_case(name)
        fields = {"source": problem.source, **{f"{edge}.{attr}": getattr(cond, attr, None)
                                              for edge, cond in problem.boundaries.items()
                                              for attr in ("value", "flux_in", "h", "T_inf")}}
        out += [(name, key, f) for key, f in fields.items() if f is not None and keep(f)]
    return out
