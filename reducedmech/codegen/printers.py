"""SymPy printers for the generated NumPy and C code.

Each override says why it departs from SymPy's default printer.
"""

import math

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.precedence import precedence
from sympy.printing.pycode import PythonCodePrinter

from ..names import MATH_ALIASES, IdentifierPrinting

__all__ = ["NumpyMechPrinter", "MathMechPrinter", "CMechPrinter"]


class _ScanOnce:
    """SymPy's code printers rebuild every statement to rewrite its ``re(...)`` calls
    before printing it; a statement without one (every statement here) is printed as it
    is, after a cheaper search."""

    def _handle_UnevaluatedExpr(self, expr):  # noqa: N802 (SymPy's naming)
        return super()._handle_UnevaluatedExpr(expr) if expr.has(sp.re) else expr


class _FloatPrinting(_ScanOnce):
    """What both Python printers share, so that the NumPy module's batch path and its
    one-state path print the same operations: small integer powers as products, floats
    and rationals as doubles; ``Max``/``Min`` nested two at a time with ``_MAX``/``_MIN``."""

    _MAX = "max"
    _MIN = "min"
    _COPYSIGN = "math.copysign"

    def _print_Pow(self, expr, rational=False):
        """Small integer powers as products: ``x**2`` -> ``x*x`` (faster on arrays too)."""
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 3:
            b = self.parenthesize(base, precedence(expr))
            return "*".join([b] * int(exp))
        if exp.is_Integer and -3 <= int(exp) <= -1:
            b = self.parenthesize(base, precedence(expr))
            return "1.0/(" + "*".join([b] * -int(exp)) + ")"
        return super()._print_Pow(expr, rational=rational)

    def _nested(self, fn, expr):
        args = [self._print(a) for a in expr.args]
        out = args[-1]
        for a in reversed(args[:-1]):
            out = f"{fn}({a}, {out})"
        return out

    def _print_Max(self, expr):
        return self._nested(self._MAX, expr)

    def _print_Min(self, expr):
        return self._nested(self._MIN, expr)

    def _print_Float(self, expr):
        """Shortest repr that round-trips (17 significant digits), deterministic."""
        return repr(float(expr))

    def _print_Rational(self, expr):
        """Exact rationals as float quotients, never integer division."""
        return f"{float(expr.p)!r}/{float(expr.q)!r}"

    def _print_copysign(self, expr):
        """The closed form's branch sign (:class:`reducedmech.dyads.copysign`)."""
        return f"{self._module_format(self._COPYSIGN)}({self._print(expr.args[0])}, {self._print(expr.args[1])})"


class NumpyMechPrinter(IdentifierPrinting, _FloatPrinting, NumPyPrinter):
    """NumPy printer using the module alias ``np``; symbols print as the name table's
    identifiers. ``Max``/``Min`` as nested ``np.maximum``/``np.minimum`` (SymPy's default
    needs ``functools``, which the module does not import)."""

    _MAX = "np.maximum"
    _MIN = "np.minimum"
    _COPYSIGN = "numpy.copysign"

    def __init__(self, settings=None):
        super().__init__({"fully_qualified_modules": True, "allow_unknown_functions": False, **(settings or {})})
        self._module = "np"

    def _module_format(self, fqn, register=True):
        """Print ``numpy.sin`` as ``np.sin``: the generated module imports numpy as np."""
        if fqn.startswith("numpy."):
            fqn = "np." + fqn[len("numpy."):]
        return super()._module_format(fqn, register=False)


