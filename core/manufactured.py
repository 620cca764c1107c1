"""The method of manufactured solutions: case data derived symbolically from a chosen field T.

A case file may give ``[manufactured] T = "..."`` (or ``T_left``/``T_right`` with an interface)
instead of ``[initial]``, ``[source]``, ``[exact]`` and the boundary data; ``solver.case_file``
reads the file and calls :func:`derive` here, which returns the derived data as expression text.
With the sign conventions of ``solver.problem`` (n the outward normal):

* initial field  T(x, y, t_start); exact solution T(x, y, t) (x, y, z in 3D throughout);
* source         q = rho_c dT/dt - k lap(T)          (per material);
* Dirichlet      value = T;
* Neumann        flux  = k dT/dn                     (the heat flux into the body);
* Robin          T_inf = T + (k/h) dT/dn             (from -k dT/dn = h (T - T_inf));
* radiation      T_inf = (T^4 + k dT/dn / (e sigma))^(1/4)   (from -k dT/dn = e sigma (T^4 - T_inf^4)).

A material law k(T) or rho_c(T) (``core.problem.TemperatureLaw``, one medium only) is taken at
the field: the manufactured T is substituted for T in the law, so q = rho_c(T) dT/dt -
div(k(T) grad T) and the walls use k(T) at the wall (a constant k keeps q = rho_c dT/dt - k
lap(T), the arithmetic of the linear cases). A Robin wall with an emissivity is refused: its
T_inf is the positive root of h T_inf + e sigma T_inf^4 = h T + e sigma T^4 + k dT/dn, a
quartic whose closed form (Ferrari's) cancels badly where convection dominates, so it is not
derived (``references.cases.nonlinear.CombinedAmbient`` solves it per point by Newton's method).

On the box, the edge data are T and dT/dn restricted to the edge line (x = 0, x = Lx, ...; in 3D
the face planes, front z = 0 and back z = Lz with the normals -z and +z). On
any other domain (``Domain.fits_lattice`` false) they stay fields of (x, y, t), which the methods
evaluate at the wall's points, and dT/dn = n . grad T with the wall's outward normal: radial on an
arc, the edge normal on a polygon edge (``normals``, from ``Domain.normal_expression``).

Interface x = a (``T_left`` for x <= a, ``T_right`` for x > a): the conditions are checked
symbolically at x = a for all y, t (perfect contact: T_left = T_right and k1 dT_left/dx =
k2 dT_right/dx; contact conductance h_c: -k1 dT_left/dx = h_c (T_left - T_right) and k1 dT_left/dx =
k2 dT_right/dx); a residual that does not simplify to 0 is refused with the residual. The interface
column belongs to the left material (``solver.interface.node_materials``): the source, the exact
solution and the bottom/top edge data take the left expression for x <= a + 1e-12 (the 1e-12 m
keeps a lattice node that rounds a hair above a on the left, as node_materials does).

Safety: user text is never given to sympy as text. It is parsed by the whitelist parser of
``solver.expressions``; its tree is converted node by node to sympy (:func:`to_sympy`), and every
derived sympy expression is printed back (:func:`to_text`) using only the whitelisted grammar, so
that ``Field.expression`` re-parses it and one evaluator serves every case. Derivatives of
``abs``, ``min``, ``max``, ``where`` and comparisons are kept where sympy gives a piecewise result
(printed as comparisons and ``where``); a Dirac delta (the second derivative of a kink) or any
function outside the whitelist is refused with a one-line reason.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import sympy as sp

from .bounded import LimitExceeded, run_bounded
from .expressions import Call, Expression, Negate, Number, Operation, Variable

X, Y, Z, TT = sp.symbols("x y z t", real=True)
TEMP = sp.Symbol("T", real=True)
"""The temperature of a material law k(T) (K)."""
SYMBOLS = {"x": X, "y": Y, "z": Z, "t": TT, "T": TEMP}
AXES = (X, Y, Z)
LIMITS = {"time": ("SPHFDM_MANUFACTURE_TIMEOUT", 30.0, "seconds"),
          "memory": ("SPHFDM_MANUFACTURE_MEMORY", 1024.0, "MiB")}
"""The bounds of one derivation (``derive_bounded``): limit -> (environment variable, default, unit)."""
INTERFACE_TOLERANCE = "1e-12"  # m: the interface column stays on the left (see the module doc)
EDGE_AXIS = {"left": (0, -1), "right": (0, 1), "bottom": (1, -1), "top": (1, 1), "front": (2, -1), "back": (2, 1)}
"""An edge or face of the box: (axis, sign of its outward normal along the axis); the opposite of
``core.lattice.INWARD`` (tested), written out so that this module imports no other of the core:
``core.problem`` imports it for the slope of a material law."""


class ManufactureError(ValueError):
    """A manufactured field that cannot be used; ``key`` names the case-file key."""

    MAX_MESSAGE = 400  # characters: sympy's messages may print whole expressions

    def __init__(self, key: str, message: str):
        message = " ".join(str(message).split())  # one line: sympy's messages span several
        if len(message) > self.MAX_MESSAGE:
            message = message[:self.MAX_MESSAGE - 3] + "..."
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message

    def __reduce__(self):  # pickles (it comes back from the bounded child process)
        return type(self), (self.key, self.message)


class _Unprintable(ValueError):
    """A sympy result outside the whitelisted grammar (one-line reason)."""


# --- user tree -> sympy ----------------------------------------------------------------------

def number(value: float, name: str | None = None) -> sp.Expr:
    """A float from the user's text (or TOML) as an exact sympy number: its shortest decimal
    repr as a Rational (so 0.1 is 1/10 and interface residuals cancel exactly); pi and e symbolic."""
    if name == "pi":
        return sp.pi
    if name == "e":
        return sp.E
    return sp.Rational(repr(float(value)))


def _truth(value: sp.Expr):
    """A 0/1-valued expression as a sympy condition (for ``where``)."""
    if isinstance(value, sp.Piecewise) and len(value.args) == 2 and value.args[1].cond == sp.true \
            and value.args[0].expr == 1 and value.args[1].expr == 0:
        return value.args[0].cond
    return sp.Ne(value, 0)


_ONE = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
        "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh, "erf": sp.erf, "erfc": sp.erfc, "abs": sp.Abs}
_BESSEL = {"j0": (sp.besselj, 0), "j1": (sp.besselj, 1), "y0": (sp.bessely, 0), "y1": (sp.bessely, 1)}
_RELATION = {"<": sp.StrictLessThan, "<=": sp.LessThan, ">": sp.StrictGreaterThan, ">=": sp.GreaterThan}


def to_sympy(expression: Expression | float | int) -> sp.Expr:
    """The parsed whitelist tree of ``expression`` (or a plain number) as a sympy expression."""
    if not isinstance(expression, Expression):
        return number(expression)
    return _node(expression.tree)


def _node(node) -> sp.Expr:
    if isinstance(node, Number):
        return number(node.value, node.name)
    if isinstance(node, Variable):
        return SYMBOLS[node.name]
    if isinstance(node, Negate):
        return -_node(node.operand)
    if isinstance(node, Operation):
        value = _node(node.first)
        rest = [(op, _node(operand)) for op, operand in node.rest]
        ops = {op for op, _ in rest}
        # a chain of sums or of products is one n-ary Add or Mul (sympy's canonical form either
        # way): adding the terms one at a time re-sorts the sum at each step, quadratic in its length
        if ops <= {"+", "-"}:
            return sp.Add(value, *(other if op == "+" else -other for op, other in rest))
        if ops <= {"*", "/"}:
            return sp.Mul(value, *(other if op == "*" else 1 / other for op, other in rest))
        for op, other in rest:
            if op == "**":
                value = value ** other
            else:
                value = sp.Piecewise((1, _RELATION[op](value, other)), (0, True))
        return value
    if isinstance(node, Call):
        args = [_node(a) for a in node.args]
        if node.name in _ONE:
            return _ONE[node.name](args[0])
        if node.name in _BESSEL:
            kind, order = _BESSEL[node.name]
            return kind(order, args[0])
        if node.name == "atan2":
            return sp.atan2(args[0], args[1])
        if node.name == "hypot":
            return sp.sqrt(args[0] ** 2 + args[1] ** 2)
        if node.name == "min":
            return sp.Min(*args)
        if node.name == "max":
            return sp.Max(*args)
        if node.name == "where":
            return sp.Piecewise((args[1], _truth(args[0])), (args[2], True))
    raise _Unprintable(f"unsupported expression node {type(node).__name__}")


# --- sympy -> whitelisted text ---------------------------------------------------------------

_ADD, _MUL, _NEG, _POW, _ATOM = 1, 2, 3, 4, 5
_FUNCTION_TEXT = {sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.exp: "exp", sp.log: "log",
                  sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh", sp.erf: "erf", sp.erfc: "erfc",
                  sp.Abs: "abs"}
_RECIPROCAL = {sp.cot: "tan", sp.sec: "cos", sp.csc: "sin", sp.coth: "tanh", sp.sech: "cosh", sp.csch: "sinh"}
_REL_TEXT = {sp.StrictLessThan: "<", sp.LessThan: "<=", sp.StrictGreaterThan: ">", sp.GreaterThan: ">="}


def law_slope(law: Expression) -> str:
    """d/dT of a material law in T (``core.problem.TemperatureLaw``) as text of the whitelist
    grammar, e.g. the slope dk/dT in W/(m K^2) that Newton's method needs."""
    return to_text(sp.diff(to_sympy(law), TEMP))


