"""Cubic B-spline smoothing kernel (paper Eq. 6) and its radial derivative.

With R = r/h::

    W(r, h) = a_d * (2/3 - R**2 + R**3/2)   0 <= R < 1
            = a_d * (2 - R)**3 / 6          1 <= R < 2
            = 0                             R >= 2

a_d = 1/h in 1D, 15/(7 pi h**2) in 2D and 3/(2 pi h**3) in 3D, so that W integrates to 1. The
support radius is 2h.
Units: W in 1/m**d, dW/dr in 1/m**(d+1), d2W/dr2 and the kernel Laplacian in 1/m**(d+2).

The second radial derivative (continuous: both branches give a_d/h^2 at R = 1 and it vanishes at
R = 2)::

    d2W/dr2 = a_d/h**2 * (-2 + 3R)          0 <= R < 1
            = a_d/h**2 * (2 - R)            1 <= R < 2

and the Laplacian of the radial kernel, the second derivative of paper Eq. 4 summed over the
axes: lap W = d2W/dr2 + (d - 1)/r * dW/dr (``cubic_laplacian``; at r = 0 it is -2 d a_d/h^2).
"""
from __future__ import annotations

import math

from ._jit import jit


@jit
def normalisation(h: float, dim: int) -> float:
    """a_d of Eq. 6: 1/h (1D), 15/(7 pi h^2) (2D) or 3/(2 pi h^3) (3D)."""
    if dim == 1:
        return 1.0 / h
    if dim == 2:
        return 15.0 / (7.0 * math.pi * h * h)
    return 3.0 / (2.0 * math.pi * h * h * h)


@jit
def cubic_w(r: float, h: float, dim: int) -> float:
    """W(r, h) of Eq. 6."""
    q = r / h
    if q < 1.0:
        return normalisation(h, dim) * (2.0 / 3.0 - q * q + 0.5 * q * q * q)
    if q < 2.0:
        return normalisation(h, dim) * (2.0 - q) ** 3 / 6.0
    return 0.0


@jit
def cubic_dw(r: float, h: float, dim: int) -> float:
    """dW/dr: a_d/h * (-2R + 3R^2/2) for R < 1, a_d/h * (-(2 - R)^2/2) for 1 <= R < 2."""
    q = r / h
    if q < 1.0:
        return normalisation(h, dim) / h * (-2.0 * q + 1.5 * q * q)
    if q < 2.0:
        return normalisation(h, dim) / h * (-0.5 * (2.0 - q) ** 2)
    return 0.0


@jit
def cubic_d2w(r: float, h: float, dim: int) -> float:
    """d2W/dr2: a_d/h^2 * (-2 + 3R) for R < 1, a_d/h^2 * (2 - R) for 1 <= R < 2."""
    q = r / h
    if q < 1.0:
        return normalisation(h, dim) / (h * h) * (-2.0 + 3.0 * q)
    if q < 2.0:
        return normalisation(h, dim) / (h * h) * (2.0 - q)
    return 0.0


@jit
def cubic_laplacian(r: float, h: float, dim: int) -> float:
    """The Laplacian of W(|x|, h) at distance r: d2W/dr2 + (dim - 1)/r dW/dr (r > 0 in 2D, 3D)."""
    if dim == 1:
        return cubic_d2w(r, h, dim)
    return cubic_d2w(r, h, dim) + (dim - 1) * cubic_dw(r, h, dim) / r
