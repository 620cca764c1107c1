"""Numba flags in one place.

Kernels are cached on disk (``cache=True``) so a second process starts warm, run serially
(results are bitwise reproducible run to run), and never use ``fastmath``: the suite measures
rounding-sensitive error floors.
"""
from __future__ import annotations

import numba

jit = numba.njit(cache=True, fastmath=False, nogil=True)
"""Decorator for every jitted kernel of the solver."""
