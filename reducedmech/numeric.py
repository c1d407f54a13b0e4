"""Numeric evaluation of a derived program in Python (floats or mpmath).

This is the "symbolic evaluation" route: the program's expressions printed with SymPy's
Python (``math``) or mpmath printer into one function. It is independent of the
jinja-generated NumPy and C modules, which tests compare against it.
"""

import math

import mpmath
import sympy as sp
from sympy.printing.pycode import MpmathPrinter, PythonCodePrinter

from .names import IdentifierPrinting, IdentifierTable

__all__ = ["compile_program"]


class _MathPrinter(IdentifierPrinting, PythonCodePrinter):
    pass


class _MpmathPrinter(IdentifierPrinting, MpmathPrinter):
    pass


def compile_program(program, groups, outputs, backend="math", overrides=(), cache_as=None):
    """Compile the program into ``f(*groups) -> list`` of the ``outputs``' values.

    Parameters
    ----------
    program : Program
    groups : sequence of sequence of sympy.Symbol
        The argument groups (each passed as one sequence).
    outputs : sequence of sympy.Expr
    backend : {"math", "mpmath"}
    overrides : sequence of str
        Names of intermediates whose values the compiled function takes from an extra
        last argument (a dict) instead of computing them.
    cache_as : (model, name), optional
        Keep the function's source in the cache as ``name`` of ``model``
        (:func:`reducedmech.compiled.from_source`): the caller vouches that the name
        says which program, groups and outputs these are.

    Every symbol prints as an identifier of a :class:`~reducedmech.names.IdentifierTable`,
    so no input or intermediate can shadow ``math`` or ``mpmath``.
    """
    if cache_as is not None:
        from .compiled import from_source

        model, name = cache_as
        return from_source(model, name, [backend, list(overrides)],
                           lambda: (_source(program, groups, outputs, backend, overrides), "_f",
                                    {"math": math, "mpmath": mpmath}))
    namespace = {"math": math, "mpmath": mpmath}
    exec(compile(_source(program, groups, outputs, backend, overrides), f"<reducedmech {backend}>", "exec"),
         namespace)
    return namespace["_f"]


def _source(program, groups, outputs, backend, overrides):
    """The source of :func:`compile_program`'s function ``_f``."""
    printer = (_MathPrinter if backend == "math" else _MpmathPrinter)(
        {"fully_qualified_modules": True, "inline": True, "allow_unknown_functions": False}
    )
    table = IdentifierTable()
    for group in groups:
        for sym in group:
            table.add(sym)
    needed = program.needed(outputs)
    for sym, _ in needed:
        table.add(sym)
    for o in outputs:
        for sym in sp.sympify(o).free_symbols:
            table.add(sym)
    printer.identifiers = table.mapping()
    args = [f"_g{i}" for i in range(len(groups))] + (["_ov"] if overrides else [])
    lines = [f"def _f({', '.join(args)}):"]
    for i, group in enumerate(groups):
        if group:
            names = ", ".join(printer.doprint(s) for s in group)
            lines.append(f"    ({names},) = _g{i}")
    for sym, expr in needed:
        if sym.name in overrides:
            lines.append(f"    {printer.doprint(sym)} = _ov[{sym.name!r}]")
        else:
            lines.append(f"    {printer.doprint(sym)} = {printer.doprint(expr)}")
    lines.append(f"    return [{', '.join(printer.doprint(sp.sympify(o)) for o in outputs)}]")
    return "\n".join(lines) + "\n"
