"""A field at fixed points as a few products of a function of space and a function of time.

Why: a particle method's explicit run evaluates its forcing (the source, and the wall data that
its closures turn into the right-hand side) at every step time. For a manufactured source that
was most of the run: ``hole-neumann-2d`` sph at n = 257 spent 9.3 of its 19.3 s of stepping in
``3*y*x**2/10 - 3*y*(t + 1)/5 + 4*exp(-t)*sin(2*x + y)`` at 52 060 particles and 14 878 times, and
``mms-interface-2d`` sph-fdm at n = 129 most of its run. Such a field is

    f(x, t) = sum_k S_k(x) c_k(t) + R(x, t),

with S_k computed once at the points, c_k once per time, and R the terms that do not separate
(evaluated as before, ``problem.FieldAtPoints``). The forcing of a block of step times is then a
few outer products (``SeparatedField.rows``).

Separation (``modes``, on the parsed tree): a subtree without t is a space factor and one of t
alone a time factor; a sum separates term by term, a product factor by factor (the products of
the factors' modes), a quotient by a divisor of one mode, a negation its operand, and
``where(c, a, b)`` with c free of t as ``where(c, S_a, S_b)`` per time factor. Anything else that
mixes x and t (a function of x + t, a power of both) does not separate; at the top level such
terms are the remainder R. Terms with the same time factor (the same tree: ``exp(-t)`` in a dozen
terms of a manufactured source) share one mode, their space factors summed. At most
``MAX_MODES`` modes, else the whole field is the remainder.

Rounding: a mode multiplies its factors in another order than the tree (``3*y*(t + 1)/5`` as
(3 y / 5) (t + 1)) and sums the terms of one time factor before it multiplies, so the values
differ from ``Field.at``'s by rounding (a few ulp of the terms' magnitudes; tested), not to the
bit. ``rows`` computes a time's row the same way whatever the number of times, so a block of step
times and one time at a time agree to the bit.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .expressions import Call, Expression, Negate, Number, Operation, Variable, tree_function
from .problem import Field, FieldAtPoints

MAX_MODES = 8
"""The most time factors a field is separated into (the paper's sources have one to three)."""
TIME = "t"
_ONE = Number(1.0)
_ZERO = Number(0.0)

Modes = dict
"""Time factor (a tree in t alone; None for the constant 1) -> its space factor (a tree without t)."""


def _names(node, memo: dict) -> frozenset:
    """The variables of ``node``'s subtree (memoised by node identity)."""
    key = id(node)
    if key not in memo:
        if isinstance(node, Variable):
            memo[key] = frozenset((node.name,))
        elif isinstance(node, Number):
            memo[key] = frozenset()
        elif isinstance(node, Negate):
            memo[key] = _names(node.operand, memo)
        elif isinstance(node, Operation):
            memo[key] = _names(node.first, memo).union(*(_names(operand, memo) for _, operand in node.rest))
        else:
            memo[key] = frozenset().union(*(_names(arg, memo) for arg in node.args))
    return memo[key]


def _chain(terms: list[tuple[str, object]]):
    """The flat sum of signed terms [(op, node)], op "+" or "-" (a leading "-" as a negation)."""
    (op, first), rest = terms[0], terms[1:]
    return Operation(Negate(first) if op == "-" else first, tuple(rest)) if rest else (
        Negate(first) if op == "-" else first)


def _times(a, b):
    """The product of two time factors (None: 1)."""
    return b if a is None else a if b is None else Operation(a, (("*", b),))


def _product(a: Modes, b: Modes) -> Modes | None:
    """The modes of the product of two separated factors (None past MAX_MODES)."""
    out: dict = {}
    for ka, sa in a.items():
        for kb, sb in b.items():
            key = _times(ka, kb)
            space = sb if sa == _ONE else sa if sb == _ONE else Operation(sa, (("*", sb),))
            out.setdefault(key, []).append(("+", space))
    return {key: _chain(terms) for key, terms in out.items()} if len(out) <= MAX_MODES else None


def _quotient(a: Modes, b: Modes) -> Modes | None:
    """The modes of a / b for a divisor of one mode (None otherwise)."""
    if len(b) != 1:
        return None
    ((kb, sb),) = b.items()
    return {(ka if kb is None else Operation(_ONE if ka is None else ka, (("/", kb),))):
            (sa if sb == _ONE else Operation(sa, (("/", sb),))) for ka, sa in a.items()}


def _sum(terms: list[tuple[str, Modes]]) -> Modes | None:
    """The modes of a signed sum of separated terms, one space sum per time factor."""
    out: dict = {}
    for op, modes in terms:
        for key, space in modes.items():
            out.setdefault(key, []).append((op, space))
    return {key: _chain(parts) for key, parts in out.items()} if len(out) <= MAX_MODES else None


def _separate(node, memo: dict) -> Modes | None:
    """The modes of ``node`` (module doc), or None where it does not separate."""
    names = _names(node, memo)
    if TIME not in names:
        return {None: node}
    if names == {TIME}:
        return {node: _ONE}
    if isinstance(node, Negate):
        inner = _separate(node.operand, memo)
        return None if inner is None else {key: Negate(space) for key, space in inner.items()}
    if isinstance(node, Operation):
        ops = {op for op, _ in node.rest}
        parts = [("+", node.first), *node.rest]
        separated = [(op, _separate(operand, memo)) for op, operand in parts]
        if any(modes is None for _, modes in separated):
            return None
        if ops <= {"+", "-"}:
            return _sum(separated)
        if ops <= {"*", "/"}:
            out = separated[0][1]
            for op, modes in separated[1:]:
                out = (_product if op == "*" else _quotient)(out, modes)
                if out is None:
                    return None
            return out
        return None
    if isinstance(node, Call) and node.name == "where" and TIME not in _names(node.args[0], memo):
        cond, a, b = node.args[0], _separate(node.args[1], memo), _separate(node.args[2], memo)
        if a is None or b is None or len(a.keys() | b.keys()) > MAX_MODES:
            return None
        return {key: Call("where", (cond, a.get(key, _ZERO), b.get(key, _ZERO))) for key in {**a, **b}}
    return None


def modes(tree) -> tuple[Modes, tuple] | None:
    """(the modes of ``tree``, its remainder terms as signed nodes) (module doc): the terms of a
    top-level sum that do not separate are the remainder; None when nothing separates."""
    memo: dict = {}
    terms = [("+", tree.first), *tree.rest] if isinstance(tree, Operation) and {
        op for op, _ in tree.rest} <= {"+", "-"} else [("+", tree)]
    separated, remainder = [], []
    for op, term in terms:
        found = _separate(term, memo)
        (remainder if found is None else separated).append((op, term if found is None else found))
    table = _sum(separated) if separated else None
    if table is None:
        return None
    return table, tuple(remainder)


TimeFactor = Callable[..., np.ndarray]
"""A time factor c_k as a function of ``t=`` (an array of times)."""


def combine(modes: list[tuple[TimeFactor | None, np.ndarray]], times: np.ndarray) -> np.ndarray:
    """sum_k c_k(times) v_k for modes [(c_k or None for 1, v_k)] (at least one, the v_k of one
    length): a new C-ordered array (len(times), len(v)), the modes added in order, so that each
    row's operations are the same whatever the number of times."""
    times = np.asarray(times, dtype=float)
    out = np.empty((len(times), len(modes[0][1])))
    scratch = np.empty_like(out) if len(modes) > 1 else None
    for index, (factor, vector) in enumerate(modes):
        term = out if index == 0 else scratch
        if factor is None:
            term[...] = vector
        else:
            np.multiply(np.broadcast_to(factor(t=times), times.shape)[:, None], vector, out=term)
        if index:
            out += term
    return out


class SeparatedField:
    """A Field at fixed ``points`` (m, d), times per-point ``weight`` (default 1), as modes
    (module doc): ``rows(times)`` is w f at every time, (len(times), m). ``modes`` are the
    separated parts [(c_k or None for 1, w S_k at the points)]; the rest (the remainder terms, or
    the whole field when it is not an expression or does not separate) is ``rest_rows``."""

    def __init__(self, field: Field, points: np.ndarray, weight: np.ndarray | None = None):
        points = np.asarray(points, dtype=float)
        self.time_dependent = field.time_dependent
        self.size = m = len(points)
        self.weight = None if weight is None else np.asarray(weight, dtype=float)
        d = points.shape[1]
        coordinates = {"x": points[:, 0], "y": points[:, 1] if d >= 2 else np.zeros(m),
                       "z": points[:, 2] if d == 3 else 0.0}
        found = modes(field.fn.tree) if isinstance(field.fn, Expression) and field.time_dependent else None
        self.modes: list[tuple[TimeFactor | None, np.ndarray]] = []
        self._rest: Callable[[np.ndarray], np.ndarray] | None = None
        if found is None:
            at = FieldAtPoints(field, points)
            self._rest = lambda times: at.block(times).T
            return
        table, remainder = found
        for key, space in table.items():
            values = np.broadcast_to(tree_function(space)(**coordinates), (m,))
            self.modes.append((None if key is None else tree_function(key), self._weighted(values)))
        if remainder:
            rest = tree_function(_chain(list(remainder)), **{name: np.asarray(v, dtype=float)[None, ...]
                                                              for name, v in coordinates.items()})
            self._rest = lambda times: np.broadcast_to(rest(t=times[:, None]), (len(times), m))

    def _weighted(self, values: np.ndarray) -> np.ndarray:
        """A new C-ordered array of ``values`` times the weight."""
        out = np.empty(np.shape(values))
        if self.weight is None:
            out[...] = values
        else:
            np.multiply(values, self.weight, out=out)
        return out

    @property
    def has_rest(self) -> bool:
        """Whether some of the field is evaluated at points x times (``rest_rows``)."""
        return self._rest is not None

    def rest_rows(self, times: np.ndarray) -> np.ndarray | None:
        """The weighted remainder at every time of ``times``, a new C-ordered array
        (len(times), m); None without one."""
        if self._rest is None:
            return None
        return self._weighted(self._rest(np.asarray(times, dtype=float)))

    def rows(self, times: np.ndarray) -> np.ndarray:
        """w f at every time of ``times``: a new C-ordered array (len(times), m), the modes added
        in order and the remainder last (each row's operations the same whatever the times)."""
        rest = self.rest_rows(times)
        if not self.modes:
            return rest
        out = combine(self.modes, times)
        if rest is not None:
            out += rest
        return out

    def __call__(self, t: float) -> np.ndarray:
        """w f at time t (``rows`` of the one time, to the bit)."""
        return self.rows(np.array([float(t)]))[0]
