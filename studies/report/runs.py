"""The appendix sections about the runs themselves: what was run (cases, methods, levels, the
option sets in compact product form, provenance) and what failed or is missing."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from datetime import datetime, timezone
from html import escape
from pathlib import Path

from .compact import compact
from .figures import StyleBook
from .sections import Section, StudyView, case_order, dim, opts
from .template import details, table

PROVENANCE = (("code", (("commit", "git_commit"), ("uncommitted changes", "git_dirty"), ("sphfdm", "sphfdm_version"))),
              ("libraries", (("Python", "python_version"), ("NumPy", "numpy_version"), ("SciPy", "scipy_version"),
                             ("Numba", "numba_version"), ("scikit-fem", "scikit_fem_version"),
                             ("FiPy", "fipy_version"))),
              ("machine", (("node", "machine_node"), ("arch", "machine_arch"), ("processor", "machine_processor"))))
RECONSTRUCTION = ("The source paper (Bai, Rao, Xu, Chen, “SPH-FDM boundary for the analysis of thermal process in "
                  "homogeneous media with a discontinuous interface”, Int. J. Heat Mass Transfer 117 (2018) "
                  "517–526) survives only up to its Eq. (8). The paper's examples after Eq. (8) are reconstructed: "
                  "the cases, their exact solutions and everything the method does beyond Eq. (8) here are a "
                  "faithful reconstruction (docs/method.md, docs/cases.md, docs/claims.md), not the paper's own numbers.")


@dataclass(frozen=True)
class RunData:
    study: str
    manifest: bool
    runs: int
    stored: int
    status: str                          # 'ok 12, failed 1'
    missing: int
    methods: list[str]
    options: dict[str, list[str]]        # option -> the values swept
    notes: list[str]
    cases: list[tuple[str, str, str, str, list[str]]]  # case, dim, methods, levels, option sets (compact lines)
    provenance: list[tuple[str, list[tuple[str, list[str]]]]]  # group -> (label, distinct values)
    stamps: tuple[str, str]              # first and last run stored (UTC)
    built: str                           # when the report was built (UTC)


class RunSection(Section):
    anchor, name = "run", "Appendix E — What was run, and provenance"

    def collect(self, view: StudyView) -> RunData:
        records, m = view.records, view.data.manifest
        runs = m.get("runs", []) if m else [{"case": r["case"], "method": r["method"], "options": r["options"],
                                             "n": r["n"]} for r in records]
        by_status: dict[str, int] = defaultdict(int)
        for r in records:
            by_status[r["status"]] += 1
        by_key = {r["key"]: r for r in records}
        per_case: dict[str, dict] = {}
        for run in runs:
            rec = by_key.get(run.get("key"))
            label = rec["case"] if rec else str(run["case"])
            row = per_case.setdefault(label, {"methods": set(), "levels": set(), "options": [],
                                              "dim": dim(rec) if rec else None})
            row["methods"].add(run["method"])
            row["levels"].add(int(run["n"]))
            row["options"].append(run.get("options") or {})
        values: dict[str, set] = defaultdict(set)
        for run in runs:
            for k, v in (run.get("options") or {}).items():
                values[k].add(str(v))
        cases = [(c, str(d["dim"] or "?"), ", ".join(sorted(d["methods"])), ", ".join(map(str, sorted(d["levels"]))),
                  compact(d["options"])) for c in case_order(per_case) for d in [per_case[c]]]
        provenance = [(group, [(label, list(dict.fromkeys(str(r.get(key)) for r in
                                                          sorted(records, key=lambda r: str(r.get(key))))))
                               for label, key in fields]) for group, fields in PROVENANCE]
        stamps = sorted(r.get("timestamp_utc") or "" for r in records)
        return RunData(view.data.name, bool(m), len(runs), len(records),
                       ", ".join(f"{k} {v}" for k, v in sorted(by_status.items())), len(view.data.missing),
                       sorted({r["method"] for r in runs}), {k: sorted(v) for k, v in sorted(values.items())},
                       [str(n) for n in (m or {}).get("notes") or []], cases, provenance, (stamps[0], stamps[-1]),
                       datetime.now(timezone.utc).isoformat(timespec="seconds"))

    def render(self, d: RunData, book: StyleBook) -> list[str]:
        swept = "; ".join(f"{k} ∈ {{{', '.join(v)}}}" for k, v in d.options.items())
        return [table(["item", "value"], [
                    ["study", escape(d.study) + ("" if d.manifest else " (no manifest: every valid record in the store)")],
                    ["runs", escape(f"{d.runs} in the study; {d.stored} stored ({d.status})"
                                    + (f"; {d.missing} missing from the store" if d.missing else ""))],
                    ["methods", escape(", ".join(d.methods))],
                    ["options swept", escape(swept or "none (each method's defaults)")],
                    ["notes", "<br>".join(escape(n) for n in d.notes) or "none"],
                ], cls="kv"),
                "<h4>Cases, methods, levels and options</h4>",
                '<p class="note">Option sets in compact form: a product (×) over the values swept (∈), "key = value: …" '
                'for a part of the grid, the combinations not run after "except"; "defaults": each method\'s defaults. '
                "Options not listed take each method's defaults; the resolved options of every family are in its "
                'table (<a href="#levels">Appendix B</a>).</p>',
                details(f"{len(d.cases)} cases", table(["case", "dim", "methods", "levels n (dx = 1/(n−1) m)",
                                                        "option sets"],
                                                       [[escape(c), escape(dm), escape(m), escape(lv),
                                                         "<br>".join(escape(line) for line in sets)]
                                                        for c, dm, m, lv, sets in d.cases]), open_=True),
                '<h3 id="provenance">Provenance</h3>', f'<p class="reconstruction">{escape(RECONSTRUCTION)}</p>',
                self._provenance(d)]

    @staticmethod
    def _provenance(d: RunData) -> str:
        """Distinct values of the provenance fields over the study's records (several = mixed runs)."""
        rows = [[escape(group), "; ".join(f"{escape(label)} <span class=\"mono\">{escape(' | '.join(values))}</span>"
                                          + (f' <span class="note">({len(values)} different)</span>'
                                             if len(values) > 1 else "") for label, values in fields)]
                for group, fields in d.provenance]
        rows.append(["dates (UTC)", escape(f"runs stored {d.stamps[0][:19]} … {d.stamps[1][:19]}; report built "
                                           f"{d.built[:19]}")])
        return table(["item", "value"], rows, cls="kv")


