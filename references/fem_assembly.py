"""Finite-element discretisation of a ``Problem`` with scikit-fem (used by ``references.fem``).

Semi-discrete weak form (units: T in K, lengths in m, t in s): find T_h(t) in V_h with
T_h = g on the Dirichlet edges such that for every test function v vanishing there

    d/dt ∫ rho_c T v  +  ∫ k ∇T·∇v  +  Σ_Robin ∫_Γ h T v
        =  ∫ q v  +  Σ_Neumann ∫_Γ q_in v  +  Σ_Robin ∫_Γ h T_inf v,

i.e. ``M dT/dt + K T = F(t)``. A radiating wall (``Robin.emissivity`` > 0) adds
∫_Γ emissivity sigma (T^4 - T_inf^4) v to the left-hand side: its T_inf^4 part is a load term
here, its T^4 part and a T-dependent k or rho_c (a ``TemperatureLaw``, 0 in M and K) are the
nonlinear terms of ``references.fem_nonlinear``. The boundary terms come from integrating ∫ div(k∇T) v by parts:
the boundary integral is ∫_Γ k dT/dn v with n outward, and the Problem's conventions give
k dT/dn = q_in on a Neumann edge (q_in the flux *into* the body, W/m^2) and
k dT/dn = -h (T - T_inf) on a Robin edge (h in W/(m^2 K)).

Meshes: ``MeshLine`` (1D), the tensor ``MeshQuad`` (2D) or ``MeshHex`` (3D) on [0, Lx]
(x [0, Ly] (x [0, Lz])) with vertex spacing dx = 1/(n - 1), so the vertices are the SPH lattice;
elements ``ElementLineP1/P2``, ``ElementQuad1/Quad2`` (9-node biquadratic) and
``ElementHex1/Hex2`` (8-node trilinear, 27-node triquadratic). All dofs are nodal (Lagrange), so
a dof vector is the field's values at ``basis.doflocs``. In 3D the data are called with z
(``evaluate``), the faces are named left/right, bottom/top, front/back (``core.problem.FACES_3D``),
and the weak form, Dirichlet dofs and facet integrals are those of 2D.

Curved and polygonal domains (``not problem.domain.fits_lattice``): the body-fitted triangle mesh
of ``references.mesh`` (mesh size ~ dx), ``ElementTriP1`` on ``MeshTri1``, and ``ElementTriP2``
on the quadratic-geometry ``MeshTri2`` (isoparametric: each triangle is the image of the
reference triangle under its own P2 map), whose boundary mid-edge nodes are moved onto the wall
(the nearest point of the edge's segment). The curved edges then follow an arc to O(h^3), which
P2 needs to stay third order in L2 on arcs (straight edges cost O(h^2) of the domain's area next
to the wall: order 2). The weak form, its boundary integrals (``FacetBasis`` on the curved
facets) and the Dirichlet dofs are those of the box; boundary facets are named by the segment of
the mesh edge they are.

Interface x = a (``Problem.interface``; a vertical mesh line in 2D): a must be a whole number of
dx (``interface_column``, a ProblemError otherwise), so no element straddles it and k, rho_c are
element-wise constants (``element_materials``: the left material for elements whose centroid is
left of a). Perfect contact needs nothing else (T continuous, the natural condition of the weak
form gives k1 dT/dx(a-) = k2 dT/dx(a+)). Imperfect contact, conductance h_c (W/(m^2 K)):
``build_mesh`` duplicates the vertices on x = a (left and right copies; the elements right of a
take the copies), so the mesh is the disjoint union of the left and right subdomain meshes
(equivalent to building two meshes and a block system) and every dof on x = a exists twice.
With the interface term of the weak form

    ∫_Γ h_c (u⁻ - u⁺)(v⁻ - v⁺) ds   added to   ∫ k ∇u·∇v,

(from integrating by parts on each side with the contact law -k1 dT/dx(a-) = h_c (T⁻ - T⁺) =
-k2 dT/dx(a+)), assembled as h_c Jᵀ M_Γ J: M_Γ the facet mass matrix ∫_Γ u v ds on the left
copies of the interface facets (named boundary "interface-left"; in 1D the single node, so the
term is the 2x2 block h_c [[1, -1], [-1, 1]] on (T⁻, T⁺)), J the jump map (J u)_i = u_i - u_twin(i)
on the left interface dofs (``InterfaceDofs``; the two copies of a facet carry the same trace
basis, so u⁻ - u⁺ on Γ is the FE function with nodal values J u).
"""
from __future__ import annotations

