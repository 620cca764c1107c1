"""Error norms of a Solution against a reference T(x, y, t) (docs/method.md).

* ``linf``      max |T - T_ref| over the method's nodes
* ``l2``        sqrt(sum V_i (T_i - T_ref,i)^2), V_i the node volumes (m^d), so it is the
                continuous L2 norm up to quadrature error
* ``l2_rel``    l2 / sqrt(sum V_i T_ref,i^2)
* ``band_linf`` max error over the boundary band (nodes within 2h of a boundary or interface)
* ``linf_at``   the node (x[, y], m) where the L∞ error is largest
* ``interface_linf`` (interface cases) max error over the nodes within 2h of the interface,
                both sides of a contact jump: |T - T_ref| and |T_right - T_ref,right|
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from sphfdm.solver.solution import Solution

NORM_KEYS = ("linf", "l2", "l2_rel", "band_linf")


def reference_values(solution: Solution, reference: Callable) -> np.ndarray:
    return np.asarray(reference(solution.x, solution.y, solution.t), dtype=float)


def error_norms(solution: Solution, reference: Callable | None,
                reference_right: Callable | None = None) -> dict[str, float | None]:
    """The norms above; every value is None when there is no reference.

    ``reference_right`` is the right-side limit at an interface with a temperature jump (the
    exact solution elsewhere); it is compared with ``solution.interface.T_right``.
    """
    if reference is None:
        return dict.fromkeys(NORM_KEYS)
    with np.errstate(all="ignore"):  # an overflow gives inf: the run's status says non-finite
        return _norms(solution, reference, reference_right)


def _norms(solution: Solution, reference: Callable, reference_right: Callable | None) -> dict[str, float | None]:
    ref = reference_values(solution, reference)
    err = np.abs(solution.values - ref)
    if solution.interface is not None:
        right_ref = reference_values(solution, reference_right or reference)
        err = np.maximum(err, np.abs(np.asarray(solution.interface.T_right) - right_ref))
    l2 = float(np.sqrt(np.sum(solution.volumes * np.abs(solution.values - ref) ** 2)))
    ref_l2 = float(np.sqrt(np.sum(solution.volumes * ref ** 2)))
    worst = int(np.argmax(err))
    norms = {"linf": float(np.max(err)), "l2": l2, "l2_rel": l2 / ref_l2 if ref_l2 > 0 else None,
             "band_linf": float(np.max(err[solution.band])) if np.any(solution.band) else None,
             "linf_at": [float(v) for v in solution.nodes[worst]]}
    if solution.interface is not None and np.any(solution.interface.band):
        norms["interface_linf"] = float(np.max(err[np.asarray(solution.interface.band)]))
    return norms


def problem_norms(problem, solution: Solution, reference: Callable | None = None) -> dict[str, float | None]:
    """Norms of ``solution`` against the exact solution of ``problem`` (both sides of an
    interface jump), or against ``reference`` (a fine FEM P2 solution) for cases without one,
    plus the front and energy-balance errors a moving-front method reports."""
    if problem.exact is not None:
        norms = error_norms(solution, problem.exact, problem.exact_right)
    else:
        norms = error_norms(solution, reference)
    if solution.front is not None:
        norms["front_error"] = solution.front.error
    if solution.energy is not None:
        norms["energy_error"] = solution.energy.error
    return norms
