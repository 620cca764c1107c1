"""The ``fvm`` reference: cell-centred finite volumes with FiPy.

Grid. ``Grid1D`` / ``Grid2D`` / ``Grid3D`` with square (cubic) cells of size dx = ``lattice_spacing(problem, n)``
= 1/(n - 1), i.e. n - 1 cells per unit length (L/dx cells along an axis of length L); the
cell centres sit at (i + 1/2) dx, halfway between the SPH lattice nodes x_i = i dx. The grid
is built from arrays of spacings so FiPy uses its non-uniform grid classes: the uniform ones
lack ``_cellDistanceVectors``, which the Robin recipe needs (FiPy issue 706).

Equation, per cell P of volume V_P (two-point fluxes, second order on this orthogonal grid):

    rho_c dT_P/dt V_P = sum_f k_f (T_N - T_P) / d_PN A_f + q_P V_P,   k_f harmonic mean of k

with k and rho_c CellVariables (``k.harmonicFaceValue`` keeps the flux exact across a jump of
k at a face). Boundary faces, n the outward normal (conventions of ``solver.problem``):

* Dirichlet T = g: ``T.constrain(g, faces)``; FiPy's flux is k (g - T_P) / (dx/2).
* Neumann k dT/dn = q_in: ``T.faceGrad.constrain((q_in / k) n, faces)``, flux q_in A_f.
* Robin -k dT/dn = h (T - T_inf): FiPy's documented recipe ("Applying Robin boundary
  conditions" with a = h n, b = k, g = h T_inf): k_f is zeroed on Robin faces and the flux
  k h (T_inf - T_P) / (k + h d_Pf), from T_f = T_P + d_Pf dT/dn (d_Pf = dx/2), enters as an
  explicit divergence source plus an ``ImplicitSourceTerm``.

Time. theta-scheme, ``be`` (theta = 1) or ``cn`` (theta = 1/2, the default). The implicit part
(``DiffusionTerm``, Robin ``ImplicitSourceTerm``) has weight theta and the boundary data at
t + dt; the explicit part (``ExplicitDiffusionTerm`` and the Robin sink acting on T.old) has
weight 1 - theta and the data at t; the source is theta q(t + dt) + (1 - theta) q(t). T.old
carries its own Dirichlet and Neumann constraints at t: without them FiPy's explicit half sees
insulated faces (FiPy issues 487, 540; measured: first order on dirichlet-1d, no convergence on
neumann-1d). Time-dependent data are re-evaluated every step.

Time step (``core.schemes``, rule ``fvm``): cn dt = C dx L / alpha_max (C = 0.05, L the largest
extent, alpha_max the largest k/rho_c, both materials of an interface), be dt = C dx^2 / alpha_max
(C = 0.5), so the temporal error is O(dx^2) for both; ``dt_factor`` overrides C. The number of
steps is the fewest of at most dt over the span, dt shrunk to land on t_end. Measured temporal /
spatial L2 error (against a 16x smaller step) on the eight builtin cases at n = 17...81: cn <= 0.10
(worst dirichlet-2d; C = 0.1 gives 0.39); be 1.5-6 (dirichlet-1d, robin-1d, dirichlet-2d at
n = 21, 41), so be keeps the order but not the split.

Steady problems (``Problem.steady``): FiPy's steady equation, DiffusionTerm (and the Robin
terms) + source == 0, the same terms at theta = 1 without the TransientTerm, solved once by
``CachedLU`` (the same LU / CG policy and stopping rule as a step); dt None, 0 steps.

Linear solver: FiPy's ``LinearLUSolver`` algorithm (sparse LU with residual refinement), so
that no iterative solver can return an unconverged answer; a step whose refinement does not
reach |L x - b| <= 1e-10 |b| raises ``FVMSolveError``. The problem is linear with static
coefficients and a constant dt, so FiPy's matrix L is the same every step; FiPy itself would
re-assemble it and ``LinearLUSolver`` re-factorise it every step (FiPy's ``cacheMatrix`` only
keeps a copy, it does not skip the assembly). ``CachedLU`` therefore takes FiPy's assembled L
and right-hand side b once (``Term._prepareLinearSystem``), factorises L once with the options
of ``LinearLUSolver`` (scaled by 1/max|diag|, ``splu`` with COLAMD, relax 1, panel 10) and runs
the same refinement loop every step (same start x = T^m, same stopping rule).

3D grids (``STEP_SOLVER``, ``core.linear_solve``): the LU's fill-in grows faster than N, so on a
3D grid of 16^3 cells or more (n >= 17 on the unit cube) the scaled L is solved by
Jacobi-preconditioned CG instead. L is symmetric positive
definite there (two-point fluxes on cubic cells, a diagonal transient, Dirichlet and Robin
terms: symmetric to the last bit, tested). The stopping rule is FiPy's, unchanged: the same
start x = T^m and the same test on the true residual, |L x - b| <= 1e-10 |b| (checked after
CG stops, restarting from x if it misses); what differs is how x is improved: CG iterations (at
most ``core.linear_solve.MAX_ITERATIONS`` per start, three starts) instead of at most 10 LU
refinement sweeps. A solve that misses the rule raises ``FVMSolveError``, as before.
Measurements: docs/solvers.md.

The right-hand side b is affine in T^m (FiPy's explicit diffusion takes T's cell values, equal
to T.old = T^m when a step starts, and T.old's face constraints) and in the data a step re-sets:
b = R T^m + sum_v D_v v + c (``fvm_rhs``). R (FiPy's transient, explicit-diffusion and explicit
Robin-sink parts), each D_v and c are read from FiPy's own assembly by probing, and the map is
checked against FiPy's b for random T.old and data (1e-12 relative, else FiPy assembles b each
step). With static data nothing but T^m is probed. With time-dependent boundary data or source
the data are probed too where that takes fewer assemblies than the run has steps
(``fvm_rhs.probe_count``: 12 in 1D, 20 in 2D, 28 in 3D with CN), else FiPy assembles b every
step, still with the one factorisation. Off the box grid (the triangle meshes of curved
domains) b is assembled every step. Measured against the per-step FiPy solve: max relative
difference <= 1e-13 on all builtin fixed-domain cases and the manufactured problems of
``tests/test_fvm.py``, 2.2e-13 on mms-robin-1d at n = 321 (640 steps)
(``tests/test_reference_speed_equivalence.py``).

Reconstruction (``Solution.interpolant``, points (m, d) -> values (m,)): the cell
values are extended by values on the boundary lines x = 0, Lx (and y = 0, Ly): the Dirichlet
data, or for Neumann / Robin the quadratic T(s) through the two nearest cell centres (s = dx/2,
3 dx/2 along the inward normal s) that satisfies the condition at s = 0, which gives

    T_b = (k (9 T_1 - T_2) + 3 dx gamma) / (8 k + 3 dx beta)   for   k dT/ds = beta T_b - gamma,

beta = 0, gamma = q_in (Neumann); beta = h, gamma = h T_inf (Robin). In 2D the x-edges are
closed first, then the y-edge closures are applied to the extended columns, which closes the
corners; a corner with a Dirichlet x-edge and a non-Dirichlet y-edge takes the x-edge value.
In 3D the z-faces are closed last, from the x- and y-closed values, and a point on several faces
(an edge or a corner) takes the value of the last closure (z over y over x) unless that face is
not Dirichlet and an earlier one there is: then the datum of the last such Dirichlet face (the 2D
rule, generalised). The field is (bi/tri)linear on the tensor grid of cell centres and boundary
planes: second order. In 3D the data are called with z (``core.problem.Field``).

Interfaces (``Problem.interface``, a straight line x = a). Cells take the material of their
centre (left material for x_c < a). As in the particle methods a must be a whole number of dx
(``core.lattice.interface_column``, here with at least 2 cells to each wall), so x = a is a
cell FACE. Face diffusion coefficient: ``k.harmonicFaceValue`` everywhere, which at the
interface face is 2 k1 k2/(k1 + k2), i.e. the series conductance of the two half cells
k_eff/dx = 1/(dx/(2 k1) + dx/(2 k2)): exact for perfect contact. Imperfect contact (h_c): the
interface faces get the series conductance of the two half cells and the contact,

    k_eff/dx = 1 / (dx/(2 k1) + 1/h_c + dx/(2 k2)),

set directly as the value of the face coefficient (a FaceVariable) on those faces. Both are
exact for piecewise-linear steady states (tested) and second order in L2 (measured, tests).
Cell centres never sit on x = a, so ``Solution.interface.T_right`` equals ``values``;
``Solution.interface.band`` marks the cells whose centre is within 2.4 dx of x = a, and
``band`` includes them (boundary and interface band, as the particle methods). Interface
values from the flux F = k_eff (T_R - T_L)/dx through the face (T_L, T_R the cells at a -+ dx/2,
F = k dT/dx), linear from each cell centre with that side's slope F/k:

    T^- = T_L + F dx/(2 k1),    T^+ = T_R - F dx/(2 k2)

(T^- = T^+ = (k1 T_L + k2 T_R)/(k1 + k2) for perfect contact, T^- - T^+ = -F/h_c with contact).
F is first-order accurate (the exact second derivatives jump at a) and enters with a factor
dx/2, so T^-+ are second order. ``Solution.interpolant`` is then piecewise (bi)linear on the
tensor grid [0, centres, a] and [a, centres, L] of each side and returns the LEFT limit at
x = a; ``Solution.interpolant_right`` returns the right limit there (elsewhere the same). In 2D
each side is closed along x at its wall and then along y (the corner rule above); the interface
values are then computed by the formula above from the (y-closed) columns at a -+ dx/2, rows on
the y-edges included, except that a Dirichlet y-edge with perfect contact gives its datum at
(a, y_edge) (the rule of the particle methods, ``solver.interface``).

Nonlinear problems (``Problem.nonlinear``: radiating walls, k(T), rho_c(T)):
``NonlinearEquation``, the same theta-scheme with the coefficients of ``fvm_nonlinear`` re-set
before every FiPy sweep, swept per step (steady: once) to that module's residual rule, each sweep
one ``CachedLU`` solve (assembled and factorised per sweep). The explicit diffusion of T^m is
div(k_f grad T^m) from T.old's face gradient (``ExplicitDiffusionTerm`` multiplies the current
iterate's cell values, which a sweep changes); forced through this code, a linear problem gives
the linear code's answer to 1e-14 (tested). A steady Solution's ``steps`` is its sweep count;
the reconstruction's wall closure at a radiating wall solves the nonlinear closure for T_b
(``fvm_nonlinear.wall_temperature``), with k the wall cell's k(T). Linear problems do not enter
this code.

Phase change (``Problem.phase_change``): ``fvm``'s moving-front strategy is
``references.fvm_stefan`` (enthalpy method, backward Euler only; option ``mushy``). ``scheme``
defaults to cn without and be with a phase change (the default schemes of the two rules);
``mushy`` is an error without one.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from fipy import (
    CellVariable,
    DiffusionTerm,
    ExplicitDiffusionTerm,
    FaceVariable,
    Grid1D,
    Grid2D,
    Grid3D,
    ImplicitSourceTerm,
    TransientTerm,
)
from fipy.solvers.scipy import LinearLUSolver
from scipy.interpolate import RegularGridInterpolator

from ..core.band import band_mask as nodes_in_band
from ..core.band import near_line
from ..core.lattice import Lattice, interface_column
from ..core.linear_solve import KRYLOV_FROM_3D, Direct, Krylov, SizeRule, SolveError, extrapolate
from ..core.problem import (SIGMA, Dirichlet, Neumann, Problem, ProblemError, Robin, TemperatureLaw, check_span,
                            initial_values, lattice_spacing)
from ..core.schemes import scheme_for
from ..core.solution import InterfaceFields, Solution
from .fvm_nonlinear import SWEEP_START_ORDER, Sweeps, wall_temperature
from .fvm_rhs import WallFaces, probe_colours, probe_count, probe_rhs
from .mesh import domain_length, triangulate, wall_band
from .options import FVM_DISCRETISATION, ReferenceOptions

LU_TOLERANCE = 1e-10
LU_ITERATIONS = 10
STEP_SOLVER = SizeRule(direct=Direct(permc_spec="COLAMD", relax=1, panel_size=10),
                       krylov=Krylov("cg", "jacobi", rtol=LU_TOLERANCE), krylov_from=KRYLOV_FROM_3D)
"""FiPy's LU (its pivot threshold max|diag| set per matrix) in 1D and 2D and on 3D grids of fewer
than 16^3 cells, where it costs what CG costs (measured at n = 9, 17: docs/solvers.md) and equals
FiPy's own per-step solve to 1e-13; CG to the same stopping rule from 16^3 cells (module doc)."""
MIN_CELLS = 2
"""Cells between the interface and each wall (the wall closure of the interpolation uses two)."""


