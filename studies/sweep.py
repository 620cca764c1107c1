"""Run a study: every RunSpec as an independent task, results written to the store as they come.

Executors:
  * ``local``: in-process with ``workers=1`` (default), a process pool otherwise;
  * ``dask``: a Dask distributed cluster (``scheduler`` address, or a LocalCluster on loopback
    with ``workers`` processes).
Workers only compute (``run_one``); the coordinator alone writes the store, one atomic record
per finished run, so an interrupted study loses at most the runs in flight. Runs whose valid
record is already stored are skipped; a corrupt record is reported and recomputed. A run's key
holds the code it depends on (``code_identity.run_code``): after an edit of that code, or on a
store written before keys held code, the run is recomputed (the old record stays).

Each case is read once, at study start (``read_cases``), and the workers run what was read: a
case file edited while its study runs changes nothing in it. An interrupt (SIGINT, SIGTERM)
stops the workers at once (``_stop_workers``); the runs already written are kept.
"""
from __future__ import annotations

import gc
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TextIO

import numpy as np
from threadpoolctl import ThreadpoolController

from ..core import registry
from ..core.budget import check_budget, estimate_run, max_steps_for
from ..core.case_file import read_case_text, load_case_text
from ..core.problem import Problem
from ..core.registry import load_case
from .code_identity import RunCode, run_code
from .gci_opinion import monitor_point
from .norms import problem_norms, reference_values
from .probes import probe, target_records
from .records import failed_record, run_record
from .store import ResultStore, active_defects
from .suites import RunSpec, Study, StudyError


@dataclass(frozen=True)
class CaseInput:
    """A study's case as read at study start: a builtin name, or a case file's path and its text.
    A worker receives this and builds its Problem from the text, never from the file again;
    ``problem`` is the coordinator's reading (for the keys and the budget)."""

    case: str
    text: str | None = None
    problem: Problem | None = dataclass_field(default=None, compare=False, repr=False)

    def __reduce__(self):
        """Pickled (to a worker) without the Problem, which holds closures."""
        return CaseInput, (self.case, self.text)

    def load(self) -> Problem:
        """A fresh Problem: the builtin case, or built from the text read at study start."""
        return load_case(self.case) if self.text is None else load_case_text(self.text, Path(self.case))


def read_case(case: str) -> CaseInput:
    """Read ``case`` (a builtin name or a case-file path, as ``registry.load_case`` takes it) once."""
    path = Path(case)
    if case in registry.cases() or not (path.suffix == ".toml" or path.exists()):
        return CaseInput(case, None, load_case(case))
    text = read_case_text(path)
    return CaseInput(case, text, load_case_text(text, path))


def read_cases(study: Study) -> dict[str, CaseInput]:
    """Every case of ``study``, read once (the budget check and the run use the same reading)."""
    cases: dict[str, CaseInput] = {}
    for spec in study.runs:
        if spec.case not in cases:
            cases[spec.case] = read_case(spec.case)
    return cases


@dataclass
class RunOutput:
    """What a worker sends back: the record and, for the finest level of a family, the field."""

    record: dict
    field: dict | None = None


def run_one(spec: RunSpec, case: CaseInput) -> RunOutput:
    """Solve one run of ``case`` (as read at study start) with one BLAS thread (studies
    parallelise over runs: BLAS threads of two workers on two cores only compete; measured 18 %
    faster on a 96-run study) and compute its norms; any exception becomes a 'failed' record."""
    with _thread_pools(len(sys.modules)).limit(limits=1):
        return _run_one(spec, case)


@lru_cache(maxsize=1)
def _thread_pools(modules: int) -> ThreadpoolController:
    """The native thread pools (BLAS, OpenMP) loaded in this process, found again only when the
    number of imported modules ``modules`` has changed (an import may load another library):
    finding them reads /proc/self/maps, 2-4 ms, which every run paid (threadpoolctl 3.8's
    ``get_cached_controller`` does the same; the project takes threadpoolctl from 3.1 on)."""
    return ThreadpoolController()