def to_text(expr: sp.Expr) -> str:
    """``expr`` as text of the whitelist grammar (raises ``_Unprintable`` with a reason)."""
    return _text(expr)[0]


def _wrap(item: tuple[str, int], level: int) -> str:
    text, prec = item
    return f"({text})" if prec < level else text


def _float_text(value: float) -> str:
    if value != value or value in (float("inf"), float("-inf")):
        raise _Unprintable("the field is not finite (sympy gives an infinite or undefined value)")
    return repr(value)


def _number_text(expr: sp.Expr) -> tuple[str, int]:
    if expr.is_Integer:
        value = int(expr)
        return (str(value), _ATOM) if value >= 0 else (f"-{-value}", _NEG)
    if expr.is_Rational:
        p, q = int(expr.p), int(expr.q)
        if q <= 10 ** 6 and abs(p) <= 10 ** 12:
            return (f"{p}/{q}", _MUL) if p >= 0 else (f"-{-p}/{q}", _NEG)
        text = _float_text(float(expr))
        return (text, _ATOM) if not text.startswith("-") else (text, _NEG)
    text = _float_text(float(expr))
    return (text, _ATOM) if not text.startswith("-") else (text, _NEG)


def _condition(cond) -> str:
    """A sympy condition as a 0/1-valued expression text."""
    if cond == sp.true:
        return "1"
    if cond == sp.false:
        return "0"
    if type(cond) in _REL_TEXT:
        return f"({_text(cond.lhs)[0]} {_REL_TEXT[type(cond)]} {_text(cond.rhs)[0]})"
    if isinstance(cond, sp.Eq):
        a, b = _text(cond.lhs)[0], _text(cond.rhs)[0]
        return f"(({a} <= {b})*({a} >= {b}))"
    if isinstance(cond, sp.Ne):
        a, b = _text(cond.lhs)[0], _text(cond.rhs)[0]
        return f"(1 - ({a} <= {b})*({a} >= {b}))"
    if isinstance(cond, sp.And):
        return "(" + "*".join(_condition(c) for c in cond.args) + ")"
    if isinstance(cond, sp.Or):
        return "max(" + ", ".join(_condition(c) for c in cond.args) + ")"
    if isinstance(cond, sp.Not):
        return f"(1 - {_condition(cond.args[0])})"
    raise _Unprintable(f"condition {cond} is not expressible with the whitelisted comparisons")


