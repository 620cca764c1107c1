"""Study definitions: cases x methods x options x levels, the named suites, and study TOML files.

A study is a flat list of ``RunSpec``; runs with the same (case, method, options) form a *run
family* (one convergence curve over its levels).

Study file format (TOML)::

    name = "my-study"
    cases = ["robin-1d", "cases/slab.toml"]   # builtin names, or case files relative to this file
    methods = ["sph-fdm", "fem-p1"]
    levels = [21, 41, 81]                     # or levels_1d, levels_2d, levels_3d = [...]
    [options]                                 # scalar or list; lists are swept as a product
    kappa = [1.2, 1.5]
    normalize = [true, false]

An option is only given to the methods that take it (``kappa`` is not a FEM option). The file is
read by ``core.inputs`` (a regular UTF-8 file of at most 16 MiB), and a study of more than
``MAX_RUNS`` runs (cases x methods x option combinations x levels) is refused before it is built.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from ..core import registry
from ..core.inputs import InputError, load_toml_file
from ..core.problem import Dirichlet, Field, Material, Problem, ProblemError, lattice_spacing, level_for_dx


class StudyError(ValueError):
    """A bad study definition (one line)."""


@dataclass(frozen=True)
class RunSpec:
    """One run: a case (builtin name or case-file path), a method, its options and the level n."""

    case: str
    method: str
    options: tuple[tuple[str, Any], ...]
    n: int
    keep_field: bool = False

    @property
    def options_dict(self) -> dict[str, Any]:
        return dict(self.options)

    def label(self) -> str:
        opts = " ".join(f"{k}={v}" for k, v in self.options)
        return f"{Path(self.case).stem if self.case.endswith('.toml') else self.case} {self.method} n={self.n}" + (
            f" ({opts})" if opts else "")


@dataclass(frozen=True)
class Study:
    name: str
    runs: tuple[RunSpec, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)


def applicable(method: str, problem: Problem) -> bool:
    """Whether ``method`` handles the physics of ``problem`` (``Method.supports``)."""
    return registry.get_method(method).supports(problem) is None


def builtin_methods(*kinds: str) -> list[str]:
    """The names of this project's own methods of the given kinds (plugins are not in the
    named suites: they join a study through a study file)."""
    return [name for name, m in registry.methods().items() if m.kind in kinds and registry.is_builtin(name)]


def builtin_cases(**tags) -> list[str]:
    """The names of the builtin cases whose tags have the given values (e.g. dim=2)."""
    return [name for name, case in registry.cases().items()
            if case.origin == "builtin" and all(getattr(case.tags, k) == v for k, v in tags.items())]


def _accepted(method: str, options: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    """The options ``method`` takes, without those equal to its defaults (so that {} and
    {"kappa": 1.2} are one run family, stored once)."""
    defaults = registry.get_method(method).defaults
    return tuple(sorted((k, v) for k, v in options.items()
                        if k in defaults and not (defaults[k] is not None and _same(defaults[k], v))))


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a == b or (isinstance(a, float) and isinstance(b, (int, float))
                                             and not isinstance(b, bool) and float(b) == a)


def build_study(name: str, cases: Iterable[str], methods: Iterable[str], levels_1d, levels_2d,
                option_grid: Mapping[str, list] | None = None, notes: Iterable[str] = (),
                problems: Mapping[str, Problem] | None = None, levels_3d=()) -> Study:
    """All (case, method, options, n) combinations, with the levels of each case's dimension
    (a 3D case without ``levels_3d`` is left out); the finest level of each family keeps fields."""
    runs: list[RunSpec] = []
    grid = option_grid or {}
    combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())] or [{}]
    seen: set = set()
    for case in cases:
        problem = (problems or {}).get(case) or registry.load_case(case)
        levels = list({1: levels_1d, 2: levels_2d, 3: levels_3d}[problem.dim])
        for method in methods:
            registry.get_method(method)
            if not applicable(method, problem):
                continue
            for combo in combos:
                opts = _accepted(method, combo)
                if (case, method, opts) in seen:
                    continue
                seen.add((case, method, opts))
                for n in sorted(levels):
                    runs.append(RunSpec(case, method, opts, int(n), keep_field=(n == max(levels))))
    if not runs:
        raise StudyError(f"study {name!r} has no runs")
    return Study(name, tuple(runs), tuple(notes))


def _merge(name: str, parts: list[Study], notes: Iterable[str]) -> Study:
    runs: dict[tuple, RunSpec] = {}
    for part in parts:
        for run in part.runs:
            runs.setdefault((run.case, run.method, run.options, run.n), run)
    return Study(name, tuple(runs.values()), tuple(notes))


BENCHMARK_LEVELS = [201, 401, 801, 1601]
"""nafems-t3 (a 0.1 m bar): dx = 0.005, 0.0025, 0.00125, 0.000625 m (20 to 160 cells)."""


DISORDER_GRID = {"jitter": [0.05, 0.1, 0.2, 0.3], "kappa": [1.2, 2.0], "laplacian": ["eq5", "eq4", "fatehi"],
                 "seed": [0, 1, 2]}
"""The paper suite's disorder grid (claim C6), to n = 65; ``sphfdm study --suite disorder`` runs
the full grid of studies/disorder.toml (kappa 1.5 too, jitter 0, n to 129: ~25 core-minutes)."""


def disorder_suite() -> Study:
    """The full disorder grid of ``studies/disorder.toml``."""
    return load_study_file(Path(__file__).parent / "disorder.toml")


def curved_smooth_cases() -> list[str]:
    """The builtin cases of claim C7 with a smooth solution (no declared lower order)."""
    return [name for name, case in registry.cases().items()
            if case.origin == "builtin" and "C7" in case.claims and case.expected_order is None]


QUICK_LEVELS_3D = [9, 17, 33]
"""The quick suite's 3D levels (mms-3d, explicit sph-fdm: about 2 s in all; fitted order 2.06 there,
where mixed-3d is still pre-asymptotic at 1.42)."""

LEVELS_3D = [9, 17, 33]
"""The paper suite's 3D levels for every method (fem-p2: ``LEVELS_3D_P2``)."""

