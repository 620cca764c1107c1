"""User-defined cases from TOML (format of docs/formats.md) into a ``Problem``.

Every error is a ``CaseFileError`` with one line "FILE: KEY: problem". The file is read by
``core.inputs`` (a regular UTF-8 file of at most 16 MiB, TOML nested at most 32 levels deep), and
a ``[manufactured]`` field is derived within the limits of ``manufactured.LIMITS``. Expressions go
through the whitelist parser of ``solver.expressions``; each field is also evaluated on a sample
of the domain (and its edges) at t_start and t_end so that non-finite values are caught before a
run.

Materials: exactly one of ``[material]`` (one medium) or ``materials = [left, right]`` with an
``[interface]`` table (x = a strictly inside the domain, optional contact conductance h_c > 0);
or ``[phase_change]`` (T_m, latent > 0, front inside the domain, solid and liquid tables), whose
solid becomes the Problem's material (then neither [material] nor materials is allowed).

Geometry: ``dim`` (1, 2 or 3), ``extent`` and the optional ``[domain]`` table (a disk, an annulus,
a box with a hole or a polygon, 2D only) are read by ``core.domain_input``; without [domain] (or
with shape = "box") the Problem is the box of ``extent``, as before. The boundary tables are those
of the domain's segment names (``Domain.names``; the six faces left, right, bottom, top, front,
back of a 3D box), and the sampling checks use points inside the domain and along its walls (in 3D
a grid over the box and a grid on each face). Expressions take x, y, z, t; ``z`` is refused in a
1D or 2D case (one line naming the key), and a 3D case has no interface and no targets.

Types are strict: a key that takes a scalar (``name``, ``dim``, a boundary ``type``, a number)
given as a list or a table, a number given as a string, or ``dim = "2"`` is an error naming the
key. Numbers must be finite and representable as floats.

Robin boundaries: ``h`` (sampled on the edge at t_start and t_end) must be finite and > 0. A
boundary table may set ``allow_negative_h = true`` (a boolean; default false) to accept a zero
or negative ``h`` (e.g. a heat-generating surface); ``h`` must still be finite.

Manufactured solutions (``docs/manufactured.md``): ``[manufactured] T = "..."`` (``T_left``,
``T_right`` with an interface) replaces ``[initial]``, ``[source]``, ``[exact]`` and the edge data
(``value``, ``flux``, ``T_inf``; Robin edges still give ``h``); ``solver.manufactured`` derives
them symbolically and the derived case is then read exactly as a hand-written one (errors in a
derived key name it as ``manufactured (derived KEY)``). ``manufacture_report`` and
``manufactured_toml`` print the derived data and an equivalent hand-written case file.
``[exact] T_right`` (interfaces with contact only) is the exact right-side limit at the interface
column (the ``T_right`` a method stores there); the manufactured ``--toml`` output uses it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .domain_input import field_points, read_geometry, region, wall_points
from .expressions import TEMPERATURE, Expression, ExpressionError, parse_expression
from .inputs import InputError, parse_toml, read_text_file
from .domain import Domain
from .problem import (SIGMA, Dirichlet, Field, Interface, Material, Neumann, PhaseChange, Problem, ProblemError,
                      Radiation, Robin, Target, TemperatureLaw)

TOP_KEYS = {"name", "dim", "extent", "t_end", "t_start", "material", "boundary", "initial", "source",
            "exact", "materials", "interface", "phase_change", "manufactured", "target", "domain", "steady"}
TARGET_KEYS = {"x", "y", "t", "T", "tol", "source"}
MATERIAL_KEYS = {"k", "rho_c"}
INTERFACE_KEYS = {"x", "h_c"}
PHASE_CHANGE_KEYS = {"T_m", "latent", "front", "solid", "liquid"}
BOUNDARY_KEYS = {"dirichlet": {"value"}, "neumann": {"flux"}, "robin": {"h", "T_inf"},
                 "radiation": {"emissivity", "T_inf"}}
ROBIN_OPTIONAL = {"allow_negative_h", "emissivity"}
SAMPLES = 17
MANUFACTURED_SAMPLES = 65  # per axis: the manufactured field is checked finite on a denser grid
H_SAMPLES = 257  # along an edge (per axis of a 3D face): a manufactured Robin h is checked for zeros
# and sign changes
DERIVED_KEYS = {"dirichlet": "value", "neumann": "flux", "robin": "T_inf", "radiation": "T_inf"}


class CaseFileError(ValueError):
    """A bad user case file; the message names the file, the key and the problem."""


class _Reader:
    def __init__(self, path: Path | str):
        self.path = path
        self.derived: set[str] = set()  # keys derived from [manufactured]
        self.dim: int | None = None  # set once the geometry is read: z is refused below 3D
        self.steady = False  # set once the geometry is read: t is refused in a steady case's data

    def coordinates(self, expression: Expression, where: str) -> Expression:
        """``expression`` if its variables exist in this case's dimension (z only in 3D)."""
        if self.dim is not None and self.dim < 3 and "z" in expression.names:
            raise self.fail(where, f"unknown name 'z' in a {self.dim}D case (z is the third coordinate: "
                                   "only a dim = 3 case has it)")
        return expression

    def fail(self, key: str, problem: str) -> CaseFileError:
        if key in self.derived:
            key = f"manufactured (derived {key})"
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
            f = Field.coerce(value)
        except ExpressionError as err:
            raise self.fail(where, str(err)) from None
        if isinstance(f.fn, Expression):
            self.coordinates(f.fn, where)
        if self.steady and f.time_dependent and where != "initial.T":
            raise self.fail(where, "depends on t, but the case is steady (steady = true): steady data are "
                                   "constant in time")
        return f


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


