"""The report's curved-domain section: per case whose records carry a domain shape (``case_tags``
``shape``: every domain but the box), the particles with their band and the wall points beside
the FEM mesh, and the error maps of every family's finest stored field on one colour scale.

The particles are the lattice clipped to the domain (``core.cut_lattice.CutLattice``) at the
coarsest level of the case's particle families, so that single particles can be seen; the band
is theirs within 2h of the wall (h = κ dx of the sph-fdm family, else the default κ); the wall
points are sph-fdm's stencil points (``solver.curved.shortley_weller_arms``: where the lattice lines
cross the wall, and the dropped nodes within DROP dx of it). The FEM mesh is
``references.mesh.triangulate`` at the same dx (the mesh the FEM references solve on).
The error maps draw each stored node as a square of its own spacing (a scatter: it needs no
triangulation, which would bridge a hole or a re-entrant corner). Units: x, y, dx in m; errors in K.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from html import escape

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from scipy.spatial import cKDTree

from ...core.band import DEFAULT_KAPPA, band_radius
from ...core.cut_lattice import CutLattice
from ...core.domain import Domain
from ..disorder import is_lattice_eq5
from ..tables import Family
from .collect import builtin_problem
from .figures import MIN_PT, WIDTH, Picture, StyleBook, drawn_in_pool, picture
from .sections import Section, StudyView, case_order
from .template import figure

PARTICLE_METHOD = "sph-fdm"
"""The family whose level and κ the particle figure shows (else the first particle family), and
the first panel of the error maps."""

Mesh = tuple[np.ndarray, np.ndarray]  # vertices (N, 2) in m, triangles (K, 3) of vertex indices


def curved(record: dict) -> bool:
    """Whether a record's case is on a domain other than the box (its tags name the shape)."""
    return bool((record.get("case_tags") or {}).get("shape"))


def curved_cases(records: list[dict]) -> list[str]:
    """The cases of ``records`` on curved or polygonal domains, in report order."""
    return case_order({r["case"] for r in records if curved(r)})


def anchor(index: int) -> str:
    return f"domain-{index}"


def wall_points(lattice: CutLattice) -> dict[str, np.ndarray]:
    """The points the wall gives values to, by kind (m): sph-fdm's Shortley-Weller stencil points
    (``solver.curved``, imported on first use: a report without curved cases never loads it)."""
    from ...solver.curved import shortley_weller_arms

    points = shortley_weller_arms(lattice).points
    on = points.depth == 0
    return {"wall crossings": points.points[on], "dropped nodes (< dx/4 from the wall)": points.points[~on]}


def fem_mesh(domain: Domain, h: float) -> Mesh:
    """The FEM triangle mesh of ``domain`` at size ``h`` (vertices, triangles): ``references.mesh``
    is imported here, on first use, so that a report without curved cases never needs it."""
    from ...references import mesh as meshes

    mesh = meshes.triangulate(domain, h)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.triangles, int)


@dataclass(frozen=True)
class DomainCase:
    index: int
    name: str
    shape: str
    domain: Domain | None                 # None: a user case, whose domain the records do not hold
    dx: float                             # the level the particles are drawn at (m)
    kappa: float
    lattice: CutLattice | None
    band: np.ndarray | None               # per particle: within 2h of the wall
    walls: dict[str, np.ndarray]          # what the points are -> wall points (m)
    mesh: Mesh | None                     # None with the lattice (no domain)
    maps: list[tuple[Family, dict]]       # every family with a stored field holding exact values


class DomainsSection(Section):
    anchor, name = "domains", "Appendix C — Curved domains"

    def shown(self, view: StudyView) -> bool:
        return bool(curved_cases(view.records))

    def collect(self, view: StudyView) -> list[DomainCase]:
        by_case: dict[str, list[Family]] = defaultdict(list)
        for f in view.families:
            if is_lattice_eq5(f):
                by_case[f.case].append(f)
        return [_collect(i, case, by_case.get(case, []), view) for i, case in enumerate(curved_cases(view.records), 1)]

    def render(self, cases: list[DomainCase], book: StyleBook) -> list[str]:
        lead = ("<p>The cases on curved or polygonal domains: the particles (the lattice clipped to the domain, "
                "nodes closer than dx/4 to the wall dropped), those in the band within 2h of the wall, the wall "
                "points, and the FEM mesh of the same size; then the pointwise error of every family's finest "
                "stored field, all panels of a case on one log colour scale (docs/claims.md).</p>")
        return [lead, *(_render(c) for c in cases)]


def _particle_family(fams: list[Family]) -> Family | None:
    """The family the particle figure follows: sph-fdm's default options first, else any with κ."""
    with_kappa = [f for f in fams if f.option("kappa") is not None]
    ordered = sorted(with_kappa, key=lambda f: (f.method != PARTICLE_METHOD, bool(f.options), f.label))
    return ordered[0] if ordered else None


