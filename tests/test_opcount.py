"""The integer operation count (reducedmech.codegen.opcount) against SymPy's own
``count_ops``, on the cases its walk tells apart and on a generated program's statements."""

import pytest
import sympy as sp

from reducedmech.codegen.globalcse import GlobalCSE
from reducedmech.codegen.opcount import count_ops

from conftest import mechanism

x, y, z = sp.symbols("x y z", real=True)
f = sp.Function("f")

CASES = [
    x, sp.Integer(3), sp.Integer(-3), sp.Rational(-2, 3), sp.Float(-1.5), x + y, x - y, -x + y, -x - y, -x - y - z,
    2 * x, -2 * x, -x, x / y, -x / y, 1 / x, -1 / x, 2 / x, -2 / (x + y), x / (2 * y), x**2, x**-2, sp.sqrt(x),
    sp.exp(x), sp.exp(-x), sp.E, sp.sin(x) * sp.cos(y) - 3 * sp.atan2(y, x), sp.Max(x, y, 0), sp.Min(x, sp.Abs(y)),
    f(x) + f(y) ** 2, sp.Derivative(f(x), x), sp.Piecewise((x, x > 0), (-x, True)), sp.floor(x / (2 * sp.pi) + 1),
    (x - y) * (y - z) / (x + 1) ** 3, sp.I * x, x + sp.I,
]


@pytest.mark.parametrize("expr", CASES, ids=[str(c) for c in CASES])
def test_cases(expr):
    assert count_ops(expr) == int(sp.count_ops(expr))


def test_generated_statements():
    d = mechanism("paper_fivebar").derive().derived
    from reducedmech.codegen.functions import function_specs

    cse = GlobalCSE(d.program, [e for s in function_specs(d) for fl in s.fields for e in fl.exprs])
    exprs = list(cse.defs.values()) + list(cse.outputs)
    assert len(exprs) > 100
    assert [count_ops(e) for e in exprs] == [int(sp.count_ops(e)) for e in exprs]
