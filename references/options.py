"""The options of the FEM and FVM references, and the time-step rules (``core.schemes``
discretisations) of their fixed-domain strategies (the enthalpy references on moving fronts take
``core.front.ENTHALPY_DISCRETISATION``).

``scheme`` None is the discretisation's default scheme (cn on fixed domains, be with a moving
front); ``dt_factor`` None is the default C of that scheme's rule. A strategy receives its options
instance and returns it resolved in the Solution (``dataclasses.replace``).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.front import ENTHALPY_DISCRETISATION
from ..core.method import option
from ..core.schemes import default_scheme, scheme_names

FEM_DISCRETISATION = {1: "fem-p1", 2: "fem-p2"}
"""The FEM references' rule by element order."""
FVM_DISCRETISATION = "fvm"


@dataclass(frozen=True)
class ReferenceOptions:
    """Options of the FEM and FVM references."""

    scheme: str | None = option(None, f"time scheme (default {default_scheme(FVM_DISCRETISATION).name}; "
                                      f"{default_scheme(ENTHALPY_DISCRETISATION).name} on moving fronts)",
                                choices=scheme_names(FVM_DISCRETISATION))
    dt_factor: float | None = option(None, "time-step factor C of the method's dt rule", bounds=(0.0, None))


@dataclass(frozen=True)
class EnthalpyReferenceOptions(ReferenceOptions):
    """Options of the references with an enthalpy moving-front strategy."""

    mushy: float | None = option(None, "enthalpy baselines: width of the mushy interval (K); phase-change "
                                       "cases only")