def _text(expr) -> tuple[str, int]:
    """(text, precedence) of a sympy expression."""
    if expr in (sp.zoo, sp.oo, -sp.oo, sp.nan) or expr.has(sp.zoo, sp.oo, sp.nan):
        raise _Unprintable("the field is not finite (sympy gives an infinite or undefined value)")
    if expr is sp.pi:
        return "pi", _ATOM
    if expr is sp.E:
        return "e", _ATOM
    if expr.is_Number:
        return _number_text(expr)
    if expr.is_Symbol:
        if expr not in SYMBOLS.values():
            raise _Unprintable(f"unknown symbol {expr}")
        return str(expr), _ATOM
    if expr.is_Add:
        terms = list(expr.as_ordered_terms())
        parts = []
        for i, term in enumerate(terms):
            if i and term.could_extract_minus_sign():
                parts.append(" - " + _wrap(_text(-term), _MUL))
            else:
                parts.append((" + " if i else "") + _wrap(_text(term), _ADD if not i else _MUL))
        return "".join(parts), _ADD
    if expr.is_Mul:
        coeff, rest = expr.as_coeff_Mul()
        if coeff.is_negative:
            return "-" + _wrap(_text(-expr), _MUL), _NEG
        num, den = [], []
        for factor in sp.Mul.make_args(expr):
            if factor.is_Pow and factor.exp.is_Rational and factor.exp.is_negative:
                den.append(sp.Pow(factor.base, -factor.exp))
            elif factor.is_Rational and not factor.is_Integer and factor.q <= 10 ** 6:
                if factor.p != 1:
                    num.append(sp.Integer(factor.p))
                den.append(sp.Integer(factor.q))
            else:
                num.append(factor)
        top = "*".join(_wrap(_text(f), _MUL) for f in num) if num else "1"
        if not den:
            return top, _MUL
        bottom = [_wrap(_text(f), _POW) for f in den]
        return top + "/" + ("/".join(bottom)), _MUL
    if expr.is_Pow:
        base, exponent = expr.base, expr.exp
        if exponent == sp.Rational(1, 2):
            return f"sqrt({_text(base)[0]})", _ATOM
        if exponent.is_Rational and exponent.is_negative:
            return "1/" + _wrap(_text(sp.Pow(base, -exponent)), _POW), _MUL
        if base is sp.E:
            return f"exp({_text(exponent)[0]})", _ATOM
        return _wrap(_text(base), _ATOM) + "**" + _wrap(_text(exponent), _ATOM), _POW
    if isinstance(expr, sp.Piecewise):
        pieces = list(expr.args)
        if pieces[-1].cond != sp.true:
            raise _Unprintable(f"piecewise result {expr} is undefined outside its conditions")
        text = _text(pieces[-1].expr)[0]
        for piece in reversed(pieces[:-1]):
            text = f"where({_condition(piece.cond)}, {_text(piece.expr)[0]}, {text})"
        return text, _ATOM
    if isinstance(expr, (sp.Min, sp.Max)):
        name = "min" if isinstance(expr, sp.Min) else "max"
        return f"{name}({', '.join(_text(a)[0] for a in expr.args)})", _ATOM
    if isinstance(expr, sp.sign):
        u = _text(expr.args[0])[0]
        return f"(({u} > 0) - ({u} < 0))", _ATOM
    if isinstance(expr, sp.Heaviside):
        u = _text(expr.args[0])[0]
        half = _text(expr.args[1] if len(expr.args) > 1 else sp.Rational(1, 2))[0]
        return f"where({u} > 0, 1, where({u} < 0, 0, {half}))", _ATOM
    if isinstance(expr, sp.DiracDelta):
        raise _Unprintable(f"its derivative has a Dirac delta at {sp.sstr(expr.args[0])} = 0 (a kink or a "
                           "jump where a derivative is needed; use a smooth field)")
    if isinstance(expr, (sp.besselj, sp.bessely)):
        return _bessel_text(expr)
    if isinstance(expr, sp.atan2):
        return f"atan2({_text(expr.args[0])[0]}, {_text(expr.args[1])[0]})", _ATOM
    for kind, name in _FUNCTION_TEXT.items():
        if isinstance(expr, kind):
            return f"{name}({_text(expr.args[0])[0]})", _ATOM
    for kind, name in _RECIPROCAL.items():
        if isinstance(expr, kind):
            return f"1/{name}({_text(expr.args[0])[0]})", _MUL
    if isinstance(expr, sp.Derivative):
        raise _Unprintable(f"sympy cannot differentiate {sp.sstr(expr.expr)}")
    name = getattr(getattr(expr, "func", None), "__name__", type(expr).__name__)
    raise _Unprintable(f"the derived expression needs the function {name!r}, which is not in the whitelist")


