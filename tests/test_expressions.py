"""Tests for solver.expressions: the whitelist expression parser and evaluator."""

from __future__ import annotations

import builtins
import functools
import warnings

import numpy as np
import pytest
from scipy import special

from sphfdm.core.expressions import Expression, ExpressionError, check_finite, parse_expression

X = np.linspace(-1.0, 2.0, 7)


def value(text: str) -> float:
    """Evaluate an expression without variables to a Python float."""
    result = parse_expression(text)(0.0, 0.0, 0.0)
    assert result.shape == ()
    return float(result)


# --- values ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.3 + cos(1.1*x)", 0.3 + np.cos(1.1 * X)),
        ("where(x < 0.5, 1, 0) * exp(-t)", np.where(X < 0.5, 1.0, 0.0) * np.exp(-0.7)),
        ("sin(pi*x) * exp(-pi**2 * t)", np.sin(np.pi * X) * np.exp(-np.pi**2 * 0.7)),
        ("sqrt(abs(x)) + log(1 + x*x)", np.sqrt(np.abs(X)) + np.log(1 + X * X)),
        ("tan(x/4) - sinh(x) + cosh(x) * tanh(x)", np.tan(X / 4) - np.sinh(X) + np.cosh(X) * np.tanh(X)),
        ("erf(x) + 2*erfc(x/2)", special.erf(X) + 2 * special.erfc(X / 2)),
        ("e**x", np.exp(X)),
        ("x*y - t", X * 3.0 - 0.7),
        ("-x**2", -(X**2)),
        ("(x + 3)**-1", 1.0 / (X + 3)),
    ],
)
def test_values_match_numpy(text: str, expected: np.ndarray) -> None:
    result = parse_expression(text)(X, 3.0, 0.7)
    assert result.dtype == np.float64
    assert result.shape == X.shape
    np.testing.assert_allclose(result, expected, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("2**3**2", 512.0),
        ("(2**3)**2", 64.0),
        ("-2**2", -4.0),
        ("(-2)**2", 4.0),
        ("2**-1", 0.5),
        ("-2**-2", -0.25),
        ("1-2-3", -4.0),
        ("2*3+4", 10.0),
        ("2+3*4", 14.0),
        ("8/4/2", 1.0),
        ("2*-3", -6.0),
        ("--3", 3.0),
        ("+-+3", -3.0),
        ("-3*2", -6.0),
        ("1 + 2 < 4", 1.0),
        ("1 < 2 + 0", 1.0),
        ("-(1 < 2)", -1.0),
        ("(1 < 2) + (2 < 1)", 1.0),
    ],
)
def test_precedence_and_associativity(text: str, expected: float) -> None:
    assert value(text) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [("3", 3.0), ("3.", 3.0), (".5", 0.5), ("1e-3", 1e-3), ("2.5E+4", 2.5e4), ("1.e2", 100.0),
     ("007", 7.0), ("pi", np.pi), ("e", np.e)],
)
def test_numbers_and_constants(text: str, expected: float) -> None:
    assert value(text) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [("x < 0", [1, 0, 0]), ("x <= 0", [1, 1, 0]), ("x > 0", [0, 0, 1]), ("x >= 0", [0, 1, 1])],
)
def test_comparisons_give_zero_or_one(text: str, expected: list[int]) -> None:
    result = parse_expression(text)(np.array([-1.0, 0.0, 1.0]), 0, 0)
    assert result.dtype == np.float64
    np.testing.assert_array_equal(result, expected)


def test_where_uses_nonzero_condition() -> None:
    x = np.array([0.0, 1.0, 2.0, -3.0])
    result = parse_expression("where(x - 1, 10*x, -5)")(x, 0, 0)
    np.testing.assert_array_equal(result, [0.0, -5.0, 20.0, -30.0])


def test_min_max_with_three_arguments() -> None:
    x, y, t = np.array([0.0, 5.0, 2.0]), np.array([3.0, 1.0, 2.5]), 1.5
    np.testing.assert_array_equal(parse_expression("min(x, y, t)")(x, y, t), [0.0, 1.0, 1.5])
    np.testing.assert_array_equal(parse_expression("max(x, y, t)")(x, y, t), [3.0, 5.0, 2.5])
    np.testing.assert_array_equal(parse_expression("max(x, 1)")(x, y, t), [1.0, 5.0, 2.0])