class MathMechPrinter(IdentifierPrinting, _FloatPrinting, PythonCodePrinter):
    """Python printer on plain floats with the ``math`` module: the NumPy module's
    one-state path, the same expression tree as :class:`NumpyMechPrinter` prints."""

    def __init__(self, settings=None):
        super().__init__({"fully_qualified_modules": True, "allow_unknown_functions": False, **(settings or {})})

    def _module_format(self, fqn, register=True):
        """``math.sin`` as its alias ``_sin`` (:data:`reducedmech.names.MATH_ALIASES`: one
        global lookup per call instead of a global and an attribute), any other as it is
        (the module imports math); never registered."""
        module, _, name = fqn.partition(".")
        if module == "math" and name in MATH_ALIASES:
            return "_" + name
        return super()._module_format(fqn, register=False)

    def _print_Add(self, expr, order=None):
        """SymPy's sum, but ``y - x`` where it prints ``-x + y``: the same number to the
        last bit (negation is exact and addition commutes) and one negation fewer."""
        prec = precedence(expr)
        parts = []
        for term in self._as_ordered_terms(expr, order=order):
            t = self._print(term)
            neg = t.startswith("-") and not term.is_Add
            t = t[1:] if neg else t
            parts.append((neg, f"({t})" if precedence(term) < prec or term.is_Add else t))
        if len(parts) > 1 and parts[0][0] and not parts[1][0]:
            parts[0], parts[1] = parts[1], parts[0]
        return ("-" if parts[0][0] else "") + parts[0][1] + "".join(
            (" - " if neg else " + ") + t for neg, t in parts[1:])

    def _print_Integer(self, expr):
        """Integers as floats (``16.0*t1``, the same product as ``16*t1``): CPython
        specializes float-by-float arithmetic only, not a mixed int and float."""
        return f"{float(expr)!r}" if abs(int(expr)) < 2**53 else super()._print_Integer(expr)

    def _print_Pi(self, expr):
        """pi as a literal (``math.pi``'s value): a product of constants folds when compiled."""
        return repr(math.pi)

    def _print_Exp1(self, expr):
        """e as a literal, for the same reason."""
        return repr(math.e)


class CMechPrinter(IdentifierPrinting, _ScanOnce, C99CodePrinter):
    """C99 printer for double-precision code; symbols print as the name table's
    identifiers."""

    def __init__(self, settings=None):
        super().__init__({"math_macros": {}, **(settings or {})})

    def _print_Pow(self, expr):
        """Small integer powers as products (``pow(x, 2)`` costs a library call at -O2
        without -ffast-math), reciprocals as divisions, ``x**-0.5`` as ``1.0/sqrt(x)``."""
        base, exp = expr.as_base_exp()
        b = self.parenthesize(base, precedence(expr))
        if exp.is_Integer and 2 <= int(exp) <= 4:
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp.is_Integer and -4 <= int(exp) <= -1:
            return "(1.0/(" + "*".join([b] * -int(exp)) + "))"
        if exp == sp.Rational(-1, 2):
            return f"(1.0/sqrt({self._print(base)}))"
        return super()._print_Pow(expr)

    def _print_Float(self, expr):
        """17 significant digits: the value round-trips exactly."""
        return repr(float(expr))

    def _print_Rational(self, expr):
        """Exact rationals as a quotient of doubles."""
        return f"{float(expr.p)!r}/{float(expr.q)!r}"

    def _print_Pi(self, expr):
        """pi as a literal (math.h's M_PI is not C99, and no declaration may appear inside an expression)."""
        return repr(math.pi)

    def _print_Exp1(self, expr):
        """e as a literal, for the same reason."""
        return repr(math.e)

    def _print_atan2(self, expr):
        """The runtime's ``reducedmech_atan2`` (the half-angle formula through atan: about
        twice as fast as glibc's atan2, within 2 ulps); only the closed-form position
        analysis takes angles from vectors."""
        return f"reducedmech_atan2({self._print(expr.args[0])}, {self._print(expr.args[1])})"

    def _print_copysign(self, expr):
        """The closed form's branch sign (:class:`reducedmech.dyads.copysign`): C99's copysign."""
        return f"copysign({self._print(expr.args[0])}, {self._print(expr.args[1])})"

    def _print_Piecewise(self, expr):
        """A choice as one conditional expression on one line, ``(c0 ? e0 : (c1 ? e1 : e2))``
        (the last piece's condition is True: the closed form's turns of an angle)."""
        if expr.args[-1].cond != True:  # noqa: E712 - SymPy's true, not Python's
            return super()._print_Piecewise(expr)
        text = self._print(expr.args[-1].expr)
        for piece in reversed(expr.args[:-1]):
            text = f"(({self._print(piece.cond)}) ? ({self._print(piece.expr)}) : ({text}))"
        return text

    def _print_Integer(self, expr):
        """Integers as doubles where they stand alone (avoids integer division)."""
        return f"{float(expr)!r}" if abs(int(expr)) < 2**53 else super()._print_Integer(expr)
