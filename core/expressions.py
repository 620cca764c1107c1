"""Safe parser and vectorised evaluator for user-written expressions.

Case files give temperatures and boundary values as text such as
``"0.3 + cos(1.1*x)"`` or ``"where(x < 0.5, 1, 0) * exp(-t)"``.  The text is
tokenised and parsed by a small recursive-descent parser into a tree, which is
turned once into nested closures that call numpy ufuncs (``Evaluator``), its constant
subtrees computed once and its repeated subtrees once per evaluation (``_closures``: the
same bits as the plain tree); user text never reaches ``eval``, ``exec`` or ``compile``.

Grammar, lowest precedence first (the same precedence as Python)::

    expression := sum [("<" | "<=" | ">" | ">=") sum]    # 0.0 or 1.0; no chaining
    sum        := product (("+" | "-") product)*        # left-associative
    product    := unary (("*" | "/") unary)*            # left-associative
    unary      := ("+" | "-") unary | power
    power      := primary ["**" unary]                  # right-associative; -2**2 == -4
    primary    := NUMBER | "x" | "y" | "z" | "t" | "pi" | "e"
                | FUNCTION "(" [expression ("," expression)*] ")"
                | "(" expression ")"

NUMBER is an unsigned decimal literal such as ``3``, ``.5``, ``1e-3`` or ``2.5E+4``.
FUNCTION is one of ``sin cos tan exp log sqrt sinh cosh tanh erf erfc abs`` and the Bessel
functions of the first and second kind ``j0 j1 y0 y1`` (one argument), ``atan2(y, x)`` (the
angle of the point (x, y) in (-pi, pi], as numpy's ``arctan2``) and ``hypot(a, b)``
(sqrt(a**2 + b**2)), both of two arguments, ``min max`` (two or more arguments, elementwise) or
``where(condition, a, b)`` (``a`` where the condition is nonzero, else ``b``). The polar ones
let exact solutions be written in polar form: r = hypot(x, y), theta = atan2(y, x).
Anything else is an :class:`ExpressionError`.

Limits: an expression is at most ``MAX_LENGTH`` (100 000) characters, checked before it is
tokenised, so a huge text is refused at once; nesting (parentheses, calls, signs and powers) is
at most ``MAX_NESTING`` (50) levels deep, so that neither the recursive-descent parser nor the
recursive evaluator comes near Python's recursion limit (each level costs about 7 parser
frames). Both give an ExpressionError.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import reduce
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

VARIABLES = ("x", "y", "t", "z")
"""The variables an expression may use: coordinates (m) and time t (s); z only in 3D cases
(``core.case_file`` refuses it in fewer dimensions)."""
TEMPERATURE = ("T",)
"""The one variable of a material law such as k(T) (``parse_expression(text, TEMPERATURE)``):
the temperature in K."""
_CONSTANTS = {"pi": np.pi, "e": np.e}
MAX_LENGTH = 100_000  # characters, checked before tokenising (tests use ~22 000-character chains)
MAX_NESTING = 50  # keeps parser and evaluator recursion far below Python's limit
_MAX_NESTING = MAX_NESTING

_ONE_ARGUMENT = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log,
    "sqrt": np.sqrt, "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh,
    "erf": special.erf, "erfc": special.erfc, "abs": np.abs,
    "j0": special.j0, "j1": special.j1, "y0": special.y0, "y1": special.y1,
}
# name -> (implementation, minimum argument count, maximum argument count or None)
_FUNCTIONS: dict[str, tuple[Callable[..., Any], int, int | None]] = {
    **{name: (func, 1, 1) for name, func in _ONE_ARGUMENT.items()},
    "atan2": (np.arctan2, 2, 2),
    "hypot": (np.hypot, 2, 2),
    "min": (lambda *args: reduce(np.minimum, args), 2, None),
    "max": (lambda *args: reduce(np.maximum, args), 2, None),
    "where": (lambda cond, a, b: np.where(np.not_equal(cond, 0), a, b), 3, 3),
}


def _comparison(ufunc: np.ufunc) -> Callable[[Any, Any], Any]:
    return lambda a, b: ufunc(a, b).astype(np.float64)


_OPERATORS: dict[str, Callable[[Any, Any], Any]] = {
    "+": np.add, "-": np.subtract, "*": np.multiply, "/": np.true_divide, "**": np.power,
    "<": _comparison(np.less), "<=": _comparison(np.less_equal),
    ">": _comparison(np.greater), ">=": _comparison(np.greater_equal),
}
_COMPARISONS = ("<", "<=", ">", ">=")


class ExpressionError(ValueError):
    """Bad expression.

    ``str(err)`` is one line naming the problem and, where there is one, the
    offending token and its 1-based column, e.g. ``"unknown name 'foo' at column 5"``.
    """


# --- syntax tree -------------------------------------------------------------------

Env = dict
"""The variables by name (float64 arrays), and the values of the shared subtrees computed so far
in this evaluation, by their integer ids (``_closures``)."""
Evaluator = Callable[[Env], Any]
"""A node's value as a function of the variables: the tree turned, once, into nested closures
(no node dispatch per evaluation: a manufactured source of 2 000 terms is evaluated every step)."""


@dataclass(frozen=True)
class _Number:
    value: float
    name: str | None = None  # "pi" or "e" for the named constants (kept for symbolic use)


@dataclass(frozen=True)
class _Variable:
    name: str


@dataclass(frozen=True)
class _Negate:
    operand: _Node


@dataclass(frozen=True)
class _Operation:
    """``first op1 operand1 op2 operand2 ...`` applied left to right."""

    first: _Node
    rest: tuple[tuple[str, _Node], ...]


@dataclass(frozen=True)
class _Call:
    name: str
    args: tuple[_Node, ...]


_Node = _Number | _Variable | _Negate | _Operation | _Call

# Public names of the tree nodes (read-only use: walking a parsed tree).
Number, Variable, Negate, Operation, Call = _Number, _Variable, _Negate, _Operation, _Call


def _children(node: _Node) -> tuple[_Node, ...]:
    if isinstance(node, _Negate):
        return (node.operand,)
    if isinstance(node, _Operation):
        return (node.first, *(operand for _, operand in node.rest))
    if isinstance(node, _Call):
        return node.args
    return ()


def _key(node: _Node, ids: tuple[int, ...]) -> tuple:
    """What makes two subtrees the same computation, given their children's ids."""
    if isinstance(node, _Number):
        return ("number", node.value)
    if isinstance(node, _Variable):
        return ("variable", node.name)
    if isinstance(node, _Negate):
        return ("negate", *ids)
    if isinstance(node, _Operation):
        return ("operation", tuple(op for op, _ in node.rest), ids)
    return ("call", node.name, ids)


