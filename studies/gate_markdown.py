"""The gate's checks as Markdown for a CI job summary or a pull-request comment: a verdict
line, the failed checks first (with their detail), then a compact table of the passed ones."""
from __future__ import annotations

from .gate import Check


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _measured(c: Check) -> str:
    return "missing" if c.measured is None else f"{c.measured:.4g}"


def format_markdown(checks: list[Check]) -> str:
    failed = [c for c in checks if not c.passed]
    passed = [c for c in checks if c.passed]
    verdict = "✅ all checks hold" if not failed else f"❌ {len(failed)} of {len(checks)} checks failed"
    out = ["## sphfdm regression gate", "", f"**{verdict}** ({len(passed)} passed, {len(failed)} failed)", ""]
    if failed:
        out += ["### Failed", "", "| gate | check | expected | measured | detail |", "|---|---|---|---|---|"]
        out += [f"| {_cell(c.gate)} | {_cell(c.check)} | {_cell(c.expected)} | {_measured(c)} | {_cell(c.detail)} |"
                for c in failed]
        out.append("")
    if passed:
        out += ["<details><summary>Passed checks</summary>", "", "| gate | check | expected | measured | margin |",
                "|---|---|---|---|---|"]
        out += [f"| {_cell(c.gate)} | {_cell(c.check)} | {_cell(c.expected)} | {_measured(c)} | "
                f"{'' if c.margin is None else f'{c.margin:+.3g}'} |" for c in passed]
        out += ["", "</details>"]
    return "\n".join(out)
