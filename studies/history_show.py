"""``sphfdm history show``: a family's history over commits as a table, CSV, JSON or an HTML page
with one trend plot per family (fitted order with its CI band, finest error, wall time / the
calibration kernel), the steps (``history_steps``) marked in the table and the plots.

The HTML page is one self-contained file: the plots are inline SVG (matplotlib, Agg), no script
and no external resource.
"""
from __future__ import annotations

import csv
import html
import io
import json

from . import strict_json
from .history import Entry
from .history_steps import Step, detect

COLUMNS = ("case", "method", "options", "commit", "label", "dirty", "timestamp_utc", "finest_n", "order",
           "order_half", "finest_linf", "wall_s", "wall_ratio", "machine", "code_id", "steps")


def _row(e: Entry, steps: list[Step]) -> dict:
    return {"case": e["case"], "method": e["method"], "options": json.dumps(e["options"], sort_keys=True),
            "commit": e["commit"], "label": e["label"], "dirty": e["dirty"], "timestamp_utc": e["timestamp_utc"],
            "finest_n": e["finest_n"], "order": e["order"], "order_half": e["order_half"],
            "finest_linf": e["finest_linf"], "wall_s": e["wall_s"], "wall_ratio": e["wall_ratio"],
            "machine": e["machine"].get("node"), "code_id": e["code_id"],
            "steps": "; ".join(f"{s.metric} {'worse' if s.worse else 'better'}: {s.detail}" for s in steps)}


def rows(families: dict[tuple, list[Entry]], rtol: float) -> list[dict]:
    out = []
    for entries in families.values():
        steps = detect(entries, rtol)
        out += [_row(e, [s for s in steps if s.index == i]) for i, e in enumerate(entries)]
    return out


def _num(value, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def format_table(families: dict[tuple, list[Entry]], rtol: float) -> str:
    out = []
    for (case, method, options), entries in families.items():
        steps = detect(entries, rtol)
        out.append(f"{case} / {method}" + ("" if options == "{}" else f" {options}"))
        out.append(f"  {'commit':<14} {'dirty':<5} {'n':>5} {'order':>7} {'±CI':>6} {'finest linf':>11} "
                   f"{'wall s':>8} {'ratio':>8}  {'machine':<12} steps")
        for i, e in enumerate(entries):
            flags = ", ".join(f"{s.metric}{'↓' if s.worse else '↑'}" for s in steps if s.index == i)
            out.append(f"  {e.name[:14]:<14} {'yes' if e['dirty'] else 'no':<5} {e['finest_n']:>5} "
                       f"{_num(e['order'], '7.3f')} {_num(e['order_half'], '6.3f')} {_num(e['finest_linf'], '11.3e')} "
                       f"{_num(e['wall_s'], '8.3f')} {_num(e['wall_ratio'], '8.3g')}  "
                       f"{str(e['machine'].get('node'))[:12]:<12} {('STEP ' + flags) if flags else ''}")
        for s in steps:
            out.append(f"  step at {s.name}: {s.metric} {'worse' if s.worse else 'better'}: {s.detail}")
        out.append("")
    return "\n".join(out).rstrip() + "\n" if out else "no history entries\n"


def format_csv(families: dict[tuple, list[Entry]], rtol: float) -> str:
    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows(families, rtol))
    return buffer.getvalue()


def format_json(families: dict[tuple, list[Entry]], rtol: float) -> str:
    out = []
    for (case, method, options), entries in families.items():
        out.append({"case": case, "method": method, "options": json.loads(options),
                    "entries": [e.data for e in entries], "steps": [s.as_json() for s in detect(entries, rtol)]})
    return strict_json.dumps(out, indent=1)


