"""The published engineering benchmark NAFEMS T3, with its published target value.

``nafems-t3``: NAFEMS benchmark T3, one-dimensional transient heat transfer (The Standard NAFEMS
Benchmarks, TNSB Rev. 3, NAFEMS, 1990; also in the verification manuals of code_aster, TTLL01,
and of most commercial FE codes). A bar of length 0.1 m, k = 35 W/(m K), rho = 7200 kg/m^3,
c = 440.5 J/(kg K), initially at 0 °C; T(0, t) = 0 °C and T(0.1 m, t) = 100 sin(pi t / 40) °C.
Published target: T = 36.60 °C at x = 0.08 m, t = 32 s.

Reproduced independently here by the exact solution, the periodic response plus its transient:
with w = pi/40 s^-1, kappa = sqrt(i w / alpha), lambda_n = n pi / L,

    T = Im[100 e^{i w t} sinh(kappa x) / sinh(kappa L)]
        + sum_n d_n e^{-alpha lambda_n^2 t} sin(lambda_n x),
    d_n = (2/L) 100 (-1)^(n+1) lambda_n (w/alpha) / (lambda_n^4 + (w/alpha)^2),

(the periodic part meets both walls for all t; the series cancels it at t = 0). The transient
decays like e^{-0.35 n^2} at t = 32 s, so ``SERIES_TERMS`` = 400 terms are exact to rounding for
t >= 1 s. T(0.08 m, 32 s) = 36.6031 °C, which rounds to the published 36.60 °C; the target's
tolerance is the published value's last digit, 0.005 K. (A plain sine series of (x/L) g(t) + u
converges like n^-2 near x = L and left a 1e-5 K error there at 2000 terms.)
"""
from __future__ import annotations

import math

import numpy as np

from ...core.case import Case
from ...core.problem import Dirichlet, Field, Material, Problem, Target
from .common import declare

LENGTH = 0.1
STEEL = Material(k=35.0, rho_c=7200.0 * 440.5)
OMEGA = math.pi / 40.0
SERIES_TERMS = 400
SOURCE = "NAFEMS T3 (The Standard NAFEMS Benchmarks, TNSB Rev. 3, 1990): T = 36.60 °C at x = 0.08 m, t = 32 s"


def t3_exact(x, y, t) -> np.ndarray:
    """The exact solution of the module doc (°C), vectorised over x."""
    x = np.asarray(x, dtype=float)
    kappa = np.sqrt(1j * OMEGA / STEEL.alpha)
    periodic = np.imag(100.0 * np.exp(1j * OMEGA * t) * np.sinh(kappa * x) / np.sinh(kappa * LENGTH))
    lam = np.arange(1, SERIES_TERMS + 1, dtype=float) * math.pi / LENGTH
    ratio = OMEGA / STEEL.alpha
    d = (2.0 / LENGTH) * 100.0 * (-1.0) ** np.arange(2, SERIES_TERMS + 2) * lam * ratio / (lam ** 4 + ratio ** 2)
    transient = np.sin(np.multiply.outer(x, lam)) @ (d * np.exp(-STEEL.alpha * lam ** 2 * t))
    return periodic + transient


CASES: list[Case] = []


@declare(CASES, "nafems-t3", ("C2",),
         "a published engineering benchmark (NAFEMS T3) with a target value, time-dependent first-type data, "
         "physical units (a 0.1 m steel bar over 32 s)")
def nafems_t3(name: str) -> Problem:
    zero = Dirichlet(Field.constant(0.0))
    hot = Dirichlet(Field.expression("100*sin(pi*t/40)"))
    return Problem(name=name, extent=(LENGTH,), material=STEEL, boundaries={"left": zero, "right": hot},
                   initial=Field.constant(0.0), t_end=32.0, exact=t3_exact,
                   targets=(Target(x=0.08, y=None, t=32.0, T=36.60, tol=0.005, source=SOURCE),),
                   description="NAFEMS T3: steel bar 0.1 m, T(0)=0, T(L)=100 sin(pi t/40) °C, target T(0.08 m, 32 s)")
