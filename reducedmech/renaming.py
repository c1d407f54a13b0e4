"""Memoising a symbolic function up to a renaming of its symbols (:func:`up_to_renaming`).

A chain of repeated loops asks the same simplification once per loop, of expressions that
differ only in their symbols' names (``b7``, ``b9``, ...). Renaming the free symbols, in
their sorted order, to ``_r0000``, ``_r0001``, ... (same assumptions) keeps every
comparison SymPy's canonical ordering makes between them, so the renamed expressions of
two such loops are one expression, built with the same argument order; the function's
value on it, renamed back, is its value on the original for a function that reads its
arguments' structure and the symbols' assumptions, not their names (a simplification).
Arguments with a :class:`sympy.Dummy` (whose order is its creation's) are not memoised.
"""

from collections.abc import Callable
from functools import lru_cache, wraps
from typing import Any

import sympy as sp

__all__ = ["up_to_renaming"]


def _renaming(args):
    """``(forward, back)`` renamings of the plain symbols of ``args``, or None."""
    free = set().union(*(a.free_symbols for a in args))
    if any(type(x) is not sp.Symbol for x in free):
        return None
    order = sorted(free, key=sp.default_sort_key)
    new = [sp.Symbol(f"_r{k:04d}", **x.assumptions0) for k, x in enumerate(order)]
    return dict(zip(order, new)), dict(zip(new, order))


def up_to_renaming(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` (of SymPy expressions, returning an expression, a tuple of them or None)
    memoised on its arguments up to a renaming of their symbols (see the module)."""
    cached = lru_cache(maxsize=4096)(fn)

    @wraps(fn)
    def wrapper(*args):
        args = tuple(sp.ImmutableMatrix(a) if isinstance(a, sp.MatrixBase) else sp.sympify(a) for a in args)
        ren = _renaming(args)
        if ren is None:
            return fn(*args)
        forward, back = ren
        return _renamed(cached(*(a.xreplace(forward) for a in args)), back)

    return wrapper


def _renamed(value, back):
    if value is None:
        return None
    if isinstance(value, tuple):
        return tuple(_renamed(v, back) for v in value)
    return value.xreplace(back)
