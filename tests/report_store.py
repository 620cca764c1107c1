"""A synthetic results store shaped like a named suite, for the report's layout tests: every run
of the suite gets a record with the suite's case, method, options and level, errors that follow
a chosen law (second order for the second-order claims' method, first order for truncated SPH,
an error floor for raw Morris and for jittered particles, a growing error for Eq. 4 under
jitter), and a field at the finest level of each family. No solver runs; the numbers are made up
so that the report has every kind of verdict to lay out, not to check any claim.
"""
from __future__ import annotations

import numpy as np

from sphfdm.core import registry
from sphfdm.core.case import CaseTags
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.norms import REGIONS
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import Study


def _law(run, dx: float, rng) -> float:
    o = run.options_dict
    noise = 1.0 + 0.03 * rng.standard_normal()
    if o.get("jitter"):
        return (1e-3 * o["jitter"] + 0.4 * dx ** 2) * (30.0 / dx ** 0.3 if o.get("laplacian") == "eq4" else 1.0) * noise
    if run.method == "sph":
        return 0.3 * dx * noise
    if o.get("normalize") is False:
        return (2e-3 + dx ** 2) * noise
    return 0.8 * dx ** 2 * (1 + 0.5 * dx) * noise


def _nodes(dim: int, n: int, extent) -> np.ndarray:
    axes = [np.linspace(0.0, float(extent[a]), n) for a in range(dim)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def synthetic_store(path, study: Study, field_cap: int = 65) -> ResultStore:
    """Write a record for every run of ``study`` and a field for each family's finest level (at
    most ``field_cap`` nodes per axis, so that the store stays small), and the study's manifest."""
    store = ResultStore(path)
    rng = np.random.default_rng(1)
    where = np.random.default_rng(2)  # its own stream, so that the errors' law draws as before
    problems = {}
    finest: dict[tuple, object] = {}
    for run in study.runs:
        fam = (run.case, run.method, tuple(sorted(run.options_dict.items())))
        if fam not in finest or run.n > finest[fam].n:
            finest[fam] = run
    keys = {}
    for run in study.runs:
        if run.case not in problems:
            case = registry.cases()[run.case]
            problems[run.case] = (case, case.problem())
        case, problem = problems[run.case]
        tags = CaseTags.of(problem).as_record()
        dim = int(tags.get("dim") or 1)
        dx = 1.0 / (run.n - 1)
        e = _law(run, dx, rng)
        exact = bool(tags.get("exact", True))
        method = registry.get_method(run.method)
        resolved = {k: v for k, v in method.defaults.items()}
        resolved.update(run.options_dict)
        record = {"case": run.case, "case_text": problem.describe(), "case_tags": tags, "method": run.method,
                  "n": run.n, "options": run.options_dict, "resolved_options": resolved, "dx": dx, "dt": dx * dx,
                  "steps": run.n * run.n, "dofs": run.n ** dim, "wall_s": 1e-4 * run.n ** dim, "linf": e,
                  "l2": 0.5 * e, "l2_rel": e, "band_linf": 0.7 * e, "status": "ok",
                  "front_error": 0.1 * e if tags.get("phase_change") else None,
                  "reference_error_estimate": None if exact else e / 1e3}
        if dim >= 2:  # where the largest error sits, and the box's regions (studies.norms), as a run stores them
            record["linf_at"] = [float(v) for v in np.round(where.uniform(0, 1, dim) * np.asarray(problem.extent), 4)]
            if problem.domain.fits_lattice:
                record.update({f"{region}_linf": e * 10.0 ** -k for k, region in enumerate(REGIONS[dim][::-1])})
        key = store.put(record)
        keys[run] = key
        fam = (run.case, run.method, tuple(sorted(run.options_dict.items())))
        if finest[fam] is run:
            m = min(run.n, field_cap)
            nodes = _nodes(dim, m, problem.extent)
            truth = np.sin(np.pi * nodes[:, 0] / max(float(problem.extent[0]), 1e-9))
            wave = e * np.cos(3 * nodes[:, 0]) * (1 + nodes[:, -1])
            extra = None
            if tags.get("phase_change"):
                t = np.linspace(0.01, 1.0, 40)
                extra = {"front_t": t, "front_s": 0.1 * np.sqrt(t) + 0.1 * e}
            store.save_field(key, nodes, truth + wave, truth if exact else None, extra)
    write_manifest(store, study, keys)
    return store
