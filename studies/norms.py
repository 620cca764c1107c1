"""Error norms of a Solution against a reference T(x, y, t) (SPEC §5).

* ``linf``      max |T - T_ref| over the method's nodes
* ``l2``        sqrt(sum V_i (T_i - T_ref,i)^2), V_i the node volumes (m^d), so it is the
                continuous L2 norm up to quadrature error
* ``l2_rel``    l2 / sqrt(sum V_i T_ref,i^2)
* ``band_linf`` max error over the boundary band (nodes within 2h of a boundary)
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from solver.solution import Solution

NORM_KEYS = ("linf", "l2", "l2_rel", "band_linf")


def reference_values(solution: Solution, reference: Callable) -> np.ndarray:
    return np.asarray(reference(solution.x, solution.y, solution.t), dtype=float)


def error_norms(solution: Solution, reference: Callable | None) -> dict[str, float | None]:
    """The four norms above; every value is None when there is no reference."""
    if reference is None:
        return dict.fromkeys(NORM_KEYS)
    ref = reference_values(solution, reference)
    err = np.abs(solution.values - ref)
    l2 = float(np.sqrt(np.sum(solution.volumes * err ** 2)))
    ref_l2 = float(np.sqrt(np.sum(solution.volumes * ref ** 2)))
    return {"linf": float(np.max(err)), "l2": l2, "l2_rel": l2 / ref_l2 if ref_l2 > 0 else None,
            "band_linf": float(np.max(err[solution.band])) if np.any(solution.band) else None}
