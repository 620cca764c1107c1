"""The particle methods as ``Method`` objects: ``sph-fdm`` (the paper's) and its SPH baselines.

Each is a particle variant (``solver.variants``) solved on a static lattice by ``solver.sph``
(``fixed``, and ``steady``: the same assembly solved at rest, ``solver.steady``); ``sph-fdm`` tracks a moving front (``solver.stefan``) and ``sph`` solves it in
enthalpy form (``solver.enthalpy``). Every strategy receives the method's options instance
(``solver.options``). Nonlinear problems (radiating walls, k(T), rho_c(T)) on the box lattice go
to ``solver.nonlinear`` (every variant declares ``nonlinear``; ``sph-ghost`` through its
nonlinear mirror relations, ``solver.ghosts``). Adding a particle variant is one class in ``solver.variants``
and one ``Method`` here.
"""
from __future__ import annotations

from ..core.method import Method
from ..core.problem import Problem, ProblemError
from ..core.solution import Solution
from . import enthalpy, stefan
from .options import DISCRETISATION, EnthalpyParticleOptions, ParticleOptions, RawParticleOptions
from .curved import solve_curved
from .nonlinear import nonlinear_reason, solve_nonlinear
from .sph import solve_particles
from .variants import VARIANTS


def _fixed(name: str):
    """The static-lattice strategy of the particle variant ``name``."""
    variant = VARIANTS[name]

    def solve(problem: Problem, n: int, o: ParticleOptions) -> Solution:
        if getattr(o, "mushy", None) is not None:
            raise ProblemError("option 'mushy' applies to phase-change cases only")
        if not problem.domain.fits_lattice:
            return solve_curved(problem, n, variant, o)
        if problem.nonlinear:
            return solve_nonlinear(problem, n, variant, o)
        return solve_particles(problem, n, variant, o)
    return solve


def _interface_check(name: str):
    """Why the variant ``name`` cannot take a problem: its interface, its domain, then its
    nonlinearity (``solver.nonlinear``; asked only of the methods that declare ``nonlinear``)."""
    variant = VARIANTS[name]

    def supports(problem: Problem) -> str | None:
        return variant.interface_reason(problem) or variant.domain_reason(problem) or nonlinear_reason(problem)
    return supports


def _lattice_only(o: ParticleOptions) -> None:
    """The moving-front solvers run on the lattice with the Morris operator only."""
    if o.jitter != 0.0:
        raise ProblemError("option 'jitter' is not supported on moving-front (phase-change) cases: "
                           "the front solvers run on the lattice (use jitter = 0)")
    if o.laplacian != "eq5":
        raise ProblemError(f"option 'laplacian' = {o.laplacian!r} is not supported on moving-front "
                           "(phase-change) cases: the front solvers use the Morris operator (use eq5)")


def _front_tracking(problem: Problem, n: int, o: ParticleOptions) -> Solution:
    _lattice_only(o)
    return stefan.solve_front_tracking(problem, n, o)


def _enthalpy(problem: Problem, n: int, o: EnthalpyParticleOptions) -> Solution:
    _lattice_only(o)
    return enthalpy.solve_enthalpy(problem, n, o)


METHODS = (
    Method("sph-fdm", "SPH interior + FDM boundary band + Eq. 7-8 closures (the paper's method)",
           ParticleOptions, _fixed("sph-fdm"), _front_tracking, _interface_check("sph-fdm"),
           style={"color": "#0072B2", "marker": "o", "linestyle": "-"},
           discretisation=DISCRETISATION, front_discretisation=stefan.DISCRETISATION, steady=_fixed("sph-fdm"),
           nonlinear=True),
    Method("sph", "SPH with the kernel truncated at the boundary, two-point closures; enthalpy SPH for fronts",
           EnthalpyParticleOptions, _fixed("sph"), _enthalpy, _interface_check("sph"),
           style={"color": "#D55E00", "marker": "s", "linestyle": "--"},
           discretisation=DISCRETISATION, front_discretisation=enthalpy.DISCRETISATION, steady=_fixed("sph"),
           nonlinear=True),
    Method("sph-ghost", "SPH with mirror (ghost) particles outside the boundary",
           RawParticleOptions, _fixed("sph-ghost"), None, _interface_check("sph-ghost"),
           style={"color": "#CC79A7", "marker": "^", "linestyle": "-."}, discretisation=DISCRETISATION,
           steady=_fixed("sph-ghost"), nonlinear=True),
    Method("cspm", "corrected (CSPM) Laplacian everywhere, Eq. 7-8 closures",
           ParticleOptions, _fixed("cspm"), None, _interface_check("cspm"),
           style={"color": "#009E73", "marker": "D", "linestyle": ":"}, discretisation=DISCRETISATION,
           steady=_fixed("cspm"), nonlinear=True),
)
"""The particle methods, one per variant of ``solver.variants`` (its table says what each is)."""
