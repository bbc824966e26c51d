"""Property-based tests: random input never crashes with anything but our own errors."""

from pathlib import Path

import pytest
import sympy
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aej.errors import SpecError
from codegen.expressions import ExpressionError, parse_expression
from codegen.spec import load_spec

NAMES = ["x", "y", "d1", "d3"]
SYMBOLS = {n: sympy.Symbol(n, real=True) for n in NAMES}

ALPHABET = "xyd13 +-*/()0123456789.e_,sqrtcoinexplgabdfu[]{}:'\"=<>!@#%^&|~\\\n\t"


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet=ALPHABET, max_size=60))
def test_random_text_parses_or_is_refused(text):
    try:
        expr = parse_expression(text, SYMBOLS)
    except ExpressionError:
        return
    assert isinstance(expr, sympy.Basic)
    assert expr.free_symbols <= set(SYMBOLS.values())


# A formula as (text, sympy built by hand from the same tree).
leaves = st.one_of(
    st.sampled_from(NAMES).map(lambda n: (n, SYMBOLS[n])),
    st.integers(0, 50).map(lambda v: (str(v), sympy.Integer(v))),
    st.sampled_from(["0.5", "1.25", "2.0"]).map(lambda v: (v, sympy.Float(float(v)))),
    st.just(("pi", sympy.pi)),
)


def _atan2(a, b):
    """sympy's atan2, except that an undefined argument (atan2(0, 0) = nan inside) gives
    nan instead of raising, so that the test below skips such formulas as it skips others."""
    if a.has(sympy.nan, sympy.zoo) or b.has(sympy.nan, sympy.zoo):
        return sympy.nan
    return sympy.atan2(a, b)


def _extend(children):
    binary = st.tuples(children, st.sampled_from(["+", "-", "*"]), children).map(
        lambda t: (f"({t[0][0]} {t[1]} {t[2][0]})",
                   {"+": lambda a, b: a + b, "-": lambda a, b: a - b,
                    "*": lambda a, b: a * b}[t[1]](t[0][1], t[2][1])))
    power = st.tuples(children, st.integers(0, 4)).map(
        lambda t: (f"({t[0][0]})**{t[1]}", t[0][1] ** t[1]))
    divide = st.tuples(children, st.integers(1, 9)).map(
        lambda t: (f"({t[0][0]})/{t[1]}", t[0][1] / t[1]))
    call = st.tuples(st.sampled_from(["sin", "cos", "exp", "atan", "sqrt"]), children).map(
        lambda t: (f"{t[0]}({t[1][0]})", getattr(sympy, t[0])(t[1][1])))
    atan2 = st.tuples(children, children).map(
        lambda t: (f"atan2({t[0][0]}, {t[1][0]})", _atan2(t[0][1], t[1][1])))
    negate = children.map(lambda c: (f"-({c[0]})", -c[1]))
    return st.one_of(binary, power, divide, call, atan2, negate)


formulas = st.recursive(leaves, _extend, max_leaves=12)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas)
def test_accepted_formulas_equal_sympy_built_by_hand(formula):
    text, expected = formula
    try:
        parsed = parse_expression(text, SYMBOLS)
    except ExpressionError as exc:
        # Only the limits may refuse a well-formed formula: sizes, and constants that are
        # not finite real numbers (sqrt(-1), say).
        assert any(word in str(exc) for word in ("too", "infinite", "division by zero",
                                                 "complex constant", "not real", "finite"))
        return
    if parsed.has(sympy.zoo, sympy.nan) or expected.has(sympy.zoo, sympy.nan):
        return
    assert parsed == expected or sympy.simplify(parsed - expected) == 0


GOOD = (Path(__file__).resolve().parents[1] / "robots" / "planar_4p.yaml").read_text()

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10, 10),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
documents = st.recursive(scalars, lambda c: st.one_of(
    st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=4)), max_leaves=20)


@settings(max_examples=200, deadline=None)
@given(documents)
def test_random_yaml_documents_are_refused_cleanly(data):
    text = yaml.safe_dump(data)
    try:
        load_spec("random.yaml", text)
    except SpecError as exc:
        assert str(exc).startswith("random.yaml")
        assert "\n" not in str(exc)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, GOOD.count("\n") - 1), st.text(alphabet=ALPHABET + "&*!|>", max_size=20),
       st.booleans())
def test_mutated_robot_files_load_or_are_refused_cleanly(line, replacement, whole):
    lines = GOOD.splitlines()
    if whole:
        lines[line] = replacement
    else:
        head, sep, _ = lines[line].partition(":")
        lines[line] = f"{head}{sep} {replacement}" if sep else replacement
    try:
        spec = load_spec("mutated.yaml", "\n".join(lines) + "\n")
    except SpecError as exc:
        assert str(exc).startswith("mutated.yaml")
        return
    assert spec.r == spec.n - spec.m


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_random_text_as_yaml_is_refused_cleanly(text):
    try:
        load_spec("text.yaml", text)
    except SpecError:
        return
    pytest.fail("random text accepted as a robot file")
