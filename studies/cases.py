"""The builtin cases of SPEC §3 by name, and user cases from TOML files.

Every builtin case takes its initial field, boundary data and exact solution from the analytic
solutions in ``references.exact`` (eigenvalues solved from their equations there).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from references import exact
from solver.case_file import load_case_file
from solver.problem import Condition, Dirichlet, Field, Material, Neumann, Problem, Robin

UNIT = Material(k=1.0, rho_c=1.0)


def _initial(sol, name: str) -> Field:
    return Field.function(lambda x, y, t: sol(x, y, 0.0), f"exact:{name}@t=0", time_dependent=False)


def _const(value: float) -> Field:
    return Field.constant(value)


def _flux_from_exact(sol, edge: str, name: str, k: float = 1.0) -> Neumann:
    """q_in = k dT/dn_outward from the analytic gradient (n outward of ``edge``)."""
    axis, sign = {"left": (0, -1.0), "right": (0, 1.0), "bottom": (1, -1.0), "top": (1, 1.0)}[edge]
    return Neumann(Field.function(lambda x, y, t: sign * k * sol.grad(x, y, t)[axis],
                                  f"exact-flux:{name}:{edge}"))


def _problem(name: str, sol, extent, boundaries: dict[str, Condition], t_end: float, text: str) -> Problem:
    return Problem(name=name, extent=tuple(extent), material=UNIT, boundaries=boundaries,
                   initial=_initial(sol, name), t_end=t_end, exact=sol, description=text)


def dirichlet_1d() -> Problem:
    sol = exact.dirichlet_1d()
    return _problem("dirichlet-1d", sol, [1.0], {"left": Dirichlet(_const(0)), "right": Dirichlet(_const(0))},
                    0.1, "T(0)=T(1)=0, T0 = sin(pi x); exact e^{-pi^2 t} sin(pi x)")


def neumann_1d() -> Problem:
    sol = exact.neumann_1d()
    return _problem("neumann-1d", sol, [1.0], {"left": Neumann(_const(0.5)), "right": Neumann(_const(-0.5))},
                    0.1, "q_in(0)=0.5, q_in(1)=-0.5; exact 1 - x/2 + e^{-pi^2 t} cos(pi x)")


def robin_1d() -> Problem:
    sol = exact.robin_1d(biot=1.0, T_inf=0.5)
    return _problem("robin-1d", sol, [1.0], {"left": Neumann(_const(0)), "right": Robin(_const(1.0), _const(0.5))},
                    0.1, "insulated x=0; Robin x=1 (Bi=1, T_inf=0.5); exact T_inf + cos(lambda x) e^{-lambda^2 t}")


def robin_dirichlet_1d() -> Problem:
    sol = exact.robin_dirichlet_1d(biot=1.0)
    return _problem("robin-dirichlet-1d", sol, [1.0], {"left": Dirichlet(_const(0)), "right": Robin(_const(1.0), _const(0.0))},
                    0.1, "T(0)=0; Robin x=1 (Bi=1, T_inf=0); exact sin(beta x) e^{-beta^2 t}")


def dirichlet_2d() -> Problem:
    sol = exact.dirichlet_2d()
    zero = Dirichlet(_const(0))
    return _problem("dirichlet-2d", sol, [1.0, 1.0], dict.fromkeys(("left", "right", "bottom", "top"), zero),
                    0.05, "T=0 on all edges; exact sin(pi x) sin(pi y) e^{-2 pi^2 t}")


def neumann_2d() -> Problem:
    sol = exact.neumann_2d()
    edges = {e: _flux_from_exact(sol, e, "neumann-2d") for e in ("left", "right", "bottom", "top")}
    return _problem("neumann-2d", sol, [1.0, 1.0], edges, 0.05,
                    "edge fluxes from the exact 1 - x/2 + y/4 + cos(pi x) cos(pi y) e^{-2 pi^2 t}")


def robin_2d() -> Problem:
    sol = exact.robin_2d(biot=1.0, T_inf=0.5)
    robin = Robin(_const(1.0), _const(0.5))
    insulated = Neumann(_const(0))
    return _problem("robin-2d", sol, [1.0, 1.0], {"left": insulated, "bottom": insulated, "right": robin, "top": robin},
                    0.05, "insulated x=0, y=0; Robin x=1, y=1 (Bi=1, T_inf=0.5)")


def mixed_2d() -> Problem:
    sol = exact.mixed_2d(biot=1.0)
    robin = Robin(_const(1.0), _const(0.0))
    return _problem("mixed-2d", sol, [1.0, 1.0], {"left": Dirichlet(_const(0)), "bottom": Neumann(_const(0)),
                                                   "right": robin, "top": robin},
                    0.05, "T=0 at x=0; Robin (Bi=1, T_inf=0) at x=1, y=1; insulated y=0")


BUILTIN: dict[str, Callable[[], Problem]] = {
    "dirichlet-1d": dirichlet_1d,
    "neumann-1d": neumann_1d,
    "robin-1d": robin_1d,
    "robin-dirichlet-1d": robin_dirichlet_1d,
    "dirichlet-2d": dirichlet_2d,
    "neumann-2d": neumann_2d,
    "robin-2d": robin_2d,
    "mixed-2d": mixed_2d,
}


class UnknownCase(ValueError):
    pass


def get_case(name: str) -> Problem:
    """A builtin case by its SPEC §3 name."""
    try:
        return BUILTIN[name]()
    except KeyError:
        raise UnknownCase(f"unknown case {name!r}; known: {', '.join(BUILTIN)}") from None


def load_case(name_or_path: str | Path) -> Problem:
    """A builtin case name or the path of a user TOML case file."""
    if str(name_or_path) in BUILTIN:
        return get_case(str(name_or_path))
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_case_file(path)
    return get_case(str(name_or_path))
