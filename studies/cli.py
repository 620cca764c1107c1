"""The ``sphfdm`` command line (also ``python -m sphfdm``).

Bad arguments or cases exit with status 2 and one line on stderr, no traceback, nothing written.
Every error and warning line is printed by ``_say``, which escapes control characters (a case name
with a newline or a terminal escape prints as ``\\n`` or ``\\x1b``). Outputs are checked before any
work (``core.files.check_outputs``); a failed write, to a file or to stdout, is one line and exit 2;
a closed stdout pipe (``sphfdm cases | head -1``) ends the command quietly with status 141.
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
import unicodedata
from pathlib import Path
from typing import Sequence

import numpy as np

from ..core import defects, registry
from ..core.budget import GIB, MAX_STEPS, MAX_STEPS_REFERENCE, check_budget, default_max_memory, estimate_run, \
    max_steps_for
from ..core.case_file import CaseFileError
from ..core.expressions import ExpressionError
from ..core.files import OutputError, atomic_write, check_outputs
from ..core.method import Method
from ..core.problem import Problem, ProblemError, lattice_spacing, level_for_dx
from ..core.registry import UnknownCase, load_case
from ..core.solution import Solution
from .code_identity import family_code, package_identity, run_code
from .decomposition import TINY_DT_FACTOR, check_decomposable, decompose, format_table, tiny_step_options
from .gate import (
    DEFAULT_BASELINE,
    DEFAULT_GATES,
    GateUsageError,
    check_gates,
    format_checks,
    load_baseline,
    load_gates,
    make_baseline,
    self_test,
    write_baseline,
    write_json,
    write_junit,
)
from .gate_markdown import format_markdown
from .history import HistoryError
from .manifest import check_study_name, read_manifest, studies_in, write_manifest
from .norms import problem_norms, reference_values
from .probes import check_inside, parse_probe, probe, target_records
from .records import run_record
from .report import ReportError
from . import strict_json
from .store import STORE_ENV, ResultStore, StoreError, default_store, store_location
from .suites import MAX_RUNS, SUITES, Study, StudyError, load_study_file
from .sweep import check_budgets, norm_reference, read_cases, run_study, study_records
from .tables import family_key, format_study

USAGE_ERRORS = (ProblemError, CaseFileError, UnknownCase, ExpressionError, StudyError, GateUsageError, ReportError,
                OutputError, HistoryError)
DEFAULT_STORE = "results/store"


class UsageError(Exception):
    """Reported as one line with exit status 2."""


class StdoutError(Exception):
    """Writing to stdout failed (other than a closed pipe): one line, exit 2."""


class StdoutClosed(Exception):
    """The reader of stdout went away (``sphfdm cases | head -1``): a quiet exit."""


class _GuardedStdout:
    """sys.stdout during a command: a failed write or flush raises StdoutClosed (a closed pipe)
    or StdoutError, so that ``main`` tells them from a failed file write or another pipe."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    @staticmethod
    def _guard(call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise StdoutClosed() from None
        except OSError as err:
            raise StdoutError(f"cannot write to stdout: {err.strerror or err}") from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of argparse's usage block
        raise UsageError(f"{self.prog}: {message}")


def _count(minimum: int):
    """An argparse type: an integer >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
        return value
    return parse


def _positive(text: str) -> float:
    """An argparse type: a positive finite number whose reciprocal is finite too (a spacing of
    1e-320 m would overflow 1/dx; NaN would switch a limit off)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0 and math.isfinite(1.0 / value)):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity where the platform tells, else the count)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:
        return os.cpu_count() or 1


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sphfdm", description="SPH-FDM verification and benchmark suite")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="solve one case with one method and print its errors")
    where = run.add_mutually_exclusive_group(required=True)
    where.add_argument("case", nargs="?", help="builtin case name (see 'sphfdm cases')")
    where.add_argument("--case-file", type=Path, help="user case in TOML (docs/formats.md)")
    run.add_argument("--method", default="sph-fdm", help="registered method (default sph-fdm)")
    resolution = run.add_mutually_exclusive_group(required=True)
    resolution.add_argument("--n", type=_count(2), help="particles per unit length: dx = 1/(n-1) m")
    resolution.add_argument("--dx", type=_positive, help="lattice spacing in m instead of --n (1/dx a whole number that "
                                                     "divides every extent)")
    run.add_argument("--probe", action="append", default=[], metavar="X[,Y[,Z]]",
                     help="print T at this point (m) from the method's own interpolant, and the exact T; repeatable")
    _add_method_options(run)
    run.add_argument("--save", type=Path, help="write one CSV row per node")
    run.add_argument("--save-front", type=Path, help="moving-front cases: write t, s, s_exact per step")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    _add_budget(run)

    decompose = sub.add_parser("decompose", help="take the error of a run apart: spatial vs temporal, corner vs edge "
                                                 "vs interior (docs/claims.md)")
    where = decompose.add_mutually_exclusive_group(required=True)
    where.add_argument("case", nargs="?", help="builtin case name (see 'sphfdm cases')")
    where.add_argument("--case-file", type=Path, help="user case in TOML (docs/formats.md)")
    decompose.add_argument("--method", default="sph-fdm", help="registered method (default sph-fdm)")
    decompose.add_argument("--levels", required=True, metavar="N,N,...", help="the levels n, comma-separated")
    _add_method_options(decompose)
    decompose.add_argument("--json", action="store_true", help="print a JSON array, one object per level")
    _add_budget(decompose)

    manufacture = sub.add_parser("manufacture", help="print the data a [manufactured] case file derives (runs no solver)")
    manufacture.add_argument("case_file", type=Path, help="a case file with [manufactured] T = \"...\"")
    manufacture.add_argument("--toml", action="store_true", help="print an equivalent hand-written case file instead")

    sub.add_parser("cases", help="list the builtin cases")
    sub.add_parser("methods", help="list the registered methods")

    study = sub.add_parser("study", help="run a convergence study into the results store")
    which = study.add_mutually_exclusive_group(required=True)
    which.add_argument("--suite", choices=sorted(SUITES), help="a named suite")
    which.add_argument("--study-file", type=Path, help="a study described in TOML")
    study.add_argument("--max-runs", type=_count(1), default=MAX_RUNS, metavar="N",
                       help=f"refuse a study file that sweeps more runs (default {MAX_RUNS:,})")
    _add_store(study)
    _add_executor(study)
    _add_budget(study)

    paper = sub.add_parser("paper", help="the main job: run the paper suite into the store, then its report")
    _add_store(paper)
    _add_executor(paper)
    _add_budget(paper)
    _add_report_args(paper)

    report = sub.add_parser("report", help="build the HTML/PDF report of a study from the store (runs no solver)")
    _add_store(report)
    _add_report_args(report)
    report.add_argument("--study", help="manifest name (default: paper, else the only/most recent; 'all' = every record)")
    report.add_argument("--summary", action="store_true",
                        help="write the one-page summary alone (<study>.summary.html/.pdf) for a PR comment or an e-mail")
    report.add_argument("--report-url", metavar="URL",
                        help="with --summary: where the full report is published (its links point there; default "
                             "<study>.html beside it)")

    claims = sub.add_parser("claims", help="print the claims table of a study from the store (runs no solver)")
    _add_store(claims)
    claims.add_argument("--study", help="manifest name (default: paper, else the only/most recent; 'all' = every record)")
    claims.add_argument("--json", action="store_true", help="print the claims as a JSON array")

    results = sub.add_parser("results", help="print the stored results")
    _add_store(results)
    results.add_argument("--format", choices=("table", "csv", "json"), default="table")

    export = sub.add_parser("export", help="export a stored field for ParaView (meshio)")
    _add_store(export)
    export.add_argument("--case", required=True)
    export.add_argument("--method", required=True)
    export.add_argument("--level", type=_count(2), required=True, help="the n of the run")
    export.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="pick one family when several match (e.g. kappa=1.5)")
    export.add_argument("--format", choices=("vtu", "xdmf"), default="vtu")
    export.add_argument("--out", type=Path, help="output file (default CASE_METHOD_nN.FORMAT)")

    gate = sub.add_parser("gate", help="check stored results against studies/gates.toml (CI regression gate)")
    _add_store(gate)
    gate.add_argument("--gates", type=Path, default=DEFAULT_GATES, help="expectations (TOML)")
    gate.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE, help="committed baseline (JSON)")
    gate.add_argument("--json", type=Path, dest="json_out", metavar="OUT", help="write the checks as JSON")
    gate.add_argument("--junit", type=Path, metavar="OUT", help="write the checks as JUnit XML")
    gate.add_argument("--update-baseline", action="store_true", help="write the baseline from the store")
    gate.add_argument("--format", choices=("text", "markdown"), default="text",
                      help="stdout: the text table, or Markdown (failures first) for a CI job summary or PR comment")
    gate.add_argument("--report-url", metavar="URL",
                      help="with --format markdown: link every gate to its family in the report at URL "
                           "(e.g. https://ci.example/quick.html)")
    gate.add_argument("--self-test", action="store_true",
                      help="inject each known defect, run the gated particle runs of the quick suite, "
                           "and check that the gate fails for every defect and passes without")
    gate.add_argument("--history", type=Path, metavar="H",
                      help="also check each gated family against its last entry in this history directory")
    _add_history(sub)
    return parser