def _bessel_text(expr) -> tuple[str, int]:
    """J_n or Y_n as text: orders 0 and 1 are the whitelisted j0 j1 y0 y1; other integer orders
    (the derivatives of j1 and y1 give J_2, Y_2, ...) are reduced to them by the recurrence
    Z_{n+1}(u) = (2n/u) Z_n(u) - Z_{n-1}(u) (sympy's ``expand_func``)."""
    order, argument = expr.args
    prefix = "j" if isinstance(expr, sp.besselj) else "y"
    if order in (0, 1):
        return f"{prefix}{int(order)}({_text(argument)[0]})", _ATOM
    if order.is_Integer:
        return _text(sp.expand_func(expr))
    raise _Unprintable(f"the Bessel function of order {order} is not in the whitelist (orders 0 and 1)")


# --- the derivation --------------------------------------------------------------------------

@dataclass(frozen=True)
class Side:
    """One material region: its field and material (sympy numbers)."""

    T: sp.Expr
    k: sp.Expr
    rho_c: sp.Expr


@dataclass
class Derived:
    """The derived case data as whitelisted expression text.

    ``boundaries`` maps an edge to its derived keys (``value``, ``flux`` or ``T_inf``);
    ``exact_right`` is the right-side field at an interface with contact (else None);
    ``checks`` are the interface conditions checked, as (condition, residual text) pairs;
    ``gradient`` is (dT/dx, dT/dy) of the exact field ("0" for dT/dy in 1D), and (dT/dx, dT/dy,
    dT/dz) in 3D.
    """

    initial: str
    source: str
    exact: str
    boundaries: dict[str, dict[str, str]]
    exact_right: str | None = None
    checks: list[tuple[str, str]] = field(default_factory=list)
    gradient: tuple[str, ...] = ("0", "0")


