"""Numba flags in one place.

Kernels are cached on disk (``cache=True``) so a second process starts warm, run serially
(results are bitwise reproducible run to run), and never use ``fastmath``: the suite measures
rounding-sensitive error floors. One exception: the forward-Euler kernel
(``solver.stepping.contracted_jit``) allows FMA contraction and nothing else (no reassociation),
so each row keeps its order of terms and differs from mul + add by one rounding of each product
(bounded and tested): half its floating-point instructions, 1.6x in 2D under load.
"""
from __future__ import annotations

import numba

jit = numba.njit(cache=True, fastmath=False, nogil=True)
"""Decorator for every jitted kernel of the solver."""