def _rtol(text: str) -> float:
    value = _positive(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be a relative tolerance in (0, 1), got {text!r}")
    return value


def _add_history(sub) -> None:
    """``sphfdm history record|show|bisect``."""
    from .history_check import ERROR_RTOL

    history = sub.add_parser("history", help="results across commits: record a store's families, show their trends "
                                             "and steps, bisect a step")
    actions = history.add_subparsers(dest="action", required=True, parser_class=_Parser)
    record = actions.add_parser("record", help="append one summary per run family of the store to the history "
                                               "(one JSON Lines file per commit; the same commit again replaces it)")
    _add_store(record)
    record.add_argument("--history", type=Path, required=True, metavar="H", help="history directory")
    record.add_argument("--label", help="file the entry under this name instead of the commit")
    record.add_argument("--study", help="manifest name (default: paper, else the only/most recent; 'all' = every record)")
    show = actions.add_parser("show", help="the history per family over commits, with the steps flagged")
    show.add_argument("--history", type=Path, required=True, metavar="H", help="history directory")
    show.add_argument("--case")
    show.add_argument("--method")
    show.add_argument("--format", choices=("table", "csv", "json", "html", "markdown"), default="table",
                      help="markdown: the steps at the last commit, for a CI job summary")
    show.add_argument("--out", type=Path, help="write to this file instead of stdout")
    show.add_argument("--rtol", type=_rtol, default=ERROR_RTOL, help=f"finest-error step tolerance (default {ERROR_RTOL})")
    bisect = actions.add_parser("bisect", help="print (or --run) a git bisect run that finds the first commit where "
                                               "the family's order or finest error stepped")
    bisect.add_argument("--good", required=True, metavar="C1")
    bisect.add_argument("--bad", required=True, metavar="C2")
    bisect.add_argument("--case", required=True)
    bisect.add_argument("--method", required=True)
    bisect.add_argument("--level", type=_count(2), action="append", metavar="N",
                        help="a level n, repeatable (default: the family's levels at --good in --history)")
    bisect.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="a method option of the family")
    bisect.add_argument("--history", type=Path, metavar="H", help="history directory (for the default levels)")
    bisect.add_argument("--rtol", type=_rtol, default=ERROR_RTOL, help=f"finest-error step tolerance (default {ERROR_RTOL})")
    bisect.add_argument("--repo", type=Path, default=Path("."), help="the git repository (default: the current folder)")
    bisect.add_argument("--run", action="store_true", help="run the bisect instead of printing its commands")


