"""The expression language of the spec: the whitelist, the number rules, the model's
reading and the exact reading that finds the zeros float rounding hides.

Expected values come from Python's own float arithmetic (math) and from exact rational
arithmetic (fractions), never from the parser under test.
"""

import math
from fractions import Fraction

import pytest
import sympy as sp

from reducedmech.expr import (
    MAX_LENGTH,
    ExpressionError,
    exact_number,
    exact_value,
    is_zero,
    parse_expression,
    real_value,
    used_names,
)

L, a = sp.Symbol("L", real=True), sp.Symbol("a", real=True)
SYMS = {"L": L, "a": a}


def refused(text, symbols=SYMS):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, symbols)
    return str(info.value), info.value.hint


# -- the whitelist: every construct outside numbers, names, + - * / **, () and the functions --------------------
REFUSED = [
    ("L.real", "attribute access"),
    ("__import__('os').system('touch PWNED')", "attribute access"),
    ("open('PWNED', 'w')", "calls 'open', which is not an allowed function"),
    ("exp(L)", "calls 'exp', which is not an allowed function"),
    ("(lambda: 1)()", "uses lambda"),
    ("lambda: 1", "uses lambda"),
    ("[x for x in (1, 2)]", "comprehensions"),
    ("sum(x for x in (1, 2))", "calls 'sum'"),
    ("sqrt(x for x in (1, 2))", "comprehensions"),
    ("{x: 1 for x in (1,)}", "comprehensions"),
    ("f'{L}'", "f-strings"),
    ("L[0]", "subscripts"),
    ("L[1:2]", "subscripts"),
    ("(y := 2)", "assignments (':=')"),
    ("sqrt(*L)", "'*' unpacking"),
    ("L if L else 1", "'if ... else'"),
    ("L < 1", "comparisons"),
    ("L and 1", "'and'/'or'"),
    ("'abc'", "strings"),
    ("b'abc'", "strings"),
    ("L % 2", "'%'"),
    ("L // 2", "'//'"),
    ("~L", "'~'"),
    ("not L", "'not'"),
    ("L @ L", "'@'"),
    ("L << 1", "'<<'"),
    ("[1, 2]", "lists"),
    ("(1, 2)", "tuples"),
    ("{1}", "sets"),
    ("{1: 2}", "dicts"),
    ("...", "the constant Ellipsis"),
    ("True", "the constant True"),
    ("None", "the constant None"),
    ("3j", "the constant 3j"),
    ("await L", "'await'"),
    ("(yield)", "'yield'"),
    ("sqrt(x=L)", "takes no keyword arguments"),
    ("sqrt(L, L)", "sqrt() takes 1 argument, got 2"),
    ("atan2(L)", "atan2() takes 2 arguments, got 1"),
    ("sqrt", "names an unknown parameter 'sqrt'"),
    ("LL", "names an unknown parameter 'LL'"),
    ("8*L)", "does not parse"),
]


