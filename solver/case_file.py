"""User-defined cases from TOML (format of SPEC §4) into a ``Problem``.

Every error is a ``CaseFileError`` with one line "FILE: KEY: problem". Expressions go through the
whitelist parser of ``solver.expressions``; each field is also evaluated on a sample of the
domain (and its edges) at t_start and t_end so that non-finite values are caught before a run.

Materials: exactly one of ``[material]`` (one medium) or ``materials = [left, right]`` with an
``[interface]`` table (x = a strictly inside the domain, optional contact conductance h_c > 0);
or ``[phase_change]`` (T_m, latent > 0, front inside the domain, solid and liquid tables), whose
solid becomes the Problem's material (then neither [material] nor materials is allowed).

Types are strict: a key that takes a scalar (``name``, ``dim``, a boundary ``type``, a number)
given as a list or a table, a number given as a string, or ``dim = "2"`` is an error naming the
key. Numbers must be finite and representable as floats.

Robin boundaries: ``h`` (sampled on the edge at t_start and t_end) must be finite and > 0. A
boundary table may set ``allow_negative_h = true`` (a boolean; default false) to accept a zero
or negative ``h`` (e.g. a heat-generating surface); ``h`` must still be finite.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from .expressions import ExpressionError
from .problem import (Dirichlet, Field, Interface, Material, Neumann, PhaseChange, Problem, ProblemError,
                      Robin)

TOP_KEYS = {"name", "dim", "extent", "t_end", "t_start", "material", "boundary", "initial", "source",
            "exact", "materials", "interface", "phase_change"}
MATERIAL_KEYS = {"k", "rho_c"}
INTERFACE_KEYS = {"x", "h_c"}
PHASE_CHANGE_KEYS = {"T_m", "latent", "front", "solid", "liquid"}
BOUNDARY_KEYS = {"dirichlet": {"value"}, "neumann": {"flux"}, "robin": {"h", "T_inf"}}
ROBIN_OPTIONAL = {"allow_negative_h"}
SAMPLES = 17


class CaseFileError(ValueError):
    """A bad user case file; the message names the file, the key and the problem."""


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, problem: str) -> CaseFileError:
        return CaseFileError(f"{self.path}: {key}: {problem}")

    def table(self, data: dict, key: str, allowed: set[str]) -> dict:
        value = data.get(key)
        if not isinstance(value, dict):
            raise self.fail(key, "missing table" if value is None else "must be a table")
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise self.fail(f"{key}.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
        return value

    def number(self, data: dict, key: str, where: str, positive: bool = False) -> float:
        value = data.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, "missing number" if value is None else f"must be a number, got {_short(value)}")
        number = _as_float(value)
        if number is None or (positive and number <= 0):
            raise self.fail(where, f"must be a {'positive ' if positive else ''}finite number, got {_short(value)}")
        return number

    def field(self, data: dict, key: str, where: str) -> Field:
        value = data.get(key)
        if value is None:
            raise self.fail(where, "missing value")
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise self.fail(where, f"must be a number or an expression string, got {_short(value)}")
        if not isinstance(value, str):
            number = _as_float(value)
            if number is None:
                raise self.fail(where, f"non-finite value {_short(value)}")
            value = number
        try:
            return Field.coerce(value)
        except ExpressionError as err:
            raise self.fail(where, str(err)) from None


def _short(value: Any, limit: int = 60) -> str:
    """repr of a bad value, cut to one short line."""
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _as_float(value: int | float) -> float | None:
    """``value`` as a finite float, or None (nan, inf, or an int too large for a float)."""
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _sample_points(extent: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    axes = [np.linspace(0.0, L, SAMPLES) for L in extent]
    if len(extent) == 1:
        return axes[0], np.zeros(SAMPLES)
    gx, gy = np.meshgrid(*axes)
    return gx.ravel(), gy.ravel()


def _check_finite(reader: _Reader, f: Field, where: str, x, y, times) -> None:
    for t in times:
        values = f(x, y, t)
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            point = f"x={x[bad]:.4g}" + (f", y={y[bad]:.4g}" if np.any(y) else "")
            raise reader.fail(where, f"non-finite value at {point}, t={t:.4g}")


def _check_robin_h(reader: _Reader, spec: dict, h: Field, where: str, x, y, times) -> None:
    """h > 0 on the sampled edge unless the boundary says ``allow_negative_h = true``."""
    allow = spec.get("allow_negative_h", False)
    if not isinstance(allow, bool):
        raise reader.fail(f"{where}.allow_negative_h", f"must be true or false, got {_short(allow)}")
    if allow:
        return
    for t in times:
        values = np.asarray(h(x, y, t), dtype=float)
        if np.any(values <= 0):
            bad = int(np.flatnonzero(values <= 0)[0])
            point = f"x={x[bad]:.4g}" + (f", y={y[bad]:.4g}" if np.any(y) else "")
            raise reader.fail(f"{where}.h", f"Robin h must be > 0, got {values.flat[bad]:.4g} at {point}, "
                                            f"t={t:.4g} (set allow_negative_h = true in [{where}] to allow it)")


def _one_line(err: Exception) -> str:
    return " ".join(str(err).split())


def _edge_points(edge: str, extent: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    if len(extent) == 1:
        return np.array([0.0 if edge == "left" else extent[0]]), np.zeros(1)
    s = np.linspace(0.0, 1.0, SAMPLES)
    Lx, Ly = extent
    return {"left": (0 * s, s * Ly), "right": (0 * s + Lx, s * Ly),
            "bottom": (s * Lx, 0 * s), "top": (s * Lx, 0 * s + Ly)}[edge]


def _material(reader: _Reader, spec: Any, where: str) -> Material:
    if not isinstance(spec, dict):
        raise reader.fail(where, "missing table" if spec is None else "must be a table { k = ..., rho_c = ... }")
    unknown = sorted(set(spec) - MATERIAL_KEYS)
    if unknown:
        raise reader.fail(f"{where}.{unknown[0]}", "unknown key (allowed: k, rho_c)")
    return Material(reader.number(spec, "k", f"{where}.k", positive=True),
                    reader.number(spec, "rho_c", f"{where}.rho_c", positive=True))


def _materials(reader: _Reader, data: dict, extent: tuple[float, ...]
               ) -> tuple[Material, Interface | None, PhaseChange | None]:
    """(material, interface, phase_change) from [material], or materials + [interface], or
    [phase_change] (whose solid is then the Problem's material)."""
    if "phase_change" in data:
        for key in ("material", "materials", "interface"):
            if key in data:
                raise reader.fail(key, "contradicts [phase_change], whose solid and liquid tables give the "
                                       "materials (a phase change with an interface is not supported)")
        pc = reader.table(data, "phase_change", PHASE_CHANGE_KEYS)
        solid = _material(reader, pc.get("solid"), "phase_change.solid")
        liquid = _material(reader, pc.get("liquid"), "phase_change.liquid")
        T_m = reader.number(pc, "T_m", "phase_change.T_m")
        latent = reader.number(pc, "latent", "phase_change.latent", positive=True)
        front = reader.number(pc, "front", "phase_change.front")
        if len(extent) != 1:
            raise reader.fail("phase_change", "phase change is supported in 1D only (dim = 1)")
        if not 0.0 < front < extent[0]:
            raise reader.fail("phase_change.front", f"initial front {front!r} is outside the domain (0, {extent[0]!r})")
        return solid, None, PhaseChange(T_m=T_m, latent=latent, front=front, solid=solid, liquid=liquid)
    if "material" in data and "materials" in data:
        raise reader.fail("materials", "both [material] and materials are given; a case with both is not "
                                       "supported (give exactly one)")
    if "materials" not in data:
        if "interface" in data:
            raise reader.fail("interface", "an [interface] needs materials = [ {k, rho_c}, {k, rho_c} ] "
                                           "(left, right) instead of [material]")
        if "material" not in data:
            raise reader.fail("material", "missing: give exactly one of [material] or materials "
                                          "(with [interface])")
        return _material(reader, data["material"], "material"), None, None
    mats = data["materials"]
    if not isinstance(mats, list) or len(mats) != 2:
        raise reader.fail("materials", f"must be a list of two tables [ {{k, rho_c}}, {{k, rho_c}} ] "
                                       f"(left, right of the interface), got {_short(mats)}")
    left, right = (_material(reader, m, f"materials[{i}]") for i, m in enumerate(mats))
    if "interface" not in data:
        raise reader.fail("interface", "missing table: materials = [left, right] needs [interface] x = a")
    spec = reader.table(data, "interface", INTERFACE_KEYS)
    a = reader.number(spec, "x", "interface.x")
    if not 0.0 < a < extent[0]:
        raise reader.fail("interface.x", f"interface x = {a!r} is outside the domain: must lie strictly "
                                         f"inside (0, {extent[0]!r})")
    h_c = reader.number(spec, "h_c", "interface.h_c", positive=True) if "h_c" in spec else None
    return left, Interface(a, right, h_c), None


def load_case_file(path: str | Path) -> Problem:
    """Read a SPEC §4 TOML case; raises ``CaseFileError`` naming file, key and problem."""
    path = Path(path)
    reader = _Reader(path)
    try:
        data: dict[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CaseFileError(f"{path}: no such case file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise CaseFileError(f"{path}: invalid TOML: {_one_line(err)}") from None
    except OSError as err:
        raise CaseFileError(f"{path}: cannot read the case file: {err.strerror or err}") from None
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise reader.fail(unknown[0], "unknown key")
    dim = data.get("dim")
    if type(dim) is not int or dim not in (1, 2):
        raise reader.fail("dim", f"must be the integer 1 or 2, got {_short(dim)}")
    extent = data.get("extent")
    if not isinstance(extent, list) or len(extent) != dim:
        raise reader.fail("extent", f"must be a list of {dim} length(s), got {_short(extent)}")
    extent_t = tuple(reader.number({"L": L}, "L", f"extent[{i}]", positive=True) for i, L in enumerate(extent))
    t_end = reader.number(data, "t_end", "t_end")
    t_start = reader.number(data, "t_start", "t_start") if "t_start" in data else 0.0
    if t_end <= t_start:
        raise reader.fail("t_end", f"must be greater than t_start ({t_start})")
    material, interface, phase_change = _materials(reader, data, extent_t)
    edges = ("left", "right") if dim == 1 else ("left", "right", "bottom", "top")
    btable = reader.table(data, "boundary", set(edges))
    times = (t_start, t_end)
    boundaries = {}
    for edge in edges:
        where = f"boundary.{edge}"
        spec = btable.get(edge)
        if not isinstance(spec, dict):
            raise reader.fail(where, "missing table" if spec is None else "must be a table")
        kind = spec.get("type")
        if not isinstance(kind, str):
            raise reader.fail(f"{where}.type", "missing boundary type (dirichlet, neumann, robin)" if kind is None
                              else f"must be a string (dirichlet, neumann, robin), got {_short(kind)}")
        if kind not in BOUNDARY_KEYS:
            raise reader.fail(f"{where}.type", f"unknown boundary type {_short(kind)} (dirichlet, neumann, robin)")
        optional = ROBIN_OPTIONAL if kind == "robin" else set()
        extra = sorted(set(spec) - BOUNDARY_KEYS[kind] - optional - {"type"})
        if extra:
            raise reader.fail(f"{where}.{extra[0]}", f"not a key of a {kind} boundary "
                                                      f"(expected {', '.join(sorted(BOUNDARY_KEYS[kind]))})")
        fields = {key: reader.field(spec, key, f"{where}.{key}") for key in sorted(BOUNDARY_KEYS[kind])}
        ex, ey = _edge_points(edge, extent_t)
        for key, f in fields.items():
            _check_finite(reader, f, f"{where}.{key}", ex, ey, times)
        if kind == "robin":
            _check_robin_h(reader, spec, fields["h"], where, ex, ey, times)
        try:
            boundaries[edge] = {"dirichlet": lambda: Dirichlet(fields["value"]),
                                "neumann": lambda: Neumann(fields["flux"]),
                                "robin": lambda: Robin(fields["h"], fields["T_inf"])}[kind]()
        except ProblemError as err:
            raise reader.fail(where, str(err)) from None
    x, y = _sample_points(extent_t)
    initial = reader.field(reader.table(data, "initial", {"T"}), "T", "initial.T")
    _check_finite(reader, initial, "initial.T", x, y, (t_start,))
    source = None
    if "source" in data:
        source = reader.field(reader.table(data, "source", {"q"}), "q", "source.q")
        _check_finite(reader, source, "source.q", x, y, times)
    exact = None
    if "exact" in data:
        exact = reader.field(reader.table(data, "exact", {"T"}), "T", "exact.T")
        _check_finite(reader, exact, "exact.T", x, y, times)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise reader.fail("name", f"must be a string, got {_short(name)}")
    try:
        return Problem(name=name, extent=extent_t, material=material, boundaries=boundaries,
                       initial=initial, t_end=t_end, t_start=t_start, source=source, exact=exact,
                       description=f"user case from {path.name}", interface=interface,
                       phase_change=phase_change)
    except ProblemError as err:
        raise reader.fail("case", str(err)) from None