LEVELS_3D_P2 = [5, 9, 17]
"""fem-p2 in 3D: Q2 at n has the dofs of Q1 at 2n - 1 and a 5^3-point quadrature per cell."""

LEVELS_3D_CN = [17, 25, 33, 49, 65]
"""The 3D families that decide C2 and C3: sph-fdm with Crank-Nicolson to 65^3 (274 625 particles;
five levels, since three give a CI about ±0.2 wide). n = 129 (2.1e6 particles) would take about
16x the n = 65 run (~40 s): past the 60 s a run may take in the paper suite."""


COMPOSITE_CN_DT_FACTOR = 0.5
"""composite-2d's Crank-Nicolson family steps at dt = 0.5 dx L/alpha, not the default 0.05: its
alpha = 10 makes the default step 10x smaller in diffusion time than on the unit-diffusivity
cases (2560 steps at n = 257, slower than explicit Euler). At 0.5 its time error is 0.094 and
0.083 of the spatial error at n = 33 and 65 (``sphfdm decompose``, against the FEM P2 reference),
below the 0.3 that time-accurate evidence allows; at 1.0 it is 0.33 at n = 129."""


LEVELS_3D_SPH_FINE = 65
"""sph on the 3D cases of claim C1 also at n = 65: over n = 9, 17, 33 its families on dirichlet-3d and
mixed-3d were undecided (CIs [-0.98, 2.07] and [-0.08, 3.31] straddle 1.5); at 65 every one shows its
error floor (6.0e-3 to 6.8e-3 K), about 18 s per run. Added after seeing those errors, as the
rule's "to settle" hint asked (docs/claims.md)."""

LEVELS_NONLINEAR_2D = [17, 33, 65]
"""The paper suite's 2D levels of the nonlinear cases (fem-p2: ``LEVELS_NONLINEAR_2D_P2``)."""
LEVELS_NONLINEAR_2D_P2 = [9, 17, 33]


