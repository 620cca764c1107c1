"""Setting up a curved domain: the clipped lattice, the band stencils, the wall relations and the
cut-cell volumes of sph-fdm on a disk of radius 1 m at dx = 1/256 (about 2e5 particles). The issue
asks for under 10 s on this machine; the work is O(N) (the lattice's own index arithmetic, a
k-d tree for the probes and the kernel's cell lists, never all pairs).

Skipped by default (``--benchmark-skip`` in the project's addopts); run with
``pytest tests/benchmarks/test_bench_curved.py --benchmark-only``.
"""
from sphfdm.core.cut_lattice import CutLattice
from sphfdm.core.domain import Disk
from sphfdm.core.problem import Dirichlet, Field, Material, Problem
from sphfdm.solver.curved import assemble_curved
from sphfdm.solver.options import ParticleOptions
from sphfdm.solver.variants import VARIANTS

DX = 1 / 256


def _setup(problem):
    cut = CutLattice.for_domain(problem.domain, DX)
    system, _, wall = assemble_curved(problem, cut, VARIANTS["sph-fdm"], ParticleOptions())
    return cut.size, len(wall), float(cut.volumes.sum()), system.A.nnz


def test_bench_disk_setup(benchmark):
    problem = Problem("disk", (2.0, 2.0), Material(1.0, 1.0), {"outer": Dirichlet(Field.constant(0.0))},
                      Field.constant(1.0), t_end=0.1, domain=Disk((0.0, 0.0), 1.0))
    particles, wall_points, area, nnz = benchmark.pedantic(_setup, args=(problem,), rounds=3, iterations=1)
    benchmark.extra_info.update(particles=particles, wall_points=wall_points, nnz=nnz)
    assert particles > 2e5 and abs(area - 3.14159265) < 1e-3
