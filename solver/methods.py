"""The particle methods as ``Method`` objects: ``sph-fdm`` (the paper's) and its SPH baselines.

Each is a variant of ``solver.sph`` on a static lattice (``fixed``); ``sph-fdm`` tracks a moving
front (``solver.stefan``) and ``sph`` solves it in enthalpy form (``solver.enthalpy``). Adding a
particle variant is one entry of ``solver.sph.VARIANTS`` and one ``Method`` here.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.band import DEFAULT_KAPPA
from .enthalpy import solve_enthalpy
from .disorder import MAX_JITTER, check_jitter
from ..core.method import Method, option
from .operators import LAPLACIANS
from ..core.problem import Problem, ProblemError
from ..core.solution import Solution
from .sph import VARIANTS, interface_reason, solve_particles
from .stefan import solve_front_tracking
from .stepping import SCHEMES


@dataclass(frozen=True)
class ParticleOptions:
    """Options of every particle method."""

    kappa: float = option(DEFAULT_KAPPA, "h/dx, the smoothing length in particle spacings (0.5 < kappa <= 8: "
                                         "the support 2h must reach the nearest neighbours)", bounds=(0.5, 8.0))
    normalize: bool = option(True, "moment-normalise the interior SPH Laplacian")
    scheme: str = option("explicit", "time scheme", choices=tuple(SCHEMES))
    dt_factor: float | None = option(None, "time-step factor: explicit = fraction of the stable step (<= 1); "
                                           "be/cn: dt = C dx L/alpha", bounds=(0.0, None))
    jitter: float = option(0.0, f"move each particle outside the lattice band by a uniform random offset of at most "
                                f"jitter*dx per axis (0 <= jitter < {MAX_JITTER}; 0 = the lattice)")
    seed: int = option(0, "random seed of the jitter (numpy PCG64): the same seed gives the same particles",
                       bounds=(-1, None))
    laplacian: str = option("eq5", "interior Laplacian: eq5 (Morris, paper Eq. 5), eq4 (kernel second derivative, "
                                   "paper Eq. 4), fatehi (consistent, Fatehi & Manzari 2011)", choices=LAPLACIANS)

    def __post_init__(self) -> None:
        # [0, 0.5) is not a (lo, hi] bound: checked here, when the options are made (one line).
        check_jitter(self.jitter, self.seed)


@dataclass(frozen=True)
class RawParticleOptions(ParticleOptions):
    """The baselines' options: the raw (paper-literal) Morris interior by default."""

    normalize: bool = option(False, "moment-normalise the interior SPH Laplacian")


@dataclass(frozen=True)
class EnthalpyParticleOptions(RawParticleOptions):
    """``sph``'s options: its enthalpy form on moving fronts has a mushy interval."""

    mushy: float | None = option(None, "enthalpy baselines: width of the mushy interval (K); phase-change "
                                       "cases only")


def _fixed(name: str):
    """The static-lattice strategy of particle variant ``name``."""
    def solve(problem: Problem, n: int, o: ParticleOptions) -> Solution:
        if getattr(o, "mushy", None) is not None:
            raise ProblemError("option 'mushy' applies to phase-change cases only")
        return solve_particles(problem, n, name, o.kappa, o.normalize, o.scheme, o.dt_factor,
                               o.jitter, o.seed, o.laplacian)
    return solve


def _lattice_only(o: ParticleOptions) -> None:
    """The moving-front solvers run on the lattice with the Morris operator only."""
    if o.jitter != 0.0:
        raise ProblemError("option 'jitter' is not supported on moving-front (phase-change) cases: "
                           "the front solvers run on the lattice (use jitter = 0)")
    if o.laplacian != "eq5":
        raise ProblemError(f"option 'laplacian' = {o.laplacian!r} is not supported on moving-front "
                           "(phase-change) cases: the front solvers use the Morris operator (use eq5)")


def _interface_check(name: str):
    return lambda problem: interface_reason(problem, VARIANTS[name])


def _front_tracking(problem: Problem, n: int, o: ParticleOptions) -> Solution:
    _lattice_only(o)
    return solve_front_tracking(problem, n, o.kappa, o.normalize, o.scheme, o.dt_factor)


def _enthalpy(problem: Problem, n: int, o: EnthalpyParticleOptions) -> Solution:
    _lattice_only(o)
    return solve_enthalpy(problem, n, o.kappa, o.normalize, o.scheme, o.dt_factor, o.mushy)


METHODS = (
    Method("sph-fdm", "SPH interior + FDM boundary band + Eq. 7-8 closures (the paper's method)",
           ParticleOptions, _fixed("sph-fdm"), _front_tracking, _interface_check("sph-fdm"),
           style={"color": "#0072B2", "marker": "o", "linestyle": "-"}),
    Method("sph", "SPH with the kernel truncated at the boundary, two-point closures; enthalpy SPH for fronts",
           EnthalpyParticleOptions, _fixed("sph"), _enthalpy, _interface_check("sph"),
           style={"color": "#D55E00", "marker": "s", "linestyle": "--"}),
    Method("sph-ghost", "SPH with mirror (ghost) particles outside the boundary",
           RawParticleOptions, _fixed("sph-ghost"), None, _interface_check("sph-ghost"),
           style={"color": "#CC79A7", "marker": "^", "linestyle": "-."}),
    Method("cspm", "corrected (CSPM) Laplacian everywhere, Eq. 7-8 closures",
           ParticleOptions, _fixed("cspm"), None, _interface_check("cspm"),
           style={"color": "#009E73", "marker": "D", "linestyle": ":"}),
)
