"""The boundary band: one rule for every method (the band norm of the studies, the FDM band of
sph-fdm, the particles that keep the lattice).

A node is in the band when its distance to a wall, an interface or a moving front is less than
the kernel support 2h (h = kappa dx), less a slack of 1e-9 dx so that a node exactly at 2h
(kappa = 1.5 on the lattice) is outside: its support reaches the boundary without crossing it.
Methods without a kernel (FEM, FVM, exact) use the band of the particle methods' default
``DEFAULT_KAPPA``, so that band errors of all methods cover the same strip.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

SUPPORT = 2.0
"""The kernel support radius in units of h (the cubic B-spline of every particle method: 2h)."""

DEFAULT_KAPPA = 1.2
"""h/dx of the particle methods by default (and of the band of the kernel-free methods)."""


def band_radius(dx: float, kappa: float = DEFAULT_KAPPA) -> float:
    """The kernel support 2h = 2 kappa dx (m)."""
    return SUPPORT * kappa * dx


def inside(distance: np.ndarray, radius: float, dx: float) -> np.ndarray:
    """distance < radius, with the slack of the module doc."""
    return np.asarray(distance) < radius - 1e-9 * dx


def wall_distance(points: np.ndarray, extent: tuple[float, ...]) -> np.ndarray:
    """Distance (m) from each point (m, d) to the nearest wall of the box [0, L_x] (x [0, L_y]
    (x [0, L_z]))."""
    dist = np.minimum(points[:, 0], extent[0] - points[:, 0])
    for axis in range(1, len(extent)):
        dist = np.minimum(dist, np.minimum(points[:, axis], extent[axis] - points[:, axis]))
    return dist


def band_mask(points: np.ndarray, extent: tuple[float, ...], dx: float, kappa: float = DEFAULT_KAPPA,
              lines: Iterable[float] = ()) -> np.ndarray:
    """Points within 2h of a wall or of a vertical line x = a (an interface or a front)."""
    band = inside(wall_distance(points, extent), band_radius(dx, kappa), dx)
    for a in lines:
        band |= near_line(points, a, dx, kappa)
    return band


def near_line(points: np.ndarray, a: float, dx: float, kappa: float = DEFAULT_KAPPA) -> np.ndarray:
    """Points within 2h of the vertical line x = a."""
    return inside(np.abs(points[:, 0] - a), band_radius(dx, kappa), dx)
