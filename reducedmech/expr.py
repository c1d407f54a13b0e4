"""Safe parsing of the spec's numeric expressions into SymPy, without ``eval``.

Only numbers, parameter names, ``+ - * / **``, parentheses and a few functions are
accepted; anything else (attribute access, calls of other names, subscripts, strings,
lambdas, comprehensions) is rejected by a walk over the syntax tree before anything is
built, let alone run. The text must be ASCII: Python's parser would NFKC-normalise a
full-width ``ａ`` into ``a``. Numbers are decimal (no ``0x``, no ``_``) of magnitude 0
or between :data:`MIN_NUMBER` and :data:`MAX_NUMBER`. Exponents are bounded so that an
expression cannot make SymPy compute a gigantic exact integer (``10**10**10``).

Two readings of one expression:

- :func:`parse_expression`, the model's: a SymPy expression of the parameter symbols,
  with floats for the decimal numbers (what the derivation uses);
- :func:`exact_value`, the checks': the value at given exact parameter values, each
  decimal number read from its text as a rational (``0.15 - 0.1`` is exactly ``1/20``),
  so that a zero that float rounding would hide is found. Irrational steps (``sqrt``,
  ``sin``, ``pi``, ...) are carried at :data:`EXACT_DIGITS` significant digits, and
  :func:`is_zero` counts such a value as zero within :data:`ZERO_BELOW`. A division by
  an exact zero is an :class:`ExpressionError` naming the divisor.
"""

import ast
import difflib
import keyword
import math
import re

import sympy as sp

__all__ = [
    "ExpressionError",
    "parse_expression",
    "real_value",
    "exact_value",
    "exact_number",
    "is_zero",
    "check_text",
    "decimal_number",
    "used_names",
    "FUNCTIONS",
    "CONSTANTS",
    "MAX_LENGTH",
    "MAX_EXPONENT",
    "MAX_NUMBER",
    "MIN_NUMBER",
    "EXACT_DIGITS",
    "ZERO_BELOW",
]

FUNCTIONS = {
    "sqrt": sp.sqrt,
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "atan2": sp.atan2,
    "abs": sp.Abs,
}
#: Number of arguments of each function.
ARITY = {"sqrt": 1, "sin": 1, "cos": 1, "tan": 1, "atan2": 2, "abs": 1}
CONSTANTS = {"pi": sp.pi}
#: The longest expression string accepted [characters].
MAX_LENGTH = 1000
#: The largest exponent (in absolute value) of a power with a numeric exponent.
MAX_EXPONENT = 100
#: The largest magnitude of a number (a literal, or a power of numbers).
MAX_NUMBER = 1e300
#: The smallest magnitude of a non-zero number (below it a float loses it).
MIN_NUMBER = 5e-324  # the smallest double: below it a number vanishes
#: Significant digits of the irrational steps of :func:`exact_value`.
EXACT_DIGITS = 200
#: :func:`is_zero` counts a value carried at EXACT_DIGITS digits as zero below this.
ZERO_BELOW = sp.Float("1e-120", EXACT_DIGITS)

# Integers and rationals up to this size stay exact in the model's expressions; beyond
# it they become floats (a 300-digit integer inside sin() would reach the generated
# code as a Python int that no float routine takes).
_EXACT_INT_LIMIT = 2**53
# Beyond this many digits (numerator or denominator) an exact value is carried at
# EXACT_DIGITS digits instead: chained powers of parameters cannot grow without bound.
_EXACT_DIGIT_BUDGET = 2000
_DECIMAL = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_CONTROL_OK = "\t\n\r"

_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}
_OPERATOR_TEXT = {
    ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>",
    ast.BitOr: "|", ast.BitXor: "^", ast.BitAnd: "&", ast.Invert: "~", ast.Not: "not",
}
_CONSTRUCTS = {
    ast.Attribute: "attribute access ('.')",
    ast.Subscript: "subscripts ('[...]')",
    ast.Slice: "subscripts ('[...]')",
    ast.Lambda: "lambda",
    ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions",
    ast.JoinedStr: "f-strings",
    ast.FormattedValue: "f-strings",
    ast.NamedExpr: "assignments (':=')",
    ast.Compare: "comparisons",
    ast.BoolOp: "'and'/'or'",
    ast.IfExp: "'if ... else'",
    ast.List: "lists",
    ast.Tuple: "tuples",
    ast.Set: "sets",
    ast.Dict: "dicts",
    ast.Starred: "'*' unpacking",
    ast.Await: "'await'",
    ast.Yield: "'yield'",
    ast.YieldFrom: "'yield'",
}
_ALLOWED = f"use numbers, parameters, + - * / **, parentheses, pi and {', '.join(FUNCTIONS)}"


