"""Common-subexpression elimination of a mechanism's program and outputs, once for all
the generated functions (:class:`GlobalCSE`)."""

import functools
import re
from collections import ChainMap

import sympy as sp

from ..quantities import GUARDS
from .opcount import count_ops

__all__ = ["GlobalCSE", "CSE_BLOCK"]


class GlobalCSE:
    """Common-subexpression elimination once per mechanism over all outputs stacked: the
    program's intermediates and every generated function's outputs. Each function then
    takes the statements it needs, in one global order (temporaries just before their
    first use, after what they use). Temporaries are :class:`sympy.Dummy` symbols: no
    spec name can equal one."""

    def __init__(self, program, outputs):
        names = [sym for sym, _ in program.assignments]
        outputs = list(outputs)
        # Numbers and symbols are their own eliminations (most outputs of a large mechanism are zeros).
        busy = [k for k, e in enumerate(outputs) if not e.is_Atom]
        repl, reduced = _cse([e for _, e in program.assignments] + [outputs[k] for k in busy])
        eliminated = list(outputs)
        for k, e in zip(busy, reduced[len(names):]):
            eliminated[k] = e
        reduced = reduced[:len(names)] + eliminated
        self.program = program
        self.defs = dict(repl)
        self.defs.update(zip(names, reduced[: len(names)]))
        self.temp_index = {t: k for k, (t, _) in enumerate(repl)}
        self.outputs = reduced[len(names):]
        self.named_index = {sym: k for k, sym in enumerate(names)}
        self.order = []
        self._dep_cache = {}
        self._reads = {}
        placed = set()

        def emit(sym):
            if sym in placed:
                return
            placed.add(sym)
            for dep in sorted(self._def_deps(sym), key=self._key):
                emit(dep)
            self.order.append(sym)

        for sym in names:
            emit(sym)
        for t, _ in repl:
            emit(t)
        self.position = {sym: k for k, sym in enumerate(self.order)}
        self.guards = {}  # guard kind -> [(symbol, record)] in program order
        for sym in names:
            rec = program.record(sym)
            if rec.kind in GUARDS.values():
                self.guards.setdefault(rec.kind, []).append((sym, rec))
        self._ops = {}
        self._printed = {}
        self._temp_at = dict(enumerate(t for t, _ in repl))

    def is_temp(self, sym):
        return sym in self.temp_index

    def _key(self, sym):
        return (0, self.temp_index[sym]) if sym in self.temp_index else (1, self.named_index[sym])

    def _deps(self, expr):
        return {x for x in expr.free_symbols if x in self.defs}

    def reads(self, sym):
        """The free symbols of ``sym``'s definition (kept: SymPy walks the expression
        for each ``free_symbols``, and every function asks them again)."""
        free = self._reads.get(sym)
        if free is None:
            free = self._reads[sym] = self.defs[sym].free_symbols
        return free

    def _def_deps(self, sym):
        """The definitions ``sym``'s definition reads."""
        deps = self._dep_cache.get(sym)
        if deps is None:
            deps = self._dep_cache[sym] = {x for x in self.reads(sym) if x in self.defs}
        return deps

    def needed(self, exprs):
        need, stack = set(), [x for e in exprs for x in self._deps(e)]
        while stack:
            x = stack.pop()
            if x not in need:
                need.add(x)
                stack.extend(self._def_deps(x))
        return sorted(need, key=self.position.__getitem__)

    def ops(self, sym):
        if sym not in self._ops:
            self._ops[sym] = count_ops(self.defs[sym])
        return self._ops[sym]

    def output_ops(self, expr):
        """The operation count of an output (a number's counted once)."""
        if expr.is_Symbol:
            return 0
        if not expr.is_Number:
            return count_ops(expr)
        if expr not in self._ops:
            self._ops[expr] = count_ops(expr)
        return self._ops[expr]

    def printed_output(self, printer, expr):
        """The code of an output; a number's (most outputs of a large mechanism are
        zeros) printed once."""
        if not expr.is_Number:
            return printer.doprint(expr)
        key = (type(printer), expr)
        if key not in self._printed:
            self._printed[key] = printer.doprint(expr)
        return self._printed[key]

    def printed(self, printer, sym, temps):
        """The code of ``sym``'s definition with the temporaries named by ``temps``
        (printed once, with a placeholder ``@k@`` for temporary ``k``)."""
        key = (type(printer), sym)
        if key not in self._printed:
            expr = self.defs[sym]
            names = printer.identifiers
            # An overlay, not a copy: the table has an entry per intermediate of the program.
            printer.identifiers = ChainMap({x: f"@{self.temp_index[x]}@" for x in self.reads(sym)
                                            if x in self.temp_index}, names)
            self._printed[key] = printer.doprint(expr)
            printer.identifiers = names
        text = self._printed[key]
        return _PLACEHOLDER.sub(lambda m: temps[self._temp_at[int(m.group(1))]], text) if "@" in text else text


_PLACEHOLDER = re.compile(r"@(\d+)@")

#: Expressions per common-subexpression elimination: a longer program (a chain of many
#: loops) is eliminated in consecutive blocks of this many, since SymPy's search for
#: common arguments grows faster than the program. Shorter ones are eliminated at once.
CSE_BLOCK = 1500


def _cse(exprs):
    """``sympy.cse`` of ``exprs`` (canonical order, :class:`sympy.Dummy` temporaries
    ``cse0``, ``cse1``, ... numbered on through the blocks), in blocks of
    :data:`CSE_BLOCK` when there are more."""
    if len(exprs) <= CSE_BLOCK:
        repl, reduced = _cse_block(tuple(exprs), 0)
        return list(repl), list(reduced)
    repl, reduced = [], []
    start = 0
    for k in range(0, len(exprs), CSE_BLOCK):
        r, e = _cse_block(tuple(exprs[k:k + CSE_BLOCK]), start)
        repl += r
        reduced += e
        if r:  # where one numbering through all blocks goes on
            start = int(r[-1][0].name[len("cse"):]) + 1
    return repl, reduced


@functools.lru_cache(maxsize=8)
def _cse_block(exprs, start):
    """One block's ``sympy.cse``, its temporaries numbered from ``start``. Kept: the
    closed form's program opens the input of both its own kernel's and
    ``forward_closed_form``'s elimination, and a block's temporaries never leave it."""
    symbols = sp.numbered_symbols("cse", cls=sp.Dummy, start=start, real=True)
    repl, reduced = sp.cse(list(exprs), symbols=symbols, order="canonical")
    return tuple(repl), tuple(reduced)