def test_erf_erfc_values() -> None:
    assert value("erf(0)") == 0.0
    assert value("erfc(0)") == 1.0
    assert value("erf(1)") == pytest.approx(0.8427007929497149, rel=1e-15)
    assert value("erfc(1)") == pytest.approx(0.15729920705028513, rel=1e-15)
    assert value("erf(0.3) + erfc(0.3)") == pytest.approx(1.0, rel=1e-15)


# --- shapes and broadcasting -------------------------------------------------------


def test_broadcasting_array_x_with_scalar_y_and_t() -> None:
    x = np.linspace(0.0, 1.0, 5)
    result = parse_expression("x + 10*y + 100*t")(x, 2.0, 3.0)
    assert result.shape == (5,)
    np.testing.assert_allclose(result, x + 320.0)


def test_broadcasting_to_full_grid_even_when_some_variables_unused() -> None:
    x, y = np.arange(3.0)[:, None], np.arange(4.0)[None, :]
    assert parse_expression("x")(x, y, 0.0).shape == (3, 4)
    np.testing.assert_array_equal(parse_expression("x*y")(x, y, 0.0), x * y)


def test_constant_expression_returns_full_shape_array() -> None:
    result = parse_expression("2")(np.zeros((2, 3)), 0.0, 0.0)
    assert result.shape == (2, 3)
    assert result.dtype == np.float64
    np.testing.assert_array_equal(result, np.full((2, 3), 2.0))
    assert parse_expression("2*pi")(1.0, 2.0, 3.0).shape == ()


def test_result_is_a_new_writable_float_array() -> None:
    x = np.array([1, 2, 3])  # integers are accepted and converted
    result = parse_expression("x")(x, 0, 0)
    assert result.dtype == np.float64
    result[0] = 99.0
    assert x[0] == 1
    constant = parse_expression("1")(np.zeros(4), 0, 0)
    constant[0] = 5.0  # a broadcast view would be read-only
    np.testing.assert_array_equal(constant, [5.0, 1.0, 1.0, 1.0])


