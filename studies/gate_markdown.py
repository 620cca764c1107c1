"""The gate's checks as Markdown for a CI job summary or a pull-request comment: a verdict
line, the failed checks first (with their detail), then a compact table of the passed ones. With
``report_url`` (the published report, e.g. ``https://ci.example/quick.html``) the report is
linked under the verdict line and every gate's name links to its family's table in the report
(``report.anchors.family_anchor``)."""
from __future__ import annotations

from .gate import Check
from .report.anchors import family_anchor


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _measured(c: Check) -> str:
    return "missing" if c.measured is None else f"{c.measured:.4g}"


def gate_anchor(name: str) -> str:
    """The report anchor of a gate named 'case/method[k=v,...]' (``gate.Gate.name``)."""
    family, _, opts = name.partition("[")
    case, _, method = family.rpartition("/")
    options = dict(item.split("=", 1) for item in opts.rstrip("]").split(",") if "=" in item)
    return family_anchor(case, method, options)


def _gate_cell(name: str, report_url: str | None) -> str:
    text = _cell(name)
    if not report_url:
        return text
    return f"[{text.replace('[', '&#91;').replace(']', '&#93;')}]({report_url}#{gate_anchor(name)})"


def format_markdown(checks: list[Check], report_url: str | None = None) -> str:
    failed = [c for c in checks if not c.passed]
    passed = [c for c in checks if c.passed]
    verdict = "✅ all checks hold" if not failed else f"❌ {len(failed)} of {len(checks)} checks failed"
    out = ["## sphfdm regression gate", "", f"**{verdict}** ({len(passed)} passed, {len(failed)} failed)", ""]
    if report_url:
        out += [f"Report: [summary and verdicts]({report_url}#summary) · [claims]({report_url}#claims) · "
                f"[cases]({report_url}#cases)", ""]
    if failed:
        out += ["### Failed", "", "| gate | check | expected | measured | detail |", "|---|---|---|---|---|"]
        out += [f"| {_gate_cell(c.gate, report_url)} | {_cell(c.check)} | {_cell(c.expected)} | {_measured(c)} | "
                f"{_cell(c.detail)} |" for c in failed]
        out.append("")
    if passed:
        out += ["<details><summary>Passed checks</summary>", "", "| gate | check | expected | measured | margin |",
                "|---|---|---|---|---|"]
        out += [f"| {_gate_cell(c.gate, report_url)} | {_cell(c.check)} | {_cell(c.expected)} | {_measured(c)} | "
                f"{'' if c.margin is None else f'{c.margin:+.3g}'} |" for c in passed]
        out += ["", "</details>"]
    return "\n".join(out)
