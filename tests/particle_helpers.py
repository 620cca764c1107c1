"""Helpers of the particle-method tests: the reduced system of a variant, and the row-by-row
forward-Euler kernel, the slow twin of ``solver.stepping._euler_steps_runs``."""
import numpy as np

from sphfdm.core.problem import Problem
from sphfdm.solver._jit import jit
from sphfdm.solver.affine import ReducedSystem
from sphfdm.core.lattice import Lattice
from sphfdm.solver.sph import assemble
from sphfdm.solver.stepping import StencilSplit
from sphfdm.solver.variants import ParticleVariant


def build_system(problem: Problem, lattice: Lattice, variant: ParticleVariant, kappa: float, normalize: bool,
                 laplacian: str = "eq5") -> ReducedSystem:
    """The reduced system dT/dt = A T + b(t) of the particle ``variant`` on ``lattice``."""
    return assemble(problem, lattice, variant, kappa, normalize, laplacian).system


@jit
def _euler_steps(st_rows, offsets, weights, rest_rows, indptr, indices, data, T, b, dt, steps):
    """``steps`` forward-Euler steps with constant forcing b, row by row; returns the new T."""
    nxt = np.empty_like(T)
    cur = T.copy()
    for _ in range(steps):
        for p in range(st_rows.size):
            i = st_rows[p]
            acc = b[i]
            for k in range(offsets.size):
                acc += weights[k] * cur[i + offsets[k]]
            nxt[i] = cur[i] + dt * acc
        for p in range(rest_rows.size):
            i = rest_rows[p]
            acc = b[i]
            for q in range(indptr[p], indptr[p + 1]):
                acc += data[q] * cur[indices[q]]
            nxt[i] = cur[i] + dt * acc
        cur, nxt = nxt, cur
    return cur


def euler_steps_rowwise(split: StencilSplit, T: np.ndarray, b: np.ndarray, dt: float,
                        steps: int) -> np.ndarray:
    """``stepping.euler_steps`` by the row-by-row kernel (reference for tests and benchmarks)."""
    return _euler_steps(split.stencil_rows, split.offsets, split.weights, split.rest_rows,
                        split.indptr, split.indices, split.data, np.asarray(T, dtype=float),
                        np.asarray(b, dtype=float), float(dt), int(steps))