@pytest.mark.parametrize("text,fragment", REFUSED, ids=[t for t, _ in REFUSED])
def test_whitelist_refuses(text, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    message, hint = refused(text)
    assert fragment in message, message
    assert hint
    assert not (tmp_path / "PWNED").exists()


def test_hints_name_the_fix():
    assert refused("sqrt")[1] == "sqrt is a function: call it, e.g. sqrt(x)"
    assert refused("LL")[1] == "did you mean 'L'?"
    assert refused("sqrtt(L)")[1] == "did you mean 'sqrt'?"
    # a parameter named like a Python keyword cannot appear in an expression: the hint says why
    msg, hint = refused("2*class", {"class": sp.Symbol("class")})
    assert "does not parse" in msg and "'class' is a Python keyword" in hint


# -- the text: ASCII only (Python would NFKC-normalise a full-width letter), no control characters ---------------
@pytest.mark.parametrize("text,shown", [
    ("\uff41", "U+FF41"),           # full-width a: Python's parser reads it as a
    ("2*\uff2c", "U+FF2C"),         # full-width L
    ("L\u00b2", "U+00B2"),          # superscript two
    ("L\u00a0", "U+00A0"),          # no-break space, which str.strip would remove
    ("\u0430", "U+0430"),           # Cyrillic a
    ("L*\ud800", "U+D800"),         # a lone surrogate (JSON can hold one)
])
def test_non_ascii_is_refused_naming_the_character(text, shown):
    message, hint = refused(text, {"a": a, "L": L})
    assert "non-ASCII character" in message and shown in message
    assert "ASCII" in hint


def test_full_width_letter_would_be_read_as_ascii_by_python():
    """The reason for the rule: ast folds the full-width letter into a known name."""
    import ast

    assert ast.parse("\uff41", mode="eval").body.id == "a"
    assert "non-ASCII" in refused("\uff41")[0]


@pytest.mark.parametrize("text", ["L\x00", "L\x1b", "L\x7f", "L\x0b"])
def test_control_characters_are_refused(text):
    assert "control character" in refused(text)[0]


def test_newlines_and_tabs_inside_brackets_are_fine():
    e = parse_expression("(3*L\n +\t2)", SYMS)
    assert real_value(e, {L: 0.1})[0] == 3 * 0.1 + 2


def test_length_limit():
    ok = "+".join(["L"] * (MAX_LENGTH // 2))  # 999 characters
    assert len(ok) <= MAX_LENGTH
    parse_expression(ok, SYMS)
    msg, _ = refused("L+" * (MAX_LENGTH // 2) + "L")
    assert f"at most {MAX_LENGTH}" in msg


@pytest.mark.parametrize("text", ["", "   ", "\n"])
def test_empty(text):
    assert "the expression is empty" in refused(text)[0]


# -- numbers: decimal, finite, within [1e-300, 1e300] --------------------------------------------------------------
@pytest.mark.parametrize("text,fragment", [
    ("0x10", "the number '0x10' is not written in decimal"),
    ("0o7", "not written in decimal"),
    ("0b101", "not written in decimal"),
    ("1_000", "not written in decimal"),
    ("1e400", "the number 1e400 is too large"),
    ("2e300*L", "the number 2e300 is too large"),
    ("1e-400", "the number 1e-400 is too small"),
    ("1e-330", "the number 1e-330 is too small"),
    ("10**1000", "the power with exponent 1000 is too large"),
    ("L**101", "the power with exponent 101 is too large"),
    ("(2**100)**100", "too large"),
    ("10**10**10", "too large"),
])
def test_number_rules(text, fragment):
    assert fragment in refused(text)[0]


@pytest.mark.parametrize("value,fragment", [
    (True, "a boolean is not a number"),
    (None, "got null"),
    ([1], "got a list"),
    ({"a": 1}, "got a table"),
    (float("nan"), "nan is not a finite number"),
    (float("inf"), "inf is not a finite number"),
    (10**400, "is too large"),
])
def test_number_values(value, fragment):
    with pytest.raises(ExpressionError) as info:
        parse_expression(value, SYMS)
    assert fragment in str(info.value)


def test_values_of_the_model_reading_match_float_arithmetic():
    cases = [
        ("3*L + 2.5e-3", 3 * 0.1 + 2.5e-3),
        ("-L/2", -0.1 / 2),
        ("sqrt(2)*L", math.sqrt(2) * 0.1),
        ("atan2(L, -a)", math.atan2(0.1, -0.06)),
        ("abs(a - L)**1.5", abs(0.06 - 0.1) ** 1.5),
        ("sin(pi/6) + cos(L) * tan(a)", math.sin(math.pi / 6) + math.cos(0.1) * math.tan(0.06)),
        ("1e300 * 1e-300", 1.0),
        (".5 + 1. + 2E+2", 0.5 + 1.0 + 200.0),
    ]
    for text, expected in cases:
        v, why = real_value(parse_expression(text, SYMS), {L: 0.1, a: 0.06})
        assert why is None
        assert v == pytest.approx(expected, rel=1e-14, abs=1e-300), text


def test_large_numbers_stay_floats_in_the_model():
    """A 301-digit integer inside sin() would reach the generated code as a Python int."""
    e = parse_expression("sin(1e300)", {})
    assert isinstance(e, sp.Float) and -1 <= float(e) <= 1
    assert isinstance(parse_expression("1e300", {}), sp.Float)
    e = parse_expression(2**60, {})
    assert isinstance(e, sp.Float) and float(e) == 2.0**60
    assert parse_expression(3, {}) == sp.Integer(3) and parse_expression(2.0, {}) == sp.Integer(2)


def test_real_value_reports_why():
    assert "undefined or infinite" in real_value(parse_expression("L/0", SYMS), {L: 0.1})[1]
    assert "not a real number" in real_value(parse_expression("sqrt(-L)", SYMS), {L: 0.1})[1]
    assert "depends on L" in real_value(parse_expression("2*L", SYMS))[1]


def test_used_names():
    assert set(used_names("sqrt(L)*a + pi - L")) == {"L", "a", "pi"}
    assert used_names(3.5) == []


# -- the exact reading ---------------------------------------------------------------------------------------
def R(text):
    """A decimal text as an exact rational, by the standard library."""
    f = Fraction(text)
    return sp.Rational(f.numerator, f.denominator)


def test_the_float_residue_the_exact_reading_exists_for():
    assert 0.15 - 0.1 - 0.05 != 0  # floats: a residue of about 1e-17 hides the zero


def test_decimal_numbers_are_read_exactly():
    assert exact_value("0.15 - 0.1", {}) == R("0.15") - R("0.1") == sp.Rational(1, 20)
    assert exact_value("0.1 + 0.2", {}) == R("0.3")
    assert exact_value("2.5e-3 * 4", {}) == sp.Rational(1, 100)
    assert exact_value(0.1, {}) == R("0.1")  # a float from its shortest decimal text
    assert exact_number(7) == sp.Integer(7)
    assert exact_value("L*3", {"L": R("0.1")}) == R("0.3")


def test_division_by_an_exact_zero_names_the_divisor():
    r = exact_value("0.15 - 0.1", {})
    with pytest.raises(ExpressionError) as info:
        exact_value("m/(r - 0.05)", {"m": sp.Integer(4), "r": r})
    assert "divides by 'r - 0.05', which is exactly 0" in str(info.value)
    # the model's float reading of the same parameters sees no zero
    v, why = real_value(parse_expression("4/(r - 0.05)", {"r": sp.Symbol("r")}), {sp.Symbol("r"): 0.15 - 0.1})
    assert why is None and abs(v) > 1e16


@pytest.mark.parametrize("text", [
    "1/0",
    "1/(L - L)",
    "1/(sqrt(2)**2 - 2)",
    "1/sin(pi)",
    "1/(cos(1)**2 + sin(1)**2 - 1)",   # zero, but not simplified by SymPy: found at 200 digits
    "1/(sqrt(L)**2 - L)",
    "0**-1",
    "(L - 0.1)**-2",
    "1/(atan2(1, 1) - pi/4)",
    "L*0/0",
])
def test_zero_divisors_are_found(text):
    with pytest.raises(ExpressionError) as info:
        exact_value(text, {"L": R("0.1")})
    assert "which is exactly 0" in str(info.value)


def test_atan2_of_zero_zero():
    with pytest.raises(ExpressionError, match=r"atan2\(0, 0\) is undefined"):
        exact_value("atan2(L - 0.1, 0)", {"L": R("0.1")})


@pytest.mark.parametrize("text", ["1/1e-100", "1/(L - 0.1000000000000000001)", "1/sin(1e-100)",
                                  "1/(sqrt(2) - 1.41421356)"])
def test_small_divisors_that_are_not_zero_pass(text):
    assert not is_zero(exact_value(text, {"L": R("0.1")}))


def test_unknown_state_values_propagate():
    names = {"T0": sp.Integer(5), "w0": sp.Integer(100), "dphi": None, "t": sp.Integer(0)}
    assert exact_value("T0*(1 - dphi/w0)", names) is None
    assert exact_value("T0/dphi", names) is None         # a divisor of the state is not known before assembly
    with pytest.raises(ExpressionError, match="and t = 0"):
        exact_value("T0/t", names)
    with pytest.raises(ExpressionError, match="divides by 'w0 - w0'"):
        exact_value("dphi/(w0 - w0)", names)


def test_is_zero():
    assert is_zero(sp.Integer(0)) and not is_zero(sp.Rational(1, 10**300))
    assert is_zero(sp.Float("1e-130", 200)) and not is_zero(sp.Float("1e-110", 200))
    assert not is_zero(sp.zoo) and not is_zero(sp.nan)


def test_exact_reading_is_bounded():
    """Chained powers of a parameter cannot grow an exact rational without bound: past
    the digit budget the value is carried at 200 digits."""
    import time

    p = R("1.0000001")
    start = time.perf_counter()
    for _ in range(6):
        p = exact_value("p**100", {"p": p})
    assert time.perf_counter() - start < 5
    assert isinstance(p, sp.Float)
    expected_log10 = 100**6 * math.log1p(1e-7) / math.log(10)  # p = 1.0000001**(1e12), beyond a float
    assert float(sp.log(p, 10)) == pytest.approx(expected_log10, rel=1e-9)