@dataclass(frozen=True)
class FailureData:
    failed: list[dict]       # records of runs that failed or went non-finite
    missing: list[dict]      # manifest runs with no valid stored record
    problems: list           # record files that do not count (StoreProblem)


class FailuresSection(Section):
    anchor, name = "failures", "Appendix F — Failures"

    def collect(self, view: StudyView) -> FailureData:
        return FailureData(view.failures, view.data.missing, view.data.problems)

    def render(self, d: FailureData, book: StyleBook) -> list[str]:
        out = []
        if d.failed:
            rows = [[escape(r["case"]), escape(r["method"]), str(r["n"]), escape(opts(r["options"])),
                     escape(r["status"]), escape(str(r.get("reason") or ""))] for r in d.failed]
            out.append(table(["case", "method", "n", "options", "status", "reason"], rows))
        else:
            out.append("<p>No run of this study failed or went non-finite.</p>")
        if d.missing:
            rows = [[escape(str(r.get("case"))), escape(str(r.get("method"))), escape(str(r.get("n"))),
                     escape(opts(r.get("options") or {})), f'<span class="mono">{escape(str(r.get("key")))}</span>']
                    for r in d.missing]
            out.append("<h4>Runs of the study missing from the store</h4>")
            out.append(table(["case", "method", "n", "options", "key"], rows))
        if d.problems:
            rows = [[f'<span class="mono">{escape(Path(p.path).name)}</span>', escape(p.kind), escape(p.detail),
                     "recomputed by the next study" if p.recomputed else "ignored"] for p in d.problems]
            out.append("<h4>Files in records/ that do not count (corrupt records, stray or temporary files)</h4>")
            out.append(table(["file", "kind", "detail", "what becomes of it"], rows))
        return out
