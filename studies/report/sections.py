"""What the report's sections share: the study as they read it, the section pair (collect, then
render), and the helpers several sections use.

A section is collected from the study (records, run families, verdicts, stored fields; no HTML)
and then rendered from what it collected and the figures' style book alone (every text that comes
from a record, a manifest or a case file is escaped there). The table of contents is the list of
top-level sections.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from html import escape
from typing import Any, Callable, Iterable

from ...core import registry
from ..claims import ClaimResult, ClaimSpec, evaluate_claims
from ..tables import Family, failures, families
from .collect import StudyData
from .figures import StyleBook


@dataclass(frozen=True)
class StudyView:
    """The study as the sections read it: its records (``data``), their run families and failed
    runs, the verdicts of the claims it is given and the style book of every figure (fixed once
    from all families, so a family looks the same in every figure)."""

    data: StudyData
    families: list[Family]
    failures: list[dict]
    claims: list[ClaimResult]
    book: StyleBook
    href: str = ""  # what links to the report's anchors start with: "" in the report, "paper.html" in its summary
    _memo: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def records(self) -> list[dict]:
        return self.data.records

    def once(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()`` the first time ``key`` is asked for, its stored result after: what two sections
        collect alike (the case sections and Appendix B) is read from the store once."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def field(self, key: str) -> dict | None:
        """The stored field of the record ``key`` (``ResultStore.load_field``), read once per report."""
        return self.once(f"field:{key}", lambda: self.data.store.load_field(key))


def study_view(data: StudyData, claims: tuple[ClaimSpec, ...], href: str = "") -> StudyView:
    fams = families(data.records)
    return StudyView(data, fams, failures(data.records), evaluate_claims(fams, claims), StyleBook(fams), href)


class Section:
    """One part of the report under a heading (``level`` 2: a top-level section, listed in the
    table of contents by ``title`` and linked by ``anchor``). ``collect`` reads what it shows from
    the study; ``render`` turns that into HTML fragments."""

    anchor = ""
    name = ""
    level = 2

    def title(self, view: StudyView) -> str:
        """The table-of-contents entry."""
        return self.name

    def shown(self, view: StudyView) -> bool:
        """Whether the section is in this report (a section about what the study may lack, such as
        curved domains, leaves the page and its contents when there is nothing to show)."""
        return True

    def heading(self, view: StudyView) -> str:
        return self.title(view)

    def entries(self, view: StudyView) -> list[tuple[str, str]]:
        """(anchor, title) of the parts listed under the section in the table of contents."""
        return []

    def collect(self, view: StudyView) -> Any:
        raise NotImplementedError

    def render(self, data: Any, book: StyleBook) -> list[str]:
        raise NotImplementedError

    def head(self, view: StudyView) -> str:
        return f'<h{self.level} id="{self.anchor}">{escape(self.heading(view))}</h{self.level}>'

    def html(self, view: StudyView) -> str:
        return "\n".join([self.head(view), *self.render(self.collect(view), view.book)])


def toc(sections: Iterable[Section], view: StudyView) -> str:
    """The contents: every shown section, with the parts it lists (claims, cases) under it."""
    def item(anchor: str, title: str, sub: list[tuple[str, str]]) -> str:
        inner = "<ol>" + "".join(item(a, t, []) for a, t in sub) + "</ol>" if sub else ""
        return f'<li><a href="#{escape(anchor)}">{escape(title)}</a>{inner}</li>'

    return ('<nav class="toc"><b>Contents</b><ol>'
            + "".join(item(s.anchor, s.title(view), s.entries(view)) for s in sections if s.shown(view))
            + "</ol></nav>")


def opts(options: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(options.items())) or "defaults"


def dim(record: dict) -> int | None:
    """The dimension of a record's case (None for a failed run whose case did not load)."""
    return (record.get("case_tags") or {}).get("dim")


def case_order(names: Iterable[str]) -> list[str]:
    """The registered cases in registry order, then the others by name."""
    rank = {n: i for i, n in enumerate(registry.cases())}
    return sorted(set(names), key=lambda n: (rank.get(n, len(rank)), n))