def quick_suite() -> Study:
    """A subset for CI: the fixed-boundary 1D cases, two 2D cases, raw vs normalised sph-fdm,
    the interface and moving-front cases with sph-fdm and fem-p1, nafems-t3, jittered robin-2d,
    sph-fdm with Crank-Nicolson on robin-1d (what catches a broken theta-scheme), and sph-fdm on
    the smooth curved cases (one per condition type: a Dirichlet disk, a Robin annulus, a Neumann
    hole), and sph-fdm on mms-3d (Dirichlet, Neumann and Robin faces, time-dependent data) at n = 9, 17, 33."""
    main = build_study("quick", ["dirichlet-1d", "neumann-1d", "robin-1d", "robin-dirichlet-1d"],
                       ["sph-fdm", "sph", "fem-p1", "fvm"], [21, 41, 81, 161], [])
    raw = build_study("quick", ["dirichlet-1d", "robin-1d"], ["sph-fdm"], [21, 41, 81, 161], [],
                      {"normalize": [False]})
    two_d = build_study("quick", ["robin-2d", "mixed-2d"], ["sph-fdm"], [], [17, 33, 65])
    physics = build_study("quick", ["composite-1d", "contact-1d", "stefan-1d"], ["sph-fdm", "fem-p1"],
                          [21, 41, 81, 161], [])
    benchmark = build_study("quick", ["nafems-t3"], ["sph-fdm"], BENCHMARK_LEVELS[:-1], [])
    jittered = build_study("quick", ["robin-2d"], ["sph-fdm"], [], [17, 33, 65],
                           {"jitter": [0.1], "laplacian": ["fatehi"]})
    crank_nicolson = build_study("quick", ["robin-1d"], ["sph-fdm"], [21, 41, 81, 161], [], {"scheme": ["cn"]})
    curved = build_study("quick", curved_smooth_cases(), ["sph-fdm"], [], [17, 33, 65])
    three_d = build_study("quick", ["mms-3d"], ["sph-fdm"], [], [], levels_3d=QUICK_LEVELS_3D)
    return _merge("quick", [main, raw, two_d, physics, benchmark, jittered, crank_nicolson, curved, three_d],
                  ["explicit Euler at 0.5 x the stable step for the particle methods; CN for FEM/FVM "
                   "(BE with the enthalpy Picard iteration on moving fronts)"])


