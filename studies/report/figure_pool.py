"""Encode the report's figures in worker processes while its sections are written.

Drawing a figure (matplotlib's layout, rasterising, PNG) is most of the report's figure time,
and each figure is independent of the others. While ``rendering`` is active, ``figures.picture``
hands each figure, pickled, to a pool of ``WORKERS`` processes and returns a ``Pending``
placeholder; ``FigurePool.resolve`` replaces the placeholders in the finished page by the
encoded figures. A worker encodes exactly what the main process would (``figures.encode`` on
the same figure), so the page is the same byte for byte as a serial one. Where a pool cannot
start or breaks (no semaphores, a worker killed), the figures are encoded in the main process.

A figure is unpickled with ``transforms_keyed_by_id``: matplotlib's own unpickling keeps the
transforms' parent links keyed by the ids their parents had in the pickling process, so a
transform created while drawing can take such an id, replace the link, and leave an unpickled
transform stale (seen as an axis label drawn 37 px off, in a build now and then).
"""
from __future__ import annotations

import contextlib
import os
import pickle
import re
import weakref
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from matplotlib.figure import Figure
from matplotlib.transforms import TransformNode

from .figures import POOL, Picture, encode

WORKERS = 2
"""Worker processes (the report runs after the study, so both cores of the reference machine are free)."""
_TOKEN = re.compile("\x00figure ([0-9]+) (uri|text)\x00")


@dataclass(frozen=True)
class Pending:
    """A figure being encoded: what ``template.figure`` writes (its width now; its data URI and
    smallest text as tokens that ``FigurePool.resolve`` replaces)."""

    index: int
    width_in: float

    def data_uri(self) -> str:
        return f"\x00figure {self.index} uri\x00"

    def text_attr(self) -> str:
        return f"\x00figure {self.index} text\x00"


def _state_keyed_by_id(node: TransformNode, state: dict) -> None:
    """``TransformNode.__setstate__`` with each parent link keyed by the id its parent has in this
    process (the invalidation system's key, as ``set_children`` writes it), not in the pickler's."""
    node.__dict__ = state
    parents: dict[int, weakref.ref] = {}
    for parent in state["_parents"].values():
        if parent is not None:
            parents[id(parent)] = weakref.ref(parent, lambda _, pop=parents.pop, key=id(parent): pop(key, None))
    node._parents = parents


@contextlib.contextmanager
def transforms_keyed_by_id():
    """While active, unpickled matplotlib transforms link to their parents by their ids in this
    process (``_state_keyed_by_id``)."""
    original = TransformNode.__setstate__
    TransformNode.__setstate__ = _state_keyed_by_id
    try:
        yield
    finally:
        TransformNode.__setstate__ = original


def load_figure(blob: bytes) -> Figure:
    """The pickled figure, its transforms linked as if it had been built in this process."""
    with transforms_keyed_by_id():
        return pickle.loads(blob)


def _encode(blob: bytes) -> Picture:
    return encode(load_figure(blob))


class FigurePool:
    """Figures submitted in order, encoded by ``workers`` processes (serially with fewer than 2)."""

    def __init__(self, workers: int):
        self._workers = workers
        self._executor: ProcessPoolExecutor | None = None
        self._jobs: list[tuple[bytes, Future | None]] = []
        self._done: dict[int, Picture] = {}

    def submit(self, fig: Figure) -> Pending | Picture:
        """A placeholder for ``fig``, being encoded by a worker; the encoded figure itself when no
        pool can run."""
        if self._workers < 2:
            return encode(fig)
        blob = pickle.dumps(fig, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(max_workers=self._workers)
            future = self._executor.submit(_encode, blob)
        except (OSError, NotImplementedError, RuntimeError, BrokenProcessPool):  # no pool here: serial
            self._workers = 0
            return encode(fig)
        self._jobs.append((blob, future))
        return Pending(len(self._jobs) - 1, float(fig.get_figwidth()))

    def _picture(self, index: int) -> Picture:
        if index not in self._done:
            blob, future = self._jobs[index]
            try:
                self._done[index] = future.result()
            except BrokenProcessPool:  # a worker died: this figure in the main process
                self._done[index] = _encode(blob)
        return self._done[index]

    def resolve(self, html: str) -> str:
        """``html`` with every placeholder replaced by its figure's data URI and smallest text."""
        def fill(m: re.Match) -> str:
            pic = self._picture(int(m.group(1)))
            return pic.data_uri() if m.group(2) == "uri" else pic.text_attr()
        return _TOKEN.sub(fill, html)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def rendering(workers: int = WORKERS):
    """While active, ``figures.picture`` hands figures to a ``FigurePool`` of ``workers``
    processes (at most the machine's cores; 0 or 1: serial); yields the pool, whose ``resolve``
    completes the page."""
    pool = FigurePool(min(workers, os.cpu_count() or 1))
    token = POOL.set(pool)
    try:
        yield pool
    finally:
        POOL.reset(token)
        pool.close()