def _closures(tree: _Node, fixed: Env | None = None) -> Evaluator:
    """The tree as nested closures, each subtree written once:

    * a subtree without variables, or with only the variables ``fixed`` gives values of (e.g. the
      coordinates of points where the expression is evaluated at many times), is computed here,
      once, and so are the leading operands of a chain that are (constant folding, partial
      evaluation: ``Expression.bind``);
    * a subtree that occurs more than once (a manufactured source repeats ``exp(-t/8000)`` and
      ``sin(5*x/2 + 2/5)``) in more than one distinct subtree is computed once per evaluation,
      its value kept in the evaluation's env under the subtree's id (common subexpressions).

    Either way every operation takes the same operands in the same order as the tree's own
    left-to-right evaluation, so the values are the same to the bit. The pass is linear in the
    tree's size: a subtree's identity is its kind and its children's ids (hash-consing)."""
    fixed = {} if fixed is None else fixed
    ids: dict[int, int] = {}        # id(node) -> subtree id
    table: dict[tuple, int] = {}    # key -> subtree id
    uses: Counter = Counter()       # subtree id -> its uses by the distinct subtrees over it
    known: dict[int, bool] = {}     # subtree id -> computed here (no variable but fixed ones)
    order: list[_Node] = []         # post-order, so children come first
    stack: list[tuple[_Node, bool]] = [(tree, False)]
    while stack:
        node, expanded = stack.pop()
        if id(node) in ids:
            continue
        if not expanded:
            stack.append((node, True))
            stack.extend((child, False) for child in reversed(_children(node)))
            continue
        child_ids = tuple(ids[id(child)] for child in _children(node))
        uid = table.setdefault(_key(node, child_ids), len(table))
        ids[id(node)] = uid
        if uid not in known:
            known[uid] = node.name in fixed if isinstance(node, _Variable) else all(known[c] for c in child_ids)
            uses.update(child_ids)
            order.append(node)
    built: dict[int, Evaluator] = {}
    budget = _Budget(BIND_BYTES)
    with np.errstate(all="ignore"):
        for node in order:
            uid = ids[id(node)]
            children = _children(node)
            evaluate = _node_closure(node, tuple(built[ids[id(child)]] for child in children),
                                     tuple(known[ids[id(child)]] for child in children), fixed, budget)
            if known[uid] and not isinstance(node, _Number):
                value = evaluate(dict(fixed))
                if isinstance(node, _Variable) or budget.take(value):
                    evaluate = _value(value)
                else:  # over the budget: computed at each evaluation, and so is every subtree over it
                    known[uid] = False
            if uses[uid] > 1 and children and not known[uid]:
                evaluate = _shared(uid, evaluate)
            built[uid] = evaluate
    return built[ids[id(tree)]]