class ExpressionError(ValueError):
    """An expression that does not parse, names something unknown or uses a construct
    that is not allowed. ``hint`` says what to do."""

    def __init__(self, message, hint=None):
        self.hint = hint
        super().__init__(message)


def _check_magnitude(x, shown, decimal=False):
    """A number's magnitude must be 0 or within [MIN_NUMBER, MAX_NUMBER]. A ``decimal``
    text that reads as infinite overflowed (1e400)."""
    if not math.isfinite(x) and not decimal:
        raise ExpressionError(f"{shown} is not a finite number", "give a finite number")
    if not abs(x) <= MAX_NUMBER:
        raise ExpressionError(f"the number {shown} is too large (at most {MAX_NUMBER:g} in magnitude)",
                              "give a finite number; see docs/spec.md for the caps of each field")
    if x != 0 and abs(x) < MIN_NUMBER:
        raise ExpressionError(f"the number {shown} is too small (0, or at least {MIN_NUMBER:g} in magnitude)",
                              "give 0 or a larger number")


def decimal_number(literal):
    """The float of an unsigned decimal number text (``12``, ``0.5``, ``2.5e-3``), of
    magnitude 0 or within [MIN_NUMBER, MAX_NUMBER]; an ExpressionError otherwise (also
    for a text that reads as 0 or infinity only because a float cannot hold it)."""
    if not _DECIMAL.fullmatch(literal):
        raise ExpressionError(f"the number {literal!r} is not written in decimal",
                              "write numbers like 12, 0.5 or 2.5e-3 (no 0x, 0o, 0b, no '_')")
    x = float(literal)
    if x == 0 and any(c in "123456789" for c in re.split(r"[eE]", literal)[0]):
        raise ExpressionError(f"the number {literal} is too small (0, or at least {MIN_NUMBER:g} in magnitude)",
                              "give 0 or a larger number")
    _check_magnitude(x, literal, decimal=True)
    return x


def _check_value_type(value):
    if isinstance(value, bool):
        raise ExpressionError("a boolean is not a number", "give a number or an expression string")
    if not isinstance(value, (int, float, str)):
        got = "a table" if isinstance(value, dict) else "a list" if isinstance(value, (list, tuple)) \
            else "null" if value is None else type(value).__name__
        raise ExpressionError(f"expected a number or an expression string, got {got}",
                              "give a number or an expression string such as \"3*L\"")


def _tame(x):
    """The model's form of a number: small integers and rationals stay exact, larger
    ones become 17-digit floats."""
    if isinstance(x, sp.Rational) and (abs(x.p) > _EXACT_INT_LIMIT or x.q > _EXACT_INT_LIMIT):
        return sp.Float(x, 17)
    return x


def _number(value):
    """A numeric (not string) spec value as the model's SymPy number."""
    if isinstance(value, int):
        if abs(value) > 10**301:  # compared as integers: float(value) would overflow
            raise ExpressionError(f"the integer {str(value)[:20]}... ({len(str(abs(value)))} digits) is too large",
                                  f"give a finite number (at most {MAX_NUMBER:g} in magnitude)")
        _check_magnitude(float(value), str(value))
        return _tame(sp.Integer(value))
    _check_magnitude(value, repr(value))
    if value == int(value) and abs(value) <= _EXACT_INT_LIMIT:
        return sp.Integer(int(value))
    return sp.Float(repr(value), 17)


def exact_number(value):
    """A numeric (not string) spec value as an exact rational: an integer as itself, a
    float from its shortest decimal text (``repr``: ``0.1`` is ``1/10``)."""
    _check_value_type(value)
    if isinstance(value, str):
        raise TypeError("exact_number takes a number; use exact_value for an expression")
    _number(value)  # the same checks as the model's reading
    return sp.Integer(value) if isinstance(value, int) else sp.Rational(repr(value))


def check_text(value):
    """Refuse an expression text with a non-ASCII or a control character, naming it."""
    for i, ch in enumerate(value):
        if not ch.isascii():
            raise ExpressionError(
                f"expression {value!r} holds the non-ASCII character {ch!r} (U+{ord(ch):04X}) at column {i + 1}",
                "write expressions in ASCII: a full-width or accented letter would be read as another name")
        if (ord(ch) < 32 or ord(ch) == 127) and ch not in _CONTROL_OK:
            raise ExpressionError(
                f"expression {value!r} holds the control character U+{ord(ch):04X} at column {i + 1}",
                "remove it: an expression is numbers, names, operators and parentheses")


