"""The method of manufactured solutions: ``[manufactured]`` case files (``solver.manufactured``).

Tolerances: derived data against the hand-derived builtin cases to 1e-12 absolute (the derived
expressions are exact; only floating-point evaluation differs); the --toml round trip to 0 (the
same expression text is re-parsed) except where stated; the builtin manufactured cases converge
for sph-fdm with an L-inf order within 0.3 of 2 on the finest pair of levels (measured: see
docs/manufactured.md).
"""
from __future__ import annotations

import json
import math
import textwrap
import time

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.references.cases.separable import robin_eigenvalue
from sphfdm.core.case_file import CaseFileError, load_case_file, manufacture_report, manufactured_toml
from sphfdm.core.expressions import parse_expression
from sphfdm.core.manufactured import to_sympy, to_text
from sphfdm.core.problem import Field

RNG = np.random.default_rng(20240521)
TIMES = (0.0, 0.013, 0.031, 0.05)
EDGES_2D = ("left", "right", "bottom", "top")

SQUARE = """
dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 1.0
rho_c = 1.0
"""


def write(tmp_path, text: str, name: str = "case.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def boundaries(**kinds) -> str:
    out = []
    for edge, spec in kinds.items():
        out.append(f"[boundary.{edge}]")
        out.extend(f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in spec.items())
    return "\n".join(out).replace("'", '"') + "\n"


def edge_points(edge: str, count: int = 41):
    s = RNG.uniform(0.0, 1.0, count)
    return {"left": (0 * s, s), "right": (0 * s + 1, s), "bottom": (s, 0 * s), "top": (s, 0 * s + 1)}[edge]


def interior_points(count: int = 200):
    return RNG.uniform(0.0, 1.0, count), RNG.uniform(0.0, 1.0, count)


def builtin_data(problem, edge):
    cond = problem.boundaries[edge]
    return cond.kind, {name: getattr(cond, name) for name in ("value", "flux_in", "h", "T_inf") if hasattr(cond, name)}


# --- the derived data reproduce hand-derived builtin cases ------------------------------------

def test_robin_2d_from_its_exact_solution(tmp_path):
    lam = robin_eigenvalue(1.0)
    field = f"0.5 + cos({lam!r}*x)*cos({lam!r}*y)*exp(-2*{lam!r}**2*t)"
    path = write(tmp_path, SQUARE + boundaries(
        left={"type": "neumann"}, bottom={"type": "neumann"},
        right={"type": "robin", "h": 1.0}, top={"type": "robin", "h": 1.0}) + f'[manufactured]\nT = "{field}"\n')
    made, builtin = load_case_file(path), registry.get_case("robin-2d")
    x, y = interior_points()
    for t in TIMES:
        assert np.max(np.abs(made.source(x, y, t))) <= 1e-12
        assert np.max(np.abs(made.exact(x, y, t) - builtin.exact(x, y, t))) <= 1e-12
        for edge in EDGES_2D:
            ex, ey = edge_points(edge)
            kind, data = builtin_data(builtin, edge)
            assert made.boundaries[edge].kind == kind
            if kind == "robin":
                assert np.max(np.abs(made.boundaries[edge].T_inf(ex, ey, t) - 0.5)) <= 1e-12
                assert np.max(np.abs(made.boundaries[edge].T_inf(ex, ey, t) - data["T_inf"](ex, ey, t))) <= 1e-12
            else:
                assert np.max(np.abs(made.boundaries[edge].flux_in(ex, ey, t))) <= 1e-12
                assert np.max(np.abs(made.boundaries[edge].flux_in(ex, ey, t) - data["flux_in"](ex, ey, t))) <= 1e-12
    assert np.max(np.abs(made.initial(x, y, 0.0) - builtin.initial(x, y, 0.0))) <= 1e-12


def test_neumann_2d_fluxes_from_its_exact_solution(tmp_path):
    field = "1 - x/2 + y/4 + cos(pi*x)*cos(pi*y)*exp(-2*pi**2*t)"
    path = write(tmp_path, SQUARE + boundaries(**{e: {"type": "neumann"} for e in EDGES_2D})
                 + f'[manufactured]\nT = "{field}"\n')
    made, builtin = load_case_file(path), registry.get_case("neumann-2d")
    x, y = interior_points()
    for t in TIMES:
        assert np.max(np.abs(made.source(x, y, t))) <= 1e-12
        assert np.max(np.abs(made.exact(x, y, t) - builtin.exact(x, y, t))) <= 1e-12
        for edge in EDGES_2D:
            ex, ey = edge_points(edge)
            got = made.boundaries[edge].flux_in(ex, ey, t)
            want = builtin.boundaries[edge].flux_in(ex, ey, t)
            assert np.max(np.abs(got - want)) <= 1e-12, edge
    # the symbolic derivation sees pi exactly: the fluxes are the constants of the builtin case
    report = manufacture_report(path)
    assert "boundary.left   neumann   flux = k dT/dn (into the body) = 1/2" in report


def test_signs_of_each_edge_type_against_finite_differences(tmp_path):
    """Neumann flux = +k dT/dn (outward n), Robin T_inf = T + (k/h) dT/dn, source rho_c T_t - k lap T,
    checked against central differences of the field (tolerance 1e-6 for step 1e-5)."""
    field = "1 + sin(x + 2*y)*exp(-t) + x*y*t"
    text = SQUARE.replace("k = 1.0", "k = 2.5").replace("rho_c = 1.0", "rho_c = 0.7") + boundaries(
        left={"type": "neumann"}, right={"type": "robin", "h": "1 + y"}, bottom={"type": "robin", "h": 3.0},
        top={"type": "dirichlet"}) + f'[manufactured]\nT = "{field}"\n'
    made = load_case_file(write(tmp_path, text))
    T = parse_expression(field)
    d = 1e-5
    k, rc, t = 2.5, 0.7, 0.02
    s = np.linspace(0.05, 0.95, 7)
    dTdx = lambda x, y: (T(x + d, y, t) - T(x - d, y, t)) / (2 * d)  # noqa: E731
    dTdy = lambda x, y: (T(x, y + d, t) - T(x, y - d, t)) / (2 * d)  # noqa: E731
    np.testing.assert_allclose(made.boundaries["left"].flux_in(0 * s, s, t), -k * dTdx(0 * s, s), atol=1e-6)
    np.testing.assert_allclose(made.boundaries["right"].T_inf(0 * s + 1, s, t),
                               T(0 * s + 1, s, t) + k / (1 + s) * dTdx(0 * s + 1, s), atol=1e-6)
    np.testing.assert_allclose(made.boundaries["bottom"].T_inf(s, 0 * s, t),
                               T(s, 0 * s, t) - k / 3.0 * dTdy(s, 0 * s), atol=1e-6)
    np.testing.assert_allclose(made.boundaries["top"].value(s, 0 * s + 1, t), T(s, 0 * s + 1, t), atol=1e-14)
    lap = lambda x, y: ((T(x + d, y, t) - 2 * T(x, y, t) + T(x - d, y, t))  # noqa: E731
                        + (T(x, y + d, t) - 2 * T(x, y, t) + T(x, y - d, t))) / d ** 2
    T_t = (T(s, s, t + d) - T(s, s, t - d)) / (2 * d)
    np.testing.assert_allclose(made.source(s, s, t), rc * T_t - k * lap(s, s), atol=1e-4)


# --- bad input: one line naming the file and the key ------------------------------------------

NEUMANN_ALL = boundaries(**{e: {"type": "neumann"} for e in EDGES_2D})
GOOD_FIELD = '[manufactured]\nT = "1 + sin(x + 2*y)*exp(-t)"\n'


@pytest.mark.parametrize("extra, key", [
    ('[initial]\nT = "0"\n', "initial"),
    ('[source]\nq = "0"\n', "source"),
    ('[exact]\nT = "0"\n', "exact"),
])
def test_conflicting_tables(tmp_path, extra, key):
    path = write(tmp_path, SQUARE + NEUMANN_ALL + GOOD_FIELD + extra)
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    assert str(err.value).startswith(f"{path}: {key}: conflicts with [manufactured]")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("edge, spec, key", [
    ("left", {"type": "neumann", "flux": 0.0}, "boundary.left.flux"),
    ("top", {"type": "dirichlet", "value": "1"}, "boundary.top.value"),
    ("right", {"type": "robin", "h": 1.0, "T_inf": 0.5}, "boundary.right.T_inf"),
])
def test_conflicting_edge_data(tmp_path, edge, spec, key):
    kinds = {e: {"type": "neumann"} for e in EDGES_2D}
    kinds[edge] = spec
    path = write(tmp_path, SQUARE + boundaries(**kinds) + GOOD_FIELD)
    with pytest.raises(CaseFileError, match=rf"^.*: {key}: conflicts with \[manufactured\]"):
        load_case_file(path)


def test_phase_change_refused(tmp_path):
    path = write(tmp_path, """
        dim = 1
        extent = [2.0]
        t_end = 0.1
        [phase_change]
        T_m = 0.0
        latent = 2.0
        front = 0.5
        solid = { k = 2.0, rho_c = 1.0 }
        liquid = { k = 1.0, rho_c = 1.0 }
        [boundary.left]
        type = "dirichlet"
        [boundary.right]
        type = "dirichlet"
        [manufactured]
        T = "x - 0.5"
        """)
    with pytest.raises(CaseFileError, match=r": phase_change: a moving front cannot be manufactured"):
        load_case_file(path)


@pytest.mark.parametrize("field, key, message", [
    ("atan(x)", "manufactured.T", "unknown name 'atan'"),
    ("__import__(x)", "manufactured.T", "unknown name '__import__'"),
    ("1 + z", "manufactured.T", "unknown name 'z'"),
    ("abs(x - 0.5)", "manufactured.T (source)", "Dirac delta"),
    ("log(x)", "manufactured.T", "non-finite value at x=0"),
    ("sqrt(x - 0.5) + y", "manufactured.T", "non-finite value"),
])
def test_bad_fields_refused(tmp_path, field, key, message):
    path = write(tmp_path, SQUARE + NEUMANN_ALL + f'[manufactured]\nT = "{field}"\n')
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    text = str(err.value)
    assert text.startswith(f"{path}: {key}: ") and message in text and "\n" not in text, text


@pytest.mark.parametrize("h, extra, message", [
    ("0.0", "", "Robin h is zero"),
    ('"0*y"', "", "Robin h is zero"),
    ('"y - 0.5"', "allow_negative_h = true", "Robin h vanishes on the edge"),
])
def test_singular_robin_h_refused(tmp_path, h, extra, message):
    kinds = boundaries(left={"type": "neumann"}, bottom={"type": "neumann"}, top={"type": "neumann"})
    text = SQUARE + kinds + f'[boundary.right]\ntype = "robin"\nh = {h}\n{extra}\n' + GOOD_FIELD
    path = write(tmp_path, text)
    with pytest.raises(CaseFileError, match=rf"^.*: boundary.right.h: {message}"):
        load_case_file(path)


def test_time_dependent_robin_h_refused(tmp_path):
    kinds = boundaries(left={"type": "neumann"}, bottom={"type": "neumann"}, top={"type": "neumann"},
                       right={"type": "robin", "h": "1 + t"})
    with pytest.raises(CaseFileError, match=r"boundary.right: Robin h must not depend on t"):
        load_case_file(write(tmp_path, SQUARE + kinds + GOOD_FIELD))


def test_field_keys_checked(tmp_path):
    with pytest.raises(CaseFileError, match=r"manufactured.T_left: T_left and T_right need materials"):
        load_case_file(write(tmp_path, SQUARE + NEUMANN_ALL + '[manufactured]\nT_left = "x"\nT_right = "x"\n'))
    one_d = 'dim = 1\nextent = [1.0]\nt_end = 0.1\n[material]\nk = 1.0\nrho_c = 1.0\n' + boundaries(
        left={"type": "neumann"}, right={"type": "dirichlet"})
    with pytest.raises(CaseFileError, match=r"manufactured.T: a 1D field must not depend on y"):
        load_case_file(write(tmp_path, one_d + '[manufactured]\nT = "x + y"\n', "one.toml"))


def test_a_field_sympy_cannot_solve_for_is_one_line(tmp_path):
    """``min(x, 0.5, t)``: sympy's NotImplementedError spans two lines; now the kink's Dirac delta
    is reported in one line, as for abs."""
    path = write(tmp_path, SQUARE + NEUMANN_ALL + '[manufactured]\nT = "min(x, 0.5, t)"\n')
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    assert "\n" not in str(err.value) and "Dirac delta" in str(err.value), str(err.value)


ONE_D_DIRICHLET = 'dim = 1\nextent = [1.0]\nt_end = 0.1\n[material]\nk = 1.0\nrho_c = 1.0\n' + boundaries(
    left={"type": "dirichlet"}, right={"type": "dirichlet"})


def test_a_derivation_over_the_memory_limit_is_refused(tmp_path, monkeypatch):
    """The issue's 37 characters: sympy evaluates 2**3**4**5 exactly at the right edge (3.5 GB in
    60 s). The derivation runs within SPHFDM_MANUFACTURE_MEMORY MiB (here 300, for speed), and the
    refusal names the limit and the variable that raises it."""
    monkeypatch.setenv("SPHFDM_MANUFACTURE_MEMORY", "300")
    path = write(tmp_path, ONE_D_DIRICHLET + '[manufactured]\nT = "sin(x*t)**(x+1)**(x+2)**(x+3)**(x+4)"\n')
    start = time.monotonic()
    with pytest.raises(CaseFileError, match=r"manufactured: the symbolic derivation .*300 MiB.*"
                                            r"the memory limit .*SPHFDM_MANUFACTURE_MEMORY=N") as err:
        load_case_file(path)
    assert time.monotonic() - start < 30 and "\n" not in str(err.value)


def test_a_derivation_over_the_time_limit_is_refused(tmp_path, monkeypatch):
    """A 2 000-term sum ran past 60 s (it takes about 70 s in all); the derivation stops at
    SPHFDM_MANUFACTURE_TIMEOUT seconds (here 2)."""
    monkeypatch.setenv("SPHFDM_MANUFACTURE_TIMEOUT", "2")
    terms = " + ".join(f"sin({i}*x)*t" for i in range(1, 2001))
    path = write(tmp_path, ONE_D_DIRICHLET + f'[manufactured]\nT = "{terms}"\n')
    start = time.monotonic()
    with pytest.raises(CaseFileError, match=r"took longer than 2 s: the time limit .*SPHFDM_MANUFACTURE_TIMEOUT=N"):
        load_case_file(path)
    assert time.monotonic() - start < 10


@pytest.mark.parametrize("env, value", [("SPHFDM_MANUFACTURE_TIMEOUT", "soon"), ("SPHFDM_MANUFACTURE_MEMORY", "-1"),
                                        ("SPHFDM_MANUFACTURE_TIMEOUT", "nan")])
def test_a_bad_limit_is_one_line(tmp_path, monkeypatch, env, value):
    monkeypatch.setenv(env, value)
    path = write(tmp_path, ONE_D_DIRICHLET + '[manufactured]\nT = "x*(1 - x)*exp(-t)"\n', f"{env}{value}.toml")
    with pytest.raises(CaseFileError, match=rf"{env} must be a positive number of"):
        load_case_file(path)


def test_long_sums_convert_to_one_nary_add():
    """A chain of + (or *) is one n-ary Add (Mul), built in one call: adding 2 000 terms one at a
    time took 20 to 28 s (each addition re-sorts the sum). The time is measured by
    tests/benchmarks/test_bench_manufactured.py; here, the result and that one call builds the whole sum."""
    import sympy as sp

    terms = " + ".join(f"sin({i}*x)*t" for i in range(1, 2001))
    calls = []
    original = sp.Add.__new__

    def counting(cls, *args, **kwargs):
        calls.append(len(args))
        return original(cls, *args, **kwargs)

    sp.Add.__new__ = counting
    try:
        sym = to_sympy(parse_expression(terms))
    finally:
        sp.Add.__new__ = original
    sums = [count for count in calls if count > 1]  # adding one term at a time: 1 999 calls of 2
    assert sums == [2000], sums[:20]
    x, t = sp.symbols("x t", real=True)
    assert sym == sp.Add(*(sp.sin(i * x) * t for i in range(1, 2001)))
    assert to_sympy(parse_expression("x/2*y - 3*x/t + 1/3")) == sp.sympify("x/2*y - 3*x/t + 1/3",
                                                                          {"x": x, "y": sp.Symbol("y", real=True),
                                                                           "t": t})


# --- interfaces ----------------------------------------------------------------------------

def interface_case(T_left: str, T_right: str, h_c: float | None = None, k2: float = 4.0) -> str:
    contact = f"h_c = {h_c}\n" if h_c is not None else ""
    return (f"dim = 2\nextent = [1.0, 1.0]\nt_end = 0.05\n"
            f"materials = [ {{ k = 1.0, rho_c = 1.0 }}, {{ k = {k2}, rho_c = 2.0 }} ]\n"
            f"[interface]\nx = 0.5\n{contact}"
            + boundaries(left={"type": "dirichlet"}, right={"type": "robin", "h": 2.0},
                         bottom={"type": "neumann"}, top={"type": "neumann"})
            + f'[manufactured]\nT_left = "{T_left}"\nT_right = "{T_right}"\n')


def test_interface_flux_condition_fails_with_residual(tmp_path):
    path = write(tmp_path, interface_case("1 + x*exp(-t)", "1 + x*exp(-t)"))
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    text = str(err.value)
    assert "manufactured: interface condition k1 dT_left/dx = k2 dT_right/dx at x = a" in text
    assert "residual -3*exp(-t)" in text and "\n" not in text, text


def test_interface_continuity_fails_with_residual(tmp_path):
    path = write(tmp_path, interface_case("1 + y + 4*(x - 0.5)", "1.25 + (x - 0.5)"))
    with pytest.raises(CaseFileError, match=r"T_left = T_right at x = a .*residual y - 1/4 "):
        load_case_file(path)


def test_contact_condition_fails_with_residual(tmp_path):
    path = write(tmp_path, interface_case("2 - x", "1 - x", h_c=2.0, k2=1.0))
    with pytest.raises(CaseFileError, match=r"-k1 dT_left/dx = h_c \(T_left - T_right\) .*residual -1\b"):
        load_case_file(path)


def test_interface_pieces_and_materials(tmp_path):
    """Left expression for x <= a (the interface column), right beyond; the source per material."""
    problem = registry.get_case("mms-interface-2d")
    TL = parse_expression("1 + cos(y)*exp(-t) + 4*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)")
    TR = parse_expression("1 + cos(y)*exp(-t) + 1*(sin(2*(x - 0.5))*(1 + 0.5*y)*exp(-t) + (x - 0.5)*y*t)")
    y = np.linspace(0, 1, 11)
    for x0, T in ((0.25, TL), (0.5, TL), (0.75, TR)):
        x = np.full_like(y, x0)
        np.testing.assert_allclose(problem.exact(x, y, 0.03), T(x, y, 0.03), rtol=0, atol=1e-14)
    # the source at x = 0.25 is rho_c1 T_t - k1 lap T_left with rho_c1 = k1 = 1: at y = 0, t = 0
    # T_left = 1 + cos(y) + 4 sin(2(x - a))(1 + y/2): q = -1 - (16 sin(2(x-a)) - ... ) checked by sympy
    # against a finite difference of the left field
    d, x0, t = 1e-4, 0.25, 0.02
    x = np.full_like(y, x0)
    lap = (TL(x + d, y, t) - 2 * TL(x, y, t) + TL(x - d, y, t) + TL(x, y + d, t) - 2 * TL(x, y, t)
           + TL(x, y - d, t)) / d ** 2
    T_t = (TL(x, y, t + d) - TL(x, y, t - d)) / (2 * d)
    np.testing.assert_allclose(problem.source(x, y, t), T_t - lap, atol=1e-5)
    x = np.full_like(y, 0.75)
    lap = (TR(x + d, y, t) - 2 * TR(x, y, t) + TR(x - d, y, t) + TR(x, y + d, t) - 2 * TR(x, y, t)
           + TR(x, y - d, t)) / d ** 2
    T_t = (TR(x, y, t + d) - TR(x, y, t - d)) / (2 * d)
    np.testing.assert_allclose(problem.source(x, y, t), 2.0 * T_t - 4.0 * lap, atol=1e-5)


CONTACT = ("(2 - x)*exp(-t)*(1 + 0.5*y) + t*cos(y)", "(1.5 - x)*exp(-t)*(1 + 0.5*y) + t*cos(y)")


def test_contact_case_exact_right(tmp_path):
    path = write(tmp_path, interface_case(*CONTACT, h_c=2.0, k2=1.0))
    problem = load_case_file(path)
    assert problem.interface.h_c == 2.0
    y = np.linspace(0, 1, 5)
    a = np.full_like(y, 0.5)
    TL, TR = (parse_expression(f) for f in CONTACT)
    np.testing.assert_allclose(problem.exact(a, y, 0.02), TL(a, y, 0.02), atol=1e-14)
    np.testing.assert_allclose(problem.exact_right(a, y, 0.02), TR(a, y, 0.02), atol=1e-14)
    assert np.all(np.abs(problem.exact_right(a, y, 0.02) - problem.exact(a, y, 0.02)) > 0.1)


# --- --toml round trip and the report ---------------------------------------------------------

def fields_of(problem):
    out = {"initial": problem.initial, "source": problem.source, "exact": problem.exact}
    if problem.exact_right is not None:
        out["exact_right"] = problem.exact_right
    for edge in problem.edges:
        cond = problem.boundaries[edge]
        for name in ("value", "flux_in", "h", "T_inf"):
            if hasattr(cond, name):
                out[f"{edge}.{name}"] = getattr(cond, name)
    return out


@pytest.mark.parametrize("case", ["mms-neumann-2d", "mms-robin-corners-2d", "mms-robin-1d", "mms-interface-2d",
                                  "contact"])
def test_toml_round_trip(tmp_path, case):
    from sphfdm.references.cases import MMS_TOML

    text = interface_case(*CONTACT, h_c=2.0, k2=1.0) if case == "contact" else MMS_TOML[case]
    source = write(tmp_path, text, "made.toml")
    hand = write(tmp_path, manufactured_toml(source), "hand.toml")
    assert "[manufactured]" not in hand.read_text()
    a, b = load_case_file(source), load_case_file(hand)
    assert a.describe() == b.describe()
    assert (a.interface, a.material, a.t_end, a.t_start) == (b.interface, b.material, b.t_end, b.t_start)
    fa, fb = fields_of(a), fields_of(b)
    assert fa.keys() == fb.keys()
    x, y = interior_points()
    x = np.concatenate([x, [0.5, 0.5, 0.0, 1.0]])
    y = np.concatenate([y, [0.0, 1.0, 0.5, 0.5]]) * (a.dim == 2)
    for name in fa:
        for t in TIMES:
            assert np.array_equal(fa[name](x, y, t), fb[name](x, y, t)), name


def test_report_lists_every_derived_key(tmp_path):
    from sphfdm.references.cases import MMS_TOML

    report = manufacture_report(write(tmp_path, MMS_TOML["mms-interface-2d"]))
    for word in ("T_left = ", "T_right = ", "interface check T_left = T_right at x = a: residual 0",
                 "interface check k1 dT_left/dx = k2 dT_right/dx at x = a: residual 0", "initial T(",
                 "source  q = ", "exact   T = ", "boundary.left   dirichlet value = T = ",
                 "boundary.right  robin     h = 2.0, T_inf = T + (k/h) dT/dn = ", "boundary.bottom neumann"):
        assert word in report, word
    plain = write(tmp_path, SQUARE + NEUMANN_ALL + '[initial]\nT = "0"\n', "plain.toml")
    with pytest.raises(CaseFileError, match="no \\[manufactured\\] field"):
        manufacture_report(plain)


def test_printer_uses_only_the_whitelist():
    """Derivatives of where/min/max/abs come back as whitelisted text that evaluates like sympy."""
    import sympy as sp

    for text in ("where(x < 0.5, x**2, x/3)", "max(x, y)**2", "min(x, 1 - x)*exp(-t)", "abs(x - y)**3",
                 "sqrt(1 + x**2)/(2 + y)", "erf(x)*tanh(y) + log(1 + x) - erfc(t)"):
        sym = to_sympy(parse_expression(text))
        for variable in sp.symbols("x y", real=True):
            derivative = sp.diff(sym, variable)
            printed = parse_expression(to_text(derivative))
            f = sp.lambdify(sp.symbols("x y t", real=True), derivative, ["scipy", "numpy"])  # test side only
            x, y = RNG.uniform(0.05, 0.95, 50), RNG.uniform(0.05, 0.95, 50)
            np.testing.assert_allclose(printed(x, y, 0.3), np.broadcast_to(f(x, y, 0.3), x.shape), atol=1e-12)


# --- the builtin manufactured cases converge --------------------------------------------------

def linf(problem, n: int) -> float:
    from sphfdm.studies.norms import reference_values

    solution = registry.solve(problem, n, "sph-fdm")
    err = np.abs(solution.values - reference_values(solution, problem.exact))
    if solution.interface is not None:
        right = reference_values(solution, problem.exact_right or problem.exact)
        err = np.maximum(err, np.abs(np.asarray(solution.interface.T_right) - right))
    return float(np.max(err))


@pytest.mark.parametrize("case, levels", [("mms-neumann-2d", (33, 65)), ("mms-robin-corners-2d", (33, 65)),
                                          ("mms-robin-1d", (81, 161)), ("mms-interface-2d", (33, 65))])
def test_builtin_manufactured_cases_converge(case, levels):
    """sph-fdm L-inf order on the finest pair within 0.3 of 2 (measured 1.99, 2.00, 2.00, 1.99)."""
    problem = registry.get_case(case)
    coarse, fine = (linf(problem, n) for n in levels)
    order = math.log(coarse / fine) / math.log((levels[1] - 1) / (levels[0] - 1))
    assert abs(order - 2.0) <= 0.3, f"{case}: order {order:.3f} ({coarse:.3e} -> {fine:.3e})"


def test_exact_gradient_matches_finite_differences():
    """The exact solution of a manufactured case carries its symbolic gradient (tolerance 1e-7
    for central differences of step 1e-5)."""
    for case in ("mms-neumann-2d", "mms-robin-corners-2d", "mms-robin-1d", "mms-interface-2d"):
        problem = registry.get_case(case)
        x, y = interior_points(50)
        y = y * (problem.dim == 2)
        d, t = 1e-5, 0.02
        gx, gy = problem.exact.grad(x, y, t)
        np.testing.assert_allclose(gx, (problem.exact(x + d, y, t) - problem.exact(x - d, y, t)) / (2 * d), atol=1e-7)
        if problem.dim == 2:
            np.testing.assert_allclose(gy, (problem.exact(x, y + d, t) - problem.exact(x, y - d, t)) / (2 * d),
                                       atol=1e-7)
        else:
            assert np.all(gy == 0)


def test_polar_and_bessel_functions_derive_and_print_in_the_whitelist():
    """atan2, hypot and j0 j1 y0 y1 convert to sympy (hypot as sqrt(a**2 + b**2)) and their
    first and second derivatives print back as whitelisted text that evaluates like sympy (J_2,
    Y_2, ... of the derivatives of j1, y1 are reduced to orders 0 and 1 by the recurrence)."""
    import sympy as sp

    symbols = sp.symbols("x y t", real=True)
    for text in ("atan2(y - 0.5, x + 1)", "hypot(x + 1, y)**(2/3)", "j0(2*x + y)*exp(-t)", "j1(3*hypot(x, y + 1))",
                 "y0(x + 1) + y1(1 + x*y)"):
        sym = to_sympy(parse_expression(text))
        for derivative in (sym, sp.diff(sym, symbols[0]), sp.diff(sym, symbols[0], 2) + sp.diff(sym, symbols[1], 2)):
            printed = parse_expression(to_text(derivative))
            f = sp.lambdify(symbols, derivative, ["scipy", "numpy"])  # test side only
            x, y = RNG.uniform(0.05, 0.95, 50), RNG.uniform(0.05, 0.95, 50)
            np.testing.assert_allclose(printed(x, y, 0.3), np.broadcast_to(f(x, y, 0.3), x.shape), rtol=1e-11,
                                       atol=1e-12)
    assert to_text(to_sympy(parse_expression("hypot(x, y)"))) == "sqrt(x**2 + y**2)"


# --- 3D, and the 1D/2D texts unchanged --------------------------------------------------------

CUBE = """
dim = 3
extent = [1.0, 1.0, 0.8]
t_end = 0.05
[material]
k = 2.5
rho_c = 0.7
"""
FACE_NORMALS = {"left": (0, -1), "right": (0, 1), "bottom": (1, -1), "top": (1, 1), "front": (2, -1), "back": (2, 1)}
"""Face -> (axis, sign of its outward normal)."""


def test_derived_1d_and_2d_texts_are_unchanged(tmp_path):
    """The report, the --toml text and the gradient of every builtin 1D and 2D manufactured case
    are, character for character, those derived before the derivation learnt z (stored in
    tests/data/manufactured_texts_1d_2d.json, written by the code of commit 7cc78f0)."""
    from pathlib import Path

    from sphfdm.references.cases import MMS_TOML
    from sphfdm.references.cases.curved import HOLE_TOML

    stored = json.loads((Path(__file__).parent / "data" / "manufactured_texts_1d_2d.json").read_text())
    texts = {name: text for name, text in MMS_TOML.items() if name != "mms-3d"}
    texts["hole-neumann-2d"] = 'name = "hole-neumann-2d"\n' + HOLE_TOML
    assert sorted(stored) == sorted(texts)
    for name, text in texts.items():
        path = tmp_path / "case.toml"
        path.write_text(text)
        exact = load_case_file(path).exact
        now = {"gradient": [exact.grad_x.source, exact.grad_y.source],
               "report": manufacture_report(path).replace(str(path), "CASE"), "toml": manufactured_toml(path)}
        assert now == stored[name], name


@pytest.mark.parametrize("kind", ["neumann", "robin"])
def test_signs_of_every_face_against_finite_differences_3d(tmp_path, kind):
    """On each of the six faces (normals -x, +x, -y, +y, -z, +z) the derived Neumann flux is
    +k dT/dn and the Robin T_inf is T + (k/h) dT/dn; the source is rho_c T_t - k lap T with the
    z term (central differences of step 1e-4: tolerance 1e-6 for first, 1e-4 for second
    derivatives)."""
    field = "1 + sin(x + 2*y - z)*exp(-t) + x*y*z*t"
    spec = {"type": kind, "h": "1 + 0.5*x + 0.25*z"} if kind == "robin" else {"type": kind}
    made = load_case_file(write(tmp_path, CUBE + boundaries(**dict.fromkeys(FACE_NORMALS, spec))
                                + f'[manufactured]\nT = "{field}"\n'))
    field_at, k, rc, t, d = Field.expression(field).at, 2.5, 0.7, 0.02, 1e-4
    L = np.array([1.0, 1.0, 0.8])
    steps = np.eye(3) * d
    for face, (axis, sign) in FACE_NORMALS.items():
        p = RNG.uniform(0.0, 1.0, (30, 3)) * L
        p[:, axis] = 0.0 if sign < 0 else L[axis]
        dTdn = sign * (field_at(p + steps[axis], t) - field_at(p - steps[axis], t)) / (2 * d)
        cond = made.boundaries[face]
        if kind == "neumann":
            np.testing.assert_allclose(cond.flux_in.at(p, t), k * dTdn, atol=1e-6, err_msg=face)
        else:
            np.testing.assert_allclose(cond.T_inf.at(p, t), field_at(p, t) + k / cond.h.at(p, t) * dTdn,
                                       atol=1e-6, err_msg=face)
    p = RNG.uniform(0.05, 0.95, (30, 3)) * L
    lap = sum(field_at(p + e, t) - 2 * field_at(p, t) + field_at(p - e, t) for e in steps) / d ** 2
    T_t = (field_at(p, t + d) - field_at(p, t - d)) / (2 * d)
    np.testing.assert_allclose(made.source.at(p, t), rc * T_t - k * lap, atol=1e-4)
    grads = made.exact.grad(p[:, 0], p[:, 1], t, z=p[:, 2])
    for g, e in zip(grads, steps):
        np.testing.assert_allclose(g, (field_at(p + e, t) - field_at(p - e, t)) / (2 * d), atol=1e-6)


def test_manufactured_3d_report_and_round_trip(tmp_path):
    """``sphfdm manufacture`` in 3D: the report names x, y, z and every face; the --toml text
    loads to the same data (compared bit for bit at 3D points)."""
    from sphfdm.references.cases import MMS_TOML

    source = write(tmp_path, MMS_TOML["mms-3d"], "made.toml")
    report = manufacture_report(source)
    assert "initial T(x, y, z, t_start = 0.0) = " in report
    for face in FACE_NORMALS:
        assert f"boundary.{face:<6} " in report, face
    hand = write(tmp_path, manufactured_toml(source), "hand.toml")
    a, b = load_case_file(source), load_case_file(hand)
    assert a.describe() == b.describe() and a.dim == b.dim == 3
    fa, fb = fields_of(a), fields_of(b)
    assert fa.keys() == fb.keys()
    p = RNG.uniform(0.0, 1.0, (60, 3))
    for name in fa:
        for t in TIMES:
            assert np.array_equal(fa[name].at(p, t), fb[name].at(p, t)), name