def test_domain_errors_give_nan_inf_without_warnings() -> None:
    x = np.array([-1.0, 0.0, 4.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        logs = parse_expression("log(x)")(x, 0, 0)
        inverse = parse_expression("1/x")(x, 0, 0)
        roots = parse_expression("sqrt(x) + (-8)**(1/3)")(x, 0, 0)
        assert value("1/0") == np.inf
        assert value("10**400") == np.inf
    assert np.isnan(logs[0]) and logs[1] == -np.inf and logs[2] == pytest.approx(np.log(4.0))
    np.testing.assert_array_equal(inverse, [-1.0, np.inf, 0.25])
    assert np.isnan(roots).all()


# --- metadata ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "names", "time", "constant"),
    [
        ("2*pi + e", set(), False, True),
        ("x + sin(x)", {"x"}, False, False),
        ("x*y", {"x", "y"}, False, False),
        ("exp(-t)", {"t"}, True, False),
        ("where(y < 0.5, x, t)", {"x", "y", "t"}, True, False),
    ],
)
def test_names_and_flags(text: str, names: set[str], time: bool, constant: bool) -> None:
    expr = parse_expression(text)
    assert expr.text == text
    assert expr.names == frozenset(names)
    assert expr.depends_on_time is time
    assert expr.is_constant is constant


def test_expression_is_frozen_and_compares_by_text() -> None:
    a, b = parse_expression(" x + 1 "), parse_expression(" x + 1 ")
    assert isinstance(a, Expression)
    assert a.text == " x + 1 "
    assert a == b and hash(a) == hash(b)
    assert a != parse_expression("x+1")
    with pytest.raises(AttributeError):
        a.text = "y"  # type: ignore[misc]


def test_never_uses_eval_exec_or_compile(monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("user text reached eval/exec/compile")

    for name in ("eval", "exec", "compile"):
        monkeypatch.setattr(builtins, name, forbidden)
    expr = parse_expression("where(x < 0.5, 1, 0) * exp(-t) + max(x, y, 0.1)")
    np.testing.assert_allclose(expr(np.array([0.0, 1.0]), 0.0, 0.0), [1.1, 1.0])


# --- rejection ---------------------------------------------------------------------

BAD = [
    # (text, fragment the message must contain)
    ("", "empty expression"),
    ("   ", "empty expression"),
    ("import", "'import'"),
    ("import os", "'import'"),
    ("__class__", "'__class__'"),
    ("os", "'os'"),
    ("X", "'X'"),
    ("__import__('os')", "'__import__'"),
    ("x.real", "'.'"),
    ("(1).real", "'.'"),
    ("1.5.2", "'1.5.2'"),
    ("x[0]", "'['"),
    ('"x"', "'\"'"),
    ("'os'", "\"'\""),
    ("1, 2", "','"),
    ("x = 1", "'='"),
    ("x == 1", "'='"),
    ("!x", "'!'"),
    ("x != 1", "'!'"),
    ("x & y", "'&'"),
    ("x % 2", "'%'"),
    ("x // 2", "'/'"),
    ("2***3", "'*'"),
    ("lambda: 0", "'lambda'"),
    ("sin()", "function 'sin' takes 1 argument, got 0"),
    ("sin(x, y)", "function 'sin' takes 1 argument, got 2"),
    ("where(x, 1)", "function 'where' takes 3 arguments, got 2"),
    ("min(x)", "function 'min' takes at least 2 arguments, got 1"),
    ("max()", "function 'max' takes at least 2 arguments, got 0"),
    ("sin(x,)", "')'"),
    ("max(x,,y)", "','"),
    ("sin", "'sin'"),
    ("sin x", "'sin'"),
    ("x(2)", "'('"),
    ("pi(2)", "'('"),
    ("1 +", "end of expression"),
    ("(x", "end of expression"),
    ("x)", "')'"),
    ("()", "')'"),
    ("3 x", "'x'"),
    ("2x", "'2x'"),
    ("x < y < t", "'<'"),
    ("1 < 2 >= 0", "'>='"),
    ("1e", "'1e'"),
    ("1e-", "'1e'"),
    ("é", "'é'"),
    ("\u0661", "'\u0661'"),  # ARABIC-INDIC DIGIT ONE is not an ASCII number
    ("1 +\n", "end of expression"),
    ("(" * 60 + "x" + ")" * 60, "nested too deeply"),
    ("-" * 60 + "x", "nested too deeply"),
]


@pytest.mark.parametrize(("text", "fragment"), BAD)
def test_rejected(text: str, fragment: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_expression(text)
    message = str(info.value)
    assert "\n" not in message
    assert fragment in message
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1 + foo", "unknown name 'foo' at column 5"),
        ("sin(x))", "unexpected token ')' at column 7"),
        ("(x", "unexpected end of expression at column 3, expected ')'"),
        ("x < y < t", "comparisons cannot be chained: unexpected token '<' at column 7"),
        ("x +\t#", "unexpected character '#' at column 5"),
        ("  sin(x, y)", "function 'sin' takes 1 argument, got 2 (at column 3)"),
        ("1 + 1e", "malformed number '1e' at column 5"),
    ],
)
def test_exact_messages_and_columns(text: str, message: str) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_expression(text)
    assert str(info.value) == message


def test_moderate_nesting_and_long_chains_are_fine() -> None:
    assert value("(" * 20 + "1" + ")" * 20) == 1.0
    assert value(" + ".join(["1"] * 5000)) == 5000.0
    assert value(" * ".join(["sin(0.5)"] * 2000)) == pytest.approx(np.sin(0.5) ** 2000)


def test_non_string_is_rejected() -> None:
    with pytest.raises(ExpressionError, match="must be a string, got float"):
        parse_expression(0.5)  # type: ignore[arg-type]


# --- check_finite ------------------------------------------------------------------


def test_check_finite_accepts_finite_values() -> None:
    check_finite(np.array([0.0, -1e300, 1e300]), "initial temperature")
    check_finite(3.0, "boundary value")


@pytest.mark.parametrize(
    ("values", "location"),
    [
        (np.array([0.0, 1.0, np.nan, np.inf]), "(nan at index 2)"),
        (np.array([[0.0, 1.0], [-np.inf, 2.0]]), "(-inf at index (1, 0))"),
        (np.float64(np.inf), "(inf)"),
    ],
)
def test_check_finite_reports_first_bad_value(values: np.ndarray, location: str) -> None:
    with pytest.raises(ExpressionError) as info:
        check_finite(values, "initial temperature 'log(x)'")
    assert str(info.value) == f"initial temperature 'log(x)' gives a non-finite value {location}"


def test_check_finite_on_evaluated_expression() -> None:
    expr = parse_expression("log(x)")
    with pytest.raises(ExpressionError, match="non-finite value"):
        check_finite(expr(np.array([1.0, 0.0]), 0, 0), "temperature")


# --- polar and Bessel functions -----------------------------------------------------------


def test_polar_and_bessel_functions_match_numpy_and_scipy() -> None:
    """atan2(y, x) is numpy's arctan2 (angle in (-pi, pi]), hypot(a, b) numpy's hypot, and
    j0 j1 y0 y1 scipy.special's Bessel functions, bit for bit."""
    x, y = np.meshgrid(X, X[::-1])
    pairs = [("atan2(y, x)", np.arctan2(y, x)), ("hypot(x, y - 1)", np.hypot(x, y - 1)),
             ("j0(x) + j1(2*y)", special.j0(x) + special.j1(2 * y)),
             ("y0(hypot(x, y) + 1) - y1(3 + x)", special.y0(np.hypot(x, y) + 1) - special.y1(3 + x))]
    for text, expected in pairs:
        np.testing.assert_array_equal(parse_expression(text)(x, y, 0.0), expected)
    assert value("atan2(0, -1)") == np.pi and value("hypot(3, 4)") == 5.0


@pytest.mark.parametrize(("text", "fragment"), [
    ("atan2(x)", "function 'atan2' takes 2 arguments, got 1"),
    ("hypot(x, y, t)", "function 'hypot' takes 2 arguments, got 3"),
    ("j0(x, y)", "function 'j0' takes 1 argument, got 2"),
    ("j2(x)", "unknown name 'j2'"),
])
def test_polar_and_bessel_argument_counts(text: str, fragment: str) -> None:
    with pytest.raises(ExpressionError, match=fragment.replace("(", r"\(")):
        parse_expression(text)


# --- z, the third coordinate ----------------------------------------------------------------


def test_z_is_a_variable_everywhere() -> None:
    """The parser accepts z in any expression (a case file refuses it below 3D, tests/test_case_file_3d.py);
    given, it is the third coordinate, broadcast with the others; not given, it is 0."""
    expr = parse_expression("x*y + sin(z)*exp(-t)")
    assert expr.names == frozenset({"x", "y", "z", "t"})
    z = np.linspace(0.0, 1.0, 5)[:, None]
    result = expr(X, 3.0, 0.7, z)
    assert result.shape == (5, X.size)
    np.testing.assert_allclose(result, X * 3.0 + np.sin(z) * np.exp(-0.7), rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(expr(X, 3.0, 0.7), X * 3.0)
    assert "z" not in parse_expression("x + y").names


def test_an_expression_pickles_and_evaluates_the_same_after():
    """The tree is turned into closures once (``Expression._evaluate``); a pickled expression
    (a plugin's or a Dask worker's) rebuilds them and gives the same bits."""
    import pickle
    e = parse_expression("where(x < 0.5, sin(3*x) + t**2, -exp(-y)) * max(x, y, 0.2) / (1 + hypot(x, y))")
    x, y = np.linspace(0, 1, 7), np.linspace(1, 0, 7)
    again = pickle.loads(pickle.dumps(e))
    assert again == e and np.array_equal(again(x, y, 0.3), e(x, y, 0.3))


# --- shared subexpressions and constant folding --------------------------------------

_WALK_OPERATORS = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.true_divide, "**": np.power,
                   "<": lambda a, b: np.less(a, b).astype(float), "<=": lambda a, b: np.less_equal(a, b).astype(float),
                   ">=": lambda a, b: np.greater_equal(a, b).astype(float)}
_WALK_FUNCTIONS = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "sqrt": np.sqrt, "erf": special.erf,
                   "hypot": np.hypot, "atan2": np.arctan2, "min": lambda *a: functools.reduce(np.minimum, a),
                   "max": lambda *a: functools.reduce(np.maximum, a),
                   "where": lambda c, a, b: np.where(np.not_equal(c, 0), a, b)}


