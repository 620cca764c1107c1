"""Run a study: every RunSpec as an independent task, results written to the store as they come.

Executors:
  * ``local``: in-process with ``workers=1`` (default), a process pool otherwise;
  * ``dask``: a Dask distributed cluster (``scheduler`` address, or a LocalCluster on loopback
    with ``workers`` processes).
Workers only compute (``run_one``); the coordinator alone writes the store, one atomic record
per finished run, so an interrupted study loses at most the runs in flight. Runs whose valid
record is already stored are skipped; a corrupt record is reported and recomputed.
"""
from __future__ import annotations

import math
import os
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Iterable, TextIO

import numpy as np
from threadpoolctl import threadpool_limits

from ..core import defects, registry
from ..core.registry import load_case
from .gci_opinion import monitor_point
from .norms import problem_norms, reference_values
from .probes import probe, target_records
from .records import failed_record, run_record
from .store import ResultStore
from .suites import RunSpec, Study


@dataclass
class RunOutput:
    """What a worker sends back: the record and, for the finest level of a family, the field."""

    record: dict
    field: dict | None = None


def run_one(spec: RunSpec) -> RunOutput:
    """Solve one run with one BLAS thread (studies parallelise over runs: BLAS threads of two
    workers on two cores only compete; measured 18 % faster on a 96-run study) and compute its
    norms; any exception becomes a 'failed' record."""
    with threadpool_limits(limits=1):
        return _run_one(spec)


def _run_one(spec: RunSpec) -> RunOutput:
    case = spec.case  # its Problem once loaded
    try:
        problem = case = load_case(spec.case)
        solution = registry.solve(problem, spec.n, spec.method, **spec.options_dict)
        reference, reference_info = _reference(problem)
        point = monitor_point(problem.extent)
        targets = target_records(problem, solution)
        record = {**run_record(problem, spec.method, spec.n, spec.options_dict, solution,
                               problem_norms(problem, solution, reference)),
                  "defects": _active_defects(), **reference_info,
                  "monitor": {"point": list(point), "T": probe(problem, solution, [point])[0].T},
                  **({"targets": targets} if targets else {})}
        field = None
        if spec.keep_field:
            truth = problem.exact or reference
            exact = reference_values(solution, truth) if truth is not None else None
            extra = {}
            if solution.interface is not None:
                extra["T_right"] = np.asarray(solution.interface.T_right)
            if solution.front is not None:
                extra["front_t"], extra["front_s"] = solution.front.times, solution.front.positions
            field = {"nodes": solution.nodes, "values": solution.values, "exact": exact, "extra": extra}
        return RunOutput(record, field)
    except Exception as err:  # recorded, and the study goes on
        reason = f"{type(err).__name__}: {err}".splitlines()[0]
        return RunOutput({**failed_record(case, spec.method, spec.n, spec.options_dict, reason),
                          "defects": _active_defects(), "traceback": traceback.format_exc(limit=8)})


def failed_output(spec: RunSpec, problem, reason: str) -> RunOutput:
    """The failed record of a run that did not return (its worker died)."""
    return RunOutput({**failed_record(problem, spec.method, spec.n, spec.options_dict, reason),
                      "defects": _active_defects()})


def _active_defects() -> str | None:
    """The defects the gate self-test injects into this process (``core.defects``), else None."""
    return os.environ.get(defects.ENV) or None


REFERENCE_FOR_ERROR = 1e-5
"""Cases without an exact solution are measured against a FEM P2 reference whose estimated error
is at most REFERENCE_FOR_ERROR / 50 (references.reference), or the finest one below the reference
cap; its estimate is stored with every run so that the claims check it is 50x below each run's own
error. 1e-5 K: composite-2d's sph-fdm error at n = 257 is 2e-5 K (its reference is then fem-p2 at
n = 129, estimated 1e-7 K)."""


def _reference(problem) -> tuple[Callable | None, dict]:
    if problem.exact is not None:
        return None, {}
    from ..references.reference import reference_solution

    ref = reference_solution(problem, REFERENCE_FOR_ERROR, best_effort=True)
    return ref.as_callable(), {"reference": "fem-p2", "reference_n": ref.n,
                               "reference_error_estimate": ref.error_estimate}


