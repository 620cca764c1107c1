"""Builtin cases from published engineering benchmarks, with their published target values.

``nafems-t3``: NAFEMS benchmark T3, one-dimensional transient heat transfer (The Standard NAFEMS
Benchmarks, TNSB Rev. 3, NAFEMS, 1990; also in the verification manuals of code_aster, TTLL01,
and of most commercial FE codes). A bar of length 0.1 m, k = 35 W/(m K), rho = 7200 kg/m^3,
c = 440.5 J/(kg K), initially at 0 °C; T(0, t) = 0 °C and T(0.1 m, t) = 100 sin(pi t / 40) °C.
Published target: T = 36.60 °C at x = 0.08 m, t = 32 s.

Reproduced independently here by the exact solution: with T = (x/L) g(t) + u, g = 100 sin(w t),
w = pi/40, u solves u_t = alpha u_xx - (x/L) g'(t) with u = 0 at both ends and at t = 0; with
x/L = sum_n b_n sin(n pi x/L), b_n = 2 (-1)^(n+1) / (n pi), and a_n = alpha (n pi/L)^2,

    u_n(t) = -b_n 100 w (a_n cos(w t) + w sin(w t) - a_n e^{-a_n t}) / (a_n^2 + w^2).

``SERIES_TERMS`` = 2000 terms (the terms fall like n^-3): T(0.08, 32) = 36.6031 °C, which rounds
to the published 36.60 °C; the target's tolerance is the published value's last digit, 0.005 K.
"""
from __future__ import annotations

import math

import numpy as np

from sphfdm.solver.case import Case
from sphfdm.solver.problem import Dirichlet, Field, Material, Problem, Target

LENGTH = 0.1
STEEL = Material(k=35.0, rho_c=7200.0 * 440.5)
OMEGA = math.pi / 40.0
SERIES_TERMS = 2000
SOURCE = "NAFEMS T3 (The Standard NAFEMS Benchmarks, TNSB Rev. 3, 1990): T = 36.60 °C at x = 0.08 m, t = 32 s"


def t3_exact(x, y, t) -> np.ndarray:
    """The series solution of the module doc (°C), vectorised over x."""
    x = np.asarray(x, dtype=float)
    n = np.arange(1, SERIES_TERMS + 1, dtype=float)
    a = STEEL.alpha * (n * math.pi / LENGTH) ** 2
    b = 2.0 * (-1.0) ** (n + 1) / (n * math.pi)
    u = -b * 100.0 * OMEGA * (a * math.cos(OMEGA * t) + OMEGA * math.sin(OMEGA * t) - a * np.exp(-a * t)) / (a * a + OMEGA ** 2)
    modes = np.sin(np.multiply.outer(x, n) * math.pi / LENGTH)
    return 100.0 * math.sin(OMEGA * t) * x / LENGTH + modes @ u


def nafems_t3() -> Problem:
    zero = Dirichlet(Field.constant(0.0))
    hot = Dirichlet(Field.expression("100*sin(pi*t/40)"))
    return Problem(name="nafems-t3", extent=(LENGTH,), material=STEEL, boundaries={"left": zero, "right": hot},
                   initial=Field.constant(0.0), t_end=32.0, exact=t3_exact,
                   targets=(Target(x=0.08, y=None, t=32.0, T=36.60, tol=0.005, source=SOURCE),),
                   description="NAFEMS T3: steel bar 0.1 m, T(0)=0, T(L)=100 sin(pi t/40) °C, target T(0.08 m, 32 s)")


CASES = (
    Case("nafems-t3", nafems_t3, ("C2",),
         "a published engineering benchmark (NAFEMS T3) with a target value, time-dependent first-type data, "
         "physical units (a 0.1 m steel bar over 32 s)"),
)