def _walk(node, env):
    """The tree's value by a plain recursive walk, each occurrence of a subtree computed anew: the
    reference for the evaluator's folded constants and shared subtrees."""
    from sphfdm.core.expressions import Call, Negate, Number, Operation, Variable
    if isinstance(node, Number):
        return node.value
    if isinstance(node, Variable):
        return env[node.name]
    if isinstance(node, Negate):
        return np.negative(_walk(node.operand, env))
    if isinstance(node, Operation):
        value = _walk(node.first, env)
        for op, operand in node.rest:
            value = _WALK_OPERATORS[op](value, _walk(operand, env))
        return value
    assert isinstance(node, Call)
    return _WALK_FUNCTIONS[node.name](*(_walk(arg, env) for arg in node.args))


def _random_text(rng, pool: list[str], depth: int) -> str:
    """A random expression over x, y, t and constants that reuses the subexpressions of ``pool``
    (so that the same subtree occurs in several places, as in a manufactured source)."""
    if depth == 0 or rng.random() < 0.2:
        leaves = ["x", "y", "t", "2/5", "3", "0.5", "pi", *pool]
        return str(rng.choice(leaves))
    kind = rng.integers(6)
    a, b = _random_text(rng, pool, depth - 1), _random_text(rng, pool, depth - 1)
    if kind == 0:
        text = f"({a} {rng.choice(['+', '-', '*', '/'])} {b} {rng.choice(['+', '-', '*', '/'])} {a})"
    elif kind == 1:
        text = f"{rng.choice(['sin', 'exp', 'erf'])}({a} / 7)"
    elif kind == 2:
        text = f"hypot({a}, {b})"
    elif kind == 3:
        text = f"where({a} < {b}, {a}, -{b})"
    elif kind == 4:
        text = f"max({a}, {b}, 0.25) ** 2"
    else:
        text = f"(({a}) >= 0.3) * sqrt({b} * {b} + 1)"
    if rng.random() < 0.5:
        pool.append(text)
    return text


