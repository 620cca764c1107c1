"""The manufactured cases (MMS): a chosen field T, with the source and the edge data derived from it.

Each case is the TOML text of a case file with a ``[manufactured]`` table (``MMS_TOML``, by name),
read by ``core.case_file`` and derived by ``core.manufactured`` (docs/manufactured.md).
"""
from __future__ import annotations

from functools import partial

from ...core.case import Case
from .common import declare_text

MMS_TOML: dict[str, str] = {}
"""Case name -> the TOML text of its case file."""
CASES: list[Case] = []


_manufactured = partial(declare_text, CASES, MMS_TOML)
"""Declare a manufactured case from the text of its case file (``common.declare_text``)."""


_manufactured("mms-neumann-2d", ("C3",),
              "manufactured: a non-separable field, four Neumann edges with fluxes varying along each "
              "edge and in time, and a source", '''dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "neumann"
[boundary.right]
type = "neumann"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "neumann"
[manufactured]
T = "1 + sin(x + 2*y)*exp(-t) + x*y*t"
''')

_manufactured("mms-robin-corners-2d", ("C3",),
              "manufactured: Robin edges (one with h varying along it) meeting a Neumann and a "
              "Dirichlet edge at the corners, time-dependent T_inf, k = rho_c = 2, a source", '''dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 2.0
rho_c = 2.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "robin"
h = "1 + 0.5*y"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "0.5 + exp(-t)*cos(1.2*x + 0.8*y) + 0.3*x*x*y*(1 + t)"
''')

_manufactured("mms-robin-1d", ("C3",), "manufactured: two Robin ends with time-dependent T_inf and a source",
              '''dim = 1
extent = [1.0]
t_end = 0.1
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "robin"
h = 0.5
[manufactured]
T = "1 + exp(-2*t)*sin(2*x + 0.5) + 0.5*x**2*t"
''')

# T_left = F + k2 G, T_right = F + k1 G with G = 0 at x = a: continuity and k1 T_left' = k2 T_right'
_manufactured("mms-interface-2d", ("C4",),
              "manufactured: a 2D perfect-contact interface with a fourfold k jump (alpha 1 | 2), "
              "a field varying along the interface, all three edge types", '''dim = 2
extent = [1.0, 1.0]
t_end = 0.05
materials = [ { k = 1.0, rho_c = 1.0 }, { k = 4.0, rho_c = 2.0 } ]
[interface]
x = 0.5
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "robin"
h = 2.0
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T_left = "1 + cos(y)*exp(-t) + 4*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)"
T_right = "1 + cos(y)*exp(-t) + 1*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)"
''')

_manufactured("mms-3d", ("C3",),
              "manufactured in 3D: a non-separable field on the unit cube with all three face types (a Robin "
              "face with h varying along it, fluxes and T_inf varying along each face and in time), k = rho_c = 2, "
              "a source", '''dim = 3
extent = [1.0, 1.0, 1.0]
t_end = 0.05
[material]
k = 2.0
rho_c = 2.0
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "robin"
h = 2.0
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "neumann"
[boundary.front]
type = "robin"
h = "1 + 0.5*x"
[boundary.back]
type = "dirichlet"
[manufactured]
T = "0.5 + exp(-t)*cos(1.2*x + 0.8*y + 0.6*z) + 0.3*x*x*y*z*(1 + t)"
''')
