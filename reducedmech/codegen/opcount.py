"""Operation counts of expressions (:func:`count_ops`): ``sympy.count_ops`` as a number.

``sympy.count_ops(expr)`` (``visual=False``) walks the expression, collects one symbolic
term per operation (``ADD``, ``NEG``, ``MUL*(n - 1)``, ...), adds them up as a SymPy
expression and returns the sum of its coefficients. This is the same walk, each decision
taken as SymPy 1.14 takes it, with the terms' coefficients summed as integers from the
start: the number is SymPy's, without building the symbolic sum (a fifth of SymPy's time
on a generated program's statements). Expressions other than :class:`sympy.Expr` (and
relationals) go to SymPy.
"""

import sympy as sp
from sympy.concrete.summations import Sum
from sympy.core.function import _coeff_isneg
from sympy.core.operations import LatticeOp
from sympy.integrals.integrals import Integral
from sympy.simplify.radsimp import fraction

__all__ = ["count_ops"]

_S = sp.S


def count_ops(expr) -> int:
    """``int(sympy.count_ops(expr))``, counted without the symbolic sum."""
    expr = sp.sympify(expr)
    if not isinstance(expr, sp.Expr) or expr.is_Relational:
        return int(sp.count_ops(expr))
    n = 0
    args = [expr]
    while args:
        a = args.pop()
        if a.is_Rational:
            if a is not _S.One:
                if a.p < 0:
                    n += 1  # NEG
                if a.q != 1:
                    n += 1  # DIV
                continue
        elif a.is_Mul or a.is_MatMul:
            if _coeff_isneg(a):
                n += 1  # NEG
                if a.args[0] is _S.NegativeOne:
                    a = a.as_two_terms()[1]
                else:
                    a = -a
            num, den = fraction(a)
            if num.is_Integer:
                n += 1  # DIV
                if num < 0:
                    n += 1  # NEG
                args.append(den)
                continue
            elif den is not _S.One:
                if not den.is_Integer:
                    args.append(den)
                n += 1  # DIV
                args.append(num)
                continue
        elif a.is_Add or a.is_MatAdd:
            aargs = list(a.args)
            negs = 0
            for i, ai in enumerate(aargs):
                if _coeff_isneg(ai):
                    negs += 1
                    args.append(-ai)
                else:
                    args.append(ai)
                if i > 0:
                    n += 1  # SUB or ADD
            if negs == len(aargs):
                n += 1  # NEG: -x - y
            # -x + y: SUB - ADD, which counts nothing
            continue
        if a.is_Pow and a.exp is _S.NegativeOne:
            n += 1  # DIV
            args.append(a.base)
            continue
        if a == _S.Exp1:
            n += 1  # EXP
            continue
        if a.is_Pow and a.base == _S.Exp1:
            n += 1  # EXP
            args.append(a.exp)
            continue
        if a.is_Mul or isinstance(a, LatticeOp):
            n += len(a.args) - 1
        elif a.args and (a.is_Pow or a.is_Function or isinstance(a, (sp.Derivative, Integral, Sum))):
            n += 1  # the function (an undefined one too)
        if not a.is_Symbol:
            args.extend(a.args)
    return n