BIND_BYTES = 128 * 2 ** 20
"""The most memory the arrays that ``bind`` keeps may take, per bound expression (the subtrees of
the fixed variables over many points: about one array per term of a long manufactured source).
Past it, the other subtrees are computed at each evaluation, as without ``bind`` (the same bits).
The paper's largest binding keeps 110 MB (mms-3d's fem-p2 source at n = 17, at the quadrature
points); the next 75 MB."""


class _Budget:
    """The bytes ``_closures`` may still keep in folded arrays."""

    def __init__(self, left: int):
        self.left = left

    def take(self, value: Any) -> bool:
        """Whether ``value`` may be kept (a scalar always), counting it if it is an array."""
        size = value.nbytes if isinstance(value, np.ndarray) and value.ndim else 0
        if size > self.left:
            return False
        self.left -= size
        return True


def _value(value: Any) -> Evaluator:
    return lambda env: value


def _shared(uid: int, evaluate: Evaluator) -> Evaluator:
    """``evaluate``, computed once per evaluation (its value kept in the env under ``uid``)."""
    def shared(env: Env) -> Any:
        value = env.get(uid)
        if value is None:
            value = env[uid] = evaluate(env)
        return value
    return shared


def _values(evaluate: Evaluator, env: Env) -> NDArray[np.float64]:
    """``evaluate`` at the variables of ``env``, as a new float64 array of their broadcast shape."""
    shapes = {v.shape for v in env.values()}
    shapes.discard(())
    shape = shapes.pop() if len(shapes) == 1 else np.broadcast_shapes(*shapes)
    with np.errstate(all="ignore"):
        values = evaluate(env)
    if np.shape(values) == shape:
        return np.array(values, dtype=np.float64)
    return np.array(np.broadcast_to(values, shape), dtype=np.float64)


def _node_closure(node: _Node, children: tuple[Evaluator, ...], known: tuple[bool, ...], fixed: Env,
                  budget: _Budget) -> Evaluator:
    """The closure of one node over its children's closures; ``known``: which children are
    computed already (their closures return their value), whose leading run in a chain is
    folded here with the values ``fixed`` (within ``budget``)."""
    if isinstance(node, _Number):
        return _value(node.value)
    if isinstance(node, _Variable):
        name = node.name
        return lambda env: env[name]
    if isinstance(node, _Negate):
        (operand,) = children
        return lambda env: np.negative(operand(env))
    if isinstance(node, _Operation):
        first = children[0]
        steps = tuple((_OPERATORS[op], operand) for (op, _), operand in zip(node.rest, children[1:]))
        lead = 0
        while known[0] and lead < len(steps) and known[lead + 1]:
            lead += 1
        if lead:  # the chain's first operations, on known operands only
            value = first(fixed)
            for op, operand in steps[:lead]:
                value = op(value, operand(fixed))
            if budget.take(value):
                first, steps = _value(value), steps[lead:]
        if len(steps) == 1:
            ((op, second),) = steps
            return lambda env: op(first(env), second(env))

        def chain(env: Env) -> Any:
            value = first(env)
            for op, operand in steps:
                value = op(value, operand(env))
            return value
        return chain
    function = _FUNCTIONS[node.name][0]
    if len(children) == 1:
        (arg,) = children
        return lambda env: function(arg(env))
    return lambda env: function(*(arg(env) for arg in children))


# --- tokenizer and parser ----------------------------------------------------------

_TOKEN = re.compile(
    r"""(?P<space>\s+)
      | (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?[\w.]*)
      | (?P<name>[A-Za-z_]\w*)
      | (?P<op>\*\*|<=|>=|[-+*/(),<>])""",
    re.VERBOSE | re.ASCII,
)
_NUMBER = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)


@dataclass(frozen=True)
class _Token:
    kind: str  # "number", "name", "op", "end" or "error"
    text: str
    column: int  # 1-based


