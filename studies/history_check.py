"""The step rule for orders and errors, and the check script of ``sphfdm history bisect``.

This module imports nothing of the package (only the standard library and NumPy): ``history
bisect`` copies it beside a JSON configuration and ``git bisect run`` runs the copy at each commit,
where the package may be another version or not importable at all. The same two functions decide
a step in ``history show`` and ``gate --history`` (``history_steps``), so bisect and the trend page
agree.

As a script (``python check.py CONFIG``) it runs one run family (case, method, options, levels)
of the checked-out commit in a fresh process, from the working tree itself (a temporary folder of
links laid out as pyproject's ``package-dir`` says, on ``PYTHONPATH``: nothing is installed), fits
its L-inf order by least squares over all the levels, and exits 0 if the family is as at the good
commit (measured once, from ``git archive`` of it, and cached beside the configuration), 1 if its
order or finest error stepped (``order_step``, ``error_step``), 125 (git bisect's "skip") if the
commit cannot run the family.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import tomllib
from pathlib import Path

ORDER_FLOOR = 0.02
"""The smallest order change flagged, whatever the CIs (a fit over exact power-law data has a CI
near 0, and rounding must not flag)."""
ERROR_RTOL = 0.01
"""The default relative change of the finest-level error flagged (1 %)."""
SKIP = 125

_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def order_step(before: float | None, before_half: float | None, after: float | None,
               after_half: float | None) -> bool:
    """Whether a fitted order changed beyond its CI: |after - before| greater than both CI
    half-widths and ``ORDER_FLOOR`` (a CI that is not known counts as 0); a fit that appears or
    disappears is a step, two missing fits are not."""
    if not _finite(before) or not _finite(after):
        return _finite(before) != _finite(after)
    halves = [h for h in (before_half, after_half) if _finite(h)]
    return abs(after - before) > max([ORDER_FLOOR, *halves])


def error_step(before: float | None, after: float | None, rtol: float = ERROR_RTOL) -> bool:
    """Whether a finest-level error changed by more than ``rtol`` relative; an error that becomes
    or stops being finite is a step."""
    if not _finite(before) or not _finite(after):
        return _finite(before) != _finite(after)
    if before == 0:
        return after != 0
    return abs(after / before - 1.0) > rtol


def fit_order(dx: list[float], errors: list[float]) -> tuple[float | None, float | None]:
    """(order, 95 % CI half-width) of errors ~ C dx^order by least squares in log-log over every
    level; (None, None) with fewer than two usable levels, half-width None with two."""
    pts = [(math.log(d), math.log(e)) for d, e in zip(dx, errors) if _finite(d) and _finite(e) and d > 0 and e > 0]
    if len(pts) < 2:
        return None, None
    n = len(pts)
    mx = sum(p[0] for p in pts) / n
    my = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    slope = sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx
    if n == 2:
        return slope, None
    resid = sum((p[1] - my - slope * (p[0] - mx)) ** 2 for p in pts)
    se = math.sqrt(resid / (n - 2) / sxx)
    return slope, _T975.get(n - 2, 1.96) * se


def _layout(tree: Path, into: Path) -> Path:
    """A folder of links that imports the package of source tree ``tree`` as ``sphfdm``."""
    dirs = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"].get("package-dir", {})
    top = into / "sphfdm"
    top.mkdir(parents=True)
    for item in (tree / "sphfdm").iterdir():
        (top / item.name).symlink_to(item.resolve())
    for name, folder in dirs.items():
        parts = name.split(".")
        if parts[0] == "sphfdm" and len(parts) == 2:
            (top / parts[1]).symlink_to((tree / folder).resolve())
    return into


_CHILD = """
import contextlib, io, json, sys
from sphfdm.studies.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    out.append(json.loads(buf.getvalue()) if code in (0, 1) else None)
print(json.dumps(out))
"""


def measure(tree: Path, config: dict) -> dict | None:
    """The family of ``config`` run from source tree ``tree``: {order, half, finest_n, finest_linf},
    or None if it cannot run there."""
    options = [f for k, v in sorted(config.get("options", {}).items())
               for f in ((f"--{k.replace('_', '-')}" if v else f"--no-{k.replace('_', '-')}",) if isinstance(v, bool)
                         else (f"--{k.replace('_', '-')}", str(v)))]
    runs = [["run", config["case"], "--method", config["method"], "--n", str(n), "--json", *options]
            for n in config["levels"]]
    with tempfile.TemporaryDirectory(prefix="sphfdm-bisect-") as tmp:
        env = {**os.environ, "PYTHONPATH": str(_layout(tree, Path(tmp)))}
        done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(runs)], env=env, cwd=tmp,
                              capture_output=True, text=True)
    try:
        records = json.loads(done.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        sys.stderr.write(done.stderr[-2000:])
        return None
    if done.returncode != 0 or any(r is None for r in records):
        return None
    order, half = fit_order([r.get("dx") for r in records], [r.get("linf") for r in records])
    finest = max(records, key=lambda r: r["n"])
    return {"order": order, "half": half, "finest_n": finest["n"], "finest_linf": finest.get("linf")}


def _reference(config_path: Path, config: dict) -> dict | None:
    """The family at the good commit, measured once from ``git archive`` and cached."""
    cache = config_path.with_name("reference.json")
    if cache.exists():
        return json.loads(cache.read_text())
    with tempfile.TemporaryDirectory(prefix="sphfdm-good-") as tmp:
        archive = subprocess.run(["git", "archive", "--format=tar", config["good"]], capture_output=True, check=True)
        tar_path = Path(tmp) / "good.tar"
        tar_path.write_bytes(archive.stdout)
        tree = Path(tmp) / "tree"
        with tarfile.open(tar_path) as tar:
            tar.extractall(tree, filter="data")
        ref = measure(tree, config)
    if ref is not None:
        cache.write_text(json.dumps(ref))
    return ref


def main(argv: list[str]) -> int:
    config_path = Path(argv[1]).resolve()
    config = json.loads(config_path.read_text())
    top = Path(subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True,
                              check=True).stdout.strip())
    ref = _reference(config_path, config)
    if ref is None:
        print("sphfdm bisect: the family does not run at the good commit", file=sys.stderr)
        return 128  # aborts git bisect
    now = measure(top, config)
    if now is None:
        return SKIP
    stepped = order_step(ref["order"], ref["half"], now["order"], now["half"]) \
        or error_step(ref["finest_linf"], now["finest_linf"], config.get("rtol", ERROR_RTOL))
    print(f"sphfdm bisect: order {now['order']} (good {ref['order']}), finest linf {now['finest_linf']} "
          f"(good {ref['finest_linf']}): {'bad' if stepped else 'good'}")
    return 1 if stepped else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