class FVMSolveError(RuntimeError):
    """The LU solve of a time step did not reach its residual tolerance."""


def make_mesh(problem: Problem, n: int):
    """(mesh, dx): square cells of size dx = 1/(n - 1), built from arrays of spacings (the
    triangle mesh of ``curved_mesh`` off the box)."""
    dx = lattice_spacing(problem, n)
    if not problem.domain.fits_lattice:
        return curved_mesh(problem.domain, dx), dx
    cells = [int(round(L / dx)) for L in problem.extent]
    if min(cells) < 2:
        raise ProblemError(f"fvm needs at least 2 cells per axis, got {cells} at n = {n}")
    if problem.dim == 1:
        return Grid1D(dx=np.full(cells[0], dx)), dx
    if problem.dim == 3:
        return Grid3D(dx=np.full(cells[0], dx), dy=np.full(cells[1], dx), dz=np.full(cells[2], dx)), dx
    return Grid2D(dx=np.full(cells[0], dx), dy=np.full(cells[1], dx)), dx


def curved_mesh(domain, dx: float):
    """FiPy's ``Mesh2D`` of the triangle mesh of ``references.mesh`` (faces = the triangles' edges,
    each once), with ``wall_faces`` (segment name -> exterior face mask) attached."""
    from fipy.meshes.mesh2D import Mesh2D

    tri = triangulate(domain, dx)
    ends = np.sort(np.concatenate([tri.triangles[:, [0, 1]], tri.triangles[:, [1, 2]], tri.triangles[:, [2, 0]]]),
                   axis=1)
    faces, cell_faces = np.unique(ends, axis=0, return_inverse=True)
    mesh = Mesh2D(tri.vertices.T.copy(), faces.T.copy(), cell_faces.ravel().reshape(3, -1))
    index = {tuple(f): i for i, f in enumerate(faces)}
    segment = -np.ones(len(faces), dtype=np.int64)
    for edge, k in zip(np.sort(tri.edges, axis=1), tri.edge_segments):
        segment[index[tuple(edge)]] = k
    mesh.wall_faces = {name: segment == k for k, name in enumerate(domain.names)}
    return mesh


