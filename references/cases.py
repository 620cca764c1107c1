"""The builtin cases as ``Case`` objects (``CASES``), in the order the report shows them.

Every builtin case takes its initial field, boundary data and exact solution from the analytic
solutions in ``references.exact`` (eigenvalues solved from their equations there); each says
which of the paper's claims it is evidence for and why it is there.
"""
from __future__ import annotations

import numpy as np

from . import exact
from ..core.case import Case
from ..core.problem import (Condition, Dirichlet, Field, Interface, Material, Neumann, PhaseChange, Problem,
                            Robin)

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


def composite_1d() -> Problem:
    sol = exact.composite_1d()
    return Problem(name="composite-1d", extent=(1.0,), material=UNIT,
                   boundaries={"left": Dirichlet(_const(0.0)), "right": Dirichlet(_const(1.0))},
                   initial=_initial(sol, "composite-1d"), t_end=0.05, exact=sol,
                   interface=Interface(0.5, Material(10.0, 1.0)),
                   description="k = 1 | 10 split at x = 0.5, T(0)=0, T(1)=1; steady + first mode")


def contact_1d() -> Problem:
    sol = exact.contact_1d()
    return Problem(name="contact-1d", extent=(1.0,), material=UNIT,
                   boundaries={"left": Dirichlet(_const(1.0)), "right": Dirichlet(_const(0.0))},
                   initial=_initial(sol, "contact-1d"), t_end=0.1, exact=sol, exact_right=sol.right,
                   interface=Interface(0.4, UNIT, h_c=2.0),
                   description="imperfect contact h_c = 2 at x = 0.4, T(0)=1, T(1)=0; steady + first mode")


def composite_2d() -> Problem:
    """No exact solution: compared against a FEM P2 reference with its own error estimate."""
    sol = exact.composite_1d()
    initial = Field.function(lambda x, y, t: sol.steady(x) + sol.mode(x) * np.cos(np.pi * y),
                             "composite-2d:T_s(x)+X1(x)cos(pi y)", time_dependent=False)
    insulated = Neumann(_const(0.0))
    return Problem(name="composite-2d", extent=(1.0, 1.0), material=UNIT,
                   boundaries={"left": Dirichlet(_const(0.0)), "right": Dirichlet(_const(1.0)),
                               "bottom": insulated, "top": insulated},
                   initial=initial, t_end=0.05, interface=Interface(0.5, Material(10.0, 1.0)),
                   description="k = 1 | 10 split at x = 0.5, T(0,y)=0, T(1,y)=1, insulated y = 0, 1")


def _stefan(name: str, sol, solid: Material, liquid: Material, latent: float, T_m: float, text: str) -> Problem:
    t0, t1, length = 0.01, 1.01, 2.0
    far = Field.function(lambda x, y, t: sol(x, y, t), f"exact:{name}:far-field")
    return Problem(name=name, extent=(length,), material=solid,
                   boundaries={"left": Dirichlet(_const(-1.0)), "right": Dirichlet(far)},
                   initial=Field.function(lambda x, y, t: sol(x, y, t0), f"exact:{name}@t0", False),
                   t_end=t1, t_start=t0, exact=sol, exact_front=sol.front,
                   phase_change=PhaseChange(T_m=T_m, latent=latent, front=sol.front(t0), solid=solid, liquid=liquid),
                   description=text)


def stefan_1d() -> Problem:
    sol = exact.stefan_two_phase()
    return _stefan("stefan-1d", sol, Material(2.0, 1.0), Material(1.0, 1.0), 2.0, 0.0,
                   "two-phase Neumann solidification: wall T=-1, T_m=0, T_i=0.5, k_s=2, k_l=1, L=2")


def stefan_1phase_1d() -> Problem:
    sol = exact.stefan_one_phase()
    return _stefan("stefan-1phase-1d", sol, UNIT, UNIT, 1.0, 0.0,
                   "one-phase Neumann solidification: wall T=-1, T_m=T_i=0, k=1, L=1")


FIXED = "the boundary closures alone, against an exact eigenfunction solution"