def _point(points: tuple[np.ndarray, ...], i: int, with_y: bool) -> str:
    """The sample point ``i`` as text: x, y if ``with_y``, and z in 3D."""
    x, y, *z = points
    text = f"x={x[i]:.4g}" + (f", y={y[i]:.4g}" if with_y or z else "")
    return text + (f", z={z[0][i]:.4g}" if z else "")


def _check_finite(reader: _Reader, f: Field, where: str, points: tuple[np.ndarray, ...], times) -> None:
    """f finite at ``points`` ((x, y) or (x, y, z)) at each of ``times``."""
    for t in times:
        values = f(points[0], points[1], t, *points[2:])
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise reader.fail(where, f"non-finite value at {_point(points, bad, np.any(points[1]))}, t={t:.4g}")


def _check_robin_h(reader: _Reader, spec: dict, h: Field, where: str, points: tuple[np.ndarray, ...],
                   times) -> None:
    """h > 0 on the sampled edge unless the boundary says ``allow_negative_h = true``."""
    allow = spec.get("allow_negative_h", False)
    if not isinstance(allow, bool):
        raise reader.fail(f"{where}.allow_negative_h", f"must be true or false, got {_short(allow)}")
    if allow:
        return
    for t in times:
        values = np.asarray(h(points[0], points[1], t, *points[2:]), dtype=float)
        if np.any(values <= 0):
            bad = int(np.flatnonzero(values <= 0)[0])
            point = _point(points, bad, np.any(points[1]))
            raise reader.fail(f"{where}.h", f"Robin h must be > 0, got {values.flat[bad]:.4g} at {point}, "
                                            f"t={t:.4g} (set allow_negative_h = true in [{where}] to allow it)")


def _material(reader: _Reader, spec: Any, where: str) -> Material:
    if not isinstance(spec, dict):
        raise reader.fail(where, "missing table" if spec is None else "must be a table { k = ..., rho_c = ... }")
    unknown = sorted(set(spec) - MATERIAL_KEYS)
    if unknown:
        raise reader.fail(f"{where}.{unknown[0]}", "unknown key (allowed: k, rho_c)")
    return Material(*(_property(reader, spec, name, f"{where}.{name}") for name in ("k", "rho_c")))


def _property(reader: _Reader, spec: dict, name: str, where: str) -> float | TemperatureLaw:
    """A material property: a positive number, or a law in T (K) such as "52*(1 + 1e-3*(T - 300))",
    whose positivity is checked where it is evaluated, over the temperatures a run reaches."""
    value = spec.get(name)
    if isinstance(value, str) and not _is_number(value):
        try:
            return TemperatureLaw.parse(value, f"material {name}")
        except ProblemError as err:
            raise reader.fail(where, str(err)) from None
    return reader.number(spec, name, where, positive=True)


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
    if len(extent) == 3:
        raise reader.fail("materials", "an interface is not supported in 3D (give one [material])")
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