def _laplacian(T: sp.Expr, dim: int, key: str) -> sp.Expr:
    if dim == 3:
        return sp.Add(*(_differentiate(T, v, key, 2) for v in AXES))
    return _differentiate(T, X, key, 2) + (_differentiate(T, Y, key, 2) if dim == 2 else 0)


def _printed(expr: sp.Expr, key: str) -> str:
    try:
        return to_text(expr)
    except _Unprintable as err:
        raise ManufactureError(key, f"cannot derive it: {err}") from None


def _differentiate(expr: sp.Expr, symbol, key: str, order: int = 1) -> sp.Expr:
    """d^order expr / d symbol^order, with abs/min/max kept symbolic (their derivatives are sign
    and Heaviside, printed as comparisons)."""
    try:
        result = sp.diff(expr, symbol, order)
        return _drop_null_deltas(result) if result.has(sp.DiracDelta) else result
    except ManufactureError:
        raise
    except Exception as err:  # sympy raises many kinds; one line naming the key
        raise ManufactureError(key, f"cannot differentiate: {type(err).__name__}: {err}") from None


def _drop_null_deltas(expr: sp.Expr) -> sp.Expr:
    """``expr`` without the Dirac deltas whose coefficient vanishes where the delta sits (e.g.
    the second derivative of abs(u)**3 gives u**2 DiracDelta(u) = 0); others are kept (and then
    refused when printed)."""
    expr = sp.expand(expr)
    for delta in sorted(expr.atoms(sp.DiracDelta), key=sp.default_sort_key):
        if len(delta.args) > 1:
            continue
        u = delta.args[0]
        coefficient = expr.coeff(delta)
        if coefficient.has(sp.DiracDelta):
            continue
        symbol = sorted(u.free_symbols, key=sp.default_sort_key)[0] if u.free_symbols else None
        try:
            roots = sp.solve(u, symbol) if symbol is not None else []
        except NotImplementedError:  # e.g. x - Min(1/2, t): sympy has no solver; the delta is kept
            roots = []
        if roots and all(sp.simplify(coefficient.subs(symbol, r)) == 0 for r in roots):
            expr = expr.subs(delta, 0)
    return expr