CASES: tuple[Case, ...] = (
    Case("dirichlet-1d", dirichlet_1d, ("C1", "C2"), f"first-type edges: {FIXED}"),
    Case("neumann-1d", neumann_1d, ("C1", "C3"), f"second-type edges with a net flux through the slab: {FIXED}"),
    Case("robin-1d", robin_1d, ("C1", "C3"), f"an insulated edge and a third-type edge: {FIXED}"),
    Case("robin-dirichlet-1d", robin_dirichlet_1d, ("C1", "C3"),
         f"a first-type edge against a third-type edge: {FIXED}"),
    Case("dirichlet-2d", dirichlet_2d, ("C1", "C2"), f"first-type edges and corners in 2D: {FIXED}"),
    Case("neumann-2d", neumann_2d, ("C1", "C3"),
         f"four second-type edges (every corner joins two Neumann edges) in 2D: {FIXED}. It approaches "
         "second order slowly: its decay-rate error -2.17 dx^2 + 35 dx^3 has a large next term of the "
         "opposite sign (from the Eq. 7-8 closure and the band), and explicit Euler adds +1.23 dx^2 of the "
         "opposite sign, so C3 is decided on its Crank-Nicolson family with the two-term fit (docs/cases.md)"),
    Case("robin-2d", robin_2d, ("C1", "C3", "C6"), f"insulated and third-type edges meeting at corners in 2D: {FIXED}"),
    Case("mixed-2d", mixed_2d, ("C1", "C3", "C6"), f"all three edge types on one square: {FIXED}"),
    Case("composite-1d", composite_1d, ("C4",), "a perfect-contact interface with a tenfold jump of k"),
    Case("contact-1d", contact_1d, ("C4",), "an imperfect-contact interface (a temperature jump)"),
    Case("composite-2d", composite_2d, ("C4",),
         "a 2D interface with a k jump; no exact solution, so measured against a fine FEM P2 reference"),
    Case("stefan-1d", stefan_1d, ("C5",), "two-phase solidification with a moving front (Neumann's solution)"),
    Case("stefan-1phase-1d", stefan_1phase_1d, ("C5",),
         "one-phase solidification (liquid at the melting point) with a moving front"),
)


# --- manufactured cases (MMS): the data derived by solver.manufactured from a chosen field ----

MMS_TOML = {
    "mms-neumann-2d": '''
name = "mms-neumann-2d"
dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "neumann"
[boundary.right]
type = "neumann"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "neumann"
[manufactured]
T = "1 + sin(x + 2*y)*exp(-t) + x*y*t"
''',
    "mms-robin-corners-2d": '''
name = "mms-robin-corners-2d"
dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 2.0
rho_c = 2.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "robin"
h = "1 + 0.5*y"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "0.5 + exp(-t)*cos(1.2*x + 0.8*y) + 0.3*x*x*y*(1 + t)"
''',
    "mms-robin-1d": '''
name = "mms-robin-1d"
dim = 1
extent = [1.0]
t_end = 0.1
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "robin"
h = 0.5
[manufactured]
T = "1 + exp(-2*t)*sin(2*x + 0.5) + 0.5*x**2*t"
''',
    # T_left = F + k2 G, T_right = F + k1 G with G = 0 at x = a: continuity and k1 T_left' = k2 T_right'
    "mms-interface-2d": '''
name = "mms-interface-2d"
dim = 2
extent = [1.0, 1.0]
t_end = 0.05
materials = [ { k = 1.0, rho_c = 1.0 }, { k = 4.0, rho_c = 2.0 } ]
[interface]
x = 0.5
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "robin"
h = 2.0
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T_left = "1 + cos(y)*exp(-t) + 4*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)"
T_right = "1 + cos(y)*exp(-t) + 1*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)"
''',
}

MMS_PURPOSE = {
    "mms-neumann-2d": "manufactured: a non-separable field, four Neumann edges with fluxes varying along each "
                      "edge and in time, and a source",
    "mms-robin-corners-2d": "manufactured: Robin edges (one with h varying along it) meeting a Neumann and a "
                            "Dirichlet edge at the corners, time-dependent T_inf, k = rho_c = 2, a source",
    "mms-robin-1d": "manufactured: two Robin ends with time-dependent T_inf and a source",
    "mms-interface-2d": "manufactured: a 2D perfect-contact interface with a fourfold k jump (alpha 1 | 2), "
                        "a field varying along the interface, all three edge types",
}


def _manufactured_case(name: str):
    def build() -> Problem:
        from dataclasses import replace

        from ..core.case_file import load_case_text

        problem = load_case_text(MMS_TOML[name], f"builtin:{name}")
        return replace(problem, description=MMS_PURPOSE[name])
    build.__name__ = name.replace("-", "_")
    return build


CASES = CASES + (
    Case("mms-neumann-2d", _manufactured_case("mms-neumann-2d"), ("C3",), MMS_PURPOSE["mms-neumann-2d"]),
    Case("mms-robin-corners-2d", _manufactured_case("mms-robin-corners-2d"), ("C3",),
         MMS_PURPOSE["mms-robin-corners-2d"]),
    Case("mms-robin-1d", _manufactured_case("mms-robin-1d"), ("C3",), MMS_PURPOSE["mms-robin-1d"]),
    Case("mms-interface-2d", _manufactured_case("mms-interface-2d"), ("C4",), MMS_PURPOSE["mms-interface-2d"]),
)
