"""Safe parsing of the spec's numeric expressions into SymPy, without ``eval``.

Only numbers, parameter names, ``+ - * / **``, parentheses and a few functions are
accepted; anything else (attribute access, calls of other names, subscripts, strings,
lambdas, comprehensions) is rejected by a walk over the syntax tree before anything is
built, let alone run. Exponents are bounded so that an expression cannot make SymPy
compute a gigantic exact integer (``10**10**10``).
"""

import ast
import difflib
import math

import sympy as sp

__all__ = ["ExpressionError", "parse_expression", "real_value", "FUNCTIONS", "CONSTANTS", "MAX_LENGTH", "MAX_EXPONENT"]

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


def _number(value):
    if isinstance(value, bool):
        raise ExpressionError("a boolean is not a number", "give a number or an expression string")
    if isinstance(value, int):
        if abs(value) >= 10**308:
            raise ExpressionError(f"the integer {str(value)[:20]}... is too large", "give a finite number")
        return sp.Integer(value)
    if not math.isfinite(value):
        raise ExpressionError(f"{value} is not a finite number", "give a finite number")
    return sp.Float(repr(value), 17) if value != int(value) else sp.Integer(int(value))


def parse_expression(value, symbols):
    """Turn a spec value (number or expression string) into a SymPy expression.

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
    if isinstance(value, (int, float)):
        return _number(value)
    if not isinstance(value, str):
        raise ExpressionError(f"expected a number or an expression string, got {type(value).__name__}",
                              "give a number or an expression string such as \"3*L\"")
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
        raise ExpressionError(f"expression {value!r} does not parse ({exc.msg}{col})", _ALLOWED) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(f"expression {value!r} does not parse ({exc.__class__.__name__})", _ALLOWED) from None
    try:
        _check(tree.body, symbols, value)
        return _convert(tree.body, symbols, value)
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


def _check(node, symbols, text):
    """Pre-order walk: reject the first node that is not in the whitelist (nothing is
    converted or run before the whole tree has passed)."""
    if isinstance(node, ast.Constant):
        if isinstance(node.value, (int, float)) and not isinstance(node.value, (bool, complex)):
            return
        _disallowed(node, text)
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
        _check(node.left, symbols, text)
        _check(node.right, symbols, text)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        _check(node.operand, symbols, text)
    elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS:
        name = node.func.id
        if node.keywords:
            raise ExpressionError(f"expression {text!r}: {name}() takes no keyword arguments",
                                  f"write {name}(x)" if ARITY[name] == 1 else f"write {name}(y, x)")
        for a in node.args:
            _check(a, symbols, text)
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
            too_big = abs(float(exp)) * abs(_log10(base)) > 400
        if too_big:
            raise ExpressionError(
                f"expression {text!r}: the power with exponent {exp} is too large "
                f"(exponents up to {MAX_EXPONENT}, values up to 1e400)",
                "give the value as a floating-point number")
    return base**exp


def _convert(node, symbols, text):
    if isinstance(node, ast.Constant):
        return _number(node.value)
    if isinstance(node, ast.Name):
        return symbols[node.id] if node.id in symbols else CONSTANTS[node.id]
    if isinstance(node, ast.BinOp):
        left, right = _convert(node.left, symbols, text), _convert(node.right, symbols, text)
        if isinstance(node.op, ast.Pow):
            return _power(left, right, text)
        return _BINOPS[type(node.op)](left, right)
    if isinstance(node, ast.UnaryOp):
        operand = _convert(node.operand, symbols, text)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.Call):
        args = [_convert(a, symbols, text) for a in node.args]
        return FUNCTIONS[node.func.id](*args)
    raise AssertionError("unchecked node")  # pragma: no cover - _check rejects it first


def real_value(e, subs=None):
    """The value of a SymPy expression as a float, or a reason why it has none.

    Returns ``(value, None)`` for a real finite number and ``(None, reason)`` otherwise
    (complex, undefined such as a division by zero, infinite or too large).
    """
    try:
        v = sp.sympify(e)
        if subs:
            v = v.subs(subs)
        v = v.evalf()
    except (TypeError, ValueError, ArithmeticError, RecursionError):
        return None, "cannot be evaluated"
    if v.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        return None, "is undefined or infinite (a division by zero?)"
    if v.free_symbols:
        return None, f"depends on {', '.join(sorted(map(str, v.free_symbols)))}"
    try:
        re, im = v.as_real_imag()
        if abs(float(im)) > 1e-12 * max(1.0, abs(float(re))):
            return None, f"is not a real number ({v})"
        x = float(re)
    except (TypeError, ValueError, OverflowError, ArithmeticError):
        return None, "is not a real number"
    if not math.isfinite(x):
        return None, "is not finite (too large?)"
    return x, None