@pytest.mark.parametrize("seed", range(40))
def test_shared_subtrees_and_folded_constants_give_the_tree_walk_bits(seed):
    """The evaluator computes a subtree without variables once, when the expression is parsed,
    and a subtree that occurs in several places once per evaluation (``_closures``); both must
    give the bits of the plain walk that computes every occurrence anew (40 random expressions
    that reuse their own subexpressions, over 50 points; exact equality, since the operations
    and their order are the same)."""
    rng = np.random.default_rng(seed)
    text = _random_text(rng, ["sin(2/5)", "exp(-t/8000)", "(x*x + 1)"], depth=5)
    expr = parse_expression(text)
    x, y = rng.uniform(-1.0, 2.0, 50), rng.uniform(0.0, 1.0, 50)
    with np.errstate(all="ignore"):
        walked = np.broadcast_to(_walk(expr.tree, {"x": x, "y": y, "t": 1234.5, "z": 0.0}), x.shape)
    got = expr(x, y, 1234.5)
    assert got.view(np.int64).tolist() == np.asarray(walked, dtype=float).view(np.int64).tolist(), text


def test_a_shared_subtree_is_recomputed_for_each_evaluation():
    """A shared subtree's value is kept for one evaluation only: the next call, at another t or
    other points, computes it again."""
    e = parse_expression("exp(-t) * x + exp(-t) * y + sin(x) * sin(x)")
    x, y = np.linspace(0, 1, 5), np.linspace(1, 2, 5)
    for t in (0.0, 0.5, 2.0):
        np.testing.assert_array_equal(e(x, y, t), np.exp(-t) * x + np.exp(-t) * y + np.sin(x) * np.sin(x))
    np.testing.assert_array_equal(e(x[:2], y[:2], 1.0), np.exp(-1.0) * x[:2] + np.exp(-1.0) * y[:2] + np.sin(x[:2]) * np.sin(x[:2]))


