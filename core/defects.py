"""Documented test hooks that inject known defects, so the regression gate can prove it
catches them (``sphfdm gate --self-test``). Never active unless the environment variable
``SPHFDM_DEFECTS`` names them (comma-separated); worker processes inherit it. A name that is not
one of these is an error (``DefectError``); ``active_set()`` is the validated set.

* ``neumann-first-order``: the Eq. 7-8 Neumann closure degraded to the two-point closure
* ``robin-sign``:          the Robin closure with the sign of h flipped
* ``no-fdm-band``:         sph-fdm without its FDM boundary band (SPH everywhere)
* ``no-normalize``:        the moment normalisation of the Morris weights skipped
* ``corner-copy``:         a 2D corner particle (in 3D an edge or corner particle) copies its diagonal inward
                           neighbour instead of the corner rule (first order at the corners). The issue's example, one edge's closure only,
                           is no regression: the corner values feed no other row and either edge's closure is
                           second order (measured: mixed-2d n = 65 errors identical to all digits)
* ``interface-mean-k``:    the interface closure with the arithmetic-mean conductivity on both sides
* ``contact-sign``:        the contact law with the sign of h_c flipped
* ``stefan-speed``:        the Stefan condition's front speed 10 % too fast (latent heat / 1.1)
* ``cn-as-be``:            the particle methods' Crank-Nicolson steps taken with theta = 1 (backward
                           Euler): first order in time at dt ∝ dx
"""
from __future__ import annotations

import os

from .problem import ProblemError

KNOWN = ("neumann-first-order", "robin-sign", "no-fdm-band", "no-normalize", "corner-copy", "interface-mean-k",
         "contact-sign", "stefan-speed", "cn-as-be")
ENV = "SPHFDM_DEFECTS"


class DefectError(ProblemError):
    """``SPHFDM_DEFECTS`` names a defect that does not exist (one line naming the known ones): a
    misspelt defect would otherwise run clean while the user believes it injected."""


def active_set() -> frozenset[str]:
    """The defects ``SPHFDM_DEFECTS`` switches on (blank names ignored), validated: an unknown
    name is a ``DefectError``."""
    names = frozenset(d.strip() for d in os.environ.get(ENV, "").split(",") if d.strip())
    unknown = sorted(names - set(KNOWN))
    if unknown:
        raise DefectError(f"{ENV}: unknown defect{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(map(repr, unknown))} (known: {', '.join(KNOWN)})")
    return names


def active(name: str) -> bool:
    """Whether defect ``name`` is switched on by ``SPHFDM_DEFECTS`` (a ``DefectError`` if that
    names an unknown defect)."""
    if name not in KNOWN:
        raise ValueError(f"unknown defect {name!r}")
    return name in active_set()
