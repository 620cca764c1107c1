"""Exact 3D box problems for the reference tests (built here, independent of the builtin 3D cases).

* ``sine_cube()``: T = sin(pi x) sin(pi y) sin(pi z) exp(-3 pi^2 alpha t) on the unit cube, T = 0 on
  every face.
* ``mixed_box()``: T = cos(a x + p) cos(b y + q) cos(c z + r) exp(-alpha (a^2 + b^2 + c^2) t) on
  [0, 1] x [0, 0.5] x [0, 0.75] with k = 2, rho_c = 1.5 and a different condition on each face:
  Dirichlet (left, top), Neumann (right, front), Robin h = 3 (bottom, back), the data taken from
  the exact solution with each face's outward normal n (Neumann k dT/dn, Robin T + (k/h) dT/dn),
  so edges and corners of the kinds D-N, D-R, N-R, N-N, R-R, D-D, D-N-R meet. With ``source``
  the time factor is 1 + t instead of the decay, driven by q = rho_c dT/dt - k lap T
  = (rho_c + k (a^2 + b^2 + c^2)(1 + t)) cos cos cos (time-dependent source and face data).
"""
from __future__ import annotations

import numpy as np

from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem, Robin

FACE_NORMALS = {"left": (0, -1), "right": (0, 1), "bottom": (1, -1), "top": (1, 1), "front": (2, -1), "back": (2, 1)}
"""Face -> (axis, sign of its outward normal along that axis)."""


def sine_cube(alpha: float = 1.0, t_end: float = 0.02) -> Problem:
    def exact(x, y, t, z=None):
        return np.sin(np.pi * x) * np.sin(np.pi * y) * np.sin(np.pi * z) * np.exp(-3 * np.pi ** 2 * alpha * t)

    zero = Field.constant(0.0)
    return Problem("sine-cube", (1.0, 1.0, 1.0), Material(alpha, 1.0), {f: Dirichlet(zero) for f in FACE_NORMALS},
                   Field.function(exact, "sine-cube exact"), t_end, exact=exact)


K, RHO_C, H = 2.0, 1.5, 3.0
WAVES = ((1.1, 0.3), (0.9, -0.2), (1.3, 0.5))
"""(wavenumber, phase) per axis of the mixed product solution."""
MIXED_KINDS = {"left": "dirichlet", "right": "neumann", "bottom": "robin", "top": "dirichlet",
               "front": "neumann", "back": "robin"}


def mixed_box(t_end: float = 0.1, source: bool = False) -> Problem:
    waves = sum(a ** 2 for a, _ in WAVES)
    decay = K / RHO_C * waves

    def factors(x, y, t, z):
        return [np.cos(a * s + p) for s, (a, p) in zip((x, y, z), WAVES)], (1.0 + t) if source else np.exp(-decay * t)

    def q(x, y, t, z=None):
        (X, Y, Z), _ = factors(x, y, t, z)
        return (RHO_C + K * waves * (1.0 + t)) * X * Y * Z

    def exact(x, y, t, z=None):
        (X, Y, Z), e = factors(x, y, t, z)
        return X * Y * Z * e

    def normal_derivative(face):
        axis, sign = FACE_NORMALS[face]
        a, p = WAVES[axis]

        def dTdn(x, y, t, z=None):
            coords = (x, y, z)
            parts, e = factors(x, y, t, z)
            parts[axis] = -a * np.sin(a * coords[axis] + p)
            return sign * parts[0] * parts[1] * parts[2] * e
        return dTdn

    boundaries = {}
    for face, kind in MIXED_KINDS.items():
        dTdn = normal_derivative(face)
        if kind == "dirichlet":
            boundaries[face] = Dirichlet(Field.function(exact, "mixed exact"))
        elif kind == "neumann":
            boundaries[face] = Neumann(Field.function(lambda x, y, t, z=None, f=dTdn: K * f(x, y, t, z), f"k dT/dn {face}"))
        else:
            boundaries[face] = Robin(Field.constant(H), Field.function(
                lambda x, y, t, z=None, f=dTdn: exact(x, y, t, z) + K / H * f(x, y, t, z), f"T_inf {face}"))
    return Problem("mixed-box-source" if source else "mixed-box", (1.0, 0.5, 0.75), Material(K, RHO_C), boundaries,
                   Field.function(exact, "mixed exact"), t_end, exact=exact,
                   source=Field.function(q, "mixed source") if source else None)


def linf_at_nodes(solution, problem: Problem) -> float:
    """max |T_h - T| over the solution's nodes at its time."""
    exact = problem.exact(solution.x, solution.y, solution.t, z=solution.z)
    return float(np.max(np.abs(solution.values - exact)))


def orders(errors: list[float], levels: tuple[int, ...]) -> list[float]:
    """The observed orders log(e_i / e_{i+1}) / log(dx_i / dx_{i+1}) between successive levels."""
    dx = [1.0 / (n - 1) for n in levels]
    return [float(np.log(errors[i] / errors[i + 1]) / np.log(dx[i] / dx[i + 1])) for i in range(len(errors) - 1)]
