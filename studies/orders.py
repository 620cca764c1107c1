"""Observed orders of convergence (SPEC §5)."""
from __future__ import annotations

import numpy as np


def pairwise_orders(dx: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """p_k = ln(e_{k-1}/e_k) / ln(dx_{k-1}/dx_k) for consecutive levels (length len(dx) - 1)."""
    dx = np.asarray(dx, dtype=float)
    errors = np.asarray(errors, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(errors[:-1] / errors[1:]) / np.log(dx[:-1] / dx[1:])