def _prepare_references(problems: Iterable) -> None:
    """Compute (and cache on disk) the FEM reference of every case without an exact solution
    once, in the coordinator, so that parallel workers read it instead of each computing it."""
    for problem in problems:
        if problem.exact is None:
            print(f"sphfdm: computing the FEM P2 reference of {problem.name} (cached)", file=sys.stderr)
            _reference(problem)


def _store_key(store: ResultStore, spec: RunSpec, case_text: str) -> str:
    return store.key_for(case_text, spec.method, spec.options_dict, spec.n)


class Progress:
    """Runs done/total, the current run and an ETA from the mean wall time so far (stderr)."""

    def __init__(self, total: int, stream: TextIO = sys.stderr):
        self.total, self.done, self.start, self.stream = total, 0, time.perf_counter(), stream
        self.tty = stream.isatty()

    def update(self, label: str, status: str) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        line = f"[{self.done:>4}/{self.total}] {label:<48} {status:<10} ETA {_clock(eta)}"
        if self.tty:
            self.stream.write("\r" + line[:120].ljust(120) + ("\n" if self.done == self.total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    seconds = int(math.ceil(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s"


def _pending(study: Study, store: ResultStore) -> tuple[list[RunSpec], dict[RunSpec, str], dict]:
    """(runs to do, key of every run, Problem of every case to do)."""
    keys: dict[RunSpec, str] = {}
    problems: dict[str, object] = {}
    todo = []
    for spec in study.runs:
        if spec.case not in problems:
            problems[spec.case] = load_case(spec.case)
        keys[spec] = _store_key(store, spec, problems[spec.case].describe())
        record = store.get(keys[spec])
        missing_field = spec.keep_field and record is not None and record["status"] == "ok" \
            and not store.has_field(keys[spec])
        if record is None or missing_field:
            todo.append(spec)
    return todo, keys, {spec.case: problems[spec.case] for spec in todo}


def _write(store: ResultStore, key: str, out: RunOutput) -> None:
    """The field first, then the record: a record is the run's commit mark, so a run killed
    between the two writes is redone whole and a stored record never lacks its field."""
    record = dict(out.record)
    record.pop("traceback", None)
    record["key"] = key
    if out.field is not None:
        store.save_field(key, out.field["nodes"], out.field["values"], out.field["exact"], out.field["extra"])
    store.put(record)


def run_study(study: Study, store: ResultStore, executor: str = "local", workers: int = 1,
              scheduler: str | None = None, progress: Progress | None = None) -> dict[RunSpec, str]:
    """Run every pending run of ``study`` into ``store``; returns the key of every run."""
    for problem in store.scan():
        print(f"sphfdm: store: {problem}; the run will be recomputed", file=sys.stderr)
    todo, keys, todo_problems = _pending(study, store)
    _prepare_references(todo_problems.values())
    progress = progress or Progress(len(todo))
    if executor == "local" and workers <= 1:
        for spec in todo:
            out = run_one(spec)
            _write(store, keys[spec], out)
            progress.update(spec.label(), out.record["status"])
    elif executor == "local":
        _run_pool(todo, keys, store, progress, workers, todo_problems)
    elif executor == "dask":
        _run_dask(todo, keys, store, progress, workers, scheduler, todo_problems)
    else:
        raise ValueError(f"unknown executor {executor!r} (local, dask)")
    return keys


def _exit_with_parent(parent: int) -> None:
    """Pool-worker initializer: exit when the coordinator is gone (e.g. killed with SIGKILL),
    instead of lingering as an orphan."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


WORKER_ATTEMPTS = 2
"""A run whose worker process dies (killed, out of memory) is tried this many times in all."""


def _run_pool(todo: list[RunSpec], keys, store, progress, workers: int, problems: dict) -> None:
    """Run ``todo`` on a process pool, at most ``workers`` runs in flight. When a worker dies the
    pool breaks and every run in flight is lost; each is then tried again alone, in a pool of one
    worker, so that a death is charged to the run that caused it. A run whose worker dies
    ``WORKER_ATTEMPTS`` times is recorded as failed, and the study goes on."""
    deaths: dict[RunSpec, int] = {}
    queue, alone = list(todo), []
    while queue or alone:
        batch, width = ([alone.pop(0)], 1) if alone else (queue, workers)
        with ProcessPoolExecutor(max_workers=width, initializer=_exit_with_parent, initargs=(os.getpid(),)) as pool:
            lost, rest = _drain_pool(pool, batch, keys, store, progress, width)
        if batch is queue:
            queue = rest
        for spec in lost:
            deaths[spec] = deaths.get(spec, 0) + 1
            if deaths[spec] < WORKER_ATTEMPTS:
                alone.append(spec)
                continue
            out = failed_output(spec, problems[spec.case],
                                f"worker process died {deaths[spec]} times (killed or out of memory)")
            _write(store, keys[spec], out)
            progress.update(spec.label(), "failed")


def _results_or_lost(inflight: dict, keys, store, progress) -> list[RunSpec]:
    """Write the in-flight runs that finished before the pool broke; return the others (lost)."""
    lost = []
    for future, spec in inflight.items():
        try:
            out = future.result()
        except BrokenProcessPool:
            lost.append(spec)
            continue
        _write(store, keys[spec], out)
        progress.update(spec.label(), out.record["status"])
    return lost


def _drain_pool(pool: ProcessPoolExecutor, queue: list[RunSpec], keys, store, progress,
                window: int) -> tuple[list[RunSpec], list[RunSpec]]:
    """Run ``queue`` with at most ``window`` runs in flight. Returns ([], []) when all are done,
    or, when a worker died (the pool is then broken), (the runs in flight, the runs not yet
    submitted)."""
    pending = list(reversed(queue))
    inflight: dict = {}
    try:
        while pending or inflight:
            while pending and len(inflight) < window:
                try:
                    future = pool.submit(run_one, pending[-1])
                except BrokenProcessPool:  # a worker died before this run could be submitted
                    return _results_or_lost(inflight, keys, store, progress), list(reversed(pending))
                inflight[future] = pending.pop()
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            broken = _results_or_lost({future: inflight.pop(future) for future in done}, keys, store, progress)
            if broken:
                return broken + _results_or_lost(inflight, keys, store, progress), list(reversed(pending))
    except BaseException:
        for future in inflight:
            future.cancel()
        raise
    return [], []


def _run_dask(todo, keys, store, progress, workers: int, scheduler: str | None, problems: dict) -> None:
    """Run ``todo`` on Dask. A task whose worker is lost is rescheduled by the scheduler: a local
    cluster allows ``WORKER_ATTEMPTS - 1`` such retries (``distributed.scheduler.allowed-failures``;
    a remote scheduler keeps its own setting); a run that still does not return is recorded as
    failed with the reason, and the study goes on."""
    import dask
    from dask.distributed import Client, LocalCluster
    from dask.distributed import as_completed as dask_completed

    cluster = None
    with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_ATTEMPTS - 1}):
        if scheduler is None:
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
        try:
            with Client(scheduler or cluster) as client:
                futures = {client.submit(run_one, spec, pure=False): spec for spec in todo}
                try:
                    for future in dask_completed(futures):
                        spec = futures[future]
                        try:
                            out = future.result()
                        except Exception as err:  # a lost worker (KilledWorker) or a scheduler failure
                            out = failed_output(spec, problems[spec.case], f"{type(err).__name__}: {err}".splitlines()[0])
                        _write(store, keys[spec], out)
                        progress.update(spec.label(), out.record["status"])
                except BaseException:
                    for future in futures:
                        future.cancel()
                    raise
        finally:
            if cluster is not None:
                cluster.close()


def study_records(study: Study, store: ResultStore, keys: dict[RunSpec, str]) -> list[dict[str, Any]]:
    """The stored records of a study's runs (in study order, ``keys`` from ``run_study``), missing
    ones left out."""
    out = []
    for spec in study.runs:
        record = store.get(keys[spec])
        if record is not None:
            out.append(record)
    return out
