"""Which linear solver the particle methods' implicit solves use, by dimension and unknowns.

Two kinds of matrix, one rule each (``core.linear_solve.DimensionRule``), asked by every caller
(``solver.sph``, ``solver.curved``, ``solver.steady``, ``solver.nonlinear``) with (dim, unknowns):

* ``STEP``: the theta-scheme step I - theta dt A (and the Newton matrices of a nonlinear step).
  It is well conditioned at the schemes' dt (theta dt lambda_max ~ 1/dx), so BiCGSTAB converges
  in a few iterations. SuperLU with its default ordering (COLAMD) in 1D and in 2D below
  ``KRYLOV_FROM_2D`` unknowns (the quick suite's n <= 65, bit for bit as before); from there
  BiCGSTAB with Jacobi from the quadratic extrapolation of the last three steps (``KRYLOV_2D``):
  the 2D LU fills in like N^1.3 (166e6 entries, 3.8 GB at 2.6e5 unknowns; over 8 GB at 1e6). An
  incomplete LU needs fewer iterations (1.6-2.4 per step against about 11), but since the
  products go through the stencil split an ILU solve costs twenty of them (18 ms against
  0.9 ms at n = 513), and a run with Jacobi takes about half the time (docs/solvers.md). In 3D
  BiCGSTAB + Jacobi from the same quadratic extrapolation (``KRYLOV_3D``) on every lattice. The
  time steppers give a Krylov solve the stencil split's product (``solver.stepping.shifted_product``).
* ``STEADY``: the steady -A, whose condition number grows like n^2 (Jacobi-preconditioned
  iterations would need thousands of steps). SuperLU as the step below ``STEADY_KRYLOV_FROM_2D``,
  from there GMRES preconditioned by one V-cycle of classical (Ruge-Stüben) AMG to a true
  relative residual of 1e-12 (``KRYLOV_STEADY_2D``): 9-12 iterations, 1.1 s against the
  ``MMD_AT_PLUS_A`` LU's 11-12 s at 2.6e5 unknowns, within 6e-4 of the discretisation error of
  the LU's result (pyamg's smoothed aggregation at 1e-10, tried before, missed the accuracy of the
  superconvergent steady-dirichlet-2d: 0.047 of its error with GMRES); the 3D lattice as its step.

Measured (tables, and the Krylov result against the LU result relative to the discretisation
error): docs/solvers.md.
"""
from __future__ import annotations

from ..core.linear_solve import DimensionRule, Direct, From, Krylov

KRYLOV_3D = Krylov("bicgstab", "jacobi", start_order=2)
"""The 3D lattice's steps and steady solves (docs/solvers.md); a step starts from
3T^n - 3T^{n-1} + T^{n-2} (20 -> 8.4 iterations per step at n = 65, mixed-3d CN)."""
KRYLOV_2D = Krylov("bicgstab", "jacobi", start_order=2)
"""The large 2D steps: Jacobi, started from 3T^n - 3T^{n-1} + T^{n-2}
(``core.linear_solve.extrapolated``); measured against the incomplete LU of before in docs/solvers.md."""
KRYLOV_FROM_2D = 10_000
"""Unknowns from which the 2D steps use ``KRYLOV_2D``: above the quick suite's 2D lattices (n = 65,
4225 nodes), below the paper suite's n = 129 (16 641), where BiCGSTAB already beats the LU."""
KRYLOV_STEADY_2D = Krylov("gmres", "classical-amg", rtol=1e-12)
"""The large 2D steady solves (docs/solvers.md): 1e-12 keeps the solver's share of the
superconvergent steady-dirichlet-2d's error at 6e-4 at n = 513 (1e-10: 5.5e-3)."""
STEADY_KRYLOV_FROM_2D = 10_000
"""Unknowns from which the 2D steady solve uses ``KRYLOV_STEADY_2D`` (above the quick suite's n = 65)."""

STEP = DimensionRule(Direct(), (From(2, KRYLOV_FROM_2D, KRYLOV_2D), From(3, 0, KRYLOV_3D)))
"""The rule of the theta-scheme step matrices (module doc)."""
STEADY = DimensionRule(Direct(), (From(2, STEADY_KRYLOV_FROM_2D, KRYLOV_STEADY_2D), From(3, 0, KRYLOV_3D)))
"""The rule of the steady matrices (module doc)."""
