"""Sparse symbolic linear algebra for the derivation.

Each loop-closure row of a mechanism, each body angle and each point position depends
on a few coordinates only, so the dense Jacobians of ``Phi``, ``Phi_x xd`` and the point
positions (``n`` derivatives per expression, nearly all of them zero) cost ``O(n^2)``
for a chain of ``n`` loops where the result has ``O(n)`` entries. Here a row is a dict
``column -> entry`` of its nonzero entries; an expression is differentiated only by the
coordinates it holds. The entries are the same expressions as SymPy's dense
``Matrix.jacobian`` and matrix products give: products sum their terms with one
``Add`` in ascending column order, as the dense product does.
"""

import functools

import sympy as sp

__all__ = ["jacobian_rows", "matvec", "rows_matrix", "gradient"]


def gradient(expr, x, index=None):
    """The nonzero partial derivatives of ``expr`` by the symbols ``x``: ``{column: d}``,
    in ascending column order (``index``: symbol -> column, when already built)."""
    index = index if index is not None else {s: j for j, s in enumerate(x)}
    expr = sp.sympify(expr)
    out = {}
    for j in sorted(index[s] for s in expr.free_symbols if s in index):
        d = _diff(expr, x[j])
        if d != 0:
            out[j] = d
    return out


@functools.lru_cache(maxsize=1 << 16)
def _diff(expr, symbol):
    # The driver chart's derivation and the spanning tree's differentiate the same point
    # positions: SymPy's own cache is too small to keep them.
    return expr.diff(symbol)


def jacobian_rows(exprs, x):
    """The Jacobian of ``exprs`` by ``x`` as one dict of nonzero entries per row."""
    index = {s: j for j, s in enumerate(x)}
    return [gradient(e, x, index) for e in exprs]


def matvec(rows, v):
    """``A v`` for the rows of ``A`` (dicts) and a sequence ``v``: one expression per row."""
    out = []
    for row in rows:
        terms = [a * v[j] for j, a in row.items() if v[j] != 0]
        out.append(sp.Add(*terms) if terms else sp.Integer(0))
    return out


def rows_matrix(rows, ncols):
    """The dense :class:`sympy.Matrix` of the rows (dicts), ``ncols`` columns."""
    entries = {(i, j): a for i, row in enumerate(rows) for j, a in row.items()}
    return sp.Matrix(sp.SparseMatrix(len(rows), ncols, entries))
