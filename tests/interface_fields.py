"""Exact piecewise-linear steady states across an interface x = a, shared by the interface tests
of the references (tests/test_fem_interface.py, tests/test_fvm_interface.py)."""
from __future__ import annotations

import dataclasses

import numpy as np

from sphfdm.core.problem import Dirichlet, Field, Interface, Material, Neumann, Problem


@dataclasses.dataclass(frozen=True)
class PiecewiseLinear:
    """T⁻ = A + B1 x + C y (x < a, k1), T⁺ = T⁻(a) + J + B2 (x - a) + C y (x > a, k2) with
    k1 B1 = k2 B2 and the contact jump J = T⁺(a) - T⁻(a) = k1 B1 / h_c (0 for perfect contact):
    harmonic on each side, flux-continuous, and -k1 T'(a-) = h_c (T⁻ - T⁺).

    ``problem(dim)`` is the steady state as a ``Problem`` on the unit interval / square
    (Dirichlet x-walls; in 2D Neumann y-edges with the exact flux, or with ``top_dirichlet`` a
    Dirichlet top edge whose datum at x = a is the left value), ``exact_right`` its right limit."""

    a: float = 0.4
    k1: float = 1.0
    k2: float = 4.0
    h_c: float | None = None
    A: float = 0.3
    B1: float = 0.8
    C: float = 0.0

    @property
    def jump(self) -> float:
        return 0.0 if self.h_c is None else self.k1 * self.B1 / self.h_c

    def left(self, x, y, t=0.0):
        return self.A + self.B1 * np.asarray(x) + self.C * np.asarray(y)

    def right(self, x, y, t=0.0):
        B2 = self.k1 * self.B1 / self.k2
        return self.A + self.B1 * self.a + self.jump + B2 * (np.asarray(x) - self.a) + self.C * np.asarray(y)

    def __call__(self, x, y, t=0.0):  # left value on x = a, as Problem.exact
        x = np.asarray(x, dtype=float)
        return np.where(x > self.a, self.right(x, y), self.left(x, y))

    def right_limit(self, x, y, t=0.0):  # right value on x = a
        x = np.asarray(x, dtype=float)
        return np.where(x >= self.a, self.right(x, y), self.left(x, y))

    def problem(self, dim: int, top_dirichlet: bool = False) -> Problem:
        f = Field.function
        bc = {"left": Dirichlet(f(self.left, "pl:left", False)),
              "right": Dirichlet(f(self.right, "pl:right", False))}
        if dim == 2:
            k = lambda x: np.where(np.asarray(x) > self.a, self.k2, self.k1)  # noqa: E731
            bc["bottom"] = Neumann(f(lambda x, y, t: -k(x) * self.C, "pl:q-bottom", False))
            bc["top"] = Neumann(f(lambda x, y, t: k(x) * self.C, "pl:q-top", False))
            if top_dirichlet:
                bc["top"] = Dirichlet(f(self, "pl:top", False))
        return Problem(name=f"pl-{dim}d", extent=(1.0,) * dim, material=Material(self.k1, 1.0),
                       boundaries=bc, initial=f(self, "pl:T0", False), t_end=0.05, exact=self,
                       exact_right=self.right_limit,
                       interface=Interface(self.a, Material(self.k2, 2.0), self.h_c))
