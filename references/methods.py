"""The reference methods as ``Method`` objects: ``fem-p1``, ``fem-p2`` (scikit-fem), ``fvm`` (FiPy)
and ``exact`` (the exact solution sampled on the lattice).

Fixed domains: ``references.fem`` and ``references.fvm`` (Crank-Nicolson by default); moving
fronts: the enthalpy references ``references.fem_stefan`` (fem-p1) and ``references.fvm_stefan``
(backward Euler, the only scheme their time-step rule has). Each strategy receives its options
instance (``references.options``) and resolves the scheme from the registry (``core.schemes``).
Steady problems: each method's own steady solve (``fem.steady_dofs``, ``fvm``'s steady equation),
``exact`` samples the steady exact solution.
FiPy is imported only when ``fvm`` runs.

Nonlinear problems (radiating walls, k(T), rho_c(T)): every method here declares ``nonlinear``;
fem-p1/fem-p2 solve them by Newton's method (``references.fem_nonlinear``), fvm by FiPy sweeps
(``references.fvm_nonlinear``), steady and transient, on every domain each method solves
(fvm: boxes in 1D-3D); ``exact`` samples the exact solution.

Curved and polygonal domains: ``fem-p1`` and ``fem-p2`` solve them on the body-fitted triangle
mesh of ``references.mesh`` (P2 with curved, isoparametric wall elements) and ``exact`` samples
the clipped lattice; ``fvm`` refuses them (``_fvm_domain``: FiPy's cell-centred fluxes do not
converge on that mesh, measured in ``tests/test_fvm_curved.py``, nor on Cartesian cut cells,
measured in docs/method.md).

3D boxes: ``fem-p1``/``fem-p2`` on hexahedra (trilinear Q1, triquadratic Q2; ``references.fem_assembly``),
``fvm`` on FiPy's ``Grid3D`` and ``exact`` on the 3D lattice, each with the 2D box's rules
(conditions by face name, sources, schemes and dt rules, band and volumes).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.band import DEFAULT_KAPPA
from ..core.front import ENTHALPY_DISCRETISATION
from ..core.method import Method, option
from ..core.problem import Problem, ProblemError
from ..core.solution import Solution
from .exact_method import solve_exact
from .fem import solve_fem
from .fem_stefan import solve_fem_stefan
from .options import FEM_DISCRETISATION, FVM_DISCRETISATION, EnthalpyReferenceOptions, ReferenceOptions


@dataclass(frozen=True)
class ExactOptions:
    """``exact`` takes kappa only to report the same band as the particle methods."""

    kappa: float = option(DEFAULT_KAPPA, "h/dx, the smoothing length in particle spacings (0.5 < kappa <= 8: "
                                         "the support 2h must reach the nearest neighbours)", bounds=(0.5, 8.0))


def _no_mushy(o) -> None:
    if getattr(o, "mushy", None) is not None:
        raise ProblemError("option 'mushy' applies to phase-change cases only")


def _fem(order: int):
    def solve(problem: Problem, n: int, o: ReferenceOptions) -> Solution:
        _no_mushy(o)
        return solve_fem(problem, n, order, o)
    return solve


def _fvm(problem: Problem, n: int, o: EnthalpyReferenceOptions) -> Solution:
    from .fvm import solve_fvm  # FiPy only when fvm runs
    _no_mushy(o)
    return solve_fvm(problem, n, o)


def _linear_fronts(problem: Problem) -> str | None:
    """The enthalpy references (moving fronts) have no nonlinear terms: refused, not dropped."""
    if problem.phase_change is None or not problem.nonlinear:
        return None
    return f"its phase-change strategy solves linear problems only (this one has {', '.join(problem.nonlinear)})"


def _fvm_domain(problem: Problem) -> str | None:
    if problem.domain.fits_lattice:
        return _linear_fronts(problem)
    return ("FiPy's two-point fluxes have no non-orthogonality correction, so on the triangle mesh or Cartesian "
            f"cut cells of a {problem.domain.shape} domain fvm does not converge (measured orders < 1)")


def _fvm_front(problem: Problem, n: int, o: EnthalpyReferenceOptions) -> Solution:
    from .fvm_stefan import solve_fvm_stefan
    return solve_fvm_stefan(problem, n, o)


def _has_exact(problem: Problem) -> str | None:
    return None if problem.exact is not None else "the case has no exact solution"


def _exact(problem: Problem, n: int, o: ExactOptions) -> Solution:
    return solve_exact(problem, n, o.kappa)


METHODS = (
    Method("fem-p1", "FEM reference: P1 (1D) / Q1 (2D, 3D hexahedra) Lagrange elements, theta-scheme (scikit-fem)",
           EnthalpyReferenceOptions, _fem(1), solve_fem_stefan, _linear_fronts, kind="reference",
           style={"color": "#E69F00", "marker": "v", "linestyle": (0, (5, 1.5))},
           discretisation=FEM_DISCRETISATION[1], front_discretisation=ENTHALPY_DISCRETISATION, steady=_fem(1),
           nonlinear=True),
    Method("fem-p2", "FEM reference: P2 (1D) / Q2 (2D, 3D hexahedra) Lagrange elements, theta-scheme (scikit-fem)",
           ReferenceOptions, _fem(2), None, kind="reference",
           style={"color": "#56B4E9", "marker": "P", "linestyle": (0, (3, 1, 1, 1, 1, 1))},
           discretisation=FEM_DISCRETISATION[2], steady=_fem(2), nonlinear=True),
    Method("fvm", "FiPy cell-centred finite volumes, theta-scheme, LU (reference); enthalpy method for fronts",
           EnthalpyReferenceOptions, _fvm, _fvm_front, _fvm_domain, kind="reference",
           style={"color": "#000000", "marker": "X", "linestyle": (0, (1, 1))},
           discretisation=FVM_DISCRETISATION, front_discretisation=ENTHALPY_DISCRETISATION, steady=_fvm,
           nonlinear=True),
    Method("exact", "the exact solution sampled on the lattice (no time stepping)",
           ExactOptions, _exact, _exact, _has_exact, kind="exact", steady=_exact, nonlinear=True,
           style={"color": "#777777", "marker": "*", "linestyle": "-"}),
)