def _split(left: str, right: str, a: sp.Expr, tolerance: bool = True) -> str:
    """where(x <= a (+ tolerance), left, right) as text."""
    if left == right:
        return left
    cut = _text(a)[0] + (f" + {INTERFACE_TOLERANCE}" if tolerance else "")
    return f"where(x <= {cut}, {left}, {right})"


def _residual(expr: sp.Expr) -> sp.Expr:
    """``expr`` simplified (0 when the condition holds identically)."""
    expr = sp.expand(expr)
    if expr == 0:
        return expr
    return sp.simplify(expr)


@dataclass(frozen=True)
class _BoxWall:
    """An edge of the box: the field restricted to the line var = at, the normal derivative
    sign * d/dvar there (n = -e or +e of the axis)."""

    var: sp.Symbol
    at: sp.Expr
    sign: int

    @classmethod
    def of(cls, edge: str, lengths: list) -> "_BoxWall":
        axis, sign = EDGE_AXIS[edge]
        return cls(AXES[axis], sp.Integer(0) if sign < 0 else lengths[axis], sign)

    def restrict(self, expr: sp.Expr) -> sp.Expr:
        return expr.subs(self.var, self.at)

    def normal_derivative(self, T: sp.Expr, where: str) -> sp.Expr:
        return (self.sign * _differentiate(T, self.var, where)).subs(self.var, self.at)


@dataclass(frozen=True)
class _NormalWall:
    """A wall of any other domain (an arc, a polygon edge, a box edge of a box with a hole): the
    data stay fields of (x, y, t), evaluated by the methods at the wall's points, and the normal
    derivative is n . grad T with the outward normal (nx, ny) of ``Domain.normal_expression``
    (radial on an arc)."""

    normal: tuple[sp.Expr, sp.Expr]

    @classmethod
    def of(cls, normal: tuple[Expression | float, Expression | float]) -> "_NormalWall":
        return cls((to_sympy(normal[0]), to_sympy(normal[1])))

    def restrict(self, expr: sp.Expr) -> sp.Expr:
        return expr

    def normal_derivative(self, T: sp.Expr, where: str) -> sp.Expr:
        nx, ny = self.normal
        return nx * _differentiate(T, X, where) + ny * _differentiate(T, Y, where)


def _law(value: Expression | float, T: sp.Expr) -> sp.Expr:
    """A material property at the manufactured field: a number, or a law in T (``Expression``
    in the one variable T, K) with the field ``T`` substituted."""
    return to_sympy(value).subs(TEMP, T) if isinstance(value, Expression) else number(value)


def _conduction(side: Side, dim: int, key: str) -> sp.Expr:
    """div(k grad T) of a side: k lap(T) for a constant k (the arithmetic of linear cases, kept
    as it was), sum_i d/dx_i (k(T) dT/dx_i) for a k that depends on T."""
    if not side.k.free_symbols:
        return side.k * _laplacian(side.T, dim, key)
    return sp.Add(*(_differentiate(side.k * _differentiate(side.T, v, key), v, key) for v in AXES[:dim]))