import dataclasses
from typing import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from skfem import (
    Basis,
    BilinearForm,
    CellBasis,
    ElementHex1,
    ElementHex2,
    ElementLineP1,
    ElementLineP2,
    ElementQuad1,
    ElementQuad2,
    ElementTriP1,
    ElementTriP2,
    FacetBasis,
    MeshHex,
    MeshLine,
    MeshQuad,
    MeshTri1,
    MeshTri2,
)
from skfem.helpers import dot, grad

from ..core.lattice import INWARD
from ..core.problem import SIGMA, Dirichlet, Field, FieldAtPoints, Neumann, Problem, ProblemError, Robin, TemperatureLaw, lattice_spacing
from ..core.separable import SeparatedField, combine
from .mesh import project_to_wall, triangulate

ELEMENTS = {(1, 1): ElementLineP1, (1, 2): ElementLineP2, (2, 1): ElementQuad1, (2, 2): ElementQuad2,
            (3, 1): ElementHex1, (3, 2): ElementHex2}
"""(dimension, polynomial order) -> scikit-fem element class."""
HEX_INTORDER = {ElementHex1: 4, ElementHex2: 8}
"""Quadrature order on hexahedra: that of the 2D element of the same degree (scikit-fem's default
2 maxdeg of ``ElementQuad1``/``ElementQuad2``), so the same Gauss points per axis as in 2D (3 for
Q1, 5 for Q2). scikit-fem's default 2 maxdeg (6, 12 on hexahedra) would take 4 and 7 per axis,
64 and 343 points per element (measured on the shared machine: 29 s of basis and assembly for
P2 at n = 17, 12 s with these)."""
TRIANGLES = {1: ElementTriP1, 2: ElementTriP2}
"""Polynomial order -> scikit-fem element class on the triangle mesh of a curved domain."""

QuadData = Callable[..., np.ndarray]
"""data(x, y, t) (data(x, y, t, z=z) in 3D) evaluated at quadrature points (arrays of shape
(elements, points))."""


