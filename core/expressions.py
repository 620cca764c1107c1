"""Safe parser and vectorised evaluator for user-written expressions.

Case files give temperatures and boundary values as text such as
``"0.3 + cos(1.1*x)"`` or ``"where(x < 0.5, 1, 0) * exp(-t)"``.  The text is
tokenised and parsed by a small recursive-descent parser into a tree, which is
turned once into nested closures that call numpy ufuncs (``Evaluator``); user text
never reaches ``eval``, ``exec`` or ``compile``.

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
from collections.abc import Callable, Mapping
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

Env = Mapping[str, NDArray[np.float64]]
Evaluator = Callable[[Env], Any]
"""A node's value as a function of the variables: the tree turned, once, into nested closures
(no node dispatch per evaluation: a manufactured source of 2 000 terms is evaluated every step)."""


@dataclass(frozen=True)
class _Number:
    value: float
    name: str | None = None  # "pi" or "e" for the named constants (kept for symbolic use)

    def evaluator(self) -> Evaluator:
        value = self.value
        return lambda env: value


@dataclass(frozen=True)
class _Variable:
    name: str

    def evaluator(self) -> Evaluator:
        name = self.name
        return lambda env: env[name]


@dataclass(frozen=True)
class _Negate:
    operand: _Node

    def evaluator(self) -> Evaluator:
        operand = self.operand.evaluator()
        return lambda env: np.negative(operand(env))


@dataclass(frozen=True)
class _Operation:
    """``first op1 operand1 op2 operand2 ...`` applied left to right."""

    first: _Node
    rest: tuple[tuple[str, _Node], ...]

    def evaluator(self) -> Evaluator:
        first = self.first.evaluator()
        steps = tuple((_OPERATORS[op], operand.evaluator()) for op, operand in self.rest)
        if len(steps) == 1:
            ((op, second),) = steps
            return lambda env: op(first(env), second(env))

        def chain(env: Env) -> Any:
            value = first(env)
            for op, operand in steps:
                value = op(value, operand(env))
            return value
        return chain


@dataclass(frozen=True)
class _Call:
    name: str
    args: tuple[_Node, ...]

    def evaluator(self) -> Evaluator:
        function = _FUNCTIONS[self.name][0]
        args = tuple(arg.evaluator() for arg in self.args)
        if len(args) == 1:
            (arg,) = args
            return lambda env: function(arg(env))
        return lambda env: function(*(arg(env) for arg in args))


_Node = _Number | _Variable | _Negate | _Operation | _Call

# Public names of the tree nodes (read-only use: walking a parsed tree).
Number, Variable, Negate, Operation, Call = _Number, _Variable, _Negate, _Operation, _Call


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
        object.__setattr__(self, "_evaluate", self._tree.evaluator())

    def __reduce__(self):
        """Pickled as its text, names and tree; the closures are rebuilt when it is read."""
        return Expression, (self.text, self.names, self._tree)

    def of(self, **values: ArrayLike) -> NDArray[np.float64]:
        """Evaluate with the named variables (e.g. ``of(T=...)`` for a material law), as a new
        float64 array of their broadcast shape."""
        env = {name: np.asarray(v, dtype=np.float64) for name, v in values.items()}
        shape = np.broadcast_shapes(*(v.shape for v in env.values()))
        with np.errstate(all="ignore"):
            out = self._evaluate(env)
        return np.array(np.broadcast_to(out, shape), dtype=np.float64)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: ArrayLike, z: ArrayLike | None = None) -> NDArray[np.float64]:
        """Evaluate elementwise; returns a new float64 array of the broadcast shape of
        ``(x, y, t[, z])`` (z = 0 when not given).  Domain errors give nan/inf silently (see
        :func:`check_finite`)."""
        env = {name: np.asarray(v, dtype=np.float64) for name, v in zip(VARIABLES, (x, y, t, 0.0 if z is None else z))}
        shape = np.broadcast_shapes(*(v.shape for v in env.values()))
        with np.errstate(all="ignore"):
            values = self._evaluate(env)
        return np.array(np.broadcast_to(values, shape), dtype=np.float64)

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
