"""Cases as objects: a named problem builder, what the case is evidence for, and its tags.

A ``Case`` keeps together what a study, the claims and the report need to know about a case:
how to build its ``Problem`` (which carries the exact solution, if any), which of the paper's
claims (C1-C6) it is evidence for, and why it is there. ``CaseTags`` are derived from the
problem itself (dimension, edge conditions, interface, contact, phase change, exact solution),
so no module has to parse a case's text or keep its own list of case names.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

from .problem import Problem, ProblemError

CLAIM_IDS = ("C1", "C2", "C3", "C4", "C5", "C6", "C7")


@dataclass(frozen=True)
class CaseTags:
    """What kind of case a problem is (derived, never typed by hand)."""

    dim: int
    conditions: frozenset[str]
    interface: bool
    contact: bool
    phase_change: bool
    exact: bool
    interface_x: float | None = None
    shape: str = "box"
    steady: bool = False
    nonlinear: tuple[str, ...] = ()

    @classmethod
    def of(cls, problem: Problem) -> "CaseTags":
        iface = problem.interface
        return cls(dim=problem.dim,
                   conditions=frozenset(problem.boundaries[e].kind for e in problem.edges),
                   interface=iface is not None, contact=iface is not None and iface.h_c is not None,
                   phase_change=problem.phase_change is not None, exact=problem.exact is not None,
                   interface_x=None if iface is None else float(iface.x), shape=problem.domain.shape,
                   steady=problem.steady, nonlinear=problem.nonlinear)

    @property
    def fixed_boundary(self) -> bool:
        """No interface and no moving front: the boundary conditions alone are tested."""
        return not (self.interface or self.phase_change)

    def as_record(self) -> dict:
        """The tags as plain JSON values (stored with every run record; ``shape`` only when the
        domain is not the box, ``steady`` only when true and ``nonlinear`` (what makes the problem
        nonlinear: radiation walls, k(T), rho_c(T)) only when not empty, so that the records of
        transient box cases keep their keys)."""
        tags = {"dim": self.dim, "conditions": sorted(self.conditions), "interface": self.interface,
                "contact": self.contact, "phase_change": self.phase_change, "exact": self.exact,
                "interface_x": self.interface_x}
        if self.shape != "box":
            tags["shape"] = self.shape
        if self.steady:
            tags["steady"] = True
        if self.nonlinear:
            tags["nonlinear"] = list(self.nonlinear)
        return tags


@dataclass(frozen=True, eq=False)
class Case:
    """A named case: ``build()`` returns its ``Problem`` (whose ``name`` must be ``name``);
    ``claims`` are the claim ids it is evidence for; ``purpose`` says why it is there;
    ``expected_order`` is the L-infinity order theory predicts when it is below 2 (a corner
    singularity), which the claims then test against instead of 2 (None: second order)."""

    name: str
    build: Callable[[], Problem]
    claims: tuple[str, ...] = ()
    purpose: str = ""
    expected_order: float | None = None
    origin: str = field(default="builtin", compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name and self.name.strip() == self.name):
            raise TypeError(f"case name must be a non-empty string, got {self.name!r}")
        unknown = sorted(set(self.claims) - set(CLAIM_IDS))
        if unknown:
            raise TypeError(f"case {self.name!r}: unknown claim ids {unknown} (known: {list(CLAIM_IDS)})")

    def problem(self) -> Problem:
        """A freshly built Problem of this case."""
        problem = self.build()
        if not isinstance(problem, Problem):
            raise ProblemError(f"case {self.name!r}: its builder returned {type(problem).__name__}, not a Problem")
        if problem.name != self.name:
            raise ProblemError(f"case {self.name!r}: its builder returned a problem named {problem.name!r}")
        return problem

    @cached_property
    def tags(self) -> CaseTags:
        return CaseTags.of(self.problem())
