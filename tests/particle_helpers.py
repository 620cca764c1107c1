"""Helpers of the particle-method tests: the reduced system of a variant, and the row-by-row
forward-Euler kernel, the slow twin of ``solver.stepping._euler_steps_runs``."""
import numpy as np

from sphfdm.core.cut_lattice import CutLattice
from sphfdm.core.problem import Problem, lattice_spacing
from sphfdm.solver._jit import jit
from sphfdm.solver.affine import ReducedSystem
from sphfdm.solver.curved import assemble_curved
from sphfdm.solver.options import ParticleOptions
from sphfdm.core.lattice import Lattice
from sphfdm.solver.sph import assemble
from sphfdm.solver.stepping import StencilSplit
from sphfdm.solver.variants import ParticleVariant


def build_system(problem: Problem, lattice: Lattice, variant: ParticleVariant, kappa: float, normalize: bool,
                 laplacian: str = "eq5") -> ReducedSystem:
    """The reduced system dT/dt = A T + b(t) of the particle ``variant`` on ``lattice``."""
    return assemble(problem, lattice, variant, kappa, normalize, laplacian).system


def build_curved_system(problem: Problem, n: int, variant: ParticleVariant, kappa: float,
                        normalize: bool) -> tuple[ReducedSystem, np.ndarray]:
    """(reduced system, particle positions) of ``variant`` on the clipped lattice of a curved
    ``problem`` at n (``solver.curved``)."""
    cut = CutLattice.for_domain(problem.domain, lattice_spacing(problem, n))
    system, positions, _ = assemble_curved(problem, cut, variant, ParticleOptions(kappa=kappa, normalize=normalize))
    return system, positions


@jit
def _euler_steps(st_rows, row_stencil, offsets, weights, rest_rows, indptr, indices, data, T, b, dt,
                 steps):
    """``steps`` forward-Euler steps with constant forcing b, row by row (stencil row p by the
    stencil row_stencil[p] of ``offsets``, ``weights``); returns the new T."""
    nxt = np.empty_like(T)
    cur = T.copy()
    for _ in range(steps):
        for p in range(st_rows.size):
            i = st_rows[p]
            s = row_stencil[p]
            acc = b[i]
            for k in range(offsets.shape[1]):
                acc += weights[s, k] * cur[i + offsets[s, k]]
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
    return _euler_steps(split.stencil_rows, split.row_stencil, split.offsets, split.weights, split.rest_rows,
                        split.indptr, split.indices, split.data, np.asarray(T, dtype=float),
                        np.asarray(b, dtype=float), float(dt), int(steps))