@pytest.mark.parametrize("text", ["(x + y) * (x - y)", "x/2 + x*2 - 2/x", "sin(x) + cos(x) * tan(x)",
                                  "hypot(x, y) - hypot(y, x) + atan2(x, y)", "-x * x + (x < y) + (x <= y)",
                                  "max(x, y) - min(x, y) + max(y, x)", "(2**3) + 3**2 + 2*3 + 2/3 - sin(2/3)"])
def test_near_twin_subtrees_are_not_merged(text):
    """Subtrees with the same operands but another operator, function or order are different
    computations (the evaluator's subtree identity; constants folded): each keeps its own value."""
    x, y = np.linspace(0.1, 1.9, 9), np.linspace(1.7, 0.2, 9)
    expected = np.broadcast_to(_walk(parse_expression(text).tree, {"x": x, "y": y, "t": 0.0, "z": 0.0}), x.shape)
    assert parse_expression(text)(x, y, 0.0).view(np.int64).tolist() == np.asarray(expected, float).view(np.int64).tolist()


@pytest.mark.parametrize("budget", [None, 0, 2000])
@pytest.mark.parametrize("seed", range(20))
def test_a_bound_expression_has_the_bits_of_the_whole(seed, budget, monkeypatch):
    """``bind`` computes the subtrees (and chains' leading operands) of the fixed variables once,
    within ``BIND_BYTES`` (the default; none kept; a few kept, then the rest computed at each call);
    the bound expression at any t gives the bits of the whole expression (20 random expressions
    over 30 points at three times; the mutation of folding a chain past a t operand fails this)."""
    from sphfdm.core import expressions
    if budget is not None:
        monkeypatch.setattr(expressions, "BIND_BYTES", budget)
    rng = np.random.default_rng(100 + seed)
    text = _random_text(rng, ["sin(2/5)", "exp(-t/8000)", "(x*x + 1)", "(3*y*x*(t + 1)/10)"], depth=4)
    expr = parse_expression(text)
    x, y = rng.uniform(-1.0, 2.0, (30, 1)), rng.uniform(0.0, 1.0, (30, 1))
    bound = expr.bind(x=x, y=y, z=0.0)
    for t in (0.0, 0.7, 1234.5):
        assert bound(t=t).view(np.int64).tolist() == expr(x, y, t).view(np.int64).tolist(), text
    times = np.array([[0.0, 0.7, 1234.5]])
    assert bound(t=times).view(np.int64).tolist() == expr(x, y, times).view(np.int64).tolist()


def test_bind_keeps_no_more_than_its_budget(monkeypatch):
    """A long source bound at many points keeps at most ``BIND_BYTES`` of folded arrays (here 1 MB
    for 300 terms at 10 000 points, ~24 MB unbounded), with the same bits."""
    import gc
    import tracemalloc
    from sphfdm.core import expressions
    monkeypatch.setattr(expressions, "BIND_BYTES", 2 ** 20)
    expr = parse_expression(" + ".join(f"{k}*sin({k}*x/7 + y)*exp(-t/{k + 1})" for k in range(1, 301)))
    x, y = np.linspace(0.0, 1.0, 10_000)[:, None], np.linspace(1.0, 0.0, 10_000)[:, None]
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    bound = expr.bind(x=x, y=y, z=0.0)
    gc.collect()
    kept = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert kept < 1.5 * 2 ** 20
    assert bound(t=3.0).tolist() == expr(x, y, 3.0).tolist()