def _tokenize(text: str) -> list[_Token]:
    """Split ``text`` into tokens.  A lexical error becomes a final "error" token whose
    text is the message, so that the parser reports problems in reading order."""
    tokens = []
    pos = 0
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            message = f"unexpected character {text[pos]!r} at column {pos + 1}"
            return [*tokens, _Token("error", message, pos + 1)]
        kind, word = str(match.lastgroup), match.group()
        if kind == "number" and not _NUMBER.fullmatch(word):
            message = f"malformed number {word!r} at column {pos + 1}"
            return [*tokens, _Token("error", message, pos + 1)]
        if kind != "space":
            tokens.append(_Token(kind, word, pos + 1))
        pos = match.end()
    tokens.append(_Token("end", "", len(text) + 1))
    return tokens


def _unexpected(token: _Token, expected: str = "") -> ExpressionError:
    what = "end of expression" if token.kind == "end" else f"token {token.text!r}"
    hint = f", expected {expected!r}" if expected else ""
    return ExpressionError(f"unexpected {what} at column {token.column}{hint}")


class _Parser:
    def __init__(self, text: str, variables: tuple[str, ...] = VARIABLES) -> None:
        self._variables = variables
        self._tokens = _tokenize(text)
        self._pos = 0
        self._nesting = 0
        self.names: set[str] = set()

    def parse(self) -> _Node:
        if self._peek().kind == "end":
            raise ExpressionError("empty expression")
        tree = self._expression()
        if self._peek().kind != "end":
            raise _unexpected(self._peek())
        return tree

    def _peek(self) -> _Token:
        token = self._tokens[self._pos]
        if token.kind == "error":
            raise ExpressionError(token.text)
        return token

    def _accept(self, *ops: str) -> _Token | None:
        token = self._peek()
        if token.kind == "op" and token.text in ops:
            self._pos += 1
            return token
        return None

    def _expect(self, op: str) -> None:
        if self._accept(op) is None:
            raise _unexpected(self._peek(), expected=op)

    def _expression(self) -> _Node:
        left = self._sum()
        if op := self._accept(*_COMPARISONS):
            left = _Operation(left, ((op.text, self._sum()),))
            if chained := self._accept(*_COMPARISONS):
                raise ExpressionError(
                    f"comparisons cannot be chained: unexpected token {chained.text!r} "
                    f"at column {chained.column}"
                )
        return left

    def _chain(self, operand: Callable[[], _Node], *ops: str) -> _Node:
        first = operand()
        rest = []
        while op := self._accept(*ops):
            rest.append((op.text, operand()))
        return _Operation(first, tuple(rest)) if rest else first

    def _sum(self) -> _Node:
        return self._chain(self._product, "+", "-")

    def _product(self) -> _Node:
        return self._chain(self._unary, "*", "/")

    def _unary(self) -> _Node:
        # Every level of nesting (parentheses, calls, signs, powers) passes through here.
        self._nesting += 1
        if self._nesting > _MAX_NESTING:
            raise ExpressionError(f"expression nested too deeply (more than {MAX_NESTING} levels) "
                                  f"at column {self._peek().column}")
        if sign := self._accept("+", "-"):
            operand = self._unary()
            node: _Node = _Negate(operand) if sign.text == "-" else operand
        else:
            base = self._primary()
            node = _Operation(base, (("**", self._unary()),)) if self._accept("**") else base
        self._nesting -= 1
        return node

    def _primary(self) -> _Node:
        token = self._peek()
        if token.kind == "number":
            self._pos += 1
            return _Number(float(token.text))
        if token.kind == "name":
            self._pos += 1
            return self._name(token)
        if self._accept("("):
            node = self._expression()
            self._expect(")")
            return node
        raise _unexpected(token)

    def _name(self, token: _Token) -> _Node:
        name = token.text
        if name in self._variables:
            self.names.add(name)
            return _Variable(name)
        if name in _CONSTANTS:
            return _Number(_CONSTANTS[name], name)
        if name not in _FUNCTIONS:
            if name in VARIABLES + TEMPERATURE:
                raise ExpressionError(f"{name!r} (at column {token.column}) is not a variable here: "
                                      f"use only {', '.join(self._variables)}")
            raise ExpressionError(f"unknown name {name!r} at column {token.column}")
        if self._accept("(") is None:
            raise ExpressionError(f"function {name!r} at column {token.column} needs '('")
        args = []
        if self._accept(")") is None:
            args.append(self._expression())
            while self._accept(","):
                args.append(self._expression())
            self._expect(")")
        _, low, high = _FUNCTIONS[name]
        if len(args) < low or (high is not None and len(args) > high):
            plural = "" if low == 1 else "s"
            wanted = f"{low} argument{plural}" if high == low else f"at least {low} arguments"
            raise ExpressionError(
                f"function {name!r} takes {wanted}, got {len(args)} (at column {token.column})"
            )
        return _Call(name, tuple(args))