def wall_faces(problem: Problem, mesh) -> dict[str, np.ndarray]:
    """Boundary segment name -> mask of its exterior faces."""
    if not problem.domain.fits_lattice:
        return mesh.wall_faces
    faces = {"left": mesh.facesLeft.value, "right": mesh.facesRight.value}
    if problem.dim >= 2:
        faces.update(bottom=mesh.facesBottom.value, top=mesh.facesTop.value)
    if problem.dim == 3:  # FiPy's front is z = 0, its back z = Lz, as FACES_3D
        faces.update(front=mesh.facesFront.value, back=mesh.facesBack.value)
    return faces


def _xy(points: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """x, y rows of a (d, m) coordinate array (y = 0 in 1D)."""
    return points[0], points[1] if dim >= 2 else np.zeros_like(points[0])


def _z(points: np.ndarray, dim: int) -> np.ndarray | None:
    """The z row of a (d, m) coordinate array in 3D (the fields' z argument), else None."""
    return points[2] if dim == 3 else None


class BoundaryData:
    """The boundary data of every edge at one time level, held in FiPy FaceVariables.

    ``value``: g on Dirichlet faces; ``grad``: (q_in / k_f) n on Neumann faces (rank 1);
    ``robin_g``: h T_inf on Robin faces. ``update(t)`` re-evaluates them if any depends on t.
    """

    def __init__(self, problem: Problem, mesh, k_face: np.ndarray, t: float):
        self.problem = problem
        self.faces = wall_faces(problem, mesh)
        self.x, self.y = _xy(mesh.faceCenters.value, problem.dim)
        self.z = _z(mesh.faceCenters.value, problem.dim)
        self.k_face = k_face
        self.normals = np.asarray(mesh.faceNormals)
        self.value = FaceVariable(mesh=mesh, value=0.0)
        self.grad = FaceVariable(mesh=mesh, rank=1, value=0.0)
        self.robin_g = FaceVariable(mesh=mesh, value=0.0)
        self.varies = any(getattr(c, name).time_dependent for c in problem.boundaries.values()
                          for name in ("value", "flux_in", "T_inf") if hasattr(c, name))
        self._set(t)

    def mask(self, kind: type) -> np.ndarray:
        """Boolean face mask of the edges with conditions of class ``kind``."""
        mask = np.zeros(len(self.x), dtype=bool)
        for edge, cond in self.problem.boundaries.items():
            if isinstance(cond, kind):
                mask |= self.faces[edge]
        return mask

    def edge_data(self, kind: type, name: str, t: float) -> np.ndarray:
        """Field ``name`` of the ``kind`` conditions on their faces (zero elsewhere)."""
        out = np.zeros(len(self.x))
        for edge, cond in self.problem.boundaries.items():
            if isinstance(cond, kind):
                f = self.faces[edge]
                out[f] = getattr(cond, name)(self.x[f], self.y[f], t, None if self.z is None else self.z[f])
        return out

    def update(self, t: float) -> None:
        if self.varies:
            self._set(t)

    def reset(self, k_face: np.ndarray, t: float) -> None:
        """The data at t with the face conductivity ``k_face`` (a k(T) changes it every sweep)."""
        self.k_face = k_face
        self._set(t)

    def _set(self, t: float) -> None:
        self.value.setValue(self.edge_data(Dirichlet, "value", t))
        self.grad.setValue(self.edge_data(Neumann, "flux_in", t) / self.k_face * self.normals)
        self.robin_g.setValue(self.edge_data(Robin, "h", t) * self.edge_data(Robin, "T_inf", t))


def robin_terms(mesh, data: BoundaryData, k: CellVariable,
                t0: float) -> tuple[FaceVariable, CellVariable]:
    """FiPy's Robin coefficient R = mask k_f n / (d_Pf . a + k_f), a = h n, and its sink div(R h).

    The Robin face flux into a cell is then div(R g) - div(R h) T_P with g = h T_inf.
    """
    return robin_coefficient(mesh, data.mask(Robin), k.harmonicFaceValue,
                             FaceVariable(mesh=mesh, value=data.edge_data(Robin, "h", t0)))


def robin_coefficient(mesh, faces: np.ndarray, k_f, h: FaceVariable) -> tuple[FaceVariable, CellVariable]:
    """(R, div(R h)) of ``robin_terms`` on the faces ``faces`` for the face conductivity ``k_f``
    and the Robin coefficient ``h`` (FaceVariables: a nonlinear problem re-sets them per sweep)."""
    n = FaceVariable(mesh=mesh, value=mesh.faceNormals, rank=1)
    d_pf = FaceVariable(mesh=mesh, rank=1,
                        value=mesh._faceToCellDistanceRatio * mesh.cellDistanceVectors)
    a = h * n
    coeff = FaceVariable(mesh=mesh, value=faces) * k_f * n / (d_pf.dot(a) + k_f)
    return coeff, (coeff * n.dot(a)).divergence


def build_equation(problem: Problem, mesh, T: CellVariable, k: CellVariable,
                   rho_c: CellVariable, theta: float, k_face: FaceVariable | None = None, steady: bool = False):
    """The theta-scheme equation (module doc) and ``update(t, t_new)`` setting its data; with
    ``steady`` (and theta = 1) FiPy's steady equation DiffusionTerm + sources == 0.

    ``k_face``: the face diffusion coefficient (default ``k.harmonicFaceValue``; with a contact
    interface, ``face_conductivity``)."""
    if k_face is None:
        k_face = k.harmonicFaceValue
    k_face_values = np.asarray(k_face.value)
    t0 = problem.t_start
    new = BoundaryData(problem, mesh, k_face_values, t0)
    old = BoundaryData(problem, mesh, k_face_values, t0) if theta < 1.0 else None
    robin_faces = new.mask(Robin)
    gamma = k_face * FaceVariable(mesh=mesh, value=~robin_faces)
    rhs = DiffusionTerm(coeff=theta * gamma)
    levels = [(T, theta, new)] + ([(T.old, 1.0 - theta, old)] if old is not None else [])
    for var, _, data in levels:
        var.constrain(data.value, where=data.mask(Dirichlet))
        var.faceGrad.constrain(data.grad, where=data.mask(Neumann))
    if old is not None:
        rhs += ExplicitDiffusionTerm(coeff=(1.0 - theta) * gamma)
    explicit = []  # cell sources, summed into one term: FiPy re-assembles every term each step
    if robin_faces.any():
        robin, sink = robin_terms(mesh, new, k, t0)
        rhs -= ImplicitSourceTerm(coeff=theta * sink)
        explicit += [weight * (robin * data.robin_g).divergence for _, weight, data in levels]
        if old is not None:
            explicit.append(-(1.0 - theta) * sink * T.old)
    q = problem.source
    x, y = _xy(mesh.cellCenters.value, problem.dim)
    z = _z(mesh.cellCenters.value, problem.dim)
    source = CellVariable(mesh=mesh, value=0.0 if q is None else q(x, y, t0, z))
    if q is not None:
        explicit.append(source)
    if explicit:
        rhs += sum(explicit[1:], explicit[0])

    def update(t: float, t_new: float) -> None:
        new.update(t_new)
        if old is not None:
            old.update(t)
        if q is not None and q.time_dependent:
            source.setValue(theta * q(x, y, t_new, z) + (1.0 - theta) * q(x, y, t, z))

    update.data = tuple(v for data in (new, old) if data is not None and data.varies
                        for v in (data.value, data.grad, data.robin_g))
    update.data += (source,) if q is not None and q.time_dependent else ()
    return (rhs == 0) if steady else (TransientTerm(coeff=rho_c) == rhs), update


class NonlinearLevel:
    """The T-dependent coefficients of one time level (``fvm_nonlinear`` module doc): k(T) as
    a CellVariable, the Robin (h, g) of every Robin face with the radiating ones linearised at
    their wall temperature, and the boundary data."""

    def __init__(self, problem: Problem, mesh, T_cells: np.ndarray, t: float, dx: float):
        self.material = problem.material
        self.k = CellVariable(mesh=mesh, value=self._k(T_cells, t))
        self.k_face = self.k.harmonicFaceValue
        self.data = BoundaryData(problem, mesh, np.asarray(self.k_face.value), t)
        self.h = FaceVariable(mesh=mesh, value=0.0)
        self.g = FaceVariable(mesh=mesh, value=0.0)
        self.coeff, self.sink = robin_coefficient(mesh, self.data.mask(Robin), self.k_face, self.h)
        self.cell = np.asarray(mesh.faceCellIDs[0])
        self.emissivity = np.zeros(len(self.data.x))
        for edge, cond in problem.boundaries.items():
            if isinstance(cond, Robin) and cond.radiates:
                self.emissivity[self.data.faces[edge]] = cond.emissivity
        self.radiating = self.emissivity > 0
        self.half = 0.5 * dx
        self.set(T_cells, t)

    def _k(self, T_cells: np.ndarray, t: float, where: str = "") -> np.ndarray | float:
        if not isinstance(self.material.k, TemperatureLaw):
            return self.material.k
        self.material.check_positive(T_cells, where or f"(fvm, t = {t:.6g} s)")
        return self.material.k_of(T_cells)

    def set(self, T_cells: np.ndarray, t: float, where: str = "") -> None:
        """The coefficients at the cell temperatures ``T_cells`` and the data at time t."""
        if isinstance(self.material.k, TemperatureLaw):
            self.k.setValue(self._k(T_cells, t, where))
            self.data.reset(np.array(self.k_face.value, dtype=float), t)
        else:
            self.data.update(t)
        h = self.data.edge_data(Robin, "h", t)
        g = h * self.data.edge_data(Robin, "T_inf", t)
        f = self.radiating
        if f.any():
            T_inf = self.data.edge_data(Robin, "T_inf", t)[f]
            c = self.emissivity[f] * SIGMA
            Tb = wall_temperature(np.asarray(self.k_face.value)[f] / self.half, T_cells[self.cell[f]], h[f], c, T_inf)
            g[f] = h[f] * T_inf + c * (3.0 * Tb ** 4 + T_inf ** 4)
            h[f] = h[f] + 4.0 * c * Tb ** 3
        self.h.setValue(h)
        self.g.setValue(g)


class NonlinearEquation:
    """``build_equation``'s theta-scheme for a nonlinear problem, its coefficients re-set per
    sweep (``fvm_nonlinear``): the new level implicit with weight theta, the old level (T^m, set
    once per step) explicit with 1 - theta, its diffusion as div(k_f grad T^m) from T.old's face
    gradient (FiPy's ``ExplicitDiffusionTerm`` would take the current iterate's cell values),
    and the TransientTerm with rho_c(theta T + (1 - theta) T^m)."""

    def __init__(self, problem: Problem, mesh, T: CellVariable, theta: float, dx: float, steady: bool):
        self.problem, self.T, self.theta = problem, T, theta
        t0 = problem.t_start
        cells = np.array(T.value, dtype=float)
        self.new = NonlinearLevel(problem, mesh, cells, t0, dx)
        self.old = NonlinearLevel(problem, mesh, cells, t0, dx) if theta < 1.0 else None
        keep = FaceVariable(mesh=mesh, value=~self.new.data.mask(Robin))
        rhs = DiffusionTerm(coeff=theta * self.new.k_face * keep) - ImplicitSourceTerm(coeff=theta * self.new.sink)
        explicit = [theta * (self.new.coeff * self.new.g).divergence]
        for var, level in [(T, self.new)] + ([(T.old, self.old)] if self.old is not None else []):
            var.constrain(level.data.value, where=level.data.mask(Dirichlet))
            var.faceGrad.constrain(level.data.grad, where=level.data.mask(Neumann))
        if self.old is not None:
            old = self.old
            explicit += [(1.0 - theta) * (old.k_face * keep * T.old.faceGrad).divergence,
                         (1.0 - theta) * (old.coeff * old.g).divergence, -(1.0 - theta) * old.sink * T.old]
        self.q = problem.source
        self.x, self.y = _xy(mesh.cellCenters.value, problem.dim)
        self.z = _z(mesh.cellCenters.value, problem.dim)
        self.source = CellVariable(mesh=mesh, value=0.0 if self.q is None else self.q(self.x, self.y, t0, self.z))
        explicit.append(self.source)
        rhs += sum(explicit[1:], explicit[0])
        self.rho_c = CellVariable(mesh=mesh, value=problem.material.rho_c_of(cells))
        self.eq = (rhs == 0) if steady else (TransientTerm(coeff=self.rho_c) == rhs)

    def begin_step(self, t: float, t_new: float) -> None:
        """The old level at T.old and t, the source at the step's levels."""
        if self.old is not None:
            self.old.set(np.array(self.T.old.value, dtype=float), t)
        q, theta = self.q, self.theta
        if q is not None and q.time_dependent:
            self.source.setValue(theta * q(self.x, self.y, t_new, self.z) + (1.0 - theta) * q(self.x, self.y, t, self.z))

    def before_sweep(self, t_new: float, where: str) -> None:
        """The new level's coefficients at the current iterate T."""
        cells = np.array(self.T.value, dtype=float)
        self.new.set(cells, t_new, where)
        if isinstance(self.problem.material.rho_c, TemperatureLaw):
            W = self.theta * cells + (1.0 - self.theta) * np.array(self.T.old.value, dtype=float)
            self.problem.material.check_positive(W, where)
            self.rho_c.setValue(self.problem.material.rho_c_of(W))


class CachedLU:
    """FiPy's ``LinearLUSolver`` on a matrix assembled and factorised once (module doc).

    ``affine_in``: None, b is assembled by FiPy every step; else the FiPy variables besides
    T.old whose values b is probed in (``fvm_rhs``; () with static data), then b comes from the
    probed map where it passes its check. ``mesh``: the grid, whose wall faces hold the data."""

    def __init__(self, eq, T: CellVariable, dt: float, solver: LinearLUSolver, shape: tuple[int, ...],
                 affine_in: tuple | None, mesh=None):
        self.eq, self.T, self.dt, self.solver = eq, T, dt, solver
        L, b = self._assemble()
        self.b = b
        self.maxdiag = max(np.abs(L.diagonal()))
        self.scale = 1 / self.maxdiag
        self.L = (L * self.scale).tocsr()
        choice = STEP_SOLVER.pick(len(shape), self.L.shape[0])
        if isinstance(choice, Direct):  # FiPy's LinearLUSolver options
            choice = dataclasses.replace(choice, diag_pivot_thresh=self.maxdiag)
        self.krylov = isinstance(choice, Krylov)
        self.solve = choice.factor(self.L)
        self.affine = None
        if affine_in is not None:
            self.affine = probe_rhs(self._rhs_at, np.array(self.T.old.value, dtype=float), L,
                                    probe_colours(shape), affine_in, WallFaces.of(mesh) if affine_in else None)

    def _assemble(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """FiPy's (L, b) for the current T.old and data, unscaled."""
        self.eq._prepareLinearSystem(var=self.T, solver=self.solver, boundaryConditions=(), dt=self.dt)
        return sp.csr_matrix(self.solver.matrix.matrix), np.array(self.solver.RHSvector, dtype=float)

    def _rhs_at(self, old: np.ndarray) -> np.ndarray:
        """FiPy's b with T = T.old = ``old`` (FiPy's explicit diffusion reads T.old's face
        constraints but multiplies T's cell values, equal to T.old's at a step's start); T and
        T.old are left as they were."""
        saved = np.array(self.T.old.value, dtype=float)
        self.T.setValue(old)
        self.T.old.setValue(old)
        b = self._assemble()[1]
        self.T.setValue(saved)
        self.T.old.setValue(saved)
        return b

    def rhs(self) -> np.ndarray:
        """FiPy's b at the current T.old and data."""
        if self.affine is None:
            return self._assemble()[1]
        return self.affine(np.asarray(self.T.old.value, dtype=float))

    def residual(self) -> float:
        """|L T - b|_2 / |b|_2 of the current T with the system assembled at construction (FiPy's
        sweep residual, relative: ``fvm_nonlinear``)."""
        x = np.asarray(self.T.value, dtype=float)
        return float(np.linalg.norm(self.L @ x - self.b * self.scale) / np.linalg.norm(self.b * self.scale))

    def step(self, step: int, b: np.ndarray | None = None, refine: bool = False) -> None:
        """One solve of L T = b(T.old) into T, FiPy's refinement loop and stopping rule (``b``:
        the right-hand side already assembled, else it is assembled here; ``refine``: at least
        one LU correction even when T already meets the rule, as a sweep needs, whose start is
        the last iterate)."""
        b = (self.rhs() if b is None else b) * self.scale
        x = np.array(self.T.value, dtype=float)
        if self.krylov:
            try:
                self.T.setValue(self.solve(b, x))
            except SolveError as error:
                raise FVMSolveError(f"fvm step {step}: {error}") from None
            return
        bound = LU_TOLERANCE * np.sqrt(np.sum(b ** 2))
        iterations = min(LU_ITERATIONS, 10)
        for iteration in range(iterations):
            r = self.L @ x - b
            residual = np.sqrt(np.sum(r ** 2))
            if residual <= bound and not (refine and iteration == 0):
                break
            x -= self.solve(r, None)
        if iteration + 1 >= LU_ITERATIONS or not math.isfinite(residual):
            raise FVMSolveError(f"fvm step {step}: LU refinement did not reach the tolerance "
                                f"{LU_TOLERANCE:g} (residual {residual:.3e} after "
                                f"{iteration + 1} sweeps)")
        self.T.setValue(x)


def boundary_value(cond, T1: np.ndarray, T2: np.ndarray, k: np.ndarray, x, y, t: float,
                   dx: float, z=None) -> np.ndarray:
    """Boundary value from the closure of the module doc (T1, T2 at dx/2, 3 dx/2 inward; z in 3D)."""
    if isinstance(cond, Dirichlet):
        return cond.value(x, y, t, z)
    if isinstance(cond, Neumann):
        beta, gamma = 0.0, cond.flux_in(x, y, t, z)
    else:
        beta = cond.h(x, y, t, z)
        gamma = beta * cond.T_inf(x, y, t, z)
        if cond.radiates:  # k dT/ds = flux out at T_b, nonlinear in T_b
            return wall_temperature(8.0 * k / (3.0 * dx), (9.0 * T1 - T2) / 8.0, beta, cond.emissivity * SIGMA,
                                    cond.T_inf(x, y, t, z))
    return (k * (9.0 * T1 - T2) + 3.0 * dx * gamma) / (8.0 * k + 3.0 * dx * beta)


FACE_PAIRS = (("left", "right"), ("bottom", "top"), ("front", "back"))
"""The walls at the low and the high end of each axis (x, y, z)."""


def _close_axis(problem: Problem, E: np.ndarray, K: np.ndarray, axis: int, coords: list[np.ndarray],
                dx: float, t: float, edges: tuple[bool, bool] = (True, True)) -> np.ndarray:
    """E with boundary values appended at the two ends of the physical ``axis`` (0: x, 1: y, 2: z).

    E's array axes are the physical axes reversed ((nz,) ny, nx; a 1D field is (1, nx), its y
    coordinate 0); ``coords[b]``: E's coordinates along physical axis b (that of ``axis``
    unused); K: the conductivity at the entries of E; ``edges``: which of the two ends (low,
    high) are walls (an interface side is closed by ``InterfaceCells.values`` instead).
    """
    lo_edge, hi_edge = FACE_PAIRS[axis]
    Em, Km = np.moveaxis(E, E.ndim - 1 - axis, 0), np.moveaxis(K, E.ndim - 1 - axis, 0)
    rest = [b for b in reversed(range(E.ndim)) if b != axis]  # the physical axes of Em[0], in order

    def close(edge: str, s: float, first: int, second: int) -> np.ndarray:
        xyz = [s if b == axis else np.reshape(coords[b], [-1 if c == b else 1 for c in rest])
               for b in range(E.ndim)]
        return boundary_value(problem.boundaries[edge], Em[first], Em[second], Km[first], xyz[0], xyz[1], t, dx,
                              xyz[2] if problem.dim == 3 else None)

    parts = [Em]
    if edges[0]:
        parts.insert(0, close(lo_edge, 0.0, 0, 1)[None])
    if edges[1]:
        parts.append(close(hi_edge, problem.extent[axis], -1, -2)[None])
    return np.moveaxis(np.concatenate(parts), 0, E.ndim - 1 - axis)


def _dirichlet_corners(problem: Problem, E: np.ndarray, coords: list[np.ndarray], t: float,
                       x_edges: tuple[bool, bool] = (True, True)) -> None:
    """Where walls meet (edges, corners) the last closure (z over y over x) set the value; when
    its wall is not Dirichlet but an earlier wall there is, the point takes the datum of the
    last such Dirichlet wall (in 2D: a corner of a Dirichlet x-edge and a non-Dirichlet y-edge
    takes the x-edge value). ``coords``: E's coordinates per physical axis, walls included;
    ``x_edges``: which x ends are walls."""
    walls = []  # (axis, edge, mask of the entries of E on that wall)
    for axis in range(problem.dim):
        a = E.ndim - 1 - axis
        position = np.arange(E.shape[a]).reshape([-1 if b == a else 1 for b in range(E.ndim)])
        for edge, end, wall in zip(FACE_PAIRS[axis], (0, E.shape[a] - 1), x_edges if axis == 0 else (True, True)):
            if wall:
                walls.append((axis, edge, np.broadcast_to(position == end, E.shape)))
    last_axis = np.full(E.shape, -1)
    last_dirichlet = np.zeros(E.shape, dtype=bool)
    for axis, edge, on in walls:
        last_axis[on] = axis
        last_dirichlet[on] = isinstance(problem.boundaries[edge], Dirichlet)
    for axis, edge, on in walls:
        cond = problem.boundaries[edge]
        fix = np.nonzero(on & (last_axis > axis) & ~last_dirichlet)
        if isinstance(cond, Dirichlet) and len(fix[0]):
            xyz = [coords[b][fix[E.ndim - 1 - b]] for b in range(E.ndim)]
            E[fix] = cond.value(xyz[0], xyz[1], t, xyz[2] if problem.dim == 3 else None)


def _close_walls(problem: Problem, E: np.ndarray, K: np.ndarray, coords: list[np.ndarray], dx: float,
                 t: float, x_edges: tuple[bool, bool] = (True, True)) -> tuple[np.ndarray, list[np.ndarray]]:
    """E (array axes as ``_close_axis``) closed along x at the walls ``x_edges``, then along y,
    then z, each closure applied to the values appended before it (edges and corners are closed
    from closed values), then the Dirichlet rule of ``_dirichlet_corners``. ``coords``: the cell
    centres per physical axis; returns E and its coordinates, walls included."""
    coords = list(coords)
    for axis in range(problem.dim):
        edges = x_edges if axis == 0 else (True, True)
        E = _close_axis(problem, E, K, axis, coords, dx, t, edges)
        pad = [(0, 0)] * E.ndim
        pad[E.ndim - 1 - axis] = (int(edges[0]), int(edges[1]))
        K = np.pad(K, pad, mode="edge")
        coords[axis] = np.concatenate([[0.0]] * edges[0] + [coords[axis]] + [[problem.extent[axis]]] * edges[1])
    _dirichlet_corners(problem, E, coords, t, x_edges)
    return E, coords


@dataclass(frozen=True)
class InterfaceCells:
    """The interface x = a on the cell face after ``column`` cells (module doc).

    ``k_left``/``k_right`` the two conductivities, ``k_eff`` the face coefficient there
    (harmonic mean, or the series conductance with the contact)."""

    a: float
    column: int
    k_left: float
    k_right: float
    h_c: float | None
    dx: float

    @classmethod
    def for_problem(cls, problem: Problem, n: int) -> "InterfaceCells":
        iface = problem.interface
        column = interface_column(problem, Lattice.for_problem(problem, n), min_cells=MIN_CELLS)
        return cls(iface.x, column, problem.material.k, iface.right.k, iface.h_c,
                   lattice_spacing(problem, n))

    @property
    def k_eff(self) -> float:
        """dx / (dx/(2 k1) + 1/h_c + dx/(2 k2)) (no 1/h_c term for perfect contact)."""
        contact = 0.0 if self.h_c is None else 1.0 / self.h_c
        return self.dx / (0.5 * self.dx / self.k_left + contact + 0.5 * self.dx / self.k_right)

    def faces(self, mesh) -> np.ndarray:
        """Mask of the interior faces on x = a."""
        fx = np.asarray(mesh.faceCenters.value)[0]
        return (np.abs(fx - self.a) < 1e-9 * self.dx) & np.asarray(mesh.interiorFaces.value)

    def values(self, T_left: np.ndarray, T_right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T^-, T^+) from the cells at a - dx/2 and a + dx/2 (module doc formula)."""
        F = self.k_eff * (T_right - T_left) / self.dx
        return (T_left + F * self.dx / (2.0 * self.k_left),
                T_right - F * self.dx / (2.0 * self.k_right))


def cell_materials(problem: Problem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, rho_c) of cells with centres x: the right material for x > a."""
    k = np.full(x.shape, problem.material.k)
    rc = np.full(x.shape, problem.material.rho_c)
    if problem.interface is not None:
        right = x > problem.interface.x
        k[right] = problem.interface.right.k
        rc[right] = problem.interface.right.rho_c
    return k, rc


def face_conductivity(mesh, k: CellVariable, iface: InterfaceCells | None):
    """``k.harmonicFaceValue``, with the contact's series conductance on the interface faces."""
    k_face = k.harmonicFaceValue
    if iface is None or iface.h_c is None:
        return k_face
    values = np.array(k_face.value, dtype=float)
    values[iface.faces(mesh)] = iface.k_eff
    return FaceVariable(mesh=mesh, value=values)


def _interface_edge_rows(problem: Problem, iface: "InterfaceCells", minus: np.ndarray, plus: np.ndarray,
                         t: float) -> None:
    """2D edge rule at (a, y_edge): a Dirichlet y-edge with perfect contact gives its datum;
    otherwise the interface formula along x from the closed edge values of the cells at
    a -+ dx/2 stands (the edge datum at x = a itself would be ambiguous: k1 or k2, which side)."""
    if problem.dim == 1 or iface.h_c is not None:
        return
    for edge, j in (("bottom", 0), ("top", -1)):
        cond = problem.boundaries[edge]
        if isinstance(cond, Dirichlet):
            y = 0.0 if edge == "bottom" else problem.extent[1]
            minus[j] = plus[j] = cond.value(np.array([iface.a]), np.array([y]), t)[0]


def make_interpolator(problem: Problem, values: np.ndarray, k_cells: np.ndarray, dx: float,
                      iface: InterfaceCells | None = None, right: bool = False):
    """``points (m, d) -> values (m,)``: the reconstruction of the module doc at t_end; with an
    interface the left limit at x = a, or with ``right`` the right limit."""
    t = problem.t_end
    cells = [int(round(L / dx)) for L in problem.extent]
    axes = [np.concatenate([[0.0], (np.arange(m) + 0.5) * dx, [L]])
            for m, L in zip(cells, problem.extent)]  # cell centres and the two walls
    E = values.reshape(cells[::-1] if problem.dim >= 2 else [1, cells[0]])  # ((nz,) ny, nx), (1, nx) in 1D
    K = k_cells.reshape(E.shape)
    centres = [axis[1:-1] for axis in axes] + ([np.zeros(1)] if problem.dim == 1 else [])
    upper = np.asarray(problem.extent)
    if iface is None:
        E, _ = _close_walls(problem, E, K, centres, dx, t)
        grid = RegularGridInterpolator(tuple(axes), E.T if problem.dim >= 2 else E[0])
        pick = None
    else:  # 1D and 2D (an interface is refused in 3D)
        m = iface.column
        El, (xl, *_) = _close_walls(problem, E[:, :m], K[:, :m], [centres[0][:m]] + centres[1:], dx, t, (True, False))
        Er, (xr, *_) = _close_walls(problem, E[:, m:], K[:, m:], [centres[0][m:]] + centres[1:], dx, t, (False, True))
        xl = np.concatenate([xl, [iface.a]])
        xr = np.concatenate([[iface.a], xr])
        minus, plus = iface.values(El[:, -1], Er[:, 0])
        _interface_edge_rows(problem, iface, minus, plus, t)
        El = np.concatenate([El, minus[:, None]], axis=1)
        Er = np.concatenate([plus[:, None], Er], axis=1)
        grids = [RegularGridInterpolator((xs,) if problem.dim == 1 else (xs, axes[1]),
                                         Ei[0] if problem.dim == 1 else Ei.T) for xs, Ei in ((xl, El), (xr, Er))]
        left, right_grid = grids
        tol = 1e-9 * dx
        pick = (left, right_grid, (lambda x: x < iface.a - tol) if right else (lambda x: x <= iface.a + tol))
        grid = None

    def interpolate(points) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, problem.dim)
        slack = 1e-9 * upper
        if np.any(pts < -slack) or np.any(pts > upper + slack):
            raise ProblemError("fvm interpolate: points outside the domain")
        pts = np.clip(pts, 0.0, upper)
        if pick is None:
            return grid(pts)
        lo_grid, hi_grid, on_left = pick
        out = np.empty(len(pts))
        mask = on_left(pts[:, 0])
        a = iface.a
        if mask.any():
            out[mask] = lo_grid(np.column_stack([np.minimum(pts[mask, 0], a), pts[mask, 1:]]))
        if (~mask).any():
            out[~mask] = hi_grid(np.column_stack([np.maximum(pts[~mask, 0], a), pts[~mask, 1:]]))
        return out

    return interpolate


def _affine_in(data: tuple, box: bool, dim: int, steps: int) -> tuple | None:
    """What ``CachedLU`` probes b in: nothing off the box grid (the colourings are the grid's);
    T.old alone with static data; the data too where that costs fewer FiPy assemblies than the
    steps (``fvm_rhs.probe_count``), else b is assembled every step."""
    if not box:
        return None
    if not data:
        return ()
    return data if probe_count(dim, data) < steps else None


def solve_fvm(problem: Problem, n: int, options: ReferenceOptions = ReferenceOptions()) -> Solution:
    """Solve ``problem`` (fixed domain) on (n - 1) cells per unit length to t_end (module doc)
    with the time scheme and dt factor of ``options`` (the Solution carries them resolved)."""
    start = time.perf_counter()
    scheme = None if problem.steady else scheme_for(options.scheme, FVM_DISCRETISATION)
    theta = 1.0 if problem.steady else scheme.theta
    mesh, dx = make_mesh(problem, n)
    iface = InterfaceCells.for_problem(problem, n) if problem.interface is not None else None
    nodes = np.asarray(mesh.cellCenters.value).T.copy()
    x, y = _xy(nodes.T, problem.dim)
    T0 = initial_values(problem, nodes)
    T = CellVariable(mesh=mesh, value=T0, hasOld=True)
    if problem.nonlinear:
        return _solve_nonlinear(problem, n, options, scheme, theta, mesh, dx, nodes, T, start)
    k_cells, rc_cells = cell_materials(problem, x)
    k = CellVariable(mesh=mesh, value=k_cells)
    rho_c = CellVariable(mesh=mesh, value=rc_cells)
    eq, update = build_equation(problem, mesh, T, k, rho_c, theta, face_conductivity(mesh, k, iface), problem.steady)
    box = problem.domain.fits_lattice
    solver = LinearLUSolver(tolerance=LU_TOLERANCE, criterion="RHS", iterations=LU_ITERATIONS)
    shape = tuple(int(round(L / dx)) for L in problem.extent)
    if problem.steady:  # one solve of the steady equation, no probing (there is no T.old)
        CachedLU(eq, T, 1.0, solver, shape, None).step(0)
        return _solution(problem, n, mesh, dx, nodes, T, k_cells, iface, None, 0, options, start)
    time_step = scheme.step(FVM_DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                            length=max(problem.extent) if box else domain_length(problem.domain),
                            alpha_max=float(np.max(k_cells / rc_cells)))
    dt, steps = time_step.dt, time_step.steps
    cached = None
    for step in range(steps):
        t = problem.t_start + step * dt
        update(t, t + dt)
        T.updateOld()
        if cached is None:
            cached = CachedLU(eq, T, dt, solver, shape, _affine_in(update.data, box, problem.dim, steps), mesh)
        cached.step(step)
    return _solution(problem, n, mesh, dx, nodes, T, k_cells, iface, dt, steps,
                     dataclasses.replace(options, scheme=scheme.name, dt_factor=time_step.factor), start)


def _solve_nonlinear(problem: Problem, n: int, options: ReferenceOptions, scheme, theta: float, mesh, dx: float,
                     nodes: np.ndarray, T: CellVariable, start: float) -> Solution:
    """``solve_fvm`` for a nonlinear problem: FiPy sweeps (``fvm_nonlinear``) of the steady
    equation, or of every theta-step; a steady Solution's ``steps`` is its sweep count."""
    equation = NonlinearEquation(problem, mesh, T, theta, dx, problem.steady)
    solver = LinearLUSolver(tolerance=LU_TOLERANCE, criterion="RHS", iterations=LU_ITERATIONS)
    shape = tuple(int(round(L / dx)) for L in problem.extent)
    sweeps = Sweeps()

    def solve(t_new: float, dt: float, step: int, where: str) -> None:
        def sweep() -> float:
            equation.before_sweep(t_new, f"({where})")
            cached = CachedLU(equation.eq, T, dt, solver, shape, None)
            residual = cached.residual()
            cached.step(step, cached.b, refine=True)
            return residual
        sweeps.run(sweep, where)

    if problem.steady:
        solve(problem.t_start, 1.0, 0, "steady solve")
        dt, steps = None, sweeps.counts[0]
    else:
        material = problem.material
        alpha_max = problem.alpha_max() if material.variable else material.alpha
        time_step = scheme.step(FVM_DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                                length=max(problem.extent), alpha_max=alpha_max)
        dt, steps = time_step.dt, time_step.steps
        span = problem.temperature_span() if material.variable else None
        history: list[np.ndarray] = []  # the last steps' fields, newest first: the sweeps' start
        for step in range(steps):
            t = problem.t_start + step * dt
            T.updateOld()
            history = [np.array(T.value, dtype=float), *history[:SWEEP_START_ORDER]]
            T.setValue(extrapolate(history, SWEEP_START_ORDER))
            equation.begin_step(t, t + dt)
            solve(t + dt, dt, step, f"step {step + 1}, t = {t + dt:.6g} s")
            if span is not None:
                check_span(np.asarray(T.value), span, t + dt)
        options = dataclasses.replace(options, scheme=scheme.name, dt_factor=time_step.factor)
    k_cells = problem.material.k_of(np.asarray(T.value, dtype=float))
    solution = _solution(problem, n, mesh, dx, nodes, T, k_cells, None, dt, steps, options, start)
    return dataclasses.replace(solution, diagnostics=sweeps.summary())


def _solution(problem: Problem, n: int, mesh, dx: float, nodes: np.ndarray, T: CellVariable, k_cells: np.ndarray,
              iface, dt: float | None, steps: int, options: ReferenceOptions, start: float) -> Solution:
    """The Solution of the cell values ``T`` (the interpolants, band and interface fields)."""
    box = problem.domain.fits_lattice
    values = np.array(T.value, dtype=float)
    lines = () if iface is None else (iface.a,)
    interface = right = None
    diagnostics = {}
    if iface is not None:
        interface = InterfaceFields(T_right=values.copy(), band=near_line(nodes, iface.a, dx))
        right = make_interpolator(problem, values, k_cells, dx, iface, right=True)
        diagnostics["interface_rule"] = ("perfect contact: harmonic face k" if iface.h_c is None else
                                         "contact: face k_eff = dx/(dx/(2k1) + 1/h_c + dx/(2k2))")
    return Solution(method="fvm", case=problem.name, n=n, nodes=nodes, values=values,
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=mesh.numberOfCells,
                    wall_s=time.perf_counter() - start,
                    options=options, band=nodes_in_band(nodes, problem.extent, dx, lines=lines) if box else
                    wall_band(problem.domain, nodes, dx),
                    volumes=np.array(mesh.cellVolumes, dtype=float), interface=interface,
                    interpolant=make_interpolator(problem, values, k_cells, dx, iface) if box else None,
                    interpolant_right=right, diagnostics=diagnostics)