def _targets(reader: _Reader, data: dict, dim: int, t_end: float) -> tuple[Target, ...]:
    """``[[target]]`` entries: x (and y in 2D), t (default t_end), T, tol (a number in K, or a
    string "P%" relative to |T|) and source (free text citing where the value comes from)."""
    entries = data.get("target", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise reader.fail("target", "must be an array of tables [[target]]")
    if entries and dim == 3:
        raise reader.fail("target", "published targets are not supported in 3D")
    out = []
    for i, entry in enumerate(entries):
        where = f"target[{i}]"
        unknown = sorted(set(entry) - TARGET_KEYS)
        if unknown:
            raise reader.fail(f"{where}.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(TARGET_KEYS))})")
        if ("y" in entry) != (dim == 2):
            raise reader.fail(f"{where}.y", "a 2D case's target needs y; a 1D case's has none")
        x = reader.number(entry, "x", f"{where}.x")
        y = reader.number(entry, "y", f"{where}.y") if dim == 2 else None
        t = reader.number(entry, "t", f"{where}.t") if "t" in entry else t_end
        T = reader.number(entry, "T", f"{where}.T")
        tol, rel_tol = _tolerance(reader, entry.get("tol"), f"{where}.tol")
        source = entry.get("source", "")
        if not isinstance(source, str):
            raise reader.fail(f"{where}.source", f"must be a string, got {_short(source)}")
        try:
            out.append(Target(x=x, y=y, t=t, T=T, tol=tol, rel_tol=rel_tol, source=source))
        except ProblemError as err:
            raise reader.fail(where, str(err)) from None
    return tuple(out)


def _tolerance(reader: _Reader, value: Any, where: str) -> tuple[float | None, float | None]:
    """(absolute, relative): a positive number (K) or a string such as "1%"."""
    if isinstance(value, str) and value.strip().endswith("%"):
        try:
            percent = float(value.strip()[:-1])
        except ValueError:
            percent = math.nan
        if not (math.isfinite(percent) and percent > 0):
            raise reader.fail(where, f"a relative tolerance is a positive percentage such as \"1%\", got {value!r}")
        return None, percent / 100.0
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (_as_float(value) or 0) > 0:
        raise reader.fail(where, "missing tolerance" if value is None else
                          f"must be a positive number (K) or a percentage string such as \"1%\", got {_short(value)}")
    return float(value), None


def load_case_file(path: str | Path) -> Problem:
    """Read a docs/formats.md TOML case; raises ``CaseFileError`` naming file, key and problem."""
    path = Path(path)
    return _build(*_read(path, read_case_text(path)))


def load_case_text(text: str, origin: str | Path = "<text>") -> Problem:
    """A case from TOML text (the builtin manufactured cases); ``origin`` names it in errors and
    gives the default name."""
    return _build(*_read(origin, text))


def manufacture_report(path: str | Path) -> str:
    """The data derived from a case file's ``[manufactured]`` field as readable text: the field,
    the interface checks, the initial field, the source, the exact solution and each edge's data.
    Raises ``CaseFileError`` (a file without ``[manufactured]`` is one)."""
    path = Path(path)
    reader, data, made = _read(path, read_case_text(path))
    if made is None:
        raise reader.fail("manufactured", "missing table: the case file has no [manufactured] field")
    _build(reader, data, made)  # every check of a hand-written case (finite values, Robin h, ...)
    lines = [f"manufactured case {data.get('name', Path(str(path)).stem)} ({path})"]
    lines += [f"  {key} = {text}" for key, text in made.fields.items()]
    material = data.get("material", {})
    laws = [name for name in ("k", "rho_c") if isinstance(material.get(name), str) and not _is_number(material[name])]
    lines += [f"  {name}(T) = {material[name]} (the field substituted for T)" for name in laws]
    for what, residual in made.derived.checks:
        lines.append(f"  interface check {what}: residual {residual} (holds)")
    coordinates = "x, y, z" if data.get("dim") == 3 else "x, y"
    if "initial" in data:
        lines.append(f"initial T({coordinates}, t_start = {made.t_start!r}) = {data['initial']['T']}")
    else:
        lines.append("steady: no initial field, no time derivative")
    rule = "rho_c(T) dT/dt - div(k(T) grad T)" if laws else "rho_c dT/dt - k lap(T)"
    lines.append(f"source  q = {rule} = {data['source']['q']}")
    lines.append(f"exact   T = {data['exact']['T']}")
    if "T_right" in data["exact"]:
        lines.append(f"exact   T_right (right-side limit at the interface) = {data['exact']['T_right']}")
    for edge, spec in data["boundary"].items():
        kind = spec["type"]
        key = DERIVED_KEYS[kind]
        rule = {"dirichlet": "T", "neumann": "k dT/dn (into the body)", "robin": "T + (k/h) dT/dn",
                "radiation": "(T^4 + k dT/dn / (emissivity sigma))^(1/4)"}[kind]
        extra = {"robin": f"h = {spec.get('h')}, ",
                 "radiation": f"emissivity = {spec.get('emissivity')!r}, "}.get(kind, "")
        lines.append(f"boundary.{edge:<6} {kind:<9} {extra}{key} = {rule} = {spec[key]}")
    return "\n".join(lines) + "\n"


def manufactured_toml(path: str | Path) -> str:
    """An equivalent hand-written case file (TOML text) of a ``[manufactured]`` case file: it
    loads with ``load_case_file`` to the same Problem data. Raises ``CaseFileError``."""
    path = Path(path)
    reader, data, made = _read(path, read_case_text(path))
    if made is None:
        raise reader.fail("manufactured", "missing table: the case file has no [manufactured] field")
    _build(reader, data, made)
    data = dict(data)
    data.setdefault("name", Path(str(path)).stem)
    header = [f"# Hand-written equivalent of the manufactured case {_comment(path.name)}, derived by sphfdm:"]
    header += [f"#   {key} = {_comment(text)}" for key, text in made.fields.items()]
    return "\n".join(header) + "\n" + _toml(data)


# --- reading ----------------------------------------------------------------------------------

def read_case_text(path: Path) -> str:
    """The case file's text, read by the one bounded reader (``core.inputs``)."""
    try:
        return read_text_file(path, "case file")
    except InputError as err:
        raise CaseFileError(str(err)) from None


@dataclass
class _Manufactured:
    """What ``[manufactured]`` gave and what was derived from it."""

    fields: dict[str, str]
    derived: Any
    t_start: float
    derived_keys: set[str] = dataclass_field(default_factory=set)


def _read(path: Path | str, text: str) -> tuple[_Reader, dict, _Manufactured | None]:
    """(reader, data, manufactured): the TOML data, with the derived keys filled in when the file
    gives ``[manufactured]``."""
    reader = _Reader(path)
    try:
        data: dict[str, Any] = parse_toml(text, path)
    except InputError as err:
        raise CaseFileError(str(err)) from None
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise reader.fail(unknown[0], "unknown key")
    if "manufactured" not in data:
        return reader, data, None
    data, made = _manufacture(reader, data)
    reader.derived = made.derived_keys
    return reader, data, made


def _geometry(reader: _Reader, data: dict) -> tuple[int, tuple[float, ...], Domain | None, float, float]:
    """(dim, extent, domain, t_start, t_end); domain None for the box (``core.domain_input``). A
    steady case (``steady = true``) has no t_end: t_end is t_start, where its data are sampled."""
    dim, extent_t, domain = read_geometry(reader, data)
    reader.dim = dim
    steady = data.get("steady", False)
    if not isinstance(steady, bool):
        raise reader.fail("steady", f"must be true or false, got {_short(steady)}")
    reader.steady = steady
    t_start = reader.number(data, "t_start", "t_start") if "t_start" in data else 0.0
    if steady:
        if "t_end" in data:
            raise reader.fail("t_end", "a steady case has no t_end (remove it, or set steady = false)")
        if "phase_change" in data:
            raise reader.fail("phase_change", "a moving front has no steady state here (remove steady = true)")
        return dim, extent_t, domain, t_start, t_start
    t_end = reader.number(data, "t_end", "t_end")
    if t_end <= t_start:
        raise reader.fail("t_end", f"must be greater than t_start ({t_start})")
    return dim, extent_t, domain, t_start, t_end


_KINDS = ", ".join(BOUNDARY_KEYS)


def _emissivity(reader: _Reader, spec: dict, where: str) -> float:
    """The emissivity of a radiating wall: a number in (0, 1]."""
    e = reader.number(spec, "emissivity", f"{where}.emissivity", positive=True)
    if e > 1:
        raise reader.fail(f"{where}.emissivity", f"must be in (0, 1] (a grey body), got {_short(spec['emissivity'])}")
    return e


def _edge_spec(reader: _Reader, btable: dict, edge: str) -> tuple[dict, str]:
    where = f"boundary.{edge}"
    spec = btable.get(edge)
    if not isinstance(spec, dict):
        raise reader.fail(where, "missing table" if spec is None else "must be a table")
    kind = spec.get("type")
    if not isinstance(kind, str):
        raise reader.fail(f"{where}.type", f"missing boundary type ({_KINDS})" if kind is None
                          else f"must be a string ({_KINDS}), got {_short(kind)}")
    if kind not in BOUNDARY_KEYS:
        raise reader.fail(f"{where}.type", f"unknown boundary type {_short(kind)} ({_KINDS})")
    return spec, kind


def _expression_of(reader: _Reader, value: Any, where: str):
    """A number or the parsed Expression of a string (for the symbolic derivation)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise reader.fail(where, "missing value" if value is None
                          else f"must be a number or an expression string, got {_short(value)}")
    if isinstance(value, str):
        try:
            expression = parse_expression(value)
        except ExpressionError as err:
            raise reader.fail(where, str(err)) from None
        return reader.coordinates(expression, where)
    number = _as_float(value)
    if number is None:
        raise reader.fail(where, f"non-finite value {_short(value)}")
    return number


def _dense_points(extent: tuple[float, ...], domain: Domain | None, low: float,
                  high: float) -> tuple[np.ndarray, ...]:
    """A dense sample of the part low <= x <= high of the domain (all of a domain that is not the
    box), (x, y) or (x, y, z)."""
    if domain is not None:
        return field_points(extent, domain, MANUFACTURED_SAMPLES)
    xs = np.linspace(low, high, MANUFACTURED_SAMPLES)
    if len(extent) == 1:
        return xs, np.zeros_like(xs)
    others = (np.linspace(0.0, L, MANUFACTURED_SAMPLES) for L in extent[1:])
    return tuple(g.ravel() for g in np.meshgrid(xs, *others))


def _manufacture(reader: _Reader, data: dict) -> tuple[dict, _Manufactured]:
    """The data of an equivalent hand-written case: ``[manufactured]`` replaced by the derived
    ``[initial]``, ``[source]``, ``[exact]`` and edge keys (cached by the input)."""
    from . import manufactured  # sympy is imported only for manufactured cases

    if "phase_change" in data:
        raise reader.fail("phase_change", "a moving front cannot be manufactured: [manufactured] is not "
                                          "supported with [phase_change] (write the case by hand)")
    for key in ("initial", "source", "exact"):
        if key in data:
            raise reader.fail(key, f"conflicts with [manufactured], which derives [{key}] (give one of them)")
    dim, extent, domain, t_start, t_end = _geometry(reader, data)
    material, interface, _ = _materials(reader, data, extent)
    if interface is not None and (material.variable or interface.right.variable):
        raise reader.fail("materials", "a temperature-dependent material is supported with one medium only "
                                       "(no [interface]): give numbers for k and rho_c")
    edges = region(extent, domain).names
    btable = reader.table(data, "boundary", set(edges))
    kinds: dict[str, tuple[str, Any, float]] = {}
    for edge in edges:
        spec, kind = _edge_spec(reader, btable, edge)
        derived_key = DERIVED_KEYS[kind]
        if derived_key in spec:
            raise reader.fail(f"boundary.{edge}.{derived_key}",
                              f"conflicts with [manufactured], which derives the {kind} {derived_key} (give one)")
        h = _expression_of(reader, spec.get("h"), f"boundary.{edge}.h") if kind == "robin" else None
        emissivity = _emissivity(reader, spec, f"boundary.{edge}") if "emissivity" in spec else 0.0
        kinds[edge] = (kind, h, emissivity * SIGMA)  # e sigma, W/(m^2 K^4)
    wanted = ("T_left", "T_right") if interface is not None else ("T",)
    table = data.get("manufactured")
    if not isinstance(table, dict):
        raise reader.fail("manufactured", "must be a table: [manufactured] T = \"...\"")
    for key in sorted(table):
        if key not in wanted:
            reason = ("with materials and an [interface] give T_left (x <= a) and T_right (x > a)"
                      if interface is not None else
                      "T_left and T_right need materials and an [interface]; give T" if key in ("T_left", "T_right")
                      else f"unknown key (allowed: {', '.join(wanted)})")
            raise reader.fail(f"manufactured.{key}", reason)
    for key in wanted:
        if key not in table:
            raise reader.fail(f"manufactured.{key}", "missing field")
    fields = {key: _expression_of(reader, table[key], f"manufactured.{key}") for key in wanted}
    for key, f in fields.items():
        if reader.steady and getattr(f, "depends_on_time", False):
            raise reader.fail(f"manufactured.{key}", "depends on t, but the case is steady (steady = true): "
                                                     "give a T(x, y) with no t")
    texts = {key: (f.text if hasattr(f, "text") else repr(f)) for key, f in fields.items()}
    times = np.linspace(t_start, t_end, 5)
    ranges = {"T": (0.0, extent[0])} if interface is None else {"T_left": (0.0, interface.x),
                                                                "T_right": (interface.x, extent[0])}
    for key, f in fields.items():
        if hasattr(f, "text"):
            points = _dense_points(extent, domain, *ranges[key])
            _check_finite(reader, Field.expression(f.text), f"manufactured.{key}", points, times)
            if material.variable:
                _check_laws(reader, material, Field.expression(f.text), points, times)
    iface = None if interface is None else (interface.x, (interface.right.k, interface.right.rho_c), interface.h_c)
    edge_key = tuple((edge, kind, None if h is None else (h.text if hasattr(h, "text") else h), radiated)
                     for edge, (kind, h, radiated) in kinds.items())
    normals = None if domain is None else tuple((edge, domain.normal_expression(edge)) for edge in edges)
    laws = tuple(value.text if isinstance(value, TemperatureLaw) else value
                 for value in (material.k, material.rho_c))
    try:
        derived = _derived(tuple(sorted(texts.items())), dim, extent, t_start, laws, edge_key, iface, normals)
    except manufactured.ManufactureError as err:
        raise reader.fail(err.key, err.message) from None
    out = {key: value for key, value in data.items() if key != "manufactured"}
    out["boundary"] = {edge: dict(btable[edge]) for edge in edges}
    keys: set[str] = set()
    for edge in edges:
        for key, text in derived.boundaries[edge].items():
            out["boundary"][edge][key] = text
            keys.add(f"boundary.{edge}.{key}")
    if not reader.steady:  # a steady case has no initial field (an [initial] T is only a starting guess)
        out["initial"] = {"T": derived.initial}
        keys.add("initial.T")
    out["source"] = {"q": derived.source}
    out["exact"] = {"T": derived.exact}
    keys |= {"source.q", "exact.T"}
    if derived.exact_right is not None:
        out["exact"]["T_right"] = derived.exact_right
        keys.add("exact.T_right")
    for edge, (kind, h, _) in kinds.items():
        if kind == "robin":
            _check_h_nonzero(reader, Field.coerce(out["boundary"][edge]["h"]), edge, extent, domain,
                             (t_start, t_end))
    return out, _Manufactured(texts, derived, t_start, keys)


def _check_laws(reader: _Reader, material: Material, T: Field, points: tuple[np.ndarray, ...], times) -> None:
    """k(T) and rho_c(T) positive at the manufactured field T (sampled as for finiteness)."""
    for t in times:
        try:
            material.check_positive(T(points[0], points[1], t, *points[2:]), f"(the manufactured T at t = {t:.4g})")
        except ProblemError as err:
            raise reader.fail("material", str(err)) from None


@lru_cache(maxsize=64)
def _derived(texts: tuple, dim: int, extent: tuple, t_start: float, material: tuple, edges: tuple, iface,
             normals: tuple | None = None):
    """``manufactured.derive_bounded`` (the derivation within its time and memory limits) of the
    (hashable) inputs; the user text is parsed again here by the whitelist parser (never given to
    sympy as text). ``material``: (k, rho_c), each a number or the text of a law in T; ``edges``:
    (edge, type, Robin h or None, e sigma of a radiating wall or 0);
    ``normals``: (edge, (nx, ny) texts) of a domain that is not the box."""
    from . import manufactured

    fields = {key: parse_expression(text) if isinstance(text, str) and not _is_number(text) else float(text)
              for key, text in texts}
    material = tuple(parse_expression(v, TEMPERATURE) if isinstance(v, str) else v for v in material)
    edge_map = {edge: (kind, None if h is None else (parse_expression(h) if isinstance(h, str) else h), radiated)
                for edge, kind, h, radiated in edges}
    normal_map = None if normals is None else {edge: tuple(parse_expression(c) for c in n) for edge, n in normals}
    return manufactured.derive_bounded(fields, dim, extent, t_start, material, edge_map, iface, normal_map)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_h_nonzero(reader: _Reader, h: Field, edge: str, extent: tuple[float, ...], domain: Domain | None,
                     times) -> None:
    """A Robin h that vanishes (a zero or a sign change on a dense sample of the edge, or of a 3D
    face: a continuous h of both signs on a connected face vanishes on it, whatever the order of
    the samples) makes T_inf = T + (k/h) dT/dn singular."""
    points = wall_points(extent, domain, edge, H_SAMPLES)
    values = np.asarray(h(points[0], points[1], times[0], *points[2:]), dtype=float)
    bad = np.flatnonzero((values == 0) | ~np.isfinite(values))
    if bad.size == 0 and values.size > 1:
        bad = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))
    if bad.size:
        point = _point(points, int(bad[0]), len(extent) == 2)
        wall = "face" if len(extent) == 3 else "edge"
        raise reader.fail(f"boundary.{edge}.h", f"Robin h vanishes on the {wall} (near {point}): "
                                                f"T_inf = T + (k/h) dT/dn is singular there")


def _build(reader: _Reader, data: dict, made: _Manufactured | None = None) -> Problem:
    """The Problem of (possibly derived) case data; every error names the file and the key."""
    path = reader.path
    dim, extent_t, domain, t_start, t_end = _geometry(reader, data)
    material, interface, phase_change = _materials(reader, data, extent_t)
    edges = region(extent_t, domain).names
    btable = reader.table(data, "boundary", set(edges))
    times = (t_start, t_end)
    steady = reader.steady
    boundaries = {}
    for edge in edges:
        where = f"boundary.{edge}"
        spec, kind = _edge_spec(reader, btable, edge)
        optional = ROBIN_OPTIONAL if kind == "robin" else set()
        extra = sorted(set(spec) - BOUNDARY_KEYS[kind] - optional - {"type"})
        if extra:
            raise reader.fail(f"{where}.{extra[0]}", f"not a key of a {kind} boundary "
                                                      f"(expected {', '.join(sorted(BOUNDARY_KEYS[kind]))})")
        fields = {key: reader.field(spec, key, f"{where}.{key}") for key in sorted(BOUNDARY_KEYS[kind])
                  if key != "emissivity"}
        emissivity = _emissivity(reader, spec, where) if "emissivity" in spec else 0.0
        wall = wall_points(extent_t, domain, edge, SAMPLES)
        for key, f in fields.items():
            _check_finite(reader, f, f"{where}.{key}", wall, times)
        if kind == "robin":
            _check_robin_h(reader, spec, fields["h"], where, wall, times)
        try:
            boundaries[edge] = {"dirichlet": lambda: Dirichlet(fields["value"]),
                                "neumann": lambda: Neumann(fields["flux"]),
                                "robin": lambda: Robin(fields["h"], fields["T_inf"], emissivity),
                                "radiation": lambda: Radiation.of(emissivity, fields["T_inf"])}[kind]()
        except ProblemError as err:
            raise reader.fail(where, str(err)) from None
    inside = field_points(extent_t, domain, SAMPLES)
    initial = None
    if not steady or "initial" in data:
        initial = reader.field(reader.table(data, "initial", {"T"}), "T", "initial.T")
        _check_finite(reader, initial, "initial.T", inside, (t_start,))
    source = None
    if "source" in data:
        source = reader.field(reader.table(data, "source", {"q"}), "q", "source.q")
        _check_finite(reader, source, "source.q", inside, times)
    exact = exact_right = None
    if "exact" in data:
        table = reader.table(data, "exact", {"T", "T_right"})
        exact = reader.field(table, "T", "exact.T")
        _check_finite(reader, exact, "exact.T", inside, times)
        if "T_right" in table:
            if interface is None or interface.h_c is None:
                raise reader.fail("exact.T_right", "only for an interface with contact conductance h_c "
                                                   "(the right-side limit of the temperature jump)")
            right = reader.field(table, "T_right", "exact.T_right")
            _check_finite(reader, right, "exact.T_right", inside, times)
            exact_right = _right_limit(exact, right, interface.x)
    if made is not None and exact is not None:
        exact = GradientField(exact.fn, exact.source, exact.time_dependent,
                              *(Field.expression(g) for g in made.derived.gradient))
    name = data.get("name", Path(str(path)).stem)
    if not isinstance(name, str):
        raise reader.fail("name", f"must be a string, got {_short(name)}")
    origin = Path(str(path)).name
    targets = _targets(reader, data, dim, t_end)
    try:
        return Problem(name=name, extent=extent_t, material=material, boundaries=boundaries,
                       initial=initial, t_end=None if steady else t_end, t_start=t_start, source=source,
                       exact=exact, steady=steady,
                       description=(f"manufactured case from {origin}" if made is not None
                                    else f"user case from {origin}"),
                       interface=interface, phase_change=phase_change, exact_right=exact_right,
                       targets=targets, domain=domain)
    except ProblemError as err:
        raise reader.fail("case", str(err)) from None


@dataclass(frozen=True, eq=False)
class GradientField(Field):
    """The exact field of a manufactured case with its symbolic gradient ``grad(x, y, t)``
    -> (dT/dx, dT/dy), as the analytic solutions of the builtin cases (``references.cases``) have
    (the left-side gradient on an interface column); in 3D ``grad(x, y, t, z=z)`` -> (dT/dx,
    dT/dy, dT/dz) (without z: the first two on the plane z = 0, as an expression takes z = 0)."""

    grad_x: Field | None = None
    grad_y: Field | None = None
    grad_z: Field | None = None

    def grad(self, x, y, t: float, z=None) -> tuple[np.ndarray, ...]:
        if z is None:
            return self.grad_x(x, y, t), self.grad_y(x, y, t)
        return self.grad_x(x, y, t, z), self.grad_y(x, y, t, z), self.grad_z(x, y, t, z)


RIGHT_LIMIT_TOLERANCE = 1e-9  # m: the nodes of the interface column, however x = m dx rounds


@dataclass(frozen=True, eq=False)
class _RightLimit:
    """The exact field with its right-side limit ``right`` on the interface column x = a
    (a module-level class, so that a Problem carrying it pickles)."""

    exact: Field
    right: Field
    a: float

    def __call__(self, x, y, t):
        x = np.asarray(x, dtype=float)
        return np.where(np.abs(x - self.a) <= RIGHT_LIMIT_TOLERANCE, self.right(x, y, t), self.exact(x, y, t))


def _right_limit(exact: Field, right: Field, a: float) -> _RightLimit:
    return _RightLimit(exact, right, a)


# --- writing ----------------------------------------------------------------------------------

def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise CaseFileError(f"cannot write the value {_short(value)} as TOML")


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_string(text: str) -> str:
    r"""``text`` as a TOML basic string in ASCII: printable ASCII kept, ``"``, ``\`` and control
    characters escaped, any other character as ``\uXXXX`` or, beyond U+FFFF, ``\UXXXXXXXX``
    (JSON's surrogate pairs, ``\ud83d\ude00``, are not TOML). A lone surrogate (from a file
    name that is not UTF-8) is no character TOML can hold: a CaseFileError."""
    out = []
    for char in text:
        code = ord(char)
        if char in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[char])
        elif 0x20 <= code < 0x7F:
            out.append(char)
        elif 0xD800 <= code <= 0xDFFF:
            raise CaseFileError(f"cannot write the value {_short(text)} as TOML (it is not valid Unicode)")
        else:
            out.append(f"\\u{code:04X}" if code <= 0xFFFF else f"\\U{code:08X}")
    return '"' + "".join(out) + '"'


def _comment(text: str) -> str:
    """``text`` fit for one TOML comment line: control characters (a newline of a multi-line
    expression) as spaces, and a lone surrogate (a file name that is not UTF-8) as "?"."""
    text = text.encode("utf-8", "replace").decode("utf-8")
    return "".join(" " if ord(char) < 0x20 or ord(char) == 0x7F else char for char in text)


def _toml_key(key: str) -> str:
    return key if key.replace("_", "a").replace("-", "a").isalnum() and key.isascii() else _toml_string(key)


def _toml(data: dict) -> str:
    """TOML text of case data (scalars and lists first, then tables; boundary edges as
    [boundary.EDGE] tables)."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for key, value in data.items():
        if not isinstance(value, dict):
            continue
        nested = {k: v for k, v in value.items() if isinstance(v, dict)}
        plain = {k: v for k, v in value.items() if not isinstance(v, dict)}
        if plain or not nested:
            lines += ["", f"[{_toml_key(key)}]"] + [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in plain.items()]
        for sub, table in nested.items():
            lines += ["", f"[{_toml_key(key)}.{_toml_key(sub)}]"]
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"
