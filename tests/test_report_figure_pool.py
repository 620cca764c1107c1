"""The report's figures drawn and encoded in worker processes (studies/report/figure_pool.py): the
page is the same byte for byte as one drawn serially, no placeholder survives, where no pool can
start, a call cannot be pickled or a worker dies the work is done in the main process, and an
unpickled figure's transforms are linked as if it had been built where it is drawn."""
from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import numpy as np

import pytest

from sphfdm.studies.claims import CLAIMS
from matplotlib.figure import Figure

from sphfdm.studies.report import build, figure_pool, figures, template
from sphfdm.studies.report.collect import load_study
from sphfdm.studies.report.sections import study_view

from test_report_figures import _image, _sparse

BUILT = re.compile(r"report built [0-9T:-]+")


@pytest.fixture(scope="module")
def view(tiny_store):
    return study_view(load_study(Path(tiny_store), None), CLAIMS)


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    from sphfdm.studies.manifest import write_manifest
    from sphfdm.studies.store import ResultStore
    from sphfdm.studies.suites import Study, build_study
    from sphfdm.studies.sweep import run_study
    from helpers import QuietProgress
    part = build_study("pool", ["dirichlet-1d", "robin-2d"], ["sph-fdm"], [21, 41, 81], [9, 17, 33])
    study = Study("pool", part.runs, ())
    store = ResultStore(tmp_path_factory.mktemp("pool") / "store")
    write_manifest(store, study, run_study(study, store, progress=QuietProgress()))
    return store.path


def test_pooled_page_is_the_serial_page(view):
    pooled, serial = build.render_html(view, workers=2), build.render_html(view, workers=0)
    assert "\x00" not in pooled and pooled.count("<img") >= 3
    assert BUILT.sub("", pooled) == BUILT.sub("", serial)


def test_no_pool_falls_back_to_serial(view, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError("no semaphores here")
    monkeypatch.setattr(figure_pool, "ProcessPoolExecutor", refuse)
    assert BUILT.sub("", build.render_html(view, workers=2)) == BUILT.sub("", build.render_html(view, workers=0))


def _write(pics) -> str:
    return "".join(template.figure(p, f"figure {i}", "caption") for i, p in enumerate(pics))


@figures.drawn_in_pool
def _slopes(points: int, title: str | None = None):
    """A figure function of this module (workers find it by reference): None without points."""
    if points == 0:
        return None
    fig = Figure(figsize=(3.0, 2.0), layout="constrained")
    x = np.geomspace(0.1, 0.01, points)
    fig.subplots().loglog(x, x ** 2, marker="o")
    if title:
        fig.axes[0].set_title(title() if callable(title) else title)
    return figures.picture(fig)


def test_a_pool_returns_placeholders_that_resolve_to_the_figures_elements():
    """Figures built here (``picture``) and figure functions (``drawn_in_pool``, run by a worker)
    give placeholders; the page they write resolves to the serial page's elements, the note of a
    function that had nothing to plot included."""
    with figure_pool.rendering(2) as pool:
        pending = [figures.picture(_sparse()), figures.picture(_image()), _slopes(4, title="four"), _slopes(0)]
        done = pool.resolve(_write(pending))
    if pool._workers >= 2:  # a machine of one core draws at once
        assert all(isinstance(p, figure_pool.Pending) for p in pending)
    serial = [figures.encode(_sparse()), figures.encode(_image()), _slopes(4, title="four"), _slopes(0)]
    assert serial[3] is None and "nothing to plot" in _write(serial[3:])
    assert done == _write(serial) and "\x00" not in done
    assert figures.POOL.get() is None  # outside the context: drawn at once
    assert isinstance(figures.picture(_sparse()), figures.Picture) and isinstance(_slopes(3), figures.Picture)


def test_a_call_whose_arguments_cannot_be_pickled_runs_here():
    """A figure function given a closure (which pickle refuses) runs in the main process, its
    figure still encoded through the pool: the same element."""
    label = (lambda: "closure")  # noqa: E731
    with figure_pool.rendering(2) as pool:
        pic = _slopes(3, title=label)
        done = pool.resolve(_write([pic]))
    assert done == _write([figures.encode(_titled(3, "closure"))])


def _titled(points: int, title: str) -> Figure:
    fig = Figure(figsize=(3.0, 2.0), layout="constrained")
    x = np.geomspace(0.1, 0.01, points)
    fig.subplots().loglog(x, x ** 2, marker="o")
    fig.axes[0].set_title(title)
    return fig


@figures.drawn_in_pool
def _slopes_after_a_wait_in_a_worker(parent: int, points: int):
    """``_slopes``, after a long wait when run in another process than ``parent`` (a worker)."""
    if os.getpid() != parent:
        time.sleep(60)
    return _slopes.__wrapped__(points)


def test_a_job_of_a_dead_worker_runs_here():
    """When a worker dies (the pool is broken) while drawing, its job runs in the main process."""
    from concurrent.futures.process import BrokenProcessPool
    with figure_pool.rendering(2) as pool:
        pic = _slopes_after_a_wait_in_a_worker(os.getpid(), 5)
        if pool._workers < 2:
            pytest.skip("one core: no pool")
        for worker in list(pool._executor._processes.values()):
            os.kill(worker.pid, signal.SIGKILL)
        done = pool.resolve(_write([pic]))
        assert isinstance(pool._jobs[0][2].exception(), BrokenProcessPool)  # the fallback ran
    assert done == _write([_slopes(5)])


def _transforms(fig) -> list:
    """The matplotlib transforms reachable from ``fig`` (through matplotlib objects and containers)."""
    import gc
    from matplotlib.transforms import TransformNode
    seen, stack, found = set(), [fig], []
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, TransformNode):
            found.append(obj)
        if isinstance(obj, (dict, list, tuple, set)) or type(obj).__module__.startswith("matplotlib"):
            stack.extend(gc.get_referents(obj))
    return found


def _misfiled_links(fig) -> int:
    """Parent links not keyed by their parent's id here, the key ``set_children`` writes and a new
    transform of the same id overwrites (leaving the old parent stale)."""
    return sum(ref() is not None and key != id(ref()) for node in _transforms(fig) for key, ref in node._parents.items())


def _labelled():
    fig = _sparse()
    fig.axes[0].set_xlabel("dx (m)")
    return fig


def test_an_unpickled_figure_links_its_transforms_by_their_ids_here():
    import pickle
    blob = pickle.dumps(_labelled())
    assert _misfiled_links(pickle.loads(blob)) > 0  # matplotlib's own unpickling: the pickler's ids
    loaded = figure_pool.load_figure(blob)
    assert len(_transforms(loaded)) > 20 and _misfiled_links(loaded) == 0
    assert figures.encode(loaded) == figures.encode(_labelled())
