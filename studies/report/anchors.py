"""The report's link targets, a contract for links from outside (a CI comment linking to
``paper.html#C3`` or ``#case-neumann-2d``): ``#<claim id>`` for a claim, ``#case-<name>`` for a
case, ``#fam-<case>-<method>[-<option>-<value>…]`` for a run family (its every-level table in the
appendix). Names are lower-cased and every run of other characters than letters, digits, ``.``
and ``_`` becomes one ``-``. Imports nothing heavy (the gate's Markdown uses it)."""
from __future__ import annotations

import re
from typing import Any


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9._]+", "-", str(text).lower()).strip("-") or "x"


def claim_anchor(claim_id: str) -> str:
    return slug(claim_id).upper()


def case_anchor(case: str) -> str:
    return "case-" + slug(case)


def family_anchor(case: str, method: str, options: dict[str, Any]) -> str:
    parts = [case, method] + [f"{k}-{v}" for k, v in sorted(options.items())]
    return "fam-" + slug("-".join(map(str, parts)))
