"""Documented test hooks that inject known defects, so the regression gate can prove it
catches them (``sphfdm gate --self-test``). Never active unless the environment variable
``SPHFDM_DEFECTS`` names them (comma-separated); worker processes inherit it.

* ``neumann-first-order``: the Eq. 7-8 Neumann closure degraded to the two-point closure
* ``robin-sign``:          the Robin closure with the sign of h flipped
* ``no-fdm-band``:         sph-fdm without its FDM boundary band (SPH everywhere)
* ``no-normalize``:        the moment normalisation of the Morris weights skipped
"""
from __future__ import annotations

import os

KNOWN = ("neumann-first-order", "robin-sign", "no-fdm-band", "no-normalize")
ENV = "SPHFDM_DEFECTS"


def active(name: str) -> bool:
    """Whether defect ``name`` is switched on by ``SPHFDM_DEFECTS``."""
    if name not in KNOWN:
        raise ValueError(f"unknown defect {name!r}")
    return name in {d.strip() for d in os.environ.get(ENV, "").split(",")}
