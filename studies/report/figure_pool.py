"""Draw and encode the report's figures in worker processes while its sections are written.

Drawing a figure (building it, matplotlib's layout, rasterising, PNG) is most of the report's
time, and each figure is independent of the others. While ``rendering`` is active, a figure
function (``figures.drawn_in_pool``) is sent, by reference with its arguments pickled, to a pool
of ``WORKERS`` processes, which build and encode the figure; ``figures.picture`` of a figure built
here hands the figure itself, pickled. Either returns a ``Pending`` placeholder, and
``template.figure`` writes a token for the figure's element; ``FigurePool.resolve`` replaces the
tokens in the finished page by the elements of the finished figures (or the note of a figure
function that had nothing to plot). A worker runs exactly what the main process would, so the
page is the same byte for byte as a serial one. Where a pool cannot start or breaks (no
semaphores, a worker killed), a call's arguments cannot be pickled, or a job fails in a worker,
the work is done in the main process (where a figure's own error raises as it would serially).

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
from typing import Callable

from matplotlib.figure import Figure
from matplotlib.transforms import TransformNode

from .figures import POOL, Picture, encode

WORKERS = 2
"""Worker processes (the report runs after the study, so both cores of the reference machine are free)."""
_TOKEN = re.compile("\x00figure ([0-9]+) ([0-9]+)\x00")


@dataclass(frozen=True, eq=False)
class Pending:
    """A figure being drawn or encoded by ``pool`` (job ``index``): ``template.figure`` hands its
    way of writing the figure to ``later``, and writes the token that returns."""

    pool: "FigurePool"
    index: int

    def later(self, write: Callable[[Picture | None], str]) -> str:
        """A token that ``FigurePool.resolve`` replaces by ``write`` of the finished figure."""
        return self.pool.defer(self.index, write)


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


def _draw(blob: bytes) -> Picture | None:
    """Run a pickled figure-function call with no pool (it draws and encodes its figure here)."""
    function, args, kwargs = pickle.loads(blob)
    token = POOL.set(None)
    try:
        return function(*args, **kwargs)
    finally:
        POOL.reset(token)


class FigurePool:
    """Figure jobs submitted in order, run by ``workers`` processes (in the main process with
    fewer than 2)."""

    def __init__(self, workers: int):
        self._workers = workers
        self._executor: ProcessPoolExecutor | None = None
        self._jobs: list[tuple[Callable[[bytes], Picture | None], bytes, Future]] = []
        self._done: dict[int, Picture | None] = {}
        self._writers: list[Callable[[Picture | None], str]] = []

    def _submit(self, run: Callable[[bytes], Picture | None], blob: bytes) -> Pending | None:
        """Job ``run(blob)`` in a worker, or None when no pool can run (then from now on none is tried)."""
        try:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(max_workers=self._workers)
            future = self._executor.submit(run, blob)
        except (OSError, NotImplementedError, RuntimeError, BrokenProcessPool):  # no pool here: serial
            self._workers = 0
            return None
        self._jobs.append((run, blob, future))
        return Pending(self, len(self._jobs) - 1)

    def submit(self, fig: Figure) -> Pending | Picture:
        """A placeholder for ``fig``, being encoded by a worker; the encoded figure itself when no
        pool can run."""
        if self._workers < 2:
            return encode(fig)
        return self._submit(_encode, pickle.dumps(fig, protocol=pickle.HIGHEST_PROTOCOL)) or encode(fig)

    def call(self, function: Callable[..., Picture | None], args: tuple, kwargs: dict) -> Pending | Picture | None:
        """A placeholder for ``function(*args, **kwargs)`` (a module-level ``figures.drawn_in_pool``
        function), run by a worker; its undecorated body runs here when no pool can run or the
        arguments cannot be pickled (its figure is then encoded by ``submit``)."""
        if self._workers >= 2:
            try:
                blob = pickle.dumps((function, args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
            except Exception:  # noqa: BLE001 - any argument pickle refuses (a closure, a custom reducer's error)
                blob = None
            if blob is not None and (pending := self._submit(_draw, blob)) is not None:
                return pending
        return function.__wrapped__(*args, **kwargs)

    def defer(self, index: int, write: Callable[[Picture | None], str]) -> str:
        """A token for ``write`` of job ``index``'s figure (``Pending.later``)."""
        self._writers.append(write)
        return f"\x00figure {index} {len(self._writers) - 1}\x00"

    def _result(self, index: int) -> Picture | None:
        """Job ``index``'s figure; a job whose worker died, or that failed there (its arguments
        would not unpickle), is run here, where a real error of the figure raises as it would
        serially. The job's arguments are let go once it is done."""
        if index not in self._done:
            run, blob, future = self._jobs[index]
            try:
                self._done[index] = future.result()
            except Exception:  # noqa: BLE001 - BrokenProcessPool, or the worker's own error
                self._done[index] = run(blob)
            self._jobs[index] = (run, b"", future)
        return self._done[index]

    def resolve(self, html: str) -> str:
        """``html`` with every token replaced by its finished figure's element."""
        def fill(m: re.Match) -> str:
            return self._writers[int(m.group(2))](self._result(int(m.group(1))))
        return _TOKEN.sub(fill, html)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def rendering(workers: int = WORKERS):
    """While active, figure functions and ``figures.picture`` hand their work to a ``FigurePool``
    of ``workers`` processes (at most the machine's cores; 0 or 1: serial); yields the pool, whose
    ``resolve`` completes the page."""
    pool = FigurePool(min(workers, os.cpu_count() or 1))
    token = POOL.set(pool)
    try:
        yield pool
    finally:
        POOL.reset(token)
        pool.close()