def paper_suite() -> Study:
    """Every builtin case x every applicable method, a kappa sweep and a time-scheme comparison.

    FiPy on the composite cases (alpha = 10 makes its CN step small and each FiPy step costs
    ~10 ms) stops at n = 161 in 1D; composite-2d (measured against a FEM P2 reference) stops at
    n = 65 for every method but sph-fdm, to keep the suite within its time budget. sph-fdm runs
    composite-2d explicitly to n = 129 and with Crank-Nicolson at dt factor 0.5 to n = 257 (13 s
    against 55 s explicit): the time-accurate family that decides C4 in 2D (its time error is
    0.08-0.09 of the spatial one, ``sphfdm decompose``; docs/claims.md).
    neumann-2d also runs sph-fdm with Crank-Nicolson to n = 513 (70 s): claim C3's
    time-accurate evidence (docs/claims.md). The long families come first, so that their finest
    runs start early on a pool of workers."""
    levels_1d, levels_2d = [21, 41, 81, 161, 321], [17, 33, 65, 129]
    methods = builtin_methods("particle", "reference")
    composite = ["composite-1d", "composite-2d"]
    nonlinear = [c for c in builtin_cases() if registry.cases()[c].tags.nonlinear]
    main = build_study("paper", [c for c in builtin_cases() if c not in composite + ["nafems-t3"] + nonlinear],
                       methods, levels_1d, levels_2d)
    extensions = build_study("paper", nonlinear, [m for m in methods if m != "fem-p2"], levels_1d, LEVELS_NONLINEAR_2D)
    extensions_p2 = build_study("paper", nonlinear, ["fem-p2"], levels_1d, LEVELS_NONLINEAR_2D_P2)
    comp = build_study("paper", composite, [m for m in methods if m != "fvm"], levels_1d, levels_2d[:-1])
    comp_fvm = build_study("paper", composite, ["fvm"], levels_1d[:-1], levels_2d[:-1])
    comp_fine = build_study("paper", ["composite-2d"], ["sph-fdm"], [], levels_2d)
    comp_cn = build_study("paper", ["composite-2d"], ["sph-fdm"], [], levels_2d + [257],
                          {"scheme": ["cn"], "dt_factor": [COMPOSITE_CN_DT_FACTOR]})
    neumann_cn = build_study("paper", ["neumann-2d"], ["sph-fdm"], [], levels_2d + [257, 513], {"scheme": ["cn"]})
    steady_2d = [c for c in builtin_cases(dim=2, steady=True, shape="box", nonlinear=())]
    steady_fine = build_study("paper", steady_2d, ["sph-fdm"], [], levels_2d + [257, 513])
    eigen_2d = [c for c in builtin_cases(dim=2, fixed_boundary=True, shape="box") if "C1" in registry.cases()[c].claims]
    fine_2d = build_study("paper", eigen_2d, ["sph-fdm"], [],
                          [17, 33, 65, 129, 257])
    kappa = build_study("paper", ["dirichlet-1d", "robin-1d"], ["sph-fdm"], levels_1d, [],
                        {"kappa": [1.0, 1.2, 1.5, 2.0], "normalize": [True, False]})
    schemes = build_study("paper", ["robin-1d", "robin-2d"], ["sph-fdm"], levels_1d, levels_2d,
                          {"scheme": ["explicit", "cn"]})
    enthalpy = build_study("paper", ["stefan-1d", "stefan-1phase-1d"], ["sph"], levels_1d, [], {"kappa": [2.0]})
    benchmark = build_study("paper", ["nafems-t3"], methods, BENCHMARK_LEVELS, [])
    benchmark_fine = build_study("paper", ["nafems-t3"], ["sph-fdm"], BENCHMARK_LEVELS + [3201, 6401, 12801], [])
    disorder = build_study("paper", builtin_cases(dim=2, fixed_boundary=True, exact=True), ["sph-fdm"], [],
                           [17, 33, 65], DISORDER_GRID)
    disorder = Study("paper", tuple(r for r in disorder.runs if "C6" in registry.cases()[r.case].claims))
    curved_cn = build_study("paper", [c for c in builtin_cases() if "C7" in registry.cases()[c].claims], ["sph-fdm"],
                            [], levels_2d + [257], {"scheme": ["cn"]})
    flux_walls = [c for c in curved_smooth_cases() if "C1" in registry.cases()[c].claims
                  and registry.cases()[c].tags.conditions & {"neumann", "robin"}]
    curved_sph = build_study("paper", flux_walls, ["sph"], [], [257])
    cases_3d = builtin_cases(dim=3)
    three_d = build_study("paper", cases_3d, [m for m in methods if m != "fem-p2"], [], [], levels_3d=LEVELS_3D)
    three_d_p2 = build_study("paper", cases_3d, ["fem-p2"], [], [], levels_3d=LEVELS_3D_P2)
    three_d_cn = build_study("paper", cases_3d, ["sph-fdm"], [], [], {"scheme": ["cn"]}, levels_3d=LEVELS_3D_CN)
    three_d_sph = build_study("paper", [c for c in cases_3d if "C1" in registry.cases()[c].claims], ["sph"], [], [],
                              levels_3d=[LEVELS_3D_SPH_FINE])
    return _merge("paper", [three_d_cn, three_d_sph, curved_cn, curved_sph, comp_cn, comp_fine, neumann_cn, steady_fine, fine_2d, main, comp, comp_fvm, kappa, schemes, enthalpy,
                            benchmark, benchmark_fine, disorder, three_d, three_d_p2, extensions, extensions_p2], [
        "particle methods: explicit Euler at 0.5 x the stable step of the assembled operator (dt ~ dx^2)",
        "levels: n = 21..321 in 1D, 17..129 in 2D; sph-fdm (default options) also at n = 257 on the 2D "
        "eigenfunction cases; fvm on composite-1d up to n = 161; composite-2d up to n = 65 for every method "
        "(sph-fdm: 129 explicit, and Crank-Nicolson at dt = 0.5 dx L/alpha to 257, the family that decides C4); nafems-t3 (a 0.1 m bar) at dx = 0.005..0.000625 m, sph-fdm to 7.8e-6 m (n = 12801)",
        "time-scheme comparison: sph-fdm with Crank-Nicolson at dt = 0.05 dx L/alpha on robin-1d, robin-2d "
        "and neumann-2d (to n = 513: the time-accurate evidence of claim C3)",
        "FEM/FVM references: their default Crank-Nicolson steps; moving fronts: backward Euler with the "
        "enthalpy-consistent Picard iteration",
        "the enthalpy SPH baseline on the Stefan cases also at kappa = 2 (its raw operator stalls at 1.2)",
        "composite-2d has no exact solution: errors against a FEM P2 reference whose Richardson error "
        "estimate is stored with every run",
        "curved domains (claim C7): every applicable method on the curved cases at n = 17..129 (fvm refuses "
        "them: FiPy's two-point fluxes are inconsistent on triangles), and sph-fdm with Crank-Nicolson to "
        "n = 257, the time-accurate family that decides C7; sph on the curved cases with Neumann or Robin walls "
        "also at n = 257 (claim C1: its errors wander over n = 17..129 there, so those levels do not decide it)",
        "3D boxes (claims C1-C3 in 3D): every applicable method on the 3D cases at n = 9, 17, 33 (fem-p2: 5, 9, "
        "17), and sph-fdm with Crank-Nicolson at n = 17, 25, 33, 49, 65 (274 625 particles), the time-accurate "
        "families that decide C2 and C3 in 3D; n = 129 (2.1e6 particles) is left out: about 16x the time of "
        "n = 65, past the 60 s per run of the paper's budget; sph (claim C1) also at n = 65 on the 3D cases of C1",
        "steady cases (claims C2, C3): every applicable method at the main levels, and sph-fdm on the 2D "
        "steady boxes also at n = 257 and 513 (one sparse solve, 2 s at 513): on steady-dirichlet-2d its "
        "pairwise orders fall from 3.4 to 2.0 over n = 17..513, and n = 17..129 leave C2's rule undecided",
        "nonlinear cases (radiating walls, k(T), rho_c(T); the report's extensions, no claim): every applicable "
        "method at n = 21..321 in 1D and 17, 33, 65 in 2D (fem-p2: 9, 17, 33); n = 129 is left out in 2D: the "
        "transient runs take 50-300 s there (sph-fdm's explicit steps, fem-p2's Newton steps)",
        "particle disorder (claim C6): sph-fdm on robin-2d and mixed-2d with interior particles jittered by "
        "0.05..0.3 dx, kappa 1.2 and 2.0, Laplacians eq5/eq4/fatehi, 3 seeds, n = 17..65 (the full grid to "
        "n = 129: sphfdm study --suite disorder)",
    ])