def _add_method_options(p: argparse.ArgumentParser) -> None:
    """One flag per option of the registered methods (``Method.options``), named --name-with-dashes."""
    takers: dict[str, list[str]] = {}
    for method in registry.methods().values():
        for spec in method.specs:
            takers.setdefault(spec.name, []).append(method.name)
    for name, spec in registry.option_specs().items():
        choices = sorted({c for m in registry.methods().values() for s in m.specs
                          if s.name == name and s.choices for c in s.choices}) or None
        help = f"{spec.help} [{', '.join(takers[name])}]"
        if spec.kind is bool:
            p.add_argument(spec.flag, dest=name, action=argparse.BooleanOptionalAction, default=None, help=help)
        else:
            p.add_argument(spec.flag, dest=name, type=spec.kind, choices=choices, default=None, help=help)


def _add_budget(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-memory", type=_positive, metavar="GIB",
                   help="refuse a run estimated to need more memory (GiB; default half the available memory)")
    p.add_argument("--max-steps", type=_positive, default=None, metavar="N",
                   help=f"refuse a run estimated to take more time steps (default {MAX_STEPS:.0e}; "
                        f"{MAX_STEPS_REFERENCE:.0e} for the reference methods)")


def _max_memory(args: argparse.Namespace) -> float:
    return default_max_memory() if args.max_memory is None else args.max_memory * GIB


