"""``sphfdm export`` of curved-domain fields (studies/export.py): the particles of a disk as a VTK
vertex cloud with T, T_exact and error as point data; a field that stores its triangles on them
(P1 and P2); the box's lattice still as quads and 1D as lines (the existing outputs). Read back with
meshio; values compare exactly (VTU stores float64 as written)."""
import meshio
import numpy as np
import pytest
from sphfdm.core.cut_lattice import CutLattice
from sphfdm.core.domain import Disk
from sphfdm.studies import cli
from sphfdm.studies.export import write_field
from sphfdm.studies.store import ResultStore

DISK = Disk((0.0, 0.0), 1.0)


def disk_field(dx=0.125):
    nodes = CutLattice.for_domain(DISK, dx).nodes
    exact = 1.0 - (nodes ** 2).sum(axis=1)
    return {"nodes": nodes, "values": exact + 1e-3 * nodes[:, 0], "exact": exact, "extra": {}}


def test_particles_of_a_disk_are_a_vertex_cloud(tmp_path):
    field = disk_field()
    mesh = meshio.read(write_field(tmp_path / "disk.vtu", field, "vtu"))
    assert [c.type for c in mesh.cells] == ["vertex"] and len(mesh.cells[0].data) == len(field["nodes"])
    assert np.array_equal(mesh.points[:, :2], field["nodes"]) and np.all(mesh.points[:, 2] == 0)
    assert np.array_equal(mesh.point_data["T"], field["values"])
    assert np.array_equal(mesh.point_data["T_exact"], field["exact"])
    assert np.array_equal(mesh.point_data["error"], field["values"] - field["exact"])


@pytest.mark.parametrize("corners", [3, 6])
def test_a_field_with_its_triangles_is_written_on_them(tmp_path, corners):
    """A FEM field stored with ``extra__triangles`` ((K, 3) P1, (K, 6) P2 in VTK's node order)."""
    from scipy.spatial import Delaunay

    field = disk_field()
    triangles = Delaunay(field["nodes"]).simplices
    if corners == 6:  # made-up midside ids, only their count and range matter to the writer
        triangles = np.column_stack([triangles, triangles])
    field["extra"] = {"triangles": triangles}
    mesh = meshio.read(write_field(tmp_path / "fem.vtu", field, "vtu"))
    assert [c.type for c in mesh.cells] == [{3: "triangle", 6: "triangle6"}[corners]]
    assert np.array_equal(mesh.cells[0].data, triangles)


def test_triangles_that_do_not_index_the_nodes_fall_back_to_the_cloud(tmp_path, capsys):
    field = disk_field()
    field["extra"] = {"triangles": np.array([[0, 1, len(field["nodes"])]])}
    mesh = meshio.read(write_field(tmp_path / "bad.vtu", field, "vtu"))
    assert [c.type for c in mesh.cells] == ["vertex"]
    assert capsys.readouterr().err.startswith("sphfdm: warning: the stored triangles")


def test_box_and_1d_fields_keep_their_cells(tmp_path):
    x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 4))
    box = {"nodes": np.column_stack([x.ravel(), y.ravel()]), "values": x.ravel(), "exact": None, "extra": {}}
    mesh = meshio.read(write_field(tmp_path / "box.vtu", box, "vtu"))
    assert [c.type for c in mesh.cells] == ["quad"] and len(mesh.cells[0].data) == 4 * 3
    assert set(mesh.point_data) == {"T"}
    line = {"nodes": np.linspace(0, 1, 6)[::-1, None], "values": np.zeros(6), "exact": None, "extra": {}}
    assert [c.type for c in meshio.read(write_field(tmp_path / "line.vtu", line, "vtu")).cells] == ["line"]


def test_the_export_command_writes_a_stored_curved_field(tmp_path, capsys):
    """Through ``sphfdm export``: a record of a disk case and its stored field."""
    store = ResultStore(tmp_path / "store")
    field = disk_field()
    key = store.put({"case": "a-disk", "case_text": "name=a-disk;synthetic", "method": "sph-fdm", "n": 9,
                     "options": {}, "dx": 0.125, "dt": 1e-3, "steps": 10, "dofs": len(field["nodes"]), "wall_s": 0.1,
                     "linf": 1e-3, "l2": 1e-3, "l2_rel": 1e-3, "band_linf": 1e-3, "status": "ok"})
    store.save_field(key, field["nodes"], field["values"], field["exact"])
    out = tmp_path / "disk.vtu"
    assert cli.main(["export", "--store", str(store.path), "--case", "a-disk", "--method", "sph-fdm",
                     "--level", "9", "--out", str(out)]) == 0
    mesh = meshio.read(out)
    assert [c.type for c in mesh.cells] == ["vertex"] and np.array_equal(mesh.point_data["T"], field["values"])


@pytest.mark.parametrize("method, cell", [("fem-p1", "triangle"), ("fem-p2", "triangle6")])
def test_a_fem_run_on_a_curved_case_exports_its_triangles(tmp_path, method, cell):
    """End to end: a study stores the FEM field of disk-dirichlet-2d with its triangles, and
    ``sphfdm export`` writes the field on them (P2: the curved six-node triangles)."""
    from helpers import QuietProgress
    from sphfdm.studies.suites import build_study
    from sphfdm.studies.sweep import run_study

    store = ResultStore(tmp_path / "store")
    run_study(build_study("t", ["disk-dirichlet-2d"], [method], [], [9]), store, progress=QuietProgress())
    out = tmp_path / "fem.vtu"
    assert cli.main(["export", "--store", str(store.path), "--case", "disk-dirichlet-2d", "--method", method,
                     "--level", "9", "--out", str(out)]) == 0
    mesh = meshio.read(out)
    assert [c.type for c in mesh.cells] == [cell]
    assert np.all(np.hypot(*mesh.points[:, :2].T) <= 1.0 + 1e-9)  # every node in the closed disk
    assert np.max(np.abs(mesh.point_data["error"])) < 1e-2