def _collect(index: int, case: str, fams: list[Family], view: StudyView) -> DomainCase:
    record = next(r for r in view.records if r["case"] == case and curved(r))
    shape = record["case_tags"]["shape"]
    problem = builtin_problem(case)
    domain = problem.domain if problem is not None and problem.describe() == record["case_text"] else None
    lead = _particle_family(fams)
    if lead is not None:
        dx, kappa = float(lead.dx[0]), float(lead.option("kappa"))
    else:
        dxs = [float(f.dx[0]) for f in fams] or [float(r["dx"]) for r in view.records if r["case"] == case and r.get("dx")]
        dx, kappa = (max(dxs) if dxs else float("nan")), DEFAULT_KAPPA
    lattice = band = mesh = None
    walls: dict[str, np.ndarray] = {}
    if domain is not None and np.isfinite(dx):
        lattice = CutLattice.for_domain(domain, dx)
        band = lattice.band(kappa)
        walls = wall_points(lattice)
        mesh = fem_mesh(domain, dx)
    fields = [(f, view.field(f.records[-1]["key"]))
              for f in sorted(fams, key=lambda f: (f.method != PARTICLE_METHOD, f.method, f.label))]
    maps = [(f, fd) for f, fd in fields if fd is not None and fd.get("exact") is not None and fd["nodes"].shape[1] == 2]
    return DomainCase(index, case, shape, domain, dx, kappa, lattice, band, walls, mesh, maps)


def _render(c: DomainCase) -> str:
    out = [f'<h3 id="{anchor(c.index)}">{escape(c.name)} ({escape(c.shape)})</h3>']
    if c.lattice is None:
        out.append('<p class="note">The particle figure needs the case\'s domain, which is rebuilt from the registered '
                   "case of that name; this case is a user case or another definition of it, so it is not drawn.</p>")
    else:
        walls = "; ".join(f"{kind}: {len(points)}" for kind, points in c.walls.items())
        caption = (f"Left: the {c.lattice.size} particles at dx = {c.dx:.4g} m "
                   f"(the coarsest level run), {int(c.band.sum())} of them in the band within "
                   f"2h = {band_radius(c.dx, c.kappa):.4g} m of the wall (κ = {c.kappa:g}), and the wall points "
                   f"({walls}). Right: the FEM mesh at the same dx.")
        out.append(figure(domain_figure(c), f"domain of {c.name}", escape(caption)))
    out.append(figure(curved_error_maps(c.maps, c.domain), f"error maps on {c.name}",
                      escape("|T − T_exact| at t_end at each family's finest level, every stored node drawn as a square "
                             "of its own spacing, one log colour scale for all panels of this case; black: the wall; "
                             "red ×: the largest error."),
                      "no stored field with exact values"))
    return "\n".join(out)


