"""The schema of a stored record: what every reader of the store may rely on.

A record file counts only after it is validated whole against this one schema; a record that
breaks it is reported once and recomputed by the next study, so that ``results``, ``claims``,
``report`` and ``gate`` never meet a value of the wrong type, sign or shape. The schema is a
pydantic model in strict mode (a bool is no number, a string no number, an int is a float), with
the rules that tie fields together:

* every number that is a size (``dx``, ``dt``, ``wall_s``, the norms, ``reference_error_estimate``)
  is null, nan, +inf or >= 0; counts (``steps``, ``dofs``) are integers >= 0;
* an "ok" run has ``dx = 1/(n - 1)`` (the suite's lattice, ``core.problem.lattice_spacing``);
* ``case_tags`` agree with the case text where it states them (the dimension, the interface and
  its position, a phase change), and ``linf_at`` and the monitor point have one coordinate per
  dimension;
* each published target has its point, time, value and exactly one positive tolerance;
* the options are objects of JSON values, finite, nested at most ``MAX_DEPTH`` deep overall.

Unknown keys are allowed (a record may carry more than its readers use) and are not checked.
"""
from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

MAX_DEPTH = 16
"""The deepest nesting of objects and arrays a record may have (a record is 3 deep)."""

STATUSES = ("ok", "failed", "non-finite")


def _not_negative(value: float) -> float:
    if value < 0:
        raise ValueError("must not be negative")
    return value


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError("must be finite")
    return value


def _positive(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ValueError("must be a finite number > 0")
    return value


def _finite_json(value: dict) -> dict:
    stack = list(value.values())
    while stack:
        item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            raise ValueError(f"option values must be finite, got {item}")
        if isinstance(item, dict):
            stack += item.values()
        elif isinstance(item, list):
            stack += item
    return value


Size = Annotated[float, AfterValidator(_not_negative)]
Finite = Annotated[float, AfterValidator(_finite)]
Tolerance = Annotated[float, AfterValidator(_positive)]
Count = Annotated[int, Field(ge=0, le=2 ** 53)]
Level = Annotated[int, Field(ge=1, le=2 ** 31)]
Options = Annotated[dict[str, Any], AfterValidator(_finite_json)]
Text = str | None


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")


class CaseTags(_Strict):
    dim: Literal[1, 2, 3] | None = None
    conditions: list[str] | None = None
    interface: bool | None = None
    contact: bool | None = None
    phase_change: bool | None = None
    exact: bool | None = None
    interface_x: Finite | None = None
    shape: Literal["disk", "annulus", "box-with-hole", "polygon"] | None = None
    steady: bool | None = None
    nonlinear: list[str] | None = None


class Monitor(_Strict):
    point: list[Finite]
    T: float | None = None


class Target(_Strict):
    x: Finite
    y: Finite | None = None
    t: Finite
    T_target: Finite
    tol: Tolerance | None = None
    rel_tol: Tolerance | None = None
    source: str = ""
    T: float
    error: float
    within: bool

    @model_validator(mode="after")
    def _one_tolerance(self):
        if (self.tol is None) == (self.rel_tol is None):
            raise ValueError("a target needs exactly one tolerance, tol or rel_tol")
        return self


class Record(_Strict):
    key: Annotated[str, Field(pattern=r"^[0-9a-f]{24}$")]
    case: str
    case_text: str
    method: str
    n: Level
    options: Options
    status: Literal[STATUSES]
    timestamp_utc: str
    sphfdm_version: Text
    reason: Text = None
    defects: Text = None
    requested_options: Options | None = None
    resolved_options: Options | None = None
    case_tags: CaseTags | None = None
    dx: Size | None = None
    dt: Size | None = None
    wall_s: Size | None = None
    steps: Count | None = None
    dofs: Count | None = None
    linf: Size | None = None
    l2: Size | None = None
    l2_rel: Size | None = None
    band_linf: Size | None = None
    interface_linf: Size | None = None
    corner_linf: Size | None = None
    edge_linf: Size | None = None
    face_linf: Size | None = None
    interior_linf: Size | None = None
    front_error: Size | None = None
    energy_error: Size | None = None
    linf_at: list[Finite] | None = None
    monitor: Monitor | None = None
    targets: list[Target] | None = None
    reference: Text = None
    reference_n: Level | None = None
    reference_error_estimate: Size | None = None
    git_commit: Text = None
    git_dirty: bool | None = None
    numpy_version: Text = None
    scipy_version: Text = None
    numba_version: Text = None
    scikit_fem_version: Text = None
    fipy_version: Text = None
    python_version: Text = None
    machine_node: Text = None
    machine_arch: Text = None
    machine_processor: Text = None


def legacy_case_tags(case_text: str) -> dict:
    """The case tags a ``Problem.describe()`` text states (the only place that reads one): the
    dimension from ``extent=[..]``, the interface position from ``interface=Interface(x=..``, a
    phase change; the other tags are unknown (None). They stand in for the ``case_tags`` of a
    record written before records carried them, and are checked against those that do."""
    extent = re.search(r"(?:^|;)extent=\[([^\]]*)\]", case_text)
    iface = re.search(r";interface=Interface\(x=([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)[,)]", case_text)
    return {"dim": len(extent.group(1).split(",")) if extent else None, "conditions": None,
            "interface": iface is not None, "contact": None, "phase_change": ";phase_change=" in case_text,
            "exact": None, "interface_x": float(iface.group(1)) if iface else None}


def depth(obj) -> int:
    """The nesting depth of a JSON value (a scalar is 0), without recursion."""
    deepest, stack = 0, [(obj, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            depth += 1
            deepest = max(deepest, depth)
            if depth > MAX_DEPTH:
                break
            stack += [(v, depth) for v in (item.values() if isinstance(item, dict) else item)]
    return deepest


def _brief(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _consistency(model: Record) -> str | None:
    """What ties fields together (module doc), as "field: problem", or None."""
    stated = legacy_case_tags(model.case_text)
    tags = model.case_tags
    if tags is not None and stated["dim"] is not None:
        for name in ("dim", "interface", "phase_change", "interface_x"):
            if getattr(tags, name) is not None and getattr(tags, name) != stated[name]:
                return f"case_tags.{name}: {_brief(getattr(tags, name))} but the case text says {_brief(stated[name])}"
    dim = tags.dim if tags is not None and tags.dim is not None else stated["dim"]
    if dim is not None:
        for name, point in (("linf_at", model.linf_at), ("monitor.point", model.monitor and model.monitor.point)):
            if point is not None and len(point) != dim:
                return f"{name}: {len(point)} coordinate(s) in a {dim}D case"
        for i, target in enumerate(model.targets or ()):
            if (target.y is not None) != (dim == 2):
                return f"targets.{i}.y: {'missing' if dim == 2 else 'given'} in a {dim}D case"
    if model.status == "ok" and model.dx is not None \
            and (model.n < 2 or not math.isclose(model.dx, 1.0 / (model.n - 1), rel_tol=1e-9)):
        return f"dx: {model.dx!r} is not 1/(n - 1) for n = {model.n}"
    return None


def record_problem(record: dict) -> str | None:
    """Why a decoded record breaks the schema, as one "field: problem" line, or None if it holds."""
    if depth(record) > MAX_DEPTH:
        return f"nested more than {MAX_DEPTH} levels deep"
    try:
        model = Record.model_validate(record)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        where = ".".join(str(p) for p in first["loc"]) or "record"
        return f"{where}: {first['msg'].removeprefix('Value error, ')}, got {_brief(first.get('input'))}"
    return _consistency(model)
