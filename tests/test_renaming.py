"""Memoising up to a renaming of symbols (reducedmech.renaming).

The expected values are SymPy's own, called directly on the original expressions: the
memoised function must give exactly them, for the first loop of a shape (a miss) and for
the later ones (hits, renamed back).
"""

import sympy as sp

from reducedmech.renaming import up_to_renaming


def _loop(k):
    b, c = sp.symbols(f"b{k} c{k}", positive=True)
    p, q = sp.symbols(f"phi_coupler{k} phi_rocker{k}", real=True)
    return b * c * sp.sin(p) * sp.cos(q) - b * c * sp.sin(q) * sp.cos(p)


def test_hits_are_the_direct_results_renamed_back():
    calls = []

    @up_to_renaming
    def simplified(e):
        calls.append(e)
        return sp.trigsimp(e)

    for k in (7, 9, 10, 11, 99, 128):  # "10" sorts before "9": the renaming keeps each loop's own order
        assert simplified(_loop(k)) == sp.trigsimp(_loop(k))
    assert len(calls) == 1


def test_matrices_tuples_and_none():
    a, b = sp.symbols("a b", real=True)

    @up_to_renaming
    def gram(M):
        G = (M.T * M).applyfunc(sp.expand)
        return None if G[0, 1] != 0 else (G[0, 0], G[1, 1])

    assert gram(sp.Matrix([[a, -b], [b, a]])) == (a**2 + b**2, a**2 + b**2)
    assert gram(sp.Matrix([[a, b], [b, a]])) is None


def test_assumptions_are_kept_and_dummies_are_not_memoised():
    x = sp.Symbol("x", positive=True)
    y = sp.Symbol("x", real=True)  # the same name, other assumptions: another key
    calls = []

    @up_to_renaming
    def root(e):
        calls.append(e)
        return sp.sqrt(e**2)

    assert root(x) == x
    assert root(y) == sp.Abs(y)
    d = sp.Dummy("d", positive=True)
    assert root(d) == d and root(d) == d
    assert len(calls) == 4