def _tree(value, names):
    """The checked syntax tree of an expression text (``names``: the names it may use)."""
    check_text(value)
    text = value.strip()
    if not text:
        raise ExpressionError("the expression is empty", "give a number or an expression string such as \"3*L\"")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"the expression is {len(text)} characters long (at most {MAX_LENGTH})",
                              "use parameters to shorten it")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        col = f" at column {exc.offset}" if exc.offset else ""
        words = [w for w in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", text) if keyword.iskeyword(w) and w in names]
        hint = (f"{words[0]!r} is a Python keyword: an expression cannot name it; rename the parameter"
                if words else _ALLOWED)
        raise ExpressionError(f"expression {value!r} does not parse ({exc.msg}{col})", hint) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(f"expression {value!r} does not parse ({exc.__class__.__name__})", _ALLOWED) from None
    try:
        _check(tree.body, names, value, text)
    except RecursionError:
        raise ExpressionError(f"expression {value!r} is nested too deeply", "simplify it") from None
    return tree.body, text


def used_names(value):
    """The names (not the functions) an accepted expression text uses, each once."""
    if not isinstance(value, str):
        return []
    tree = ast.parse(value.strip(), mode="eval")
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return list(dict.fromkeys(n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in calls))


def parse_expression(value, symbols):
    """Turn a spec value (number or expression string) into the model's SymPy expression.

    Parameters
    ----------
    value : int, float or str
        The spec's value.
    symbols : dict[str, sympy.Symbol]
        The names an expression may use (the parameters).

    Raises
    ------
    ExpressionError
        Nothing of the expression is run: the whole syntax tree is checked first.
    """
    _check_value_type(value)
    if not isinstance(value, str):
        return _number(value)
    node, text = _tree(value, symbols)
    try:
        return _convert(node, symbols, value, text)
    except RecursionError:
        raise ExpressionError(f"expression {value!r} is nested too deeply", "simplify it") from None


def _disallowed(node, text):
    if isinstance(node, ast.Call):
        f = node.func
        if isinstance(f, ast.Name):
            close = difflib.get_close_matches(f.id, list(FUNCTIONS), n=1)
            raise ExpressionError(
                f"expression {text!r} calls {f.id!r}, which is not an allowed function",
                f"did you mean {close[0]!r}?" if close else _ALLOWED)
        what = _CONSTRUCTS.get(type(f), "a call of a computed function")
        raise ExpressionError(f"expression {text!r} uses {what}, which is not allowed", _ALLOWED)
    if isinstance(node, (ast.BinOp, ast.UnaryOp)):
        op = _OPERATOR_TEXT.get(type(node.op), type(node.op).__name__)
        raise ExpressionError(f"expression {text!r} uses the operator {op!r}, which is not allowed", _ALLOWED)
    if isinstance(node, ast.Constant):
        what = "strings" if isinstance(node.value, (str, bytes)) else f"the constant {node.value!r}"
        raise ExpressionError(f"expression {text!r} uses {what}, which is not allowed", _ALLOWED)
    what = _CONSTRUCTS.get(type(node), f"a {type(node).__name__} construct")
    raise ExpressionError(f"expression {text!r} uses {what}, which is not allowed", _ALLOWED)


def _literal_text(node, source):
    seg = ast.get_source_segment(source, node)
    return seg if seg is not None else repr(node.value)


def _check(node, symbols, text, source):
    """Pre-order walk: reject the first node that is not in the whitelist (nothing is
    converted or run before the whole tree has passed)."""
    if isinstance(node, ast.Constant):
        if not isinstance(node.value, (int, float)) or isinstance(node.value, bool):
            if node.value in (True, False, None) and str(node.value) in symbols:
                raise ExpressionError(f"expression {text!r} uses the constant {node.value!r}, which is not allowed",
                                      f"{node.value!r} is a Python constant: an expression cannot name the "
                                      "parameter; rename it")
            _disallowed(node, text)
        literal = _literal_text(node, source)
        try:
            decimal_number(literal)
        except ExpressionError as exc:
            raise ExpressionError(f"expression {text!r}: {exc}", exc.hint) from None
    elif isinstance(node, ast.Name):
        if node.id in symbols or node.id in CONSTANTS:
            return
        names = list(symbols) + list(CONSTANTS)
        close = difflib.get_close_matches(node.id, names, n=1)
        if node.id in FUNCTIONS:
            hint = f"{node.id} is a function: call it, e.g. {node.id}(x)"
        elif close:
            hint = f"did you mean {close[0]!r}?"
        else:
            hint = f"define it under [parameters]; known: {', '.join(names)}"
        raise ExpressionError(f"expression {text!r} names an unknown parameter {node.id!r}", hint)
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        _check(node.left, symbols, text, source)
        _check(node.right, symbols, text, source)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        _check(node.operand, symbols, text, source)
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS:
        name = node.func.id
        if node.keywords:
            raise ExpressionError(f"expression {text!r}: {name}() takes no keyword arguments",
                                  f"write {name}(x)" if ARITY[name] == 1 else f"write {name}(y, x)")
        for a in node.args:
            _check(a, symbols, text, source)
        if len(node.args) != ARITY[name]:
            n = ARITY[name]
            raise ExpressionError(
                f"expression {text!r}: {name}() takes {n} argument{'s' if n > 1 else ''}, got {len(node.args)}",
                f"write {name}(x)" if n == 1 else f"write {name}(y, x)")
    else:
        _disallowed(node, text)


def _log10(x):
    if isinstance(x, sp.Rational):
        return math.log10(abs(x.p)) - math.log10(x.q)
    return float(sp.log(abs(x), 10).evalf())


def _power(base, exp, text):
    if isinstance(exp, sp.Number) and exp.is_finite and base not in (0, 1, -1):
        too_big = abs(exp) > MAX_EXPONENT
        if not too_big and isinstance(base, sp.Number) and base.is_finite:
            too_big = abs(float(exp)) * abs(_log10(base)) > math.log10(MAX_NUMBER)
        if too_big:
            raise ExpressionError(
                f"expression {text!r}: the power with exponent {exp} is too large "
                f"(exponents up to {MAX_EXPONENT}, values up to {MAX_NUMBER:g})",
                "give the value as a floating-point number")
    return base**exp


def _convert(node, symbols, text, source):
    if isinstance(node, ast.Constant):
        return _number(node.value)
    if isinstance(node, ast.Name):
        return symbols[node.id] if node.id in symbols else CONSTANTS[node.id]
    if isinstance(node, ast.BinOp):
        left, right = _convert(node.left, symbols, text, source), _convert(node.right, symbols, text, source)
        if isinstance(node.op, ast.Pow):
            return _tame(_power(left, right, text))
        return _tame(_BINOPS[type(node.op)](left, right))
    if isinstance(node, ast.UnaryOp):
        operand = _convert(node.operand, symbols, text, source)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.Call):
        args = [_convert(a, symbols, text, source) for a in node.args]
        return FUNCTIONS[node.func.id](*args)
    raise AssertionError("unchecked node")  # pragma: no cover - _check rejects it first