# --- public API --------------------------------------------------------------------


@dataclass(frozen=True)
class Expression:
    """A parsed expression in ``x``, ``y``, ``t`` (and ``z`` in 3D); call it to evaluate."""

    text: str  # the source text, unchanged
    names: frozenset[str]  # variables used, a subset of VARIABLES (or of TEMPERATURE)
    _tree: _Node = field(repr=False, compare=False)
    _evaluate: Evaluator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_evaluate", _closures(self._tree))

    def __reduce__(self):
        """Pickled as its text, names and tree; the closures are rebuilt when it is read."""
        return Expression, (self.text, self.names, self._tree)

    def of(self, **values: ArrayLike) -> NDArray[np.float64]:
        """Evaluate with the named variables (e.g. ``of(T=...)`` for a material law), as a new
        float64 array of their broadcast shape."""
        return _values(self._evaluate, {name: np.asarray(v, dtype=np.float64) for name, v in values.items()})

    def __call__(self, x: ArrayLike, y: ArrayLike, t: ArrayLike, z: ArrayLike | None = None) -> NDArray[np.float64]:
        """Evaluate elementwise; returns a new float64 array of the broadcast shape of
        ``(x, y, t[, z])`` (z = 0 when not given).  Domain errors give nan/inf silently (see
        :func:`check_finite`)."""
        return _values(self._evaluate, {name: np.asarray(v, dtype=np.float64)
                                        for name, v in zip(VARIABLES, (x, y, t, 0.0 if z is None else z))})

    def bind(self, **fixed: ArrayLike) -> Callable[..., NDArray[np.float64]]:
        """The expression with the variables ``fixed`` given once, as a function of the others by
        keyword, e.g. ``bind(x=..., y=..., z=0.0)(t=...)``: every subtree, and every chain's
        leading operands, that uses fixed variables only is computed here (``_closures``), so an
        expression evaluated at the same points at many times computes its spatial parts once.
        A call returns a new float64 array of the broadcast shape of all the variables, with the
        bits of ``of`` given every variable at once."""
        return tree_function(self._tree, **fixed)

    @property
    def tree(self) -> "_Node":
        """The parsed syntax tree (nodes ``Number``, ``Variable``, ``Negate``, ``Operation``,
        ``Call``), for tools that walk it, e.g. the symbolic conversion of ``solver.manufactured``."""
        return self._tree

    @property
    def depends_on_time(self) -> bool:
        return "t" in self.names

    @property
    def is_constant(self) -> bool:
        return not self.names


def tree_function(tree: "_Node", **fixed: ArrayLike) -> Callable[..., NDArray[np.float64]]:
    """A syntax tree (parsed, or built of its nodes, as ``core.separable`` builds its factors) as
    a function of its other variables by keyword, with the variables ``fixed`` given once (their
    subtrees computed here: ``Expression.bind``). A call returns a new float64 array of the
    broadcast shape of all the variables."""
    arrays = {name: np.asarray(v, dtype=np.float64) for name, v in fixed.items()}
    evaluate = _closures(tree, arrays)

    def function(**values: ArrayLike) -> NDArray[np.float64]:
        return _values(evaluate, {**arrays, **{name: np.asarray(v, dtype=np.float64) for name, v in values.items()}})
    return function


def parse_expression(text: str, variables: tuple[str, ...] = VARIABLES) -> Expression:
    """Parse ``text`` (see the module docstring for the grammar) with the names ``variables``
    (the coordinates and t by default; ``TEMPERATURE`` for a material law); raises
    ExpressionError."""
    if not isinstance(text, str):
        raise ExpressionError(f"expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression too long: {len(text)} characters (at most {MAX_LENGTH})")
    parser = _Parser(text, variables)
    tree = parser.parse()
    return Expression(text, frozenset(parser.names), tree)


def check_finite(values: ArrayLike, what: str) -> None:
    """Raise ExpressionError("<what> gives a non-finite value (...)") if any value is nan/inf."""
    array = np.asarray(values, dtype=np.float64)
    bad = ~np.isfinite(array)
    if bad.any():
        first = int(np.argmax(bad))
        index = tuple(int(i) for i in np.unravel_index(first, array.shape))
        location = "" if array.ndim == 0 else f" at index {index[0] if array.ndim == 1 else index}"
        raise ExpressionError(f"{what} gives a non-finite value ({array.flat[first]}{location})")
