"""The steady state of a particle method: its reduced system (``solver.affine``) at rest.

The semi-discrete system dT_F/dt = A T_F + b (closures, ghosts and Dirichlet particles folded
into A and b) has the steady state A T_F + b = 0, i.e. the free values solve -A T_F = b by one
sparse solve, chosen by ``solver.linear_rule.STEADY``: SuperLU in 1D and in 2D below
``linear_rule.STEADY_KRYLOV_FROM_2D`` unknowns, from there GMRES with a classical-AMG V-cycle
(true relative residual 1e-12), and BiCGSTAB with a Jacobi preconditioner on the 3D lattice (1e-10),
each Krylov solve from the starting guess (``core.linear_solve``). The data are constant in time
(``Problem.steady``), so b is evaluated once, at t_start. A nonlinear steady problem can wrap
this solve in a Newton iteration (the guess is its start).
"""
from __future__ import annotations

import numpy as np

from ..core.linear_solve import Direct, LinearSolver
from . import linear_rule
from .affine import ReducedSystem
from .stepping import KRYLOV


def steady_state(system: ReducedSystem, guess: np.ndarray, t: float, krylov: bool = False,
                 dim: int | None = None) -> np.ndarray:
    """The free values T_F with A T_F + b(t) = 0 (module doc); ``guess`` (the initial field, K)
    starts a Krylov solve and is ignored by the direct one. With ``dim`` the solver is
    ``linear_rule.STEADY``'s for (dim, unknowns); without it LU, or with ``krylov`` ``KRYLOV``."""
    solver: LinearSolver = (linear_rule.STEADY.pick(dim, system.A.shape[0]) if dim is not None
                            else KRYLOV if krylov else Direct())
    solve = solver.factor(-system.A)
    return solve(system.forcing(t), np.asarray(guess, dtype=float))
