"""The particle variants: each supplies its boundary relations, its band rows and its interior rows.

A variant is one choice of interior operator, boundary-band operator and boundary treatment
(after PySPH's ``Scheme``, which supplies its equations); ``solver.sph.assemble`` asks it for
each part. Registering a subclass with ``@add_variant`` is the whole of a new variant (plus its
``Method`` in ``solver.methods``).

============  =============================  ==============  ==============================
variant       operator away from the band    band (< 2h)     boundary particles
============  =============================  ==============  ==============================
sph-fdm       Morris, normalised by default  FDM stencil     Eq. 7-8 quadratic closures
sph           Morris, raw by default         Morris (cut)    two-point (first-order) closures
sph-ghost     Morris, raw by default         Morris + ghosts Dirichlet held; others integrated
cspm          corrected + normalised Morris  same (cut)      Eq. 7-8 quadratic closures
============  =============================  ==============  ==============================

The band is the free particles within 2h of a wall or of the interface; the interior rows use
the ``laplacian`` option (``solver.operators``). When that is ``eq5``, the baselines' band and
interior rows are one Morris operator, assembled in one call over every free particle.

Discontinuous interface x = a (on a lattice column): ``sph-fdm`` treats it as an internal
first-type boundary (closures of ``solver.interface``, FDM band within 2h of it on each side,
a right-side stencil reads T^+); ``sph`` and ``cspm`` keep their operator with the
Cleary-Monaghan harmonic-mean pair conductivity and no interface closure (perfect contact only:
h_c is refused); ``sph-ghost`` refuses an interface.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Mapping

import numpy as np

from ..core import defects
from ..core.band import SUPPORT
from ..core.band import band_mask as nodes_in_band
from ..core.lattice import Lattice, interface_column
from ..core.problem import Problem
from .affine import Affine
from .boundary import ClosureOrder, boundary_relations
from .ghosts import GhostValues, MirrorClosures, ghost_points
from .interface import InterfaceLayout, interface_relations
from .nonlinear_walls import NonlinearWalls, WallClosures
from .operators import Triplets, fdm_rows, morris_rows


def band_mask(problem: Problem, lattice: Lattice, kappa: float) -> np.ndarray:
    """Nodes within 2h of a boundary or of the interface (``core.band``; lattice positions)."""
    lines = () if problem.interface is None else (problem.interface.x,)
    return nodes_in_band(lattice.lattice_nodes, lattice.extent, lattice.dx, kappa, lines)


@dataclass(frozen=True, eq=False)
class RowContext:
    """What a variant's rows read: the ``points`` the SPH sums run over (the particles, then any
    ghosts), the ``free`` particles whose rows are assembled, alpha per point, with an interface
    the ``materials`` of ``solver.operators.morris_rows`` (conductivity and rho_c per particle)
    and the interface ``layout`` of a variant that closes it."""

    problem: Problem
    lattice: Lattice
    points: np.ndarray
    free: np.ndarray
    kappa: float
    alpha: np.ndarray
    normalize: bool
    laplacian: str
    layout: InterfaceLayout | None = None
    materials: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def h(self) -> float:
        return self.kappa * self.lattice.dx


class ParticleVariant:
    """A particle variant (module table). The base class is the SPH baseline: Morris rows in the
    band (cut at the walls) and inside, closures of order ``closure`` at the boundary particles,
    no interface closure (harmonic-mean pairs, perfect contact only).

    ``band_fdm``: the band rows are lattice FDM stencils, so the particles they read stay on the
    lattice under jitter (``solver.disorder.fixed_nodes``); ``corrected``: the CSPM first-moment
    correction of the Morris weights."""

    name: ClassVar[str]
    closure: ClassVar[ClosureOrder] = "quadratic"
    corrected: ClassVar[bool] = False
    band_fdm: ClassVar[bool] = False

    def interface_reason(self, problem: Problem) -> str | None:
        """Why this variant cannot solve ``problem``'s interface, or None."""
        if problem.interface is not None and problem.interface.h_c is not None:
            return ("its harmonic-mean pair form has no contact resistance, so a contact conductance h_c "
                    "is not supported (use sph-fdm)")
        return None

    def domain_reason(self, problem: Problem) -> str | None:
        """Why this variant cannot solve on ``problem``'s domain, or None (``solver.curved``)."""
        return None

    def boundary(self, problem: Problem, lattice: Lattice, h: float) -> tuple[dict[int, Affine], np.ndarray]:
        """(relations, points): the affine relations of the algebraic particles by node index, and
        the points the operator runs over (the particles, then any extra ones)."""
        return boundary_relations(problem, lattice, order=self.closure), lattice.nodes

    def nonlinear_walls(self, problem: Problem, lattice: Lattice, h: float) -> tuple[NonlinearWalls, np.ndarray]:
        """(walls, points) of a nonlinear problem (``solver.nonlinear``): the relations of the
        algebraic points, and the points the operator runs over, as ``boundary``."""
        return WallClosures(problem, lattice, self.closure), lattice.nodes

    def interface(self, problem: Problem, lattice: Lattice) -> tuple[InterfaceLayout | None, dict[int, Affine]]:
        """(layout, relations) of the interface values (None, {} without an interface closure)."""
        interface_column(problem, lattice, min_cells=1)
        return None, {}

    def band(self, ctx: RowContext) -> np.ndarray | None:
        """Which free particles take the band rows (a mask over ``ctx.free``); None when the band
        and interior rows are one operator."""
        if ctx.laplacian == "eq5":
            return None
        return band_mask(ctx.problem, ctx.lattice, ctx.kappa)[ctx.free]

    def band_rows(self, ctx: RowContext, of: np.ndarray) -> Triplets:
        """alpha * Laplacian rows of the band particles ``of``."""
        return morris_rows(ctx.points, of, ctx.h, ctx.lattice.volume, ctx.alpha, ctx.normalize, self.corrected,
                           **ctx.materials)

    def interior_rows(self, ctx: RowContext, of: np.ndarray) -> Triplets:
        """alpha * Laplacian rows (operator ``ctx.laplacian``) of the interior particles ``of``."""
        return morris_rows(ctx.points, of, ctx.h, ctx.lattice.volume, ctx.alpha, ctx.normalize, self.corrected,
                           laplacian=ctx.laplacian, **ctx.materials)

    def rows(self, ctx: RowContext) -> list[Triplets]:
        """The rows of every free particle: band rows, then interior rows."""
        band = self.band(ctx)
        if band is None:
            return [self.band_rows(ctx, ctx.free)]
        return [self.band_rows(ctx, ctx.free[band]), self.interior_rows(ctx, ctx.free[~band])]