def _run_one(spec: RunSpec, case_input: CaseInput) -> RunOutput:
    case = spec.case  # its Problem once loaded
    try:
        problem = case = case_input.load()
        solution = registry.solve(problem, spec.n, spec.method, **spec.options_dict)
        reference, reference_info = norm_reference(problem)
        point = monitor_point(problem)
        targets = target_records(problem, solution)
        record = {**run_record(problem, spec.method, spec.n, spec.options_dict, solution,
                               problem_norms(problem, solution, reference)),
                  "defects": active_defects(), **reference_info,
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
            if solution.cells is not None:
                extra["triangles"] = np.asarray(solution.cells)
            field = {"nodes": solution.nodes, "values": solution.values, "exact": exact, "extra": extra}
        return RunOutput(record, field)
    except Exception as err:  # recorded, and the study goes on
        reason = f"{type(err).__name__}: {err}".splitlines()[0]
        return RunOutput({**failed_record(case, spec.method, spec.n, spec.options_dict, reason),
                          "defects": active_defects(), "traceback": traceback.format_exc(limit=8)})


def failed_output(spec: RunSpec, problem, reason: str) -> RunOutput:
    """The failed record of a run that did not return (its worker died)."""
    return RunOutput({**failed_record(problem, spec.method, spec.n, spec.options_dict, reason),
                      "defects": active_defects()})


REFERENCE_FOR_ERROR = 1e-5
"""Cases without an exact solution are measured against a FEM P2 reference whose estimated error
is at most REFERENCE_FOR_ERROR / 50 (references.reference), or the finest one below the reference
cap; its estimate is stored with every run so that the claims check it is 50x below each run's own
error. 1e-5 K: composite-2d's sph-fdm error at n = 257 is 2e-5 K (its reference is then fem-p2 at
n = 129, estimated 1e-7 K)."""


REFERENCES_KEPT = 4
"""FEM references a process keeps in memory (``norm_reference``), by case definition: a worker runs
every level and method of a case, and reading a reference from its disk cache took 2 s per run
(composite-2d, 20 runs in the paper suite)."""
_references: dict[str, tuple[Callable, dict]] = {}


def norm_reference(problem) -> tuple[Callable | None, dict]:
    """(T_ref(x, y, t), its record fields) of a case without an exact solution, else (None, {})."""
    if problem.exact is not None:
        return None, {}
    key = problem.describe()
    if key not in _references:
        from ..references.reference import reference_solution

        ref = reference_solution(problem, REFERENCE_FOR_ERROR, best_effort=True)
        while len(_references) >= REFERENCES_KEPT:
            _references.pop(next(iter(_references)))
        _references[key] = (ref.as_callable(), {"reference": "fem-p2", "reference_n": ref.n,
                                                "reference_error_estimate": ref.error_estimate})
    return _references[key]


def _prepare_references(problems: Iterable) -> None:
    """Compute (and cache on disk) the FEM reference of every case without an exact solution
    once, in the coordinator, so that parallel workers read it instead of each computing it."""
    for problem in problems:
        if problem.exact is None:
            print(f"sphfdm: computing the FEM P2 reference of {problem.name} (cached)", file=sys.stderr)
            norm_reference(problem)


def check_budgets(study: Study, cases: dict[str, CaseInput], max_memory: float, max_steps: float | None) -> None:
    """Refuse the study up front if any of its runs, or the FEM P2 reference of a case without an
    exact solution (budgeted at the finest level it may solve), is over a limit (``core.budget``;
    ``max_steps`` None: each method's default, ``max_steps_for``)."""
    for run in study.runs:
        method = registry.get_method(run.method)
        check_budget(estimate_run(method, cases[run.case].problem, run.n, run.options_dict),
                     max_memory, max_steps_for(method, max_steps), f"study {study.name}: {run.label()}")
    from ..references.reference import ReferenceSettings

    settings = ReferenceSettings()
    options = {"scheme": settings.scheme, "dt_factor": settings.dt_factor}
    for case in cases.values():
        if case.problem.exact is None:
            n = settings.levels(case.problem.dim)[-1]
            fem_p2 = registry.get_method("fem-p2")
            check_budget(estimate_run(fem_p2, case.problem, n, options), max_memory, max_steps_for(fem_p2, max_steps),
                         f"study {study.name}: the FEM P2 reference of {case.problem.name} (fem-p2 n={n})")


@dataclass(frozen=True)
class Planned:
    """A run's store key and the code it depends on (written into its record)."""

    key: str
    code: RunCode


def _plan(store: ResultStore, spec: RunSpec, problem: Problem) -> Planned:
    code = run_code(spec.method, problem.exact is not None)
    return Planned(store.key_for(problem.describe(), spec.method, spec.options_dict, spec.n, code.digest), code)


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


def _pending(study: Study, store: ResultStore,
             cases: dict[str, CaseInput]) -> tuple[list[RunSpec], dict[RunSpec, Planned]]:
    """(runs to do, key and code of every run)."""
    keys: dict[RunSpec, Planned] = {}
    todo = []
    for spec in study.runs:
        keys[spec] = _plan(store, spec, cases[spec.case].problem)
        record = store.get(keys[spec].key)
        missing_field = spec.keep_field and record is not None and record["status"] == "ok" \
            and not store.has_field(keys[spec].key)
        if record is None or missing_field:
            todo.append(spec)
    return todo, keys


def _write(store: ResultStore, planned: Planned, out: RunOutput) -> None:
    """The field first, then the record: a record is the run's commit mark, so a run killed
    between the two writes is redone whole and a stored record never lacks its field."""
    record = {**out.record, **planned.code.as_record(), "key": planned.key}
    record.pop("traceback", None)
    key = planned.key
    if out.field is not None:
        store.save_field(key, out.field["nodes"], out.field["values"], out.field["exact"], out.field["extra"])
    store.put(record)


def run_study(study: Study, store: ResultStore, executor: str = "local", workers: int = 1,
              scheduler: str | None = None, progress: Progress | None = None,
              cases: dict[str, CaseInput] | None = None) -> dict[RunSpec, str]:
    """Run every pending run of ``study`` into ``store``; returns the key of every run. ``cases``:
    the study's cases as read once (``read_cases``), else read here. At most ``workers`` processes,
    and no more than there are runs to do."""
    if executor not in ("local", "dask"):
        raise ValueError(f"unknown executor {executor!r} (local, dask)")
    for problem in store.scan():
        print(f"sphfdm: warning: store: {problem}", file=sys.stderr)
    cases = cases if cases is not None else read_cases(study)
    todo, keys = _pending(study, store, cases)
    out_keys = {spec: planned.key for spec, planned in keys.items()}
    if not todo:
        return out_keys
    workers = max(1, min(workers, len(todo)))
    progress = progress or Progress(len(todo))
    if executor == "dask":
        with _dask_client(scheduler, workers) as client:  # connected first: a bad scheduler costs no work
            _prepare_references(cases[c].problem for c in dict.fromkeys(spec.case for spec in todo))
            _run_dask(client, todo, keys, store, progress, cases)
        return out_keys
    if workers == 1:
        _prepare_references(cases[c].problem for c in dict.fromkeys(spec.case for spec in todo))
        for spec in todo:
            out = run_one(spec, cases[spec.case])
            _write(store, keys[spec], out)
            progress.update(spec.label(), out.record["status"])
    else:
        _run_pool(todo, keys, store, progress, workers, cases)
    return out_keys


STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def _stop_signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held blocked in this thread while the pool forks its workers: a forked
    worker inherits the mask, so a signal cannot reach it before ``_worker_init`` has set its
    handling (it would raise in the worker, a traceback). A signal held here is delivered on exit."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _worker_init(parent: int) -> None:
    """Pool-worker initializer. SIGINT is ignored (Ctrl-C reaches the whole process group: the
    coordinator alone decides, and stops the workers) and SIGTERM has its default action (the
    coordinator's terminate ends a worker at once, with no traceback). The worker exits when the
    coordinator is gone (e.g. killed with SIGKILL), instead of lingering as an orphan."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the pool's workers now (SIGTERM) and cancel the runs not started: an interrupted study
    does not wait for the runs in flight. (``ProcessPoolExecutor.terminate_workers`` from Python
    3.14 on does this.)"""
    for process in list(pool._processes.values()):
        process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


WORKER_ATTEMPTS = 2
"""A run whose worker process dies (killed, out of memory) is tried this many times in all."""


def _run_pool(todo: list[RunSpec], keys, store, progress, workers: int, cases: dict[str, CaseInput]) -> None:
    """Run ``todo`` on a process pool, at most ``workers`` runs in flight. When a worker dies the
    pool breaks and every run in flight is lost; each is then tried again alone, in a pool of one
    worker, so that a death is charged to the run that caused it. A run whose worker dies
    ``WORKER_ATTEMPTS`` times is recorded as failed, and the study goes on. On an interrupt the
    workers are stopped at once and the interrupt goes on."""
    deaths: dict[RunSpec, int] = {}
    queue, alone = list(todo), []
    while queue or alone:
        batch, width = ([alone.pop(0)], 1) if alone else (queue, min(workers, len(queue)))
        pool = ProcessPoolExecutor(max_workers=width, initializer=_worker_init, initargs=(os.getpid(),))
        try:
            lost, rest = _drain_pool(pool, batch, keys, store, progress, width, cases)
        except BaseException:
            _stop_workers(pool)
            raise
        pool.shutdown(wait=True)
        if batch is queue:
            queue = rest
        for spec in lost:
            deaths[spec] = deaths.get(spec, 0) + 1
            if deaths[spec] < WORKER_ATTEMPTS:
                alone.append(spec)
                continue
            out = failed_output(spec, cases[spec.case].problem,
                                f"worker process died {deaths[spec]} times (killed or out of memory)")
            _write(store, keys[spec], out)
            progress.update(spec.label(), "failed")


def _outputs_or_lost(futures: dict) -> tuple[list[tuple[RunSpec, RunOutput]], list[RunSpec]]:
    """(the outputs of the runs of ``futures`` {future: run} that finished, the runs lost with the
    pool when it broke)."""
    outputs, lost = [], []
    for future, spec in futures.items():
        try:
            outputs.append((spec, future.result()))
        except BrokenProcessPool:
            lost.append(spec)
    return outputs, lost


def _write_outputs(outputs: list[tuple[RunSpec, RunOutput]], keys, store, progress) -> None:
    """Write each finished run to the store, in order, and report it."""
    for spec, out in outputs:
        _write(store, keys[spec], out)
        progress.update(spec.label(), out.record["status"])


def _results_or_lost(inflight: dict, keys, store, progress) -> list[RunSpec]:
    """Write the in-flight runs that finished before the pool broke; return the others (lost)."""
    outputs, lost = _outputs_or_lost(inflight)
    _write_outputs(outputs, keys, store, progress)
    return lost


def first_alone(spec: RunSpec, cases: dict[str, CaseInput]) -> tuple[tuple, ...]:
    """What a run's first use makes ready for the runs after it, so that two workers do not both
    make it at once: the compiled kernels of its method, dimension, scheme and lattice kind
    (numba's cache: the two first 3D CN runs each compiled 8.5 s of kernels for a 0.1 s solve),
    and a case's FEM reference where it has no exact solution (17 s, cached on disk)."""
    problem = cases[spec.case].problem
    kernels = ("kernels", spec.method, problem.dim, spec.options_dict.get("scheme"), problem.domain.fits_lattice)
    return (kernels, ("reference", spec.case)) if problem.exact is None else (kernels,)


def _drain_pool(pool: ProcessPoolExecutor, queue: list[RunSpec], keys, store, progress,
                window: int, cases: dict[str, CaseInput]) -> tuple[list[RunSpec], list[RunSpec]]:
    """Run ``queue`` with at most ``window`` runs in flight, in order, except that a run waits
    while another run that shares one of its ``first_alone`` groups is in flight and no run of
    that group has finished yet (the next runs go first). The runs a finish lets start are
    submitted before the finished run is written: its record's write (two fsyncs, ~10 ms) kept a
    worker idle on every run. Returns ([], []) when all are done, or, when a worker died (the pool
    is then broken), (the runs in flight, the runs not yet submitted)."""
    pending = list(reversed(queue))
    inflight: dict = {}
    groups = {spec: first_alone(spec, cases) for spec in queue}
    ready: set = set()
    running: Counter = Counter()

    def startable() -> int | None:
        return next((i for i in range(len(pending) - 1, -1, -1)
                     if all(g in ready or not running[g] for g in groups[pending[i]])), None)

    def submit() -> bool:
        """Submit runs while fewer than ``window`` are in flight and one may start; False when the
        pool is broken (a worker died before a run could be submitted)."""
        while len(inflight) < window and (index := startable()) is not None:
            spec = pending[index]
            try:
                with _stop_signals_held():
                    future = pool.submit(run_one, spec, cases[spec.case])
            except BrokenProcessPool:
                return False
            inflight[future] = pending.pop(index)
            running.update(groups[spec])
        return True

    submitted = submit()
    while submitted and inflight:
        done, _ = wait(inflight, return_when=FIRST_COMPLETED)
        finished = {future: inflight.pop(future) for future in done}
        outputs, broken = _outputs_or_lost(finished)
        try:  # written even when the submission is interrupted
            for spec in finished.values():
                running.subtract(groups[spec])
                if spec not in broken:
                    ready.update(groups[spec])
            submitted = not broken and submit()
        finally:
            _write_outputs(outputs, keys, store, progress)
        if broken:
            return broken + _results_or_lost(inflight, keys, store, progress), list(reversed(pending))
    if not submitted:
        return _results_or_lost(inflight, keys, store, progress), list(reversed(pending))
    return [], []


SCHEDULER_TIMEOUT = 10.0
"""Seconds a Dask scheduler (``--scheduler``) has to answer, connection and handshake, before the
study is refused (one line): an unreachable or wrong address costs no more."""


class SchedulerError(StudyError):
    """The Dask scheduler cannot be used: a bad address, no answer within SCHEDULER_TIMEOUT, or
    no Dask scheduler there; or the LocalCluster did not start."""


def _connect(client_class, address, timeout: float):
    """``client_class(address)`` within ``timeout`` seconds. Dask's own ``timeout`` bounds the
    connection but not the handshake (a listener that never answers hangs it for good), so the
    client connects in a thread that is left behind when late."""
    result: dict[str, Any] = {}

    def connect() -> None:
        try:
            result["client"] = client_class(address, timeout=timeout)
        except Exception as err:  # noqa: BLE001 - reported by the caller as one line
            # without its traceback, the half-built Client is freed here and now: kept alive by
            # the frames, it was finalised by a later garbage collection, which may fall inside
            # a LocalCluster's start, where Client.__del__ -> close() waits for the loop lock
            # that the start holds (a hang, seen under pytest-xdist)
            result["error"] = err.with_traceback(None)

    thread = threading.Thread(target=connect, name="sphfdm-dask-connect", daemon=True)
    thread.start()
    thread.join(timeout + 1.0)
    if "error" in result:
        raise result["error"]
    if "client" not in result:
        raise TimeoutError(f"no answer within {timeout:g} s")
    return result["client"]


@contextmanager
def _dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A Dask client of ``scheduler``, else of a LocalCluster on loopback with ``workers`` worker
    processes of one thread each. A task whose worker is lost is rescheduled by the scheduler: a
    local cluster allows ``WORKER_ATTEMPTS - 1`` such retries (``distributed.scheduler.allowed-
    failures``; a remote scheduler keeps its own setting)."""
    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_ATTEMPTS - 1}):
        try:
            if scheduler is None:
                gc.collect()  # finalise any Client left unreferenced before the start takes the loop lock
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
            client = _connect(Client, scheduler or cluster, SCHEDULER_TIMEOUT)
        except Exception as err:  # ValueError (address), OSError (timeout), or whatever answered
            if cluster is not None:
                cluster.close()
            reason = f"{type(err).__name__}: {err}".splitlines()[0]
            raise SchedulerError(f"--scheduler: cannot use the Dask scheduler {scheduler!r} (waited at most "
                                 f"{SCHEDULER_TIMEOUT:g} s): {reason}" if scheduler else
                                 f"cannot start a Dask LocalCluster: {reason}") from None
        try:
            with client:
                yield client
        finally:
            if cluster is not None:
                cluster.close()


def _run_dask(client, todo, keys, store, progress, cases: dict[str, CaseInput]) -> None:
    """Run ``todo`` on Dask; a run that does not return (its worker lost beyond the retries, or a
    scheduler failure) is recorded as failed with the reason, and the study goes on."""
    from dask.distributed import as_completed as dask_completed

    futures = {client.submit(run_one, spec, cases[spec.case], pure=False): spec for spec in todo}
    try:
        for future in dask_completed(futures):
            spec = futures[future]
            try:
                out = future.result()
            except Exception as err:  # a lost worker (KilledWorker) or a scheduler failure
                out = failed_output(spec, cases[spec.case].problem, f"{type(err).__name__}: {err}".splitlines()[0])
            _write(store, keys[spec], out)
            progress.update(spec.label(), out.record["status"])
    except BaseException:
        for future in futures:
            future.cancel()
        raise


def study_records(study: Study, store: ResultStore, keys: dict[RunSpec, str]) -> list[dict[str, Any]]:
    """The stored records of a study's runs (in study order, ``keys`` from ``run_study``), missing
    ones left out."""
    out = []
    for spec in study.runs:
        record = store.get(keys[spec])
        if record is not None:
            out.append(record)
    return out