SUITES = {"quick": quick_suite, "paper": paper_suite, "disorder": disorder_suite}


def _check_option_grid(path: Path, methods: list[str], grid: Mapping[str, list]) -> None:
    """Every option is taken by a method of the study and has a valid value for each that takes it."""
    try:
        specs = {m: {s.name: s for s in registry.get_method(m).specs} for m in methods}
    except ProblemError as err:
        raise StudyError(f"{path}: methods: {err}") from None
    takes = sorted({name for s in specs.values() for name in s})
    for key, values in grid.items():
        if key not in takes:
            raise StudyError(f"{path}: options.{key}: no method of the study takes it "
                             f"(options: {', '.join(takes) or 'none'})")
        for method, own in specs.items():
            for value in values:
                if key in own:
                    try:
                        own[key].check(value, method)
                    except ProblemError as err:
                        raise StudyError(f"{path}: options.{key}: {err}") from None


def _levels_from_dx(path: Path, data: dict) -> list[int]:
    """``dx = [...]`` (m) as levels n = 1/dx + 1 (``solver.problem.level_for_dx``)."""
    if any(k in data for k in ("levels", "levels_1d", "levels_2d", "levels_3d")):
        raise StudyError(f"{path}: dx: give either dx or levels, not both")
    values = data["dx"]
    if not isinstance(values, list) or not values:
        raise StudyError(f"{path}: dx: must be a non-empty list of spacings in m")
    unit = Problem(name="dx", extent=(1.0,), material=Material(1.0, 1.0),
                   boundaries={e: Dirichlet(Field.constant(0.0)) for e in ("left", "right")},
                   initial=Field.constant(0.0), t_end=1.0)
    try:
        return [level_for_dx(unit, v, f"dx[{i}]") for i, v in enumerate(values)]
    except ProblemError as err:
        raise StudyError(f"{path}: {err}") from None