def derive(T: Mapping[str, Expression], dim: int, extent: tuple[float, ...], t_start: float,
           material: tuple[Expression | float, Expression | float],
           edges: Mapping[str, tuple[str, Expression | float | None, float]],
           interface: tuple[float, tuple[float, float], float | None] | None = None,
           normals: Mapping[str, tuple[Expression | float, Expression | float]] | None = None) -> Derived:
    """The case data of a manufactured field.

    ``T``: ``{"T": expr}``, or with an interface ``{"T_left": expr, "T_right": expr}``;
    ``dim`` 1, 2 or 3 (z only in 3D); ``material`` (k, rho_c) of the single or the left medium,
    each a number or a law in T (an ``Expression`` in T, one medium only: the field is
    substituted for T); ``edges`` maps each edge (each face of a 3D box) to (type, h,
    radiated) with h the Robin film coefficient (None for other types) and ``radiated`` = e sigma
    (W/(m^2 K^4)) of a radiation wall (0 for other types; a Robin wall that radiates is refused:
    its T_inf is the root of a quartic); ``interface`` is
    (a, (k2, rho_c2), h_c or None); ``normals`` (None on the box, whose edges are the lines of
    ``EDGE_AXIS``) maps each boundary segment of another domain to its outward normal (nx, ny)
    as expressions (``Domain.normal_expression``). Raises ``ManufactureError`` naming the key.
    """
    keys = ("T_left", "T_right") if interface is not None else ("T",)
    fields = {key: to_sympy(T[key]) for key in keys}
    for key, expr in fields.items():
        if dim == 1 and expr.has(Y):
            raise ManufactureError(f"manufactured.{key}", "a 1D field must not depend on y")
        if dim < 3 and expr.has(Z):
            raise ManufactureError(f"manufactured.{key}", f"unknown name 'z' in a {dim}D case (z is the third "
                                                          "coordinate of a dim = 3 case)")
    k1, rc1 = (_law(v, fields[keys[0]]) for v in material)
    sides = {"left": Side(fields[keys[0]], k1, rc1)}
    if interface is not None:
        a_value, (k2, rc2), h_c = interface
        a = number(a_value)
        sides["right"] = Side(fields["T_right"], number(k2), number(rc2))
    else:
        a, h_c = None, None
        sides["right"] = sides["left"]
    L, R = sides["left"], sides["right"]
    checks: list[tuple[str, str]] = []
    if interface is not None:
        dL = _differentiate(L.T, X, "manufactured.T_left").subs(X, a)
        dR = _differentiate(R.T, X, "manufactured.T_right").subs(X, a)
        TL, TR = L.T.subs(X, a), R.T.subs(X, a)
        if h_c is None:
            conditions = [("T_left = T_right at x = a", TL - TR)]
        else:
            conditions = [("-k1 dT_left/dx = h_c (T_left - T_right) at x = a", -L.k * dL - number(h_c) * (TL - TR))]
        conditions.append(("k1 dT_left/dx = k2 dT_right/dx at x = a", L.k * dL - R.k * dR))
        for what, residual in conditions:
            value = _residual(residual)
            text = sp.sstr(value)
            if value != 0:
                raise ManufactureError("manufactured", f"interface condition {what} (a = {a_value!r}) fails: "
                                                       f"residual {text} (must simplify to 0 for all y, t)")
            checks.append((what, text))

    def source(side: Side, where: str) -> str:
        q = side.rho_c * _differentiate(side.T, TT, where) - _conduction(side, dim, where)
        return _printed(q, where)

    def both(make, where_left: str, where_right: str, tolerance: bool = True) -> str:
        left = make(L, where_left)
        return left if interface is None else _split(left, make(R, where_right), a, tolerance)

    lk, rk = keys[0], keys[-1]
    derived_source = both(source, f"manufactured.{lk} (source)", f"manufactured.{rk} (source)")
    exact = both(lambda s, w: _printed(s.T, w), f"manufactured.{lk}", f"manufactured.{rk}")
    initial = both(lambda s, w: _printed(s.T.subs(TT, number(t_start)), w),
                   f"manufactured.{lk} (initial)", f"manufactured.{rk} (initial)")
    gradient = tuple(both(lambda s, w, v=v: _printed(_differentiate(s.T, v, w), w),
                          f"manufactured.{lk} (gradient)", f"manufactured.{rk} (gradient)")
                     if dim >= 2 or v is X else "0" for v in AXES[:max(dim, 2)])
    exact_right = None
    if interface is not None and h_c is not None:
        exact_right = _printed(R.T, f"manufactured.{rk}")
    lengths = [number(v) for v in extent]
    boundaries: dict[str, dict[str, str]] = {}
    for edge, (kind, h, radiated) in edges.items():
        wall = _BoxWall.of(edge, lengths) if normals is None else _NormalWall.of(normals[edge])

        def edge_data(side: Side, where: str, kind=kind, h=h, radiated=radiated, wall=wall) -> str:
            T_edge = wall.restrict(side.T)
            if kind == "dirichlet":
                return _printed(T_edge, where)
            dTdn = wall.normal_derivative(side.T, where)
            k_edge = wall.restrict(side.k)
            if kind == "neumann":
                return _printed(k_edge * dTdn, where)
            if kind == "radiation":  # -k dT/dn = e sigma (T^4 - T_inf^4): T_inf^4 = T^4 + k dT/dn / (e sigma)
                return _printed(sp.Pow(T_edge ** 4 + k_edge * dTdn / number(radiated), sp.Rational(1, 4)), where)
            if radiated:
                raise ManufactureError(f"boundary.{edge}.emissivity", "a manufactured Robin wall that radiates is "
                                       "not derived: its T_inf is the root of the quartic h T_inf + e sigma "
                                       "T_inf^4 = h T + e sigma T^4 + k dT/dn (use type = \"radiation\", whose "
                                       "T_inf is closed-form, or drop the emissivity)")
            h_sym = wall.restrict(to_sympy(h))
            if _residual(h_sym) == 0:
                raise ManufactureError(f"boundary.{edge}.h", "Robin h is zero: T_inf = T + (k/h) dT/dn is "
                                                             "singular (use a Neumann edge)")
            return _printed(T_edge + k_edge * dTdn / h_sym, where)

        key = {"dirichlet": "value", "neumann": "flux", "robin": "T_inf", "radiation": "T_inf"}[kind]
        where = f"boundary.{edge}.{key}"
        if interface is None or edge == "left":
            text = edge_data(L, where)
        elif edge == "right":
            text = edge_data(R, where)
        else:
            text = _split(edge_data(L, where), edge_data(R, where), a)
        boundaries[edge] = {key: text}
    return Derived(initial=initial, source=derived_source, exact=exact, boundaries=boundaries,
                   exact_right=exact_right, checks=checks, gradient=gradient)


