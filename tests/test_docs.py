"""Checks that the Markdown documentation stays true to the repository and to the CLI.

1. every relative Markdown link in every *.md file points to an existing file;
2. no *.md file mentions files that users do not have;
3. the case table of docs/cases.md and the method table of docs/formats.md list exactly the
   names that ``sphfdm cases`` and ``sphfdm methods`` print;
4. the two CI examples of docs/ci.md are valid YAML and run the commands of ``.ci/run``.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CI_RUN = ROOT / ".ci" / "run"
SPHFDM = str(Path(sys.executable).parent / "sphfdm")

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})(.*)$")
LINK = re.compile(r"(?<!!)\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
IMAGE = re.compile(r"!\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
INLINE_CODE = re.compile(r"(`+).*?\1")
FORBIDDEN = ("../shared", "SPEC.md")


def markdown_files() -> list[Path]:
    """The tracked *.md files plus docs/*.md (which may not be committed yet)."""
    files: set[Path] = set()
    try:
        out = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, capture_output=True, text=True,
                             timeout=30, check=True).stdout
        files.update(ROOT / line for line in out.splitlines() if line.strip())
    except (OSError, subprocess.SubprocessError):
        files.update(p for p in ROOT.rglob("*.md") if ".venv" not in p.parts and ".git" not in p.parts)
    files.update(DOCS.glob("*.md"))
    return sorted(p for p in files if p.is_file())


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def prose_lines(text: str, strip_code: bool = True):
    """(line number, line) outside fenced code blocks; inline code spans removed unless
    ``strip_code`` is false (table cells hold names in backticks)."""
    fence = None
    for number, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if m:
            marker = m.group(1)
            if fence is None:
                fence = marker
                continue
            if marker[0] == fence[0] and len(marker) >= len(fence) and not m.group(2).strip():
                fence = None
                continue
        if fence is None:
            yield number, (INLINE_CODE.sub("", line) if strip_code else line)


def relative_links(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every relative link or image in ``path``, #fragment stripped."""
    found = []
    for number, line in prose_lines(path.read_text(encoding="utf-8")):
        for pattern in (LINK, IMAGE):
            for target in pattern.findall(line):
                if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("#"):
                    continue  # http(s), mailto, other schemes; pure anchors
                target = target.split("#", 1)[0].split("?", 1)[0]
                if target:
                    found.append((number, target))
    return found


def test_the_docs_exist():
    for name in ("README.md", "method.md", "cases.md", "claims.md", "formats.md", "ci.md"):
        assert (DOCS / name).is_file(), f"docs/{name} is missing"


@pytest.mark.parametrize("path", markdown_files(), ids=_rel)
def test_relative_links_resolve(path: Path):
    broken = [f"{_rel(path)}:{line}: {target}" for line, target in relative_links(path)
              if not (path.parent / target).exists()]
    assert not broken, "broken relative links:\n" + "\n".join(broken)


def test_link_checker_sees_links(tmp_path: Path):
    """The checker itself: it finds links in prose and skips code, URLs and anchors."""
    page = tmp_path / "page.md"
    page.write_text("See [a](a.md#x), [b](sub/b.md) and ![i](img.png).\n"
                    "[web](https://example.org) [mail](mailto:x@y.z) [here](#top) `[c](c.md)`\n"
                    "```\n[d](d.md)\n```\n", encoding="utf-8")
    assert [t for _, t in relative_links(page)] == ["a.md", "sub/b.md", "img.png"]


@pytest.mark.parametrize("path", markdown_files(), ids=_rel)
def test_no_references_to_files_users_do_not_have(path: Path):
    text = path.read_text(encoding="utf-8")
    hits = [f"{_rel(path)}:{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1)
            if any(word in line for word in FORBIDDEN)]
    assert not hits, "mentions of files that are not part of the project:\n" + "\n".join(hits)


# --- tables against the CLI -----------------------------------------------------------------

def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every pipe table outside code blocks as rows of cells (header first, separator dropped)."""
    tables, current = [], []
    for _, line in prose_lines(text, strip_code=False):
        stripped = line.strip()
        if stripped.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", stripped.strip("|"))]
            if not all(re.fullmatch(r":?-{3,}:?", c) for c in cells):
                current.append(cells)
        elif current:
            tables.append(current)
            current = []
    if current:
        tables.append(current)
    return tables


def first_column_names(path: Path, header: str) -> list[str]:
    """The backticked names in the first column of the one table whose first header is ``header``."""
    tables = [t for t in markdown_tables(path.read_text(encoding="utf-8")) if t[0][0].lower() == header]
    assert len(tables) == 1, f"{_rel(path)}: expected one table headed '{header}', found {len(tables)}"
    names = []
    for row in tables[0][1:]:
        m = re.fullmatch(r"`([^`]+)`", row[0])
        assert m, f"{_rel(path)}: first cell {row[0]!r} of the '{header}' table is not a `name`"
        names.append(m.group(1))
    assert len(names) == len(set(names)), f"{_rel(path)}: duplicate rows in the '{header}' table"
    return names


def cli_first_column(command: str, header: bool) -> set[str]:
    out = subprocess.run([SPHFDM, command], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, f"sphfdm {command} failed ({out.returncode}): {out.stderr.strip()[-2000:]}"
    lines = [line for line in out.stdout.splitlines() if line.strip()]
    if header or (lines and lines[0].split()[0] == "name"):
        lines = lines[1:]
    names = {line.split()[0] for line in lines}
    assert names, f"sphfdm {command} printed no names"
    return names - plugin_names()


def plugin_names() -> set[str]:
    """Methods and cases of installed plugins (the example plugin in CI): not this project's to document."""
    from sphfdm import registry

    return ({n for n in registry.methods() if not registry.is_builtin(n)}
            | {n for n, c in registry.cases().items() if c.origin != "builtin"})


def test_case_table_matches_sphfdm_cases():
    documented = set(first_column_names(DOCS / "cases.md", "case"))
    printed = cli_first_column("cases", header=True)
    assert documented == printed, (f"docs/cases.md lacks {sorted(printed - documented)}, "
                                   f"documents unknown {sorted(documented - printed)}")


def test_method_table_matches_sphfdm_methods():
    documented = set(first_column_names(DOCS / "formats.md", "method"))
    printed = cli_first_column("methods", header=False)
    assert documented == printed, (f"docs/formats.md lacks {sorted(printed - documented)}, "
                                   f"documents unknown {sorted(documented - printed)}")


# --- CI examples against .ci/run ------------------------------------------------------------

def yaml_blocks(path: Path) -> list[str]:
    blocks, current, fence = [], None, None
    for line in path.read_text(encoding="utf-8").splitlines():
        m = FENCE.match(line)
        if current is None and m and m.group(2).strip().lower() in ("yaml", "yml"):
            current, fence = [], m.group(1)
        elif current is not None and m and m.group(1)[0] == fence[0] and not m.group(2).strip():
            blocks.append("\n".join(current))
            current = None
        elif current is not None:
            current.append(line)
    return blocks


def normalise(command: str) -> tuple[str, ...]:
    """The words of a command up to the first argument that starts with a quote or a variable
    (``sphfdm gate --store "$S" --junit x`` -> (sphfdm, gate, --store))."""
    words = []
    for word in command.split():
        if word[0] in "\"'$":
            break
        words.append(word)
    return tuple(words)


def required_commands() -> list[tuple[str, ...]]:
    """The ``pytest`` and ``sphfdm`` commands that .ci/run runs, normalised."""
    commands = [normalise(line.strip()) for line in CI_RUN.read_text().splitlines()
                if line.strip().startswith(("pytest", "sphfdm "))]
    assert any(c[:2] == ("sphfdm", "gate") for c in commands), ".ci/run runs no gate"
    return commands


def shell_commands(scripts: list[str]) -> list[tuple[str, ...]]:
    """Every command line of the given shell scripts (continuations joined, && split), normalised."""
    out = []
    for script in scripts:
        text = re.sub(r"\\\n", " ", script)
        for line in text.splitlines():
            for part in re.split(r"&&|;|\|\|", line):
                if part.strip() and not part.strip().startswith("#"):
                    out.append(normalise(part.strip()))
    return out


def contains(commands: list[tuple[str, ...]], wanted: tuple[str, ...]) -> bool:
    return any(c[:len(wanted)] == wanted for c in commands)


def _ci_examples():
    yaml = pytest.importorskip("yaml")
    blocks = yaml_blocks(DOCS / "ci.md")
    assert len(blocks) == 2, f"docs/ci.md: expected two yaml blocks, found {len(blocks)}"
    github, gitlab = (yaml.safe_load(b) for b in blocks)
    assert isinstance(github, dict) and "jobs" in github, "the first yaml block is not a GitHub workflow"
    assert isinstance(gitlab, dict), "the second yaml block is not a GitLab CI file"
    return github, gitlab


def _lines(value) -> list[str]:
    if value is None:
        return []
    return [value] if isinstance(value, str) else [str(v) for v in value]


def test_github_workflow_runs_the_ci_commands():
    github, _ = _ci_examples()
    runs = [step["run"] for job in github["jobs"].values() for step in job.get("steps", []) if "run" in step]
    commands = shell_commands(runs)
    missing = [" ".join(c) for c in required_commands() if not contains(commands, c)]
    assert not missing, f"the GitHub workflow in docs/ci.md does not run: {missing}"


def test_gitlab_job_runs_the_ci_commands():
    _, gitlab = _ci_examples()
    jobs = {name: job for name, job in gitlab.items() if isinstance(job, dict) and "script" in job}
    assert jobs, "the GitLab example has no job with a script"
    required = required_commands()
    ok = []
    for name, job in jobs.items():
        commands = shell_commands(_lines(job["script"]))
        if all(contains(commands, c) for c in required):
            ok.append(name)
    assert ok, (f"no GitLab job in docs/ci.md runs all of {[' '.join(c) for c in required]} "
                "in its script")


def test_normalise_stops_at_quoted_or_variable_arguments():
    assert normalise('sphfdm gate --store "$store" --junit "$(dirname "$store")/x.xml"') == \
        ("sphfdm", "gate", "--store")
    assert normalise("sphfdm study --suite quick --store $STORE") == ("sphfdm", "study", "--suite", "quick", "--store")
    assert normalise("pytest") == ("pytest",)
    assert not contains([("sphfdm", "gate")], ("sphfdm", "gate", "--store"))
