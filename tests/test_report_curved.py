"""The report's curved-domain section (studies/report/domains.py) from records and fields written
with ``ResultStore.put``/``save_field``: no solver runs. A disk case is registered for the test, so
that the report rebuilds its domain by name as it does for the builtin curved cases; the stored
"solutions" are the exact field plus a made-up error that grows towards the wall."""
import base64
import io

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.image import imread
from sphfdm.core import registry
from sphfdm.core.case import Case
from sphfdm.core.cut_lattice import CutLattice
from sphfdm.core.domain import Annulus, Disk
from sphfdm.core.problem import Dirichlet, Field, Material, Problem
from sphfdm.studies.report import build_report
from sphfdm.studies.report.domains import error_maps_figure, fem_mesh
from sphfdm.studies.store import ResultStore
from sphfdm.studies.tables import families

DISK = Disk((0.0, 0.0), 1.0)
LEVELS = (9, 17)


def disk_problem():
    zero = Field.constant(0.0)
    return Problem("test-curved-disk", (2.0, 2.0), Material(1.0, 1.0), {"outer": Dirichlet(zero)}, zero, 0.1,
                   exact=lambda x, y, t: 1.0 - x ** 2 - y ** 2, domain=DISK)


@pytest.fixture
def disk_case(monkeypatch):
    found = {**registry.cases(), "test-curved-disk": Case("test-curved-disk", disk_problem, (), "curved report test")}
    monkeypatch.setattr(registry, "cases", lambda: found)


def put_family(store, problem, method, keep_field=True):
    """Two levels of ``method`` on ``problem``; the finest level's field on the clipped lattice, with an
    error 1e-3 (1 + signed distance): largest at the wall, where the signed distance is 0."""
    for n in LEVELS:
        dx = 1.0 / (n - 1)
        key = store.put({"case": problem.name, "case_text": problem.describe(), "method": method, "n": n,
                         "options": {}, "resolved_options": {"kappa": 1.2}, "dx": dx, "dt": dx * dx, "steps": 10,
                         "dofs": n * n, "wall_s": 0.01, "linf": dx ** 2, "l2": dx ** 2, "l2_rel": dx ** 2,
                         "band_linf": dx ** 2, "status": "ok",
                         "case_tags": {"dim": 2, "conditions": ["dirichlet"], "interface": False, "contact": False,
                                       "phase_change": False, "exact": True, "interface_x": None,
                                       "shape": problem.domain.shape}})
        if keep_field and n == LEVELS[-1]:
            nodes = CutLattice.for_domain(problem.domain, dx).nodes
            exact = problem.exact(nodes[:, 0], nodes[:, 1], problem.t_end)
            error = 1e-3 * (1.0 + problem.domain.signed_distance(nodes))
            store.save_field(key, nodes, exact + error, exact)


def images(html_text):
    """The figures of an HTML fragment: PNG ones decoded, SVG ones as their text."""
    out = []
    for part in html_text.split('<img src="data:')[1:]:
        mime, data = part.split('"', 1)[0].split(";base64,")
        raw = base64.b64decode(data)
        out.append(imread(io.BytesIO(raw), format="png") if mime == "image/png" else raw.decode("utf-8"))
    return out