def split_xy(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split scikit-fem coordinates (dim, ...) into x and y (zeros in 1D)."""
    return x[0], (x[1] if len(x) == 2 else np.zeros_like(x[0]))


def quadrature(elem) -> dict:
    """The ``intorder`` keyword of every basis on ``elem``: none (scikit-fem's default) except on
    hexahedra (``HEX_INTORDER``)."""
    order = HEX_INTORDER.get(type(elem))
    return {} if order is None else {"intorder": order}


def evaluate(f: Callable, x: np.ndarray, t) -> np.ndarray:
    """f at scikit-fem coordinates x (dim, ...) and time t: f(x, y, t) in 1D and 2D (y = 0 in
    1D), f(x, y, t, z=z) in 3D (the fields' calling convention, ``core.problem.Field``)."""
    if len(x) == 3:
        return f(x[0], x[1], t, z=x[2])
    return f(*split_xy(x), t)


def interface_column(problem: Problem, dx: float) -> int | None:
    """m with a = m dx for the problem's interface (None without one); a clear ProblemError when
    a is not a whole number of dx (then elements would straddle the interface)."""
    if problem.interface is None:
        return None
    a = problem.interface.x
    m = a / dx
    if abs(m - round(m)) > 1e-9 * max(1.0, m):
        n = int(round(1.0 / dx)) + 1
        raise ProblemError(f"FEM: interface x = {a!r} is not on a mesh node: a/dx = {m:.12g} with dx = "
                           f"{dx:.6g} (n = {n}); choose n with (n - 1) a a whole number")
    return int(round(m))


def _centroids_x(mesh) -> np.ndarray:
    return mesh.p[0, mesh.t].mean(axis=0)


def _crack(mesh, a: float, tol: float):
    """The mesh with its vertices on x = a duplicated; elements right of a use the copies."""
    on = np.flatnonzero(np.abs(mesh.p[0] - a) < tol)
    p = np.hstack([mesh.p, mesh.p[:, on]])
    remap = np.arange(mesh.p.shape[1])
    remap[on] = mesh.p.shape[1] + np.arange(len(on))
    t = mesh.t.copy()
    right = _centroids_x(mesh) > a
    t[:, right] = remap[t[:, right]]
    return type(mesh)(p, t)


def is_cracked(mesh) -> bool:
    """Whether ``mesh`` carries duplicated interface vertices (imperfect contact)."""
    return mesh.boundaries is not None and "interface-left" in mesh.boundaries


def build_mesh(problem: Problem, n: int):
    """Tensor mesh of the problem's box with vertex spacing dx = 1/(n - 1) and the named
    boundaries left/right (and bottom/top in 2D, front/back in 3D); with a contact conductance, the interface
    vertices are duplicated and the boundaries "interface-left"/"interface-right" name the two
    copies of the interface facets (module doc). ``with_boundaries`` is used because
    ``MeshLine.with_defaults()`` fails on scikit-fem 12 (no attribute 'params')."""
    dx = lattice_spacing(problem, n)
    interface_column(problem, dx)
    axes = [np.linspace(0.0, L, int(round(L / dx)) + 1) for L in problem.extent]
    mesh = MeshLine(axes[0]) if problem.dim == 1 else {2: MeshQuad, 3: MeshHex}[problem.dim].init_tensor(*axes)
    tol = 1e-9 * dx
    contact = problem.interface is not None and problem.interface.h_c is not None
    if contact:
        mesh = _crack(mesh, problem.interface.x, tol)
    named: dict = {}
    for edge in problem.edges:
        axis, sign = INWARD[edge]
        value = 0.0 if sign > 0 else problem.extent[axis]
        named[edge] = lambda x, a=axis, v=value: np.abs(x[a] - v) < tol
    if contact:
        a = problem.interface.x
        boundary = mesh.boundary_facets()
        mid = mesh.p[0, mesh.facets[:, boundary]].mean(axis=0)
        on = boundary[np.abs(mid - a) < tol]
        side = _centroids_x(mesh)[mesh.f2t[0, on]] > a
        named.update({"interface-left": on[~side], "interface-right": on[side]})
    return mesh.with_boundaries(named)


def build_curved_mesh(problem: Problem, n: int, order: int):
    """The triangle mesh of a curved domain (module doc) at mesh size dx = 1/(n - 1), linear
    (``MeshTri1``) for order 1, quadratic with the boundary nodes on the wall (``MeshTri2``) for
    order 2, its boundary facets named by the segments of ``problem.domain``."""
    domain = problem.domain
    tri = triangulate(domain, lattice_spacing(problem, n))
    mesh = MeshTri1(np.ascontiguousarray(tri.vertices.T), np.ascontiguousarray(tri.triangles.T))
    boundary = mesh.boundary_facets()
    ids = {tuple(e): s for e, s in zip(np.sort(tri.edges, axis=1), tri.edge_segments)}
    segment = np.array([ids[tuple(f)] for f in np.sort(mesh.facets[:, boundary].T, axis=1)])
    named = {name: boundary[segment == k] for k, name in enumerate(domain.names)}
    if order == 2:
        mesh = MeshTri2.from_mesh(mesh)
        doflocs = mesh.doflocs.copy()
        for k, name in enumerate(domain.names):
            dofs = mesh.dofs.get_facet_dofs(named[name]).flatten()
            doflocs[:, dofs] = project_to_wall(domain, doflocs[:, dofs].T, np.full(len(dofs), k)).T
        mesh = dataclasses.replace(mesh, doflocs=doflocs)
    return mesh.with_boundaries(named)


def build_basis(problem: Problem, n: int, order: int) -> CellBasis:
    """The order-p Lagrange basis on ``build_mesh(problem, n)`` (on the triangle mesh of
    ``build_curved_mesh`` off the box)."""
    if order not in (1, 2):
        raise ProblemError(f"FEM order must be 1 or 2, got {order!r}")
    if not problem.domain.fits_lattice:
        return Basis(build_curved_mesh(problem, n, order), TRIANGLES[order]())
    elem = ELEMENTS[problem.dim, order]()
    return Basis(build_mesh(problem, n), elem, **quadrature(elem))


def element_materials(problem: Problem, basis: CellBasis) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant (k, rho_c) per element, shape (elements,): ``problem.material`` left
    of the interface (element centroid x < a), ``problem.interface.right`` right of it. A
    property that depends on T (a ``TemperatureLaw``) is 0 here: its terms are the nonlinear
    ones of ``references.fem_nonlinear``."""
    ones = np.ones(basis.nelems)
    k, rho_c = (_constant_part(problem.material.k) * ones, _constant_part(problem.material.rho_c) * ones)
    if problem.interface is not None:
        right = _centroids_x(basis.mesh) > problem.interface.x
        k[right] = problem.interface.right.k
        rho_c[right] = problem.interface.right.rho_c
    return k, rho_c


def _constant_part(value) -> float:
    return 0.0 if isinstance(value, TemperatureLaw) else value


@dataclass(frozen=True, eq=False)
class InterfaceDofs:
    """The twin dofs of a cracked mesh: ``left[i]`` and ``right[i]`` sit at the same point of
    x = a (left and right copies), ordered by y."""

    left: np.ndarray
    right: np.ndarray

    @classmethod
    def of(cls, basis: CellBasis) -> "InterfaceDofs | None":
        """None unless the basis lives on a cracked mesh."""
        mesh = basis.mesh
        if not is_cracked(mesh):
            return None
        sides = []
        for name in ("interface-left", "interface-right"):
            dofs = basis.get_dofs(facets=mesh.boundaries[name]).all()
            y = basis.doflocs[-1, dofs] if mesh.dim() == 2 else np.zeros(len(dofs))
            sides.append(dofs[np.argsort(y, kind="stable")])
        left, right = sides
        if len(left) != len(right) or not np.allclose(basis.doflocs[:, left], basis.doflocs[:, right]):
            raise AssertionError("interface copies do not pair up")  # a bug in build_mesh
        return cls(left, right)


def contact_matrix(problem: Problem, basis: CellBasis) -> sp.csr_matrix:
    """h_c Jᵀ M_Γ J, the interface term ∫_Γ h_c (u⁻ - u⁺)(v⁻ - v⁺) ds (module doc)."""
    twins = InterfaceDofs.of(basis)
    facet = FacetBasis(basis.mesh, basis.elem, facets=basis.mesh.boundaries["interface-left"])
    gamma = BilinearForm(lambda u, v, w: u * v).assemble(facet)
    m = len(twins.left)
    rows = np.concatenate([twins.left, twins.left])
    cols = np.concatenate([twins.left, twins.right])
    J = sp.csr_matrix((np.concatenate([np.ones(m), -np.ones(m)]), (rows, cols)), shape=(basis.N, basis.N))
    return sp.csr_matrix(problem.interface.h_c * (J.T @ gamma @ J))


def _at_quadrature(basis: CellBasis, per_element: np.ndarray) -> np.ndarray:
    """Element-wise constants repeated at the element's quadrature points."""
    return np.repeat(per_element[:, None], basis.X.shape[1], axis=1)


@BilinearForm
def _mass(u, v, w):
    return w.rho_c * u * v


@BilinearForm
def _diffusion(u, v, w):
    return w.k * dot(grad(u), grad(v))


def _facet_mass(basis: FacetBasis, h: Field, t: float) -> sp.csr_matrix:
    """∫_Γ h u v on the facets of ``basis`` (h evaluated at time t; it is time-independent)."""
    return BilinearForm(lambda u, v, w: evaluate(h, w.x, t) * u * v).assemble(basis)


@dataclass(frozen=True, eq=False)
class LoadTerm:
    """One term ∫ data(x, y, t) v of F(t) over the elements or facets of ``basis``.

    Assembled as ``operator @ data(points, t)``: ``operator`` (dofs x quadrature points) holds
    phi_i(x_q) w_q |J_q| (what scikit-fem's LinearForm sums), so a time-dependent term costs one
    data evaluation and one sparse product per step; a ``Field``'s parts without t are computed
    once at the quadrature points (``FieldAtPoints``, the same bits). A Field that separates into
    modes of space and time (``core.separable``: a manufactured source) is assembled as
    sum_k c_k(t) (operator @ S_k), each product once, plus its remainder through ``operator`` per
    step: equal to the one product to rounding, and a manufactured source is no longer evaluated
    at every quadrature point at every step.
    """

    basis: object
    data: QuadData
    time_dependent: bool

    def assemble(self, t: float) -> np.ndarray:
        found = self._field_at_points
        if found is None:
            return self.operator @ np.ravel(evaluate(self.data, self.points, t))
        at, modes = found
        if not modes:
            return self.operator @ at(t)
        times = np.array([float(t)])
        load = combine(modes, times)[0]
        rest = at.rest_rows(times)
        return load if rest is None else load + self.operator @ rest[0]

    @cached_property
    def _field_at_points(self) -> tuple[FieldAtPoints | SeparatedField, list] | None:
        """For a Field: the data at the quadrature points (raveled as ``assemble`` ravels them),
        as ``FieldAtPoints`` when they do not separate, else as a ``SeparatedField`` with its modes
        through ``operator`` [(c_k or None for 1, operator @ S_k)]; None for other data."""
        if not isinstance(self.data, Field):
            return None
        points = np.stack([np.ravel(c) for c in self.points], axis=1)
        separated = SeparatedField(self.data, points)
        if not separated.modes:
            return FieldAtPoints(self.data, points), []
        return separated, [(factor, self.operator @ space) for factor, space in separated.modes]

    @cached_property
    def points(self) -> np.ndarray:
        """The quadrature points' coordinates (dim, elements, points)."""
        return np.asarray(self.basis.global_coordinates())

    @cached_property
    def operator(self) -> sp.csr_matrix:
        b = self.basis
        shape = b.dx.shape
        cols = np.arange(b.dx.size).reshape(shape)
        rows = [np.broadcast_to(b.element_dofs[i][:, None], shape) for i in range(b.Nbfun)]
        vals = [np.asarray(b.basis[i][0]) * b.dx for i in range(b.Nbfun)]
        return sp.csr_matrix((np.ravel(vals), (np.ravel(rows), np.ravel([cols] * b.Nbfun))),
                             shape=(b.N, b.dx.size))


@dataclass(frozen=True, eq=False)
class Discretisation:
    """``M dT/dt + K T = F(t)`` with T = g(t) at ``dirichlet_dofs``.

    ``mass`` M = ∫ rho_c u v (J/K), ``stiffness`` K = ∫ k ∇u·∇v + Σ_Robin ∫ h u v (+ the contact
    term h_c Jᵀ M_Γ J on a cracked mesh) (W/K), F(t) in W, all per m^2 of cross-section in 1D and
    per m of depth in 2D. Dirichlet dofs on two edges (corners) take the first edge's data in the
    order left, right, bottom, top; with contact, both copies of a Dirichlet bottom/top dof on
    x = a take the (single-valued) datum g(a, y_edge).
    """

    basis: CellBasis
    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    dirichlet_dofs: np.ndarray
    dirichlet_data: tuple[tuple[np.ndarray, Field], ...]
    load_terms: tuple[LoadTerm, ...]
    load_constant: np.ndarray
    alpha_max: float

    @property
    def free_dofs(self) -> np.ndarray:
        return np.setdiff1d(np.arange(self.basis.N), self.dirichlet_dofs)

    @property
    def dirichlet_varies(self) -> bool:
        return any(field.time_dependent for _, field in self.dirichlet_data)

    @property
    def load_varies(self) -> bool:
        return any(term.time_dependent for term in self.load_terms)

    def dirichlet_values(self, t: float) -> np.ndarray:
        """g(t) at ``dirichlet_dofs`` (same order)."""
        xy = self.basis.doflocs
        parts = [evaluate(field, xy[:, dofs], t) for dofs, field in self.dirichlet_data]
        return np.concatenate(parts) if parts else np.zeros(0)

    def load(self, t: float) -> np.ndarray:
        """F(t): the time-independent part once, the others assembled at t."""
        F = self.load_constant.copy()
        for term in self.load_terms:
            if term.time_dependent:
                F += term.assemble(t)
        return F


def _robin_load(cond: Robin, t_start: float) -> QuadData:
    return lambda x, y, t, z=None: cond.h(x, y, t_start, z) * cond.T_inf(x, y, t, z)


def _radiation_load(cond: Robin) -> QuadData:
    """emissivity sigma T_inf^4 (W/m^2): the radiation received from the surroundings, the load
    part of a radiating wall (the emitted part is ``fem_nonlinear``'s)."""
    return lambda x, y, t, z=None: cond.emissivity * SIGMA * cond.T_inf(x, y, t, z) ** 4


def assemble(problem: Problem, basis: CellBasis) -> Discretisation:
    """Assemble M, K, the load terms and the Dirichlet data of ``problem`` on ``basis``."""
    mesh, elem = basis.mesh, basis.elem
    k, rho_c = element_materials(problem, basis)
    mass = _mass.assemble(basis, rho_c=_at_quadrature(basis, rho_c))
    stiffness = _diffusion.assemble(basis, k=_at_quadrature(basis, k))
    if is_cracked(mesh):
        stiffness = stiffness + contact_matrix(problem, basis)
    terms: list[LoadTerm] = []
    if problem.source is not None:
        terms.append(LoadTerm(basis, problem.source, problem.source.time_dependent))
    dirichlet: list[tuple[np.ndarray, Field]] = []
    taken = np.zeros(0, dtype=np.int64)
    for edge in problem.edges:
        cond = problem.boundaries[edge]
        facets = mesh.boundaries[edge]
        if isinstance(cond, Dirichlet):
            dofs = np.setdiff1d(basis.get_dofs(facets).all(), taken)
            dirichlet.append((dofs, cond.value))
            taken = np.concatenate([taken, dofs])
            continue
        fb = FacetBasis(mesh, elem, facets=facets, **quadrature(elem))
        if isinstance(cond, Neumann):
            terms.append(LoadTerm(fb, cond.flux_in, cond.flux_in.time_dependent))
        elif isinstance(cond, Robin):
            stiffness = stiffness + _facet_mass(fb, cond.h, problem.t_start)
            terms.append(LoadTerm(fb, _robin_load(cond, problem.t_start), cond.T_inf.time_dependent))
            if cond.radiates:
                terms.append(LoadTerm(fb, _radiation_load(cond), cond.T_inf.time_dependent))
        else:
            raise ProblemError(f"FEM: unsupported condition {type(cond).__name__} on {edge}")
    constant = sum((term.assemble(problem.t_start) for term in terms if not term.time_dependent),
                   np.zeros(basis.N))
    return Discretisation(basis=basis, mass=sp.csr_matrix(mass), stiffness=sp.csr_matrix(stiffness),
                          dirichlet_dofs=taken, dirichlet_data=tuple(dirichlet),
                          load_terms=tuple(terms), load_constant=constant,
                          alpha_max=_alpha_max(problem, k, rho_c))


def _alpha_max(problem: Problem, k: np.ndarray, rho_c: np.ndarray) -> float:
    """max k/rho_c over the elements; a variable material's bound over the problem's temperature
    span (``Problem.alpha_max``), nan on a steady problem (no time step asks for it)."""
    if not problem.material.variable:
        return float(np.max(k / rho_c))
    return float("nan") if problem.steady else problem.alpha_max()
