"""The options of the particle methods, one frozen dataclass per method family.

A strategy receives its instance (``solver.methods``) and the Solution carries it resolved (the
dt factor the one used). The time schemes offered are those with a ``particle`` rule
(``core.schemes``); the moving-front strategies check theirs with their own rule.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.band import DEFAULT_KAPPA
from ..core.method import option
from ..core.schemes import default_scheme, scheme_names
from .disorder import MAX_JITTER, check_jitter
from .operators import LAPLACIANS

DISCRETISATION = "particle"
"""The time-step rule (``core.schemes``) of the particle methods on a static lattice."""


@dataclass(frozen=True)
class ParticleOptions:
    """Options of every particle method."""

    kappa: float = option(DEFAULT_KAPPA, "h/dx, the smoothing length in particle spacings (0.5 < kappa <= 8: "
                                         "the support 2h must reach the nearest neighbours)", bounds=(0.5, 8.0))
    normalize: bool = option(True, "moment-normalise the interior SPH Laplacian")
    scheme: str = option(default_scheme(DISCRETISATION).name, "time scheme", choices=scheme_names(DISCRETISATION))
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