def _check_output_dir(flag: str, path: Path) -> None:
    """An output folder must exist as a writable folder or be creatable."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag}: {path} exists and is not a directory")
    existing = next((p for p in [path, *path.parents] if p.exists()), Path("."))
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{flag}: {path} is not writable")


def _add_store(p: argparse.ArgumentParser) -> None:
    def location(text: str) -> Path:  # argparse applies it to the default too (store.store_location)
        try:
            return store_location(text)
        except StoreError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    p.add_argument("--store", type=location, default=default_store(),
                   help=f"results store directory: absent, empty or a store (default ${STORE_ENV} or {DEFAULT_STORE})")


def _add_report_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("reports"), help="report directory (default reports/)")
    p.add_argument("--format", default="html,pdf", help="comma-separated: html, pdf")


def _add_executor(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port (default: a LocalCluster)")
    p.add_argument("--workers", type=_count(1), default=available_cpus(),
                   help="processes (local pool or LocalCluster; default and at most: the CPUs available)")
    p.add_argument("--oversubscribe", action="store_true",
                   help="run more --workers than CPUs available (with a warning) instead of capping them")
    p.add_argument("--allow-defects", action="store_true",
                   help="self-test only: run with the defects SPHFDM_DEFECTS injects (the gate refuses such a store)")


def _method_options(args: argparse.Namespace, method: Method) -> dict:
    """The method options given as flags; a flag the method does not take is a UsageError."""
    given = {name: getattr(args, name) for name in registry.option_specs() if getattr(args, name) is not None}
    unsupported = sorted(set(given) - set(method.defaults))
    if unsupported:
        raise UsageError(f"method {method.name!r} does not take --{unsupported[0].replace('_', '-')}")
    return given


def _save_csv(path: Path, problem: Problem, solution: Solution) -> None:
    columns = [solution.x] + ([solution.y] if solution.dim == 2 else []) + [solution.values]
    header = ["x"] + (["y"] if solution.dim == 2 else []) + ["T"]
    if problem.exact is not None:
        columns.append(reference_values(solution, problem.exact))
        header.append("T_exact")
    if solution.interface is not None:  # interface: right-side value (differs at a contact jump)
        columns.append(np.asarray(solution.interface.T_right))
        header.append("T_right")
        if problem.exact_right is not None:
            columns.append(reference_values(solution, problem.exact_right))
            header.append("T_exact_right")
    _write_csv(path, header, np.column_stack(columns))


def _save_front(path: Path, problem: Problem, solution: Solution) -> None:
    if solution.front is None:
        raise UsageError(f"--save-front: case {problem.name!r} has no moving front")
    t, s = solution.front.times, solution.front.positions
    exact = np.array([problem.exact_front(v) for v in t]) if problem.exact_front else np.full(len(t), np.nan)
    _write_csv(path, ["t", "s", "s_exact"], np.column_stack([t, s, exact]))


def _write_csv(path: Path, header: list[str], rows: np.ndarray) -> None:
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(header)
    writer.writerows(rows.tolist())
    atomic_write(path, lambda fh: fh.write(buffer.getvalue().encode()))


def _injected_defects(command: str, allowed: bool = True) -> str | None:
    """The defects SPHFDM_DEFECTS injects (comma-separated names), else None. ``allowed``: say so
    on stderr; not allowed (a study without --allow-defects): a UsageError, so that no store is
    filled with numbers that are wrong on purpose."""
    names = sorted(defects.active_set())  # an unknown name: a DefectError (one line)
    if not names:
        return None
    text = ",".join(names)
    if not allowed:
        raise UsageError(f"{defects.ENV}={text} injects defects: {command} refuses them unless --allow-defects "
                         "is given (the gate's self-test); unset it for real results")
    _say("warning", f"{defects.ENV}={text}: {command} with injected defects, its numbers are wrong on purpose")
    return text


def _fmt(value) -> str:
    return "n/a" if value is None else f"{value:.4e}"


def _levels(text: str) -> list[int]:
    try:
        levels = [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--levels: expected comma-separated integers, got {text!r}") from None
    if not levels or any(n < 3 for n in levels):
        raise UsageError(f"--levels: every level must be an integer >= 3, got {text!r}")
    return levels


def cmd_decompose(args: argparse.Namespace) -> int:
    method = registry.get_method(args.method)
    options = _method_options(args, method)
    method.make_options(options)
    levels = _levels(args.levels)
    _injected_defects("decompose")
    problem = load_case(args.case_file) if args.case_file is not None else load_case(args.case)
    if problem.steady:
        print(strict_json.dumps({"case": problem.name, "method": method.name, "steady": True, "temporal": 0.0})
              if args.json else f"case {problem.name} is steady: there is no time error to separate "
                                f"(the whole error is spatial; sphfdm run shows it)")
        return 0
    check_decomposable(method, problem)
    for n in levels:
        lattice_spacing(problem, n)
        for opts in (options, tiny_step_options(options)):
            check_budget(estimate_run(method, problem, n, opts), _max_memory(args),
                         max_steps_for(method, args.max_steps),
                         f"{problem.name} {method.name} n={n}")
    truth, reference = None, {}
    if problem.exact is None:
        print(f"sphfdm: computing the FEM P2 reference of {problem.name} (cached)", file=sys.stderr)
        truth, reference = norm_reference(problem)
    rows = []
    for n in levels:
        rows.append(decompose(method, problem, n, options, truth))
        if not args.json:
            print(f"sphfdm: n = {n} done", file=sys.stderr)
    if args.json:
        print(strict_json.dumps([{**r.as_json(), **reference} for r in rows]))
    else:
        against = (f" against the FEM P2 reference (n = {reference['reference_n']}, estimated error "
                   f"{reference['reference_error_estimate']:.2e} K)" if reference else "")
        print(f"case {problem.name}  method {method.name}  options {options or 'defaults'}; spatial = the error of "
              f"CN at dt factor {TINY_DT_FACTOR}{against}, temporal = T - T(tiny step); L∞ in K")
        print(format_table(rows))
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    method = registry.get_method(args.method)
    options = _method_options(args, method)
    method.make_options(options)  # bad values before any file is read
    check_outputs({"--save": args.save, "--save-front": args.save_front}, {"--case-file": args.case_file})
    injected = _injected_defects("run")
    problem = load_case(args.case_file) if args.case_file is not None else load_case(args.case)
    if args.dx is not None:
        args.n = level_for_dx(problem, args.dx, "--dx")
    points = [parse_probe(text, problem.dim) for text in args.probe]
    for point in points:
        check_inside(problem, point)
    if args.save_front is not None and problem.phase_change is None:
        raise UsageError(f"--save-front: case {problem.name!r} has no moving front")
    reason = method.supports(problem)
    if reason is not None:
        raise UsageError(f"method {method.name!r} does not support case {problem.name!r}: {reason}")
    check_budget(estimate_run(method, problem, args.n, options), _max_memory(args),
                 max_steps_for(method, args.max_steps),
                 f"{problem.name} {method.name} n={args.n}")
    solution = method.solve(problem, args.n, options)
    record = run_record(problem, method.name, args.n, options, solution, problem_norms(problem, solution),
                        options_as="resolved")
    probes = probe(problem, solution, points) if points else []
    if probes:
        record["probes"] = [p.as_json() for p in probes]
    if problem.targets:
        record["targets"] = target_records(problem, solution)
    record["defects"] = injected
    record.update(run_code(method.name, problem.exact is not None).as_record(), code_id=package_identity())
    if args.save is not None:
        _save_csv(args.save, problem, solution)
    if args.save_front is not None:
        _save_front(args.save_front, problem, solution)
    if args.json:
        print(strict_json.dumps(record))
    else:
        opts = " ".join(f"{k}={v}" for k, v in record["resolved_options"].items())
        print(f"case {record['case']}  method {record['method']}  n {record['n']}  ({opts})")
        timing = (f"dt {record['dt']:.4e}  steps {record['steps']}" if not problem.steady else
                  f"steady (Newton, {record['steps']} iterations, no time steps)" if problem.nonlinear else
                  "steady (one solve, no time steps)")
        print(f"dx {record['dx']:.4e}  {timing}  dofs {record['dofs']}  wall {record['wall_s']:.3f} s")
        if problem.exact is None:
            print("no exact solution: errors not available")
        else:
            print("  ".join(f"{k} {_fmt(record[k])}" for k in ("linf", "l2", "l2_rel", "band_linf")))
        extras = [k for k in ("interface_linf", "front_error", "energy_error") if k in record]
        if extras:
            print("  ".join(f"{k} {_fmt(record[k])}" for k in extras))
        for t in record.get("targets", []):
            print(f"target x={t['x']:g}" + (f" y={t['y']:g}" if "y" in t else "") + f" t={t['t']:g}: published "
                  f"{t['T_target']:g}, measured {t['T']:.6g}, error {t['error']:+.3g} "
                  f"({'within' if t['within'] else 'NOT within'} tolerance) — {t['source']}")
        if probes:
            print(f"{'probe':<24} {'T':>14} {'T_exact':>14} {'error':>11}")
            for p in probes:
                where = f"x={p.x:g}" + ("" if p.y is None else f" y={p.y:g}") + ("" if p.z is None else f" z={p.z:g}")
                error = "" if p.T_exact is None else f"{p.T - p.T_exact:11.3e}"
                print(f"{where:<24} {p.T:14.8g} {_fmt(p.T_exact) if p.T_exact is None else f'{p.T_exact:14.8g}':>14} {error}")
    if record["status"] != "ok":
        print("sphfdm: the solution has non-finite values", file=sys.stderr)
        return 1
    return 0


def cmd_manufacture(args: argparse.Namespace) -> int:
    from ..core.case_file import manufacture_report, manufactured_toml  # sympy only here

    print(manufactured_toml(args.case_file) if args.toml else manufacture_report(args.case_file))
    return 0


def cmd_cases(args: argparse.Namespace) -> int:
    print(f"{'name':<20} {'dim':>3}  {'exact':<5}  {'claims':<7}  conditions")
    for name, case in registry.cases().items():
        p = case.problem()
        print(f"{name:<20} {p.dim:>3}  {'yes' if p.has_exact else 'no':<5}  {','.join(case.claims) or '-':<7}  "
              f"{p.conditions_summary()}")
    return 0


def cmd_methods(args: argparse.Namespace) -> int:
    for name, m in sorted(registry.methods().items()):
        print(f"{name:<10} {m.kind:<9}  {m.summary}")
    return 0


def _run_study(study: Study, args: argparse.Namespace) -> int:
    if args.scheduler and args.executor != "dask":
        raise UsageError("--scheduler needs --executor dask")
    _injected_defects(f"study {study.name}", args.allow_defects)
    workers = _workers(args.workers, args.oversubscribe)
    check_study_name(study.name)
    _check_output_dir("--store", args.store)
    cases = read_cases(study)
    check_budgets(study, cases, _max_memory(args), args.max_steps)
    store = ResultStore(args.store)
    print(f"study {study.name}: {len(study.runs)} runs, store {args.store}", file=sys.stderr)
    from .calibration import calibrate

    before = calibrate()
    keys = run_study(study, store, args.executor, workers, args.scheduler, cases=cases)
    records = study_records(study, store, keys)
    after = calibrate()  # the least disturbed of the two
    write_manifest(store, study, keys, min(before, after, key=lambda c: c["seconds"]))
    print(format_study(records))
    failed = sum(r["status"] != "ok" for r in records)
    if failed:
        print(f"sphfdm: {failed} of {len(records)} runs failed or went non-finite (listed above)", file=sys.stderr)
    return 0


def _workers(asked: int, oversubscribe: bool) -> int:
    """--workers capped at the CPUs available (more processes than CPUs only compete), unless
    --oversubscribe; either way a warning on stderr when more were asked for."""
    cpus = available_cpus()
    if asked <= cpus:
        return asked
    if oversubscribe:
        _say("warning", f"--workers {asked} with {cpus} CPUs available: the workers compete for them (--oversubscribe)")
        return asked
    _say("warning", f"--workers {asked} capped at the {cpus} CPUs available (--oversubscribe runs {asked})")
    return cpus


def cmd_study(args: argparse.Namespace) -> int:
    study = SUITES[args.suite]() if args.suite else load_study_file(args.study_file, args.max_runs)
    return _run_study(study, args)


def _check_report_outputs(args: argparse.Namespace, study: str | None) -> None:
    """The report's --format, renderer and output files, checked before any work (the paper
    suite runs for minutes before its report is built)."""
    from .report.build import check_renderer, report_formats, report_paths  # matplotlib only when reporting

    _check_output_dir("--out", args.out)
    formats = report_formats(args.format)
    check_renderer(formats)
    if study is not None and args.out.is_dir():
        check_outputs({f"--out {p.name}": p for p in report_paths(args.out, study, formats).values()})


def cmd_paper(args: argparse.Namespace) -> int:
    from .report import build_report  # matplotlib and WeasyPrint only when reporting

    _check_report_outputs(args, "paper")
    code = _run_study(SUITES["paper"](), args)
    for path in build_report(args.store, args.out, args.format, "paper"):
        print(path)
    return code


def cmd_report(args: argparse.Namespace) -> int:
    from .report import build_report, write_summary

    if args.report_url and not args.summary:
        raise UsageError("--report-url goes with --summary")
    _check_report_outputs(args, None)
    paths = (write_summary(args.store, args.out, args.format, args.study, report_href=args.report_url)
             if args.summary else build_report(args.store, args.out, args.format, args.study))
    for path in paths:
        print(path)
    return 0


def cmd_claims(args: argparse.Namespace) -> int:
    """Exit 0 whatever the verdicts; 2 on a missing or empty store."""
    from .claims_json import study_claims
    from .report import load_study

    _store_or_fail(args.store)
    claims = study_claims(load_study(args.store, args.study))
    if args.json:
        print(strict_json.dumps(claims, indent=1))
        return 0
    for c in claims:
        used = [e for e in c["evidence"] if e["used"]]
        print(f"{c['claim']}  {c['verdict']:<12}  {len(used)} deciding families on {', '.join(c['cases_run']) or 'no case'}"
              + (f"; not run: {', '.join(c['cases_missing'])}" if c["cases_missing"] else ""))
        print(f"    {c['reason']}")
        if len(c["by_dimension"]) > 1:
            print("    by dimension: " + "; ".join(f"{v['dim']}D {v['verdict']} ({v['families']} famil{'y' if v['families'] == 1 else 'ies'})"
                                                  for v in c["by_dimension"]))
    return 0


def _store_or_fail(path: Path) -> ResultStore:
    """The existing store at ``path`` (``--store`` has checked the location)."""
    if not (path / "records").is_dir():
        raise UsageError(f"no results store at {path}")
    if not os.access(path / "records", os.R_OK | os.X_OK):
        raise UsageError(f"results store {path} is not readable")
    try:
        return ResultStore(path)
    except StoreError as err:
        raise UsageError(str(err)) from None


RESULT_COLUMNS = ("case", "method", "n", "options", "dx", "dt", "steps", "dofs", "linf", "l2", "l2_rel",
                  "band_linf", "front_error", "energy_error", "wall_s", "status", "reason", "key",
                  "code_id", "code_deps", "git_commit", "git_dirty")


def cmd_results(args: argparse.Namespace) -> int:
    store = _store_or_fail(args.store)
    records = sorted(store.records(), key=lambda r: (r["case"], r["method"], json.dumps(r["options"], sort_keys=True), r["n"]))
    rows = strict_json.nulls_for_nonfinite([{k: r.get(k) for k in RESULT_COLUMNS} for r in records])
    if args.format == "json":
        print(strict_json.dumps(rows, default=str))
    elif args.format == "csv":
        writer = csv.DictWriter(sys.stdout, fieldnames=RESULT_COLUMNS)
        writer.writeheader()
        writer.writerows({**r, "options": json.dumps(r["options"], sort_keys=True)} for r in rows)
    else:
        print(format_study(records))
        print(_code_table(records))
    return 0


def _code_table(records: list[dict]) -> str:
    """The code identity and git commit of every run family (``code_identity.family_code``)."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault(family_key(r["case"], r["method"], r["options"]), []).append(r)
    lines = ["code identity per run family (code: the whole package; deps: what the runs' keys hold):"]
    for (case, method, options), recs in sorted(groups.items()):
        label = f"{case}/{method}" + ("" if options == "{}" else f" {options}")
        lines.append(f"  {label:<48} {family_code(recs)['text']}")
    return "\n".join(lines)


