"""The reference's own evaluator of spec numbers and expressions, in mpmath.

A whitelist of syntax (no name, call or operator outside it is ever evaluated); TOML and
JSON floats arrive as their decimal text, so ``0.1`` is exactly one tenth.
"""

import ast
import decimal

import mpmath
from mpmath import mp, mpf

from .errors import SpecFormatError

__all__ = ["Evaluator", "to_mpf"]

_FUNCS = {
    "sqrt": (1, lambda x: mpmath.sqrt(x)),
    "sin": (1, lambda x: mpmath.sin(x)),
    "cos": (1, lambda x: mpmath.cos(x)),
    "tan": (1, lambda x: mpmath.tan(x)),
    "atan2": (2, lambda y, x: mpmath.atan2(y, x)),
}


def to_mpf(value):
    """Convert a number read from a file or passed by a caller to an mpf (exact decimal)."""
    if isinstance(value, bool):
        raise SpecFormatError(f"a boolean is not a number: {value!r}")
    if isinstance(value, mpf):
        return +value
    if isinstance(value, int):
        return mpf(value)
    if isinstance(value, float):
        return mpf(repr(value))
    if isinstance(value, decimal.Decimal):
        return mpf(str(value))
    raise SpecFormatError(f"not a number: {value!r}")


class Evaluator:
    """Evaluate spec numbers and expressions in mpmath.

    Whitelist: numeric literals, parameter names, the constant ``pi``, binary ``+ - * / **``,
    unary ``-`` and ``+``, parentheses and the calls ``sqrt sin cos tan atan2``. Parameters
    may reference other parameters (resolved lazily, cycles are an error). Parameter names
    shadow ``pi``.

    Parameters
    ----------
    parameters : dict
        name -> number or expression string (the spec's ``[parameters]``).
    overrides : dict, optional
        name -> number or expression string; replaces (or adds) parameters. Dependent
        parameters are re-evaluated from the overridden values.
    """

    def __init__(self, parameters, overrides=None):
        self._raw = dict(parameters or {})
        for name, value in (overrides or {}).items():
            self._raw[name] = value
        self._cache = {}
        self._busy = set()

    def param(self, name):
        """The value of parameter ``name`` (mpf)."""
        if name in self._cache:
            return self._cache[name]
        if name not in self._raw:
            raise SpecFormatError(f"unknown parameter {name!r}")
        if name in self._busy:
            raise SpecFormatError(f"circular parameter definition involving {name!r}")
        self._busy.add(name)
        try:
            val = self.value(self._raw[name], where=f"parameters.{name}")
        finally:
            self._busy.discard(name)
        self._cache[name] = val
        return val

    def params(self):
        """All parameters, evaluated: dict name -> mpf."""
        return {name: self.param(name) for name in self._raw}

    def value(self, x, where="?"):
        """Evaluate a number or an expression string to an mpf."""
        if isinstance(x, str):
            try:
                tree = ast.parse(x.strip(), mode="eval")
            except SyntaxError as exc:
                raise SpecFormatError(f"{where}: cannot parse expression {x!r}: {exc}") from None
            return self._eval(tree.body, x.strip(), where)
        try:
            return to_mpf(x)
        except SpecFormatError as exc:
            raise SpecFormatError(f"{where}: {exc}") from None

    def _eval(self, node, src, where):
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise SpecFormatError(f"{where}: literal {v!r} not allowed in {src!r}")
            if isinstance(v, float):
                text = ast.get_source_segment(src, node)
                return mpf(text) if text else mpf(repr(v))
            return mpf(v)
        if isinstance(node, ast.Name):
            if node.id in self._raw:
                return self.param(node.id)
            if node.id == "pi":
                return +mp.pi
            raise SpecFormatError(f"{where}: unknown name {node.id!r} in {src!r}")
        if isinstance(node, ast.UnaryOp):
            operand = self._eval(node.operand, src, where)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return +operand
            raise SpecFormatError(f"{where}: operator not allowed in {src!r}")
        if isinstance(node, ast.BinOp):
            left = self._eval(node.left, src, where)
            right = self._eval(node.right, src, where)
            op = node.op
            if isinstance(op, ast.Add):
                return left + right
            if isinstance(op, ast.Sub):
                return left - right
            if isinstance(op, ast.Mult):
                return left * right
            if isinstance(op, ast.Div):
                if right == 0:
                    raise SpecFormatError(f"{where}: division by zero in {src!r}")
                return left / right
            if isinstance(op, ast.Pow):
                res = left ** right
                if isinstance(res, mpmath.mpc):
                    raise SpecFormatError(f"{where}: complex result in {src!r}")
                return res
            raise SpecFormatError(f"{where}: operator not allowed in {src!r}")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCS or node.keywords:
                raise SpecFormatError(f"{where}: call not allowed in {src!r}")
            nargs, fn = _FUNCS[node.func.id]
            if len(node.args) != nargs:
                raise SpecFormatError(f"{where}: {node.func.id} takes {nargs} argument(s)")
            args = [self._eval(a, src, where) for a in node.args]
            if node.func.id == "sqrt" and args[0] < 0:
                raise SpecFormatError(f"{where}: sqrt of a negative number in {src!r}")
            return fn(*args)
        raise SpecFormatError(f"{where}: {type(node).__name__} not allowed in {src!r}")

    def vec(self, x, where="?"):
        """Evaluate a 2-vector ``[x, y]``."""
        if not isinstance(x, (list, tuple)) or len(x) != 2:
            raise SpecFormatError(f"{where}: expected [x, y], got {x!r}")
        return (self.value(x[0], where + "[0]"), self.value(x[1], where + "[1]"))

