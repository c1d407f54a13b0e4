"""Safe parsing of the spec's numeric expressions into SymPy, without ``eval``.

Only numbers, parameter names, ``+ - * / **``, parentheses and a few functions are
accepted; anything else (attribute access, calls of other names, subscripts, strings,
lambdas) is rejected before anything is run.
"""

import ast
import math

import sympy as sp

__all__ = ["ExpressionError", "parse_expression", "FUNCTIONS"]

FUNCTIONS = {
    "sqrt": sp.sqrt,
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "atan2": sp.atan2,
    "abs": sp.Abs,
}
CONSTANTS = {"pi": sp.pi}

_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


class ExpressionError(ValueError):
    """An expression that does not parse or names something unknown."""


def _number(value):
    if isinstance(value, bool):
        raise ExpressionError("a boolean is not a number")
    if isinstance(value, int):
        return sp.Integer(value)
    if not math.isfinite(value):
        raise ExpressionError(f"{value} is not a finite number")
    return sp.Float(repr(value), 17) if value != int(value) else sp.Integer(int(value))


def parse_expression(value, symbols):
    """Turn a spec value (number or expression string) into a SymPy expression.

    Parameters
    ----------
    value : int, float or str
        The spec's value.
    symbols : dict[str, sympy.Symbol]
        The names an expression may use (the parameters).
    """
    if isinstance(value, (int, float)):
        return _number(value)
    if not isinstance(value, str):
        raise ExpressionError(f"expected a number or an expression string, got {type(value).__name__}")
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"expression {value!r} does not parse ({exc.msg})") from None
    return _convert(tree.body, symbols, value)


def _convert(node, symbols, text):
    if isinstance(node, ast.Constant):
        if isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return _number(node.value)
        raise ExpressionError(f"expression {text!r}: only numbers are allowed as constants")
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        raise ExpressionError(f"expression {text!r} names an unknown parameter {node.id!r}")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _BINOPS[type(node.op)](_convert(node.left, symbols, text), _convert(node.right, symbols, text))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _convert(node.operand, symbols, text)
        return -operand if isinstance(node.op, ast.USub) else operand
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id in FUNCTIONS
        and not node.keywords
    ):
        args = [_convert(a, symbols, text) for a in node.args]
        return FUNCTIONS[node.func.id](*args)
    raise ExpressionError(
        f"expression {text!r} uses a construct that is not allowed "
        f"(only numbers, parameters, + - * / **, and {', '.join(sorted(FUNCTIONS))})"
    )