def real_value(e, subs=None):
    """The value of a SymPy expression as a float, or a reason why it has none.

    Returns ``(value, None)`` for a real finite number and ``(None, reason)`` otherwise
    (complex, undefined such as a division by zero, infinite or too large).
    """
    try:
        v = sp.sympify(e)
        if subs:  # only the symbols it holds: subs sorts every pair it is given
            v = v.subs({k: subs[k] for k in v.free_symbols if k in subs})
        v = v.evalf()
    except (TypeError, ValueError, ArithmeticError, RecursionError):
        return None, "cannot be evaluated"
    if v.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        return None, "is undefined or infinite (a division by zero?)"
    if v.free_symbols:
        return None, f"depends on {', '.join(sorted(map(str, v.free_symbols)))}"
    try:
        re_, im = v.as_real_imag()
        if abs(float(im)) > 1e-12 * max(1.0, abs(float(re_))):
            return None, f"is not a real number ({v})"
        x = float(re_)
    except (TypeError, ValueError, OverflowError, ArithmeticError):
        return None, "is not a real number"
    if not math.isfinite(x):
        return None, "is not finite (too large?)"
    return x, None


# -- the exact reading -------------------------------------------------------------------


def _digits(n):
    return len(str(abs(n))) if abs(n) < 10**400 else _EXACT_DIGIT_BUDGET + 1