def _parse_option(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise UsageError(f"--option {text!r}: expected KEY=VALUE")
    key, value = text.split("=", 1)
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def cmd_export(args: argparse.Namespace) -> int:
    store = _store_or_fail(args.store)
    wanted = dict(_parse_option(o) for o in args.option)
    matches = [r for r in store.records() if r["case"] == args.case and r["method"] == args.method
               and r["n"] == args.level and all(r["options"].get(k) == v for k, v in wanted.items())]
    if not matches:
        raise UsageError(f"no stored run {args.case} {args.method} n={args.level} {wanted or ''}".rstrip())
    if len(matches) > 1:
        choices = "; ".join(json.dumps(r["options"], sort_keys=True) for r in matches)
        raise UsageError(f"{len(matches)} runs match, pick one with --option KEY=VALUE: {choices}")
    field = store.load_field(matches[0]["key"])
    if field is None:
        raise UsageError(f"no field stored for n={args.level}: fields are kept for the finest level of each run family")
    out = args.out or Path(f"{args.case}_{args.method}_n{args.level}.{args.format}")
    check_outputs({"--out": out})
    from .export import write_field  # meshio only when exporting

    print(write_field(out, field, args.format))
    return 0


def cmd_gate(args: argparse.Namespace) -> int:
    if args.report_url and args.format != "markdown" and not (args.self_test or args.update_baseline):
        raise UsageError("--report-url goes with --format markdown")
    if args.self_test or args.update_baseline:
        mode = "--self-test" if args.self_test else "--update-baseline"
        ignored = [flag for flag, given in (("--update-baseline", args.self_test and args.update_baseline),
                                            ("--json", args.json_out), ("--junit", args.junit),
                                            ("--format markdown", args.format == "markdown"),
                                            ("--history", args.history), ("--report-url", args.report_url))
                   if given]
        if ignored:
            raise UsageError(f"{mode} does not take {ignored[0]} (it prints its own result)")
    baseline_role = {"--baseline": args.baseline}
    check_outputs({"--json": args.json_out, "--junit": args.junit, **(baseline_role if args.update_baseline else {})},
                  {"--gates": args.gates, **({} if args.update_baseline else baseline_role)})
    gates = load_gates(args.gates)
    if args.update_baseline:
        baseline = make_baseline(gates, args.store)
        write_baseline(args.baseline, baseline)
        print(f"baseline written to {args.baseline} ({len(baseline['entries'])} entries)")
        return 0
    baseline = load_baseline(args.baseline)
    if args.self_test:
        import tempfile

        particle_gates = [g for g in gates if g.method in registry.methods()
                          and registry.get_method(g.method).kind == "particle"]
        gated = {g.identity() for g in particle_gates}
        runs = tuple(r for r in SUITES["quick"]().runs if family_key(r.case, r.method, r.options_dict) in gated)
        with tempfile.TemporaryDirectory(prefix="sphfdm-selftest-") as work:
            results = self_test(particle_gates, baseline, Study("gate-self-test", runs), Path(work))
        ok = results[0][1] == 0 and all(failed > 0 for _, failed in results[1:])
        for defect, failed in results:
            expected = "pass" if defect == "none" else "fail"
            got = "pass" if failed == 0 else f"fail ({failed} checks)"
            print(f"{defect:<22} expected {expected:<5} gate: {got}")
        caught = sum(failed > 0 for _, failed in results[1:])
        print(f"mutation score: {caught} of {len(results) - 1} injected defects caught")
        print("self-test " + ("passed: the gate catches every injected defect" if ok else "FAILED"))
        return 0 if ok else 1
    checks = check_gates(gates, args.store, baseline)
    if args.history is not None:
        from .gate import history_checks
        from .history import read_history

        checks = sorted(checks + history_checks(gates, args.store, read_history(args.history), baseline,
                                                _store_calibration(ResultStore(args.store))), key=lambda c: c.passed)
    print(format_markdown(checks, args.report_url) if args.format == "markdown" else format_checks(checks))
    if args.json_out:
        write_json(args.json_out, checks)
    if args.junit:
        write_junit(args.junit, checks)
    return 0 if all(c.passed for c in checks) else 1


def _store_calibration(store: ResultStore, study: str | None = None) -> dict:
    """The calibration kernel time of the store's study ``study`` (else of its most recent manifest
    that has one), else measured now."""
    from .calibration import calibrate

    names = [study] if study not in (None, "all") else studies_in(store)
    found = [m for m in (read_manifest(store, n) for n in names) if m and m.get("calibration")]
    if found:
        return found[-1]["calibration"]
    return calibrate()


def cmd_history(args: argparse.Namespace) -> int:
    from . import history, history_show

    if args.action == "record":
        from .report import load_study

        store = _store_or_fail(args.store)
        data = load_study(args.store, args.study)
        path = history.record(data.records, args.history, args.label, _store_calibration(store, data.name))
        print(path)
        return 0
    if args.action == "show":
        if args.out is not None:
            check_outputs({"--out": args.out})
        fams = history.by_family(history.read_history(args.history), args.case, args.method)
        if not fams:
            raise UsageError(f"history {args.history}: no entries" + (f" for {args.case or ''}/{args.method or ''}"
                                                                      if args.case or args.method else ""))
        text = history_show.FORMATS[args.format](fams, args.rtol)
        if args.out is None:
            sys.stdout.write(text if text.endswith("\n") else text + "\n")
        else:
            atomic_write(args.out, lambda fh: fh.write(text.encode("utf-8")))
            print(args.out)
        return 0
    return _bisect(args)


def _bisect(args: argparse.Namespace) -> int:
    from . import history, history_bisect

    repo = history_bisect.repository(args.repo)
    options = dict(_parse_option(o) for o in args.option)
    levels = args.level
    if not levels:
        if args.history is None:
            raise UsageError("history bisect: give the levels (--level N, repeatable) or --history H")
        good = history_bisect.resolve(repo, args.good, "--good")
        entries = [e for e in history.by_family(history.read_history(args.history), args.case, args.method)
                   .get(family_key(args.case, args.method, options), []) if e["commit"] == good]
        if not entries:
            raise UsageError(f"history bisect: {args.history} has no entry of {args.case}/{args.method} at --good "
                             f"{args.good}: give --level N")
        levels = entries[-1]["levels"]
    if len(levels) < 2:
        raise UsageError("history bisect: an order needs two levels or more (--level N, repeatable)")
    folder, commands = history_bisect.prepare(repo, args.good, args.bad, args.case, args.method, levels, options,
                                              args.rtol)
    if not args.run:
        print(history_bisect.script_text(repo, commands), end="")
        return 0
    first, output = history_bisect.run(repo, commands)
    print(output, end="")
    if first is None:
        _say("error", "git bisect found no first bad commit (see its output above)")
        return 1
    print(f"first bad commit: {first}")
    return 0


COMMANDS = {"decompose": cmd_decompose, "manufacture": cmd_manufacture, "claims": cmd_claims, "gate": cmd_gate, "report": cmd_report, "run": cmd_run, "cases": cmd_cases, "methods": cmd_methods, "study": cmd_study,
            "paper": cmd_paper, "results": cmd_results, "export": cmd_export, "history": cmd_history}


_UNPRINTABLE = {"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"}


def printable(text: str) -> str:
    """``text`` as one line that cannot move the terminal: control and format characters (a newline,
    an escape, a bidirectional override) and line separators as Python escapes."""
    return "".join(c.encode("unicode_escape").decode("ascii") if unicodedata.category(c) in _UNPRINTABLE else c
                   for c in str(text))


def _say(kind: str, message: str) -> None:
    """Print one ``sphfdm: KIND: message`` line on stderr, escaped (``printable``)."""
    prefix = f"sphfdm: {kind}: "
    message = str(message)
    print(prefix + printable(message[len(prefix):] if message.startswith(prefix) else message), file=sys.stderr)


def _quiet_stdout(stream) -> None:
    """Point ``stream``'s file at /dev/null, so that the interpreter's last flush of what could
    not be written neither fails nor prints "Exception ignored"."""
    try:
        fd = stream.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


CLOSED_PIPE = 141
"""The exit status of a command whose stdout pipe was closed (128 + SIGPIPE, as a shell reports a
tool ended by the signal): ``sphfdm cases | head -1`` ends quietly."""


def main(argv: Sequence[str] | None = None) -> int:
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)
    try:
        for problem in registry.plugin_problems():
            _say("warning", problem)
        args = _build_parser().parse_args(argv)
        code = COMMANDS[args.command](args)
        sys.stdout.flush()
        return code
    except StdoutClosed:
        _quiet_stdout(stdout)
        return CLOSED_PIPE
    except StdoutError as err:
        _quiet_stdout(stdout)
        _say("error", err)
        return 2
    except (UsageError, *USAGE_ERRORS) as err:
        _say("error", err)
        return 2
    except KeyboardInterrupt:
        print("sphfdm: interrupted", file=sys.stderr)
        return 130
    finally:
        sys.stdout = stdout


if __name__ == "__main__":
    sys.exit(main())
