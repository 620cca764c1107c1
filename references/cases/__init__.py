"""The builtin cases, one module per case family; ``CASES`` in the order the report shows them.

Each family module holds its exact solution, its ``Problem`` builders and its ``Case`` objects
(claims, purpose, published targets), each case declared once with ``common.declare``:

* ``separable``: fixed domains with an exact eigenfunction solution (the boundary closures alone);
* ``interface``: perfect and imperfect contact of two layers (and a 2D one against a FEM reference);
* ``stefan``: solidification with a moving front (Neumann's similarity solution);
* ``manufactured``: manufactured solutions given as case-file text (``MMS_TOML``, also importable
  from this package, where docs/manufactured.md points);
* ``steady``: steady problems (``steady = true``), manufactured, for the spatial claims without a
  time error (``STEADY_TOML``);
* ``nonlinear``: radiating walls and k(T), rho_c(T) (a radiating rod in closed form, manufactured
  cases; ``NONLINEAR_TOML``), for no claim: the report's extensions;
* ``nafems``: the published benchmark NAFEMS T3 with its target value;
* ``curved``: disks, an annulus, a box with a hole and the L-shape (walls that are not lattice
  lines; the L-shape with its declared order below 2).

``common`` holds what the families share (docs/cases.md lists every case).
"""
from __future__ import annotations

from ...core.case import Case
from . import curved, interface, manufactured, nafems, nonlinear, separable, stefan, steady
from .manufactured import MMS_TOML

CASES: tuple[Case, ...] = (*separable.CASES, *interface.CASES, *stefan.CASES, *manufactured.CASES, *steady.CASES,
                          *nonlinear.CASES, *nafems.CASES,
                          *curved.CASES)

__all__ = ["CASES", "MMS_TOML"]