def _carry(x):
    """An exact intermediate as carried: a rational within the digit budget stays
    exact, anything else becomes an EXACT_DIGITS-digit float (or complex)."""
    if x is None:
        return None
    if isinstance(x, sp.Rational):
        if max(_digits(x.p), _digits(x.q)) <= _EXACT_DIGIT_BUDGET:
            return x
        return sp.Float(x, EXACT_DIGITS)
    if x.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        return x
    return x.evalf(EXACT_DIGITS)


def is_zero(x):
    """Whether an exact value is zero: exactly for a rational, within ZERO_BELOW for a
    value carried at EXACT_DIGITS digits."""
    if isinstance(x, sp.Rational):
        return x == 0
    if _undefined(x):
        return False
    return bool(sp.Abs(x).evalf(EXACT_DIGITS) <= ZERO_BELOW)


def _undefined(x):
    return x is not None and x.has(sp.zoo, sp.nan, sp.oo, -sp.oo)


def exact_value(value, values):
    """The value of a spec value at exact parameter values, for the zero tests.

    Parameters
    ----------
    value : int, float or str
        The spec's value (already accepted by :func:`parse_expression`).
    values : dict[str, sympy.Number or None]
        The exact value of each name the expression may use; ``None`` for a name whose
        value is not known (a load's state), which makes every result built from it
        ``None``.

    Returns
    -------
    sympy.Number or None
        A rational, or a number carried at EXACT_DIGITS digits; ``None`` when it
        depends on a name of unknown value.

    Raises
    ------
    ExpressionError
        A division by an exact zero (or a negative power of it) names the divisor.
    """
    _check_value_type(value)
    if not isinstance(value, str):
        return exact_number(value)
    node, text = _tree(value, values)
    try:
        return _exact(node, values, value, text)
    except RecursionError:
        raise ExpressionError(f"expression {value!r} is nested too deeply", "simplify it") from None


def _zero_divisor(node, source, text):
    shown = ast.get_source_segment(source, node) or "the divisor"
    timed = any(isinstance(n, ast.Name) and n.id == "t" for n in ast.walk(node))
    return ExpressionError(
        f"expression {text!r} divides by {shown!r}, which is exactly 0 at the parameters' values"
        + (" and t = 0" if timed else ""),
        "change the parameters or the expression: the values are compared exactly, "
        "so a float residue such as 0.15 - 0.1 - 0.05 is 0 here")


def _exact_power(base, exp):
    if isinstance(base, sp.Rational) and isinstance(exp, sp.Rational):
        size = max(_digits(base.p), _digits(base.q))
        if exp.q == 1 and abs(exp.p) * size <= _EXACT_DIGIT_BUDGET:
            return base**exp
        if exp.q != 1 and size <= 30:
            return base**exp
        return sp.Float(base, EXACT_DIGITS) ** exp
    return base**exp


def _exact(node, values, text, source):
    if isinstance(node, ast.Constant):
        return sp.Rational(_literal_text(node, source))
    if isinstance(node, ast.Name):
        if node.id in values:
            return values[node.id]
        return _carry(CONSTANTS[node.id])
    if isinstance(node, ast.UnaryOp):
        operand = _exact(node.operand, values, text, source)
        return None if operand is None else (-operand if isinstance(node.op, ast.USub) else operand)
    if isinstance(node, ast.BinOp):
        left = _exact(node.left, values, text, source)
        right = _exact(node.right, values, text, source)
        if isinstance(node.op, ast.Div) and right is not None and is_zero(right):
            raise _zero_divisor(node.right, source, text)
        if isinstance(node.op, ast.Pow) and left is not None and right is not None and is_zero(left) \
                and not _undefined(right) and bool(sp.re(right) < 0):
            raise _zero_divisor(node.left, source, text)
        if left is None or right is None:
            return None
        if isinstance(node.op, ast.Pow):
            return _carry(_exact_power(left, right))
        return _carry(_BINOPS[type(node.op)](left, right))
    if isinstance(node, ast.Call):
        args = [_exact(a, values, text, source) for a in node.args]
        if any(a is None for a in args):
            return None
        name = node.func.id
        if name == "sqrt":
            return _carry(_exact_power(args[0], sp.Rational(1, 2)))
        if name == "atan2" and is_zero(args[0]) and is_zero(args[1]):
            raise ExpressionError(f"expression {text!r}: atan2(0, 0) is undefined at the parameters' values",
                                  "give a direction that is not zero")
        return _carry(FUNCTIONS[name](*args))
    raise AssertionError("unchecked node")  # pragma: no cover - _check rejects it first
