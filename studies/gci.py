"""Richardson extrapolation and the Grid Convergence Index (docs/method.md).

Procedure of Celik et al. (2008), "Procedure for estimation and reporting of uncertainty due
to discretization in CFD applications", J. Fluids Eng. 130, 078001, for three grids:

* representative size h_i = (V / N_i)^(1/d), grids sorted fine → coarse, h1 < h2 < h3;
  r21 = h2/h1, r32 = h3/h2 (need not be equal).
* ε21 = φ2 − φ1, ε32 = φ3 − φ2, s = sign(ε32/ε21); s < 0 means oscillatory convergence.
* apparent order by fixed-point iteration, starting from q = 0:
      p = |ln|ε32/ε21| + q(p)| / ln r21,   q(p) = ln((r21^p − s) / (r32^p − s)).
* φ21_ext = (r21^p φ1 − φ2) / (r21^p − 1)   (and φ32_ext likewise with r32, φ2, φ3).
* e21_a = |(φ1 − φ2)/φ1|,  e21_ext = |(φ21_ext − φ1)/φ21_ext|,
  GCI21 (= GCI_fine) = Fs e21_a / (r21^p − 1).
* GCI32 (= GCI_coarse) = Fs e32_a / (r32^p − 1), e32_a = |(φ2 − φ3)/φ2|: the same estimate for
  the middle grid. In the asymptotic range GCI32 / (r21^p GCI21) ≈ 1 (= φ1/φ2 for φ = φ0 + C h^p).

GCIs and relative errors are fractions (0.0217 = 2.17 %). Fs = 1.25 for three or more grids.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence


class GCIError(ValueError):
    """The three solutions do not determine an apparent order (no fixed point, ε = 0, ...)."""


@dataclass(frozen=True)
class GCIResult:
    h: tuple[float, float, float]          # fine, medium, coarse
    cells: tuple[float, float, float]
    phi: tuple[float, float, float]
    r21: float
    r32: float
    p: float
    iterations: int
    phi_ext: float                         # φ21_ext
    phi32_ext: float
    e21_a: float
    e21_ext: float
    gci_fine: float                        # GCI21
    gci_coarse: float                      # GCI32
    asymptotic_ratio: float                # GCI32 / (r21^p GCI21)
    oscillatory: bool


def apparent_order(eps21: float, eps32: float, r21: float, r32: float, tol: float = 1e-12,
                   max_iter: int = 500) -> tuple[float, int]:
    """Fixed point of p = |ln|ε32/ε21| + q(p)| / ln r21; returns (p, iterations)."""
    if eps21 == 0 or eps32 == 0 or not (math.isfinite(eps21) and math.isfinite(eps32)):
        raise GCIError(f"solution differences must be finite and non-zero (ε21={eps21}, ε32={eps32})")
    ratio = eps32 / eps21
    s = math.copysign(1.0, ratio)
    lr, l21, l32 = math.log(abs(ratio)), math.log(r21), math.log(r32)
    p = abs(lr) / l21
    hint = (f"; the iteration is not contractive for r32 > r21^2 ({r32:.4g} > {r21 ** 2:.4g})"
            if l32 > 2 * l21 else "")
    for it in range(1, max_iter + 1):
        # q(p) = ln((r21^p - s)/(r32^p - s)), written to stay finite for large p
        try:
            q = p * (l21 - l32) + math.log1p(-s * r21 ** -p) - math.log1p(-s * r32 ** -p)
        except (ValueError, OverflowError):
            raise GCIError(f"q(p) undefined at p={p:.6g} (r21={r21:.4g}, r32={r32:.4g}, "
                           f"s={s:+.0f}): the grids show no convergence") from None
        p_new = abs(lr + q) / l21
        if not p_new < 1e6:
            raise GCIError(f"apparent order diverged (p={p_new:.3g}) after {it} iterations{hint}")
        if abs(p_new - p) <= tol * max(1.0, p_new):
            return p_new, it
        p = p_new
    raise GCIError(f"apparent order: no fixed point within {max_iter} iterations (last p={p:.6g}){hint}")


def gci(cells: Sequence[float], phi: Sequence[float], dim: int, area_or_volume: float,
        Fs: float = 1.25, tol: float = 1e-12, max_iter: int = 500) -> GCIResult:
    """Three-grid GCI; ``cells`` and ``phi`` in any (matching) order, sorted fine → coarse here."""
    if len(cells) != 3 or len(phi) != 3:
        raise ValueError(f"need exactly three grids, got {len(cells)} cells and {len(phi)} values")
    if dim not in (1, 2, 3) or not area_or_volume > 0:
        raise ValueError(f"dim must be 1, 2 or 3 and the domain size positive (got {dim}, {area_or_volume})")
    pairs = sorted(zip(cells, phi), key=lambda cp: -float(cp[0]))
    (n1, f1), (n2, f2), (n3, f3) = ((float(n), float(f)) for n, f in pairs)
    if not (n1 > n2 > n3 > 0):
        raise ValueError(f"cell counts must be positive and distinct, got {sorted(cells)}")
    h1, h2, h3 = ((area_or_volume / n) ** (1.0 / dim) for n in (n1, n2, n3))
    r21, r32 = h2 / h1, h3 / h2
    eps21, eps32 = f2 - f1, f3 - f2
    p, iterations = apparent_order(eps21, eps32, r21, r32, tol, max_iter)
    a21, a32 = r21 ** p, r32 ** p
    phi21 = (a21 * f1 - f2) / (a21 - 1)
    phi32 = (a32 * f2 - f3) / (a32 - 1)
    e21_a, e32_a = abs((f1 - f2) / f1), abs((f2 - f3) / f2)
    g21, g32 = Fs * e21_a / (a21 - 1), Fs * e32_a / (a32 - 1)
    return GCIResult((h1, h2, h3), (n1, n2, n3), (f1, f2, f3), r21, r32, p, iterations, phi21,
                     phi32, e21_a, abs((phi21 - f1) / phi21), g21, g32, g32 / (a21 * g21),
                     eps32 / eps21 < 0)