def _plot(entries: list[Entry], steps: list[Step]) -> str:
    """The trend plot of one family as inline SVG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    x = list(range(len(entries)))
    nan = float("nan")
    order = [e["order"] if e["order"] is not None else nan for e in entries]
    half = [e["order_half"] if e["order_half"] is not None else 0.0 for e in entries]
    fig = Figure(figsize=(9, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(x, order, "o-", color="C0")
    axes[0].fill_between(x, [o - h for o, h in zip(order, half)], [o + h for o, h in zip(order, half)],
                         color="C0", alpha=0.25, label="95 % CI")
    axes[0].set_ylabel("fitted L∞ order")
    axes[1].semilogy(x, [e["finest_linf"] if e["finest_linf"] else nan for e in entries], "o-", color="C1")
    axes[1].set_ylabel("finest L∞ error (K)")
    axes[2].plot(x, [e["wall_ratio"] if e["wall_ratio"] is not None else nan for e in entries], "o-", color="C2")
    axes[2].set_ylabel("wall / calibration")
    for s in steps:
        ax = axes[{"order": 0, "error": 1, "time": 2}[s.metric]]
        ax.axvline(s.index, color="C3" if s.worse else "C2", linestyle="--", linewidth=1)
    axes[2].set_xticks(x, [e.name[:10] for e in entries], rotation=45, ha="right", fontsize=7)
    fig.tight_layout()
    buffer = io.StringIO()
    fig.savefig(buffer, format="svg")
    text = buffer.getvalue()
    return text[text.index("<svg"):]


def format_html(families: dict[tuple, list[Entry]], rtol: float) -> str:
    parts = ["<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>sphfdm history</title>",
             "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse;"
             "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}tr.step{background:#fde2e2}"
             "tr.better{background:#e2f5e2}</style></head><body><h1>sphfdm history</h1>",
             f"<p>{len(families)} run families. Steps (dashed lines; red: worse, green: better) follow the rule "
             "of docs/formats.md, \"Step detection\".</p>"]
    for (case, method, options), entries in families.items():
        steps = detect(entries, rtol)
        title = f"{case} / {method}" + ("" if options == "{}" else f" {options}")
        parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(_plot(entries, steps))
        parts.append("<table><tr><th>commit</th><th>dirty</th><th>n</th><th>order ± CI</th><th>finest L∞</th>"
                     "<th>wall s</th><th>ratio</th><th>machine</th><th>code</th><th>steps</th></tr>")
        for i, e in enumerate(entries):
            here = [s for s in steps if s.index == i]
            cls = "" if not here else (" class=\"step\"" if any(s.worse for s in here) else " class=\"better\"")
            parts.append(f"<tr{cls}><td>{html.escape(e.name[:12])}</td><td>{'yes' if e['dirty'] else 'no'}</td>"
                         f"<td>{e['finest_n']}</td><td>{_num(e['order'], '.3f')} ± {_num(e['order_half'], '.3f')}</td>"
                         f"<td>{_num(e['finest_linf'], '.3e')}</td><td>{_num(e['wall_s'], '.3f')}</td>"
                         f"<td>{_num(e['wall_ratio'], '.3g')}</td><td>{html.escape(str(e['machine'].get('node')))}</td>"
                         f"<td>{html.escape(e['code_id'])}</td>"
                         f"<td>{html.escape('; '.join(f'{s.metric}: {s.detail}' for s in here))}</td></tr>")
        parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)


def format_markdown_steps(families: dict[tuple, list[Entry]], rtol: float) -> str:
    """The steps at the last entry of each family as Markdown lines (for a CI job summary)."""
    lines = []
    for (case, method, options), entries in families.items():
        for s in detect(entries, rtol):
            if s.index == len(entries) - 1:
                lines.append(f"- {'❌' if s.worse else '✅'} **{case} / {method}**"
                             + ("" if options == "{}" else f" `{options}`") + f" {s.metric} at `{s.name[:12]}`: {s.detail}")
    return "## sphfdm history\n\n" + ("\n".join(lines) if lines else "No step at the last recorded commit.") + "\n"


FORMATS = {"table": format_table, "csv": format_csv, "json": format_json, "html": format_html,
           "markdown": format_markdown_steps}
