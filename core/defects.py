"""Documented test hooks that inject known defects, so the regression gate can prove it
catches them (``sphfdm gate --self-test``). Never active unless the environment variable
``SPHFDM_DEFECTS`` names them (comma-separated); worker processes inherit it.

* ``neumann-first-order``: the Eq. 7-8 Neumann closure degraded to the two-point closure
* ``robin-sign``:          the Robin closure with the sign of h flipped
* ``no-fdm-band``:         sph-fdm without its FDM boundary band (SPH everywhere)
* ``no-normalize``:        the moment normalisation of the Morris weights skipped
* ``corner-copy``:         a 2D corner particle copies its diagonal inward neighbour instead of the corner
                           rule (first order at the corners). The issue's example, one edge's closure only,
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

KNOWN = ("neumann-first-order", "robin-sign", "no-fdm-band", "no-normalize", "corner-copy", "interface-mean-k",
         "contact-sign", "stefan-speed", "cn-as-be")
ENV = "SPHFDM_DEFECTS"


def active(name: str) -> bool:
    """Whether defect ``name`` is switched on by ``SPHFDM_DEFECTS``."""
    if name not in KNOWN:
        raise ValueError(f"unknown defect {name!r}")
    return name in {d.strip() for d in os.environ.get(ENV, "").split(",")}