MAX_RUNS = 10_000
"""The largest study a study file may sweep by default (about ten times the paper suite's 1 038
runs); ``load_study_file(..., max_runs=N)`` raises it."""


def _check_size(path: Path, data: dict, grid: Mapping[str, list], l1, l2, l3, max_runs: int) -> None:
    """Refuse, before anything is built, a study whose product cases x methods x option
    combinations x levels exceeds ``max_runs`` (the count is an upper bound of its runs: methods
    that do not take an option or a case are dropped later)."""
    combos = math.prod(len(values) for values in grid.values())
    levels = max(len(l1 or []), len(l2 or []), len(l3 or []))
    count = len(data["cases"]) * len(data["methods"]) * combos * levels
    if count > max_runs:
        raise StudyError(f"{path}: the study sweeps up to {count:,} runs ({len(data['cases'])} case(s) x "
                         f"{len(data['methods'])} method(s) x {combos:,} option combination(s) x {levels} "
                         f"level(s)), over the limit of {max_runs:,} runs (raise it with --max-runs N)")


def load_study_file(path: str | Path, max_runs: int = MAX_RUNS) -> Study:
    """A study TOML file (format in the module docstring); errors name the file and key. A study
    of more than ``max_runs`` runs is refused before it is built (``_check_size``)."""
    path = Path(path)
    try:
        data = load_toml_file(path, "study file")
    except InputError as err:
        raise StudyError(str(err)) from None
    allowed = {"name", "cases", "methods", "levels", "levels_1d", "levels_2d", "levels_3d", "dx", "options"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise StudyError(f"{path}: {unknown[0]}: unknown key (allowed: {', '.join(sorted(allowed))})")
    for key in ("cases", "methods"):
        if not isinstance(data.get(key), list) or not data[key] or not all(isinstance(v, str) for v in data[key]):
            raise StudyError(f"{path}: {key}: must be a non-empty list of strings")
    levels = data.get("levels")
    if "dx" in data:
        levels = _levels_from_dx(path, data)
    by_dim = {d: data.get(f"levels_{d}d", levels) for d in (1, 2, 3)}
    l1, l2, l3 = by_dim[1], by_dim[2], by_dim[3]
    for key, value in (("levels_1d", l1), ("levels_2d", l2), ("levels_3d", l3)):
        if value is not None and (not isinstance(value, list) or not all(isinstance(n, int) and n >= 2 for n in value)):
            raise StudyError(f"{path}: {key}: must be a list of integers >= 2")
    options = data.get("options", {})
    if not isinstance(options, dict):
        raise StudyError(f"{path}: options: must be a table")
    grid = {k: (v if isinstance(v, list) else [v]) for k, v in options.items()}
    _check_size(path, data, grid, l1, l2, l3, max_runs)
    _check_option_grid(path, data["methods"], grid)
    cases = [c if c in registry.cases() else str((path.parent / c).resolve()) for c in data["cases"]]
    problems = {}
    for case in cases:
        problem = registry.load_case(case)
        if by_dim[problem.dim] is None:
            raise StudyError(f"{path}: levels: no levels given for the {problem.dim}D case {case!r}")
        for n in by_dim[problem.dim]:
            try:
                lattice_spacing(problem, n)
            except ProblemError as err:
                raise StudyError(f"{path}: {'dx' if 'dx' in data else 'levels'}: case {case!r}: {err}") from None
        problems[case] = problem
    return build_study(str(data.get("name", path.stem)), cases, data["methods"], l1 or [], l2 or [], grid,
                       problems=problems, levels_3d=l3 or [])
