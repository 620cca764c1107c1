"""The steady state of a particle method: its reduced system (``solver.affine``) at rest.

The semi-discrete system dT_F/dt = A T_F + b (closures, ghosts and Dirichlet particles folded
into A and b) has the steady state A T_F + b = 0, i.e. the free values solve -A T_F = b by one
sparse solve, with the linear-solver policy of the implicit steps (``solver.stepping``): SuperLU
in 1D and 2D, BiCGSTAB with a Jacobi preconditioner from the starting guess on the 3D lattice
(``core.linear_solve``, true relative residual 1e-10). The data are constant in time
(``Problem.steady``), so b is evaluated once, at t_start. A nonlinear steady problem can wrap
this solve in a Newton iteration (the guess is its start).
"""
from __future__ import annotations

import numpy as np

from ..core.linear_solve import Direct
from .affine import ReducedSystem
from .stepping import KRYLOV


def steady_state(system: ReducedSystem, guess: np.ndarray, t: float, krylov: bool = False) -> np.ndarray:
    """The free values T_F with A T_F + b(t) = 0 (module doc); ``guess`` (the initial field, K)
    starts a Krylov solve and is ignored by the direct one."""
    solve = (KRYLOV if krylov else Direct()).factor(-system.A)
    return solve(system.forcing(t), np.asarray(guess, dtype=float))