VARIANTS: dict[str, ParticleVariant] = {}
"""Every particle variant by method name, in registration order."""


def add_variant(cls: type[ParticleVariant]) -> type[ParticleVariant]:
    """Class decorator: register one instance of ``cls`` under ``cls.name``."""
    VARIANTS[cls.name] = cls()
    return cls


@add_variant
class SphFdm(ParticleVariant):
    """The paper's method: FDM stencils in the band (of the walls and of the interface, a
    right-side stencil reading T^+), Morris inside, Eq. 7-8 closures and the interface closure."""

    name = "sph-fdm"
    band_fdm = True

    def interface_reason(self, problem: Problem) -> str | None:
        return None

    def interface(self, problem: Problem, lattice: Lattice) -> tuple[InterfaceLayout | None, dict[int, Affine]]:
        layout = InterfaceLayout.for_problem(problem, lattice)
        return layout, interface_relations(problem, lattice, layout)

    def band(self, ctx: RowContext) -> np.ndarray:
        near = ctx.lattice.near_boundary(SUPPORT * ctx.h)
        if ctx.layout is not None:
            near |= ctx.lattice.near_interface(ctx.layout.a, SUPPORT * ctx.h)
        return near[ctx.free]

    def band_rows(self, ctx: RowContext, of: np.ndarray) -> Triplets:
        f_rows, f_cols, f_vals = fdm_rows(ctx.lattice, of, ctx.alpha)
        layout = ctx.layout
        if layout is not None and layout.contact:
            right_side = f_rows % ctx.lattice.shape[0] > layout.column
            f_cols = np.where(right_side, layout.side_map()[f_cols], f_cols)
        return f_rows, f_cols, f_vals

    def interior_rows(self, ctx: RowContext, of: np.ndarray) -> Triplets:
        return morris_rows(ctx.points, of, ctx.h, ctx.lattice.volume, ctx.alpha, ctx.normalize,
                           laplacian=ctx.laplacian)

    def rows(self, ctx: RowContext) -> list[Triplets]:
        if defects.active("no-fdm-band"):  # gate self-test hook: the rows of the sph baseline
            return Sph().rows(ctx)
        return super().rows(ctx)


@add_variant
class Sph(ParticleVariant):
    """The SPH baseline: the kernel truncated at the walls, two-point closures."""

    name = "sph"
    closure = "two-point"


@add_variant
class SphGhost(ParticleVariant):
    """Mirror (ghost) particles outside the walls (``solver.ghosts``): the Dirichlet particles
    are held, the others integrated."""

    name = "sph-ghost"

    def interface_reason(self, problem: Problem) -> str | None:
        if problem.interface is not None:
            return "mirror particles have no interface counterpart (use sph-fdm, sph or cspm)"
        return None

    def domain_reason(self, problem: Problem) -> str | None:
        if not problem.domain.fits_lattice:
            return (f"mirror particles need straight walls on lattice lines; across the curved or oblique walls "
                    f"of a {problem.domain.shape} domain the images of neighbouring particles overlap and leave "
                    f"gaps (use sph-fdm, sph or cspm)")
        return None

    def boundary(self, problem: Problem, lattice: Lattice, h: float) -> tuple[dict[int, Affine], np.ndarray]:
        relations = boundary_relations(problem, lattice, dirichlet_only=True)
        ghosts = ghost_points(lattice, SUPPORT * h)
        values = GhostValues(problem, lattice)
        for g, p in enumerate(ghosts):
            relations[lattice.size + g] = values.value(p)
        return relations, np.vstack([lattice.nodes, ghosts])

    def nonlinear_walls(self, problem: Problem, lattice: Lattice, h: float) -> tuple[NonlinearWalls, np.ndarray]:
        ghosts = ghost_points(lattice, SUPPORT * h)
        return MirrorClosures(problem, lattice, ghosts), np.vstack([lattice.nodes, ghosts])


@add_variant
class Cspm(ParticleVariant):
    """The corrected (CSPM) Morris operator everywhere, Eq. 7-8 closures."""

    name = "cspm"
    corrected = True
