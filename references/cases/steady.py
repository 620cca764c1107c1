"""Steady cases: -div(k grad T) = q with ``steady = true``, manufactured from a T(x, y) with no t.

Each is the TOML text of a case file (``STEADY_TOML``, by name) with ``steady = true`` and a
``[manufactured]`` field, read by ``core.case_file`` (q = -k lap T and the edge data derived by
``core.manufactured``). With no time error, they test the spatial claims alone: the Dirichlet
cases C2, the Neumann/Robin cases C3 (docs/cases.md).
"""
from __future__ import annotations

from functools import partial

from ...core.case import Case
from .common import declare_text

STEADY_TOML: dict[str, str] = {}
"""Case name -> the TOML text of its case file."""
CASES: list[Case] = []

_steady = partial(declare_text, CASES, STEADY_TOML)

_steady("steady-dirichlet-1d", ("C2",),
        "steady: two Dirichlet ends, k = 2 and a source q = 8 sin(2x + 0.5) (no time error)", '''dim = 1
extent = [1.0]
steady = true
[material]
k = 2.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "dirichlet"
[manufactured]
T = "1 + sin(2*x + 0.5)"
''')

_steady("steady-robin-1d", ("C3",),
        "steady: a Neumann end and a Robin end (h = 2), k = 1.5, a source (no time error)", '''dim = 1
extent = [1.0]
steady = true
[material]
k = 1.5
rho_c = 1.0
[boundary.left]
type = "neumann"
[boundary.right]
type = "robin"
h = 2.0
[manufactured]
T = "1 + 0.5*cos(3*x) + x*x"
''')

_steady("steady-dirichlet-2d", ("C2",),
        "steady: Laplace's equation (no source) with four Dirichlet edges, T = exp(x) cos(y)", '''dim = 2
extent = [1.0, 1.0]
steady = true
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "dirichlet"
[boundary.bottom]
type = "dirichlet"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "exp(x)*cos(y)"
''')

_steady("steady-mixed-2d", ("C3",),
        "steady: two Neumann edges, a Robin edge with h varying along it and a Dirichlet edge, k = 2, a "
        "source (no time error)", '''dim = 2
extent = [1.0, 1.0]
steady = true
[material]
k = 2.0
rho_c = 1.0
[boundary.left]
type = "neumann"
[boundary.right]
type = "robin"
h = "1 + 0.5*y"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "0.5 + cos(1.2*x + 0.8*y) + 0.3*x*x*y"
''')