def _limit(which: str) -> float:
    """The value of one of ``LIMITS``: its environment variable (a positive number) or its default."""
    env, default, unit = LIMITS[which]
    text = os.environ.get(env)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ManufactureError("manufactured", f"{env} must be a positive number of {unit}, got {text!r}")
    return value


def derive_bounded(*args) -> Derived:
    """``derive(*args)`` within a time and a memory limit (``LIMITS``), in a forked child process
    (``core.bounded``): sympy's cost is not bounded by its input's size (docs/manufactured.md).
    Running out of a limit is a ``ManufactureError`` naming the limit and how to raise it."""
    seconds, megabytes = _limit("time"), _limit("memory")
    try:
        return run_bounded(derive, *args, seconds=seconds, megabytes=megabytes)
    except ManufactureError:
        raise
    except LimitExceeded as err:
        if err.limit not in LIMITS:
            raise ManufactureError("manufactured", f"the symbolic derivation {err}") from None
        env, default, unit = LIMITS[err.limit]
        raise ManufactureError("manufactured", f"the symbolic derivation {err}: the {err.limit} limit of a "
                                               f"derivation (raise it with {env}=N, in {unit}; default "
                                               f"{default:g}), or simplify the field") from None
    except Exception as err:  # noqa: BLE001 - sympy raises many kinds; one line
        raise ManufactureError("manufactured", f"cannot derive it: {type(err).__name__}: {err}") from None
