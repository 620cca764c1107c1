"""Problems on curved domains with exact solutions, built in Python for the reference tests
(independent of the builtin curved cases). k = rho_c = 1 (alpha = 1 m^2/s).

* ``disk_dirichlet``: the unit disk, T = J0(j01 r) exp(-j01^2 t), T = 0 on ``outer``.
* ``annulus_robin``: 0.5 < r < 1, the manufactured T = exp(-t/2) sin(1.3 x + 0.4) cosh(0.7 y)
  (source q = dT/dt - lap T = 0.7 T), Dirichlet on ``inner``, Robin h = 2 on ``outer`` with
  T_inf = T + (k/h) dT/dn (n = (x, y)/r).
* ``hole_neumann``: the unit box with a hole of radius 0.2 at (0.5, 0.5), the same manufactured
  T, Dirichlet on the box edges and the flux k dT/dn into the body on ``hole`` (n the domain's
  outward normal, towards the hole's centre).
"""
from __future__ import annotations

import numpy as np
from scipy.special import j0, jn_zeros
from sphfdm.core.domain import Annulus, BoxWithHole, Disk
from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem, Robin

J01 = float(jn_zeros(0, 1)[0])
UNIT = Material(1.0, 1.0)


def _bessel(x, y, t):
    return j0(J01 * np.hypot(x, y)) * np.exp(-J01 ** 2 * t)


def _T(x, y, t):
    return np.exp(-0.5 * t) * np.sin(1.3 * x + 0.4) * np.cosh(0.7 * y)


def _grad(x, y, t):
    e = np.exp(-0.5 * t)
    return (1.3 * e * np.cos(1.3 * x + 0.4) * np.cosh(0.7 * y), 0.7 * e * np.sin(1.3 * x + 0.4) * np.sinh(0.7 * y))


def _field(fn, name: str) -> Field:
    return Field.function(fn, name)


def _initial(fn, name: str) -> Field:
    return Field.function(lambda x, y, t: fn(x, y, 0.0), name, time_dependent=False)


def disk_dirichlet(t_end: float = 0.02) -> Problem:
    return Problem("test-disk-dirichlet", (2.0, 2.0), UNIT, {"outer": Dirichlet(Field.constant(0.0))},
                   _initial(_bessel, "J0(j01 r)"), t_end=t_end, domain=Disk((0.0, 0.0), 1.0), exact=_bessel)


def annulus_robin(t_end: float = 0.05, h: float = 2.0) -> Problem:
    def t_inf(x, y, t):
        gx, gy = _grad(x, y, t)
        r = np.hypot(x, y)
        return _T(x, y, t) + (gx * x + gy * y) / r / h

    return Problem("test-annulus-robin", (2.0, 2.0), UNIT,
                   {"inner": Dirichlet(_field(_T, "T")),
                    "outer": Robin(Field.constant(h), _field(t_inf, "T + dT/dn / h"))},
                   _initial(_T, "T0"), t_end=t_end, source=_field(lambda x, y, t: 0.7 * _T(x, y, t), "0.7 T"),
                   domain=Annulus((0.0, 0.0), 0.5, 1.0), exact=_T)


def hole_neumann(t_end: float = 0.05) -> Problem:
    def flux_in(x, y, t):
        gx, gy = _grad(x, y, t)
        rx, ry = x - 0.5, y - 0.5
        r = np.hypot(rx, ry)
        return -(gx * rx + gy * ry) / r

    edges = {name: Dirichlet(_field(_T, "T")) for name in ("left", "right", "bottom", "top")}
    return Problem("test-hole-neumann", (1.0, 1.0), UNIT, {**edges, "hole": Neumann(_field(flux_in, "k dT/dn"))},
                   _initial(_T, "T0"), t_end=t_end, source=_field(lambda x, y, t: 0.7 * _T(x, y, t), "0.7 T"),
                   domain=BoxWithHole((1.0, 1.0), (0.5, 0.5), 0.2), exact=_T)


PROBLEMS = {"disk-dirichlet": disk_dirichlet, "annulus-robin": annulus_robin, "hole-neumann": hole_neumann}


def linf(solution, problem: Problem) -> float:
    """max |T - T_exact| at the solution's nodes (K)."""
    return float(np.max(np.abs(solution.values - problem.exact(solution.x, solution.y, solution.t))))


def fitted_order(levels, errors) -> float:
    """The least-squares slope of ln e against ln dx (``studies.orders.fit_order``)."""
    dx = 1.0 / (np.asarray(levels, dtype=float) - 1.0)
    return float(np.polyfit(np.log(dx), np.log(errors), 1)[0])