def _outline(ax, domain: Domain | None, spacing: float, color: str = "black") -> None:
    if domain is None:
        return
    for ring in domain.rings(spacing):
        closed = np.vstack([ring.points, ring.points[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=color, linewidth=0.8, zorder=3)


def _frame(ax, domain: Domain, pad: float) -> None:
    xmin, ymin, xmax, ymax = domain.bounds
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.tick_params(labelsize=MIN_PT)


def _marker_area(ax, fig: Figure, side: float) -> float:
    """The scatter marker area (points²) of a square ``side`` m wide on ``ax`` (equal aspect)."""
    ax.apply_aspect()
    width_in = ax.get_position().width * fig.get_figwidth()
    x0, x1 = ax.get_xlim()
    return float((side * width_in * 72.0 / (x1 - x0)) ** 2)


@drawn_in_pool
def domain_figure(c: DomainCase) -> Picture:
    """The particles (grey; band orange), the wall points (black: crossings filled, dropped nodes
    open), the outline, and the FEM mesh."""
    fig = _panel_figure(WIDTH, _aspect(c.domain.bounds), 1, 2, left=0.6, right=0.15, bottom=0.75, top=0.3,
                        wspace=0.3)
    axes = fig.subplots(1, 2)
    ax = axes[0]
    _frame(ax, c.domain, c.dx)
    size = min(6.0, max(0.3, 0.35 * _marker_area(ax, fig, c.dx)))
    nodes = c.lattice.nodes
    ax.scatter(*nodes[~c.band].T, s=size, color="0.55", linewidths=0, label="interior particles")
    ax.scatter(*nodes[c.band].T, s=size, color="#E69F00", linewidths=0, label="band (within 2h)")
    for (kind, points), marker in zip(c.walls.items(), ("D", "o")):
        ax.scatter(*points.T, s=size, marker=marker, label=kind, **({"color": "black", "linewidths": 0} if marker == "D"
                   else {"facecolors": "none", "edgecolors": "black", "linewidths": 0.6}))
    _outline(ax, c.domain, c.dx / 8)
    ax.set_title(f"particles, dx = {c.dx:.3g} m", fontsize=8)
    fig.legend(fontsize=MIN_PT, loc="lower center", ncol=4, frameon=False, markerscale=2)
    points, triangles = c.mesh
    ax = axes[1]
    _frame(ax, c.domain, c.dx)
    ax.triplot(points[:, 0], points[:, 1], triangles, color="#0072B2", linewidth=0.4)
    _outline(ax, c.domain, c.dx / 8)
    ax.set_title(f"FEM mesh, {len(triangles)} triangles", fontsize=8)
    return picture(fig)


def _aspect(bounds: tuple[float, float, float, float]) -> float:
    """Height over width of (xmin, ymin, xmax, ymax)."""
    xmin, ymin, xmax, ymax = bounds
    return (ymax - ymin) / max(xmax - xmin, 1e-300)


def _panel_figure(width: float, aspect: float, rows: int, cols: int, *, left: float, right: float, bottom: float,
                  top: float, wspace: float) -> Figure:
    """A figure ``width`` inches wide whose rows x cols panels have the height/width ``aspect``; the
    margins are in inches (room for labels, a legend or a colour bar), ``wspace`` a fraction."""
    panel = (width - left - right) / (cols + wspace * (cols - 1))
    height = rows * panel * aspect * (1 + 0.15 * (rows > 1)) + bottom + top
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height, top=1 - top / height,
                        wspace=wspace, hspace=0.15)
    return fig


def _spacing(nodes: np.ndarray) -> float:
    """The median distance from a node to its nearest other node (m)."""
    if len(nodes) < 2:
        return 1.0
    return float(np.median(cKDTree(nodes).query(nodes, k=2)[0][:, 1]))


@drawn_in_pool
def curved_error_maps(entries: list[tuple[Family, dict]], domain: Domain | None, per_row: int = 3) -> Picture | None:
    """The error maps of ``error_maps_figure`` (``picture``), or None without entries."""
    return picture(error_maps_figure(entries, domain, per_row)) if entries else None


def error_maps_figure(entries: list[tuple[Family, dict]], domain: Domain | None, per_row: int = 3) -> Figure:
    """|T − T_exact| per family's finest field as squares at its nodes, one shared log colour
    scale (so the families of a case compare at a glance), the wall outlined, the largest error ×."""
    errors = [np.abs(np.asarray(fd["values"], float) - np.asarray(fd["exact"], float)) for _, fd in entries]
    positive = np.concatenate([e[np.isfinite(e) & (e > 0)] for e in errors])
    vmax = float(positive.max()) if positive.size else 1.0
    vmin = max(float(positive.min()) if positive.size else vmax * 1e-6, vmax * 1e-5)
    norm = LogNorm(vmin=vmin, vmax=vmax)
    rows, cols = -(-len(entries) // per_row), min(per_row, len(entries))
    nodes = np.asarray(entries[0][1]["nodes"], float)
    box = domain.bounds if domain is not None else (*nodes.min(axis=0), *nodes.max(axis=0))
    fig = _panel_figure(WIDTH if cols > 1 else WIDTH * 0.45, _aspect(box), rows, cols, left=0.1, right=1.0,
                        bottom=0.1, top=0.3, wspace=0.08)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes[len(entries):]:
        ax.set_visible(False)
    points = None
    for ax, (fam, fd), err in zip(axes, entries, errors):
        nodes = np.asarray(fd["nodes"], float)
        lo, hi = nodes.min(axis=0), nodes.max(axis=0)
        if domain is not None:
            xmin, ymin, xmax, ymax = domain.bounds
            lo, hi = np.minimum(lo, (xmin, ymin)), np.maximum(hi, (xmax, ymax))
        spacing = _spacing(nodes)
        ax.set_xlim(lo[0] - spacing, hi[0] + spacing)
        ax.set_ylim(lo[1] - spacing, hi[1] + spacing)
        ax.set_aspect("equal")
        shown = np.where(np.isfinite(err) & (err > 0), err, vmin)
        points = ax.scatter(nodes[:, 0], nodes[:, 1], c=shown, norm=norm, cmap="viridis", marker="s",
                            s=_marker_area(ax, fig, spacing), linewidths=0)
        _outline(ax, domain, spacing / 4)
        if np.any(np.isfinite(err)):
            worst = int(np.nanargmax(np.where(np.isfinite(err), err, -np.inf)))
            ax.plot([nodes[worst, 0]], [nodes[worst, 1]], marker="x", color="red", markersize=6, mew=1.4, zorder=4)
        ax.set_title(f"{fam.label}, n={int(fam.n[-1])}", fontsize=MIN_PT)
        ax.set_axis_off()
    right = fig.subplotpars.right
    bar = fig.colorbar(points, cax=fig.add_axes((right + 0.03, 0.1, 0.02, 0.8)))
    bar.set_label("|T − T_exact| (K)", fontsize=7)
    bar.ax.tick_params(labelsize=MIN_PT, which="both")
    return fig

