"""Error norms of a Solution against a reference T(x, y, t) (docs/method.md).

* ``linf``      max |T - T_ref| over the method's nodes
* ``l2``        sqrt(sum V_i (T_i - T_ref,i)^2), V_i the node volumes (m^d), so it is the
                continuous L2 norm up to quadrature error
* ``l2_rel``    l2 / sqrt(sum V_i T_ref,i^2)
* ``band_linf`` max error over the boundary band (nodes within 2h of a boundary or interface)
* ``linf_at``   the node (x[, y], m) where the L∞ error is largest
* ``interface_linf`` (interface cases) max error over the nodes within 2h of the interface,
                both sides of a contact jump: |T - T_ref| and |T_right - T_ref,right|
* ``corner_linf``, ``edge_linf``, ``interior_linf`` (2D) the L∞ error over three regions that
                split the nodes: within 2h of two edges (the four corner squares), within 2h of
                exactly one edge, and the rest (an interface band counts as interior). In 3D
                also ``face_linf``: corner within 2h of three faces, edge of two, face of one.
                None of these on a curved domain. 2h = 2 κ dx
                with the run's κ (its method's default if not resolved; the band's 1.2 for the
                methods without a kernel), the band's width.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..core.band import DEFAULT_KAPPA, band_radius, inside
from ..core.solution import Solution
from .records import option_value

NORM_KEYS = ("linf", "l2", "l2_rel", "band_linf")


def reference_values(solution: Solution, reference: Callable) -> np.ndarray:
    """The reference at the solution's nodes and time (z passed as a keyword in 3D)."""
    z = {} if solution.z is None else {"z": solution.z}
    return np.asarray(reference(solution.x, solution.y, solution.t, **z), dtype=float)


def error_norms(solution: Solution, reference: Callable | None, reference_right: Callable | None = None,
                regions: dict[str, np.ndarray] | None = None) -> dict[str, float | None]:
    """The norms above; every value is None when there is no reference.

    ``reference_right`` is the right-side limit at an interface with a temperature jump (the
    exact solution elsewhere); it is compared with ``solution.interface.T_right``. ``regions``
    (``region_masks``) adds ``<region>_linf`` per mask.
    """
    if reference is None:
        return dict.fromkeys(NORM_KEYS)
    with np.errstate(all="ignore"):  # an overflow gives inf: the run's status says non-finite
        return _norms(solution, reference, reference_right, regions or {})


REGIONS = {2: ("interior", "edge", "corner"), 3: ("interior", "face", "edge", "corner")}
"""The box's regions by the number of walls a node is within 2h of (0, 1, 2[, 3])."""


def region_masks(problem, solution: Solution) -> dict[str, np.ndarray]:
    """The box in 2D and 3D: masks of the regions of ``REGIONS`` (module doc); {} in 1D and on
    curved domains (their walls have no edges or corners of the box's kind)."""
    if solution.dim == 1 or not problem.domain.fits_lattice:
        return {}
    kappa = float(option_value(solution.method, solution.options, "kappa", DEFAULT_KAPPA))
    radius, dx, nodes = band_radius(solution.dx, kappa), solution.dx, solution.nodes
    near = sum(inside(np.minimum(nodes[:, a], L - nodes[:, a]), radius, dx).astype(int)
               for a, L in enumerate(problem.extent))
    return {name: near == walls for walls, name in reversed(list(enumerate(REGIONS[solution.dim])))}


def masked_max(values: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, float | None]:
    """max |values| over each mask (None for an empty mask)."""
    return {name: float(np.max(np.abs(values[m]))) if np.any(m) else None for name, m in masks.items()}


def _norms(solution: Solution, reference: Callable, reference_right: Callable | None,
           regions: dict[str, np.ndarray]) -> dict[str, float | None]:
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
    norms.update({f"{name}_linf": v for name, v in masked_max(err, regions).items()})
    return norms


def problem_norms(problem, solution: Solution, reference: Callable | None = None) -> dict[str, float | None]:
    """Norms of ``solution`` against the exact solution of ``problem`` (both sides of an
    interface jump), or against ``reference`` (a fine FEM P2 solution) for cases without one,
    plus the 2D region norms and the front and energy-balance errors a moving-front method reports."""
    regions = region_masks(problem, solution)
    if problem.exact is not None:
        norms = error_norms(solution, problem.exact, problem.exact_right, regions)
    else:
        norms = error_norms(solution, reference, regions=regions)
    if solution.front is not None:
        norms["front_error"] = solution.front.error
    if solution.energy is not None:
        norms["energy_error"] = solution.energy.error
    return norms