def test_a_curved_case_gets_its_domain_section(disk_case, tmp_path):
    store = ResultStore(tmp_path / "store")
    problem = disk_problem()
    put_family(store, problem, "sph-fdm")
    put_family(store, problem, "sph")
    (path, _) = build_report(store.path, tmp_path / "out", "html")
    html_text = path.read_text("utf-8")
    assert '<a href="#domains">Appendix C — Curved domains</a>' in html_text
    before, section = html_text.split('id="domains"', 1)
    section = section.split("<h2", 1)[0]
    assert '<h3 id="domain-1">test-curved-disk (disk)</h3>' in section
    lattice = CutLattice.for_domain(DISK, 1.0 / (LEVELS[0] - 1))  # the coarsest level is drawn
    assert f"{lattice.size} particles at dx = 0.125 m" in section
    assert f"{int(lattice.band(1.2).sum())} of them in the band within 2h = 0.3 m" in section
    assert "wall crossings: " in section  # sph-fdm's stencil points (solver.curved)
    assert 'alt="domain of test-curved-disk"' in section and 'alt="error maps on test-curved-disk"' in section
    assert len(images(section)) == 2  # the domain figure and the error maps (both families in one)
    # the case section draws its error maps on the disk (the curved renderer: no box band rectangle),
    # and its every-level part in the appendix links to the domain section
    case_part, levels = before.split('id="cases"', 1)[1].split('id="levels"', 1)
    assert case_part.count('alt="error maps on test-curved-disk"') == 1 and "Every level" in case_part
    assert '<a href="#domain-1">Curved domains</a>' in levels
    assert 'alt="error maps on test-curved-disk"' not in levels


def test_a_box_study_has_no_curved_section(tmp_path):
    store = ResultStore(tmp_path / "store")
    for n in LEVELS:
        dx = 1.0 / (n - 1)
        store.put({"case": "dirichlet-1d", "case_text": "name=dirichlet-1d;synthetic", "method": "sph-fdm", "n": n,
                   "options": {}, "resolved_options": {"kappa": 1.2, "normalize": True}, "dx": dx, "dt": dx * dx,
                   "steps": 10, "dofs": n, "wall_s": 0.01, "linf": dx ** 2, "l2": dx ** 2, "l2_rel": dx ** 2,
                   "band_linf": dx ** 2, "status": "ok"})
    (path, _) = build_report(store.path, tmp_path / "out", "html")
    html_text = path.read_text("utf-8")
    assert "Curved domains" not in html_text and 'id="domains"' not in html_text


def test_error_maps_share_one_colour_scale_and_leave_the_hole_empty():
    """Two families on an annulus, the second with 10x the error: one LogNorm for both panels up to the
    largest error of either; no node is drawn in the hole, so the pixel at its centre stays white."""
    annulus = Annulus((0.0, 0.0), 0.4, 1.0)
    nodes = CutLattice.for_domain(annulus, 1 / 16).nodes
    exact = np.zeros(len(nodes))

    def fam(method, scale):
        recs = [{"case": "ring", "method": method, "options": {}, "n": n, "dx": 1 / (n - 1), "linf": 1e-3,
                 "band_linf": 1e-3, "status": "ok"} for n in LEVELS]
        (f,) = families(recs)
        return f, {"nodes": nodes, "values": exact + scale * (1e-4 + 1e-3 * np.hypot(*nodes.T)), "exact": exact}

    fig = error_maps_figure([fam("sph-fdm", 1.0), fam("sph", 10.0)], annulus)
    panels = [ax for ax in fig.axes if ax.get_title()]  # not the colour bar
    norms = {id(ax.collections[0].norm) for ax in panels}
    assert len(panels) == 2 and len(norms) == 1
    assert panels[0].collections[0].norm.vmax == pytest.approx(10.0 * (1e-4 + 1e-3 * np.hypot(*nodes.T).max()))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[..., :3]
    for ax in panels:
        x, y = ax.transData.transform((0.0, 0.0))
        assert np.all(pixels[round(pixels.shape[0] - y), round(x)] == 255)  # white: the hole
        x, y = ax.transData.transform((0.7, 0.0))  # inside the ring: a coloured square
        assert not np.all(pixels[round(pixels.shape[0] - y), round(x)] == 255)


def test_the_fem_mesh_panel_is_the_disk():
    points, triangles = fem_mesh(DISK, 0.25)
    assert triangles.shape[1] == 3 and points.shape[1] == 2
    assert np.all(np.hypot(*points.T) <= 1.0 + 1e-9)  # every mesh node in the closed disk
