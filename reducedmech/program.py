"""A straight-line program: named intermediate quantities assigned in order.

The derivation does not build one huge closed-form expression per output. It assigns
named intermediates (the loop-closure Jacobian's block determinants, the influence
coefficients, the coordinate rates, ...) and expresses later quantities in terms of
them, so expressions stay compact and the generated code reads like the paper's
derivation. Code generation and numeric evaluation both walk this program.
"""

import sympy as sp

from .names import NameSpace
from .quantities import Kind, Quantity

__all__ = ["Program", "block_triangular", "solve_blocks"]


class Program:
    """Ordered assignments ``symbol = expression``; each expression uses only inputs and
    earlier symbols, and each symbol carries the :class:`~reducedmech.quantities.Quantity`
    it is.

    ``inputs`` are the symbols the program reads (coordinates, rates, parameters, time):
    their names are claimed first, so no intermediate can take one of them.
    """

    def __init__(self, inputs=()):
        self.assignments = []
        self.names = NameSpace()
        self.records = {}  # symbol -> Quantity
        self._value = {}  # Quantity -> symbol (or the atom it was not worth assigning)
        for sym in inputs:
            self.names.claim(sym.name)

    def assign(self, quantity, expr, force=False):
        """Assign ``expr`` to the intermediate ``quantity``; returns its symbol.

        Numbers and bare symbols are returned as they are (no assignment needed), unless
        ``force`` (generated code checks the quantity itself).
        """
        if not isinstance(quantity, Quantity):
            raise TypeError(f"a Quantity is required, not {quantity!r}")
        if quantity in self._value:
            raise ValueError(f"{quantity} assigned twice")
        expr = sp.sympify(expr)
        if expr.is_Atom and not force:
            self._value[quantity] = expr
            return expr
        sym = sp.Symbol(self.names.allocate(quantity.request), real=True)
        self.assignments.append((sym, expr))
        self.records[sym] = quantity
        self._value[quantity] = sym
        return sym

    def __contains__(self, quantity):
        return quantity in self._value

    def value(self, quantity):
        """The symbol (or atom) assigned to ``quantity``."""
        return self._value[quantity]

    def record(self, sym):
        """The quantity behind an intermediate symbol (None for an input)."""
        return self.records.get(sym)

    def needed(self, outputs):
        """The assignments that ``outputs`` depend on, in program order."""
        defined = dict(self.assignments)
        need = set()
        stack = [s for o in outputs for s in sp.sympify(o).free_symbols]
        while stack:
            s = stack.pop()
            if s in defined and s not in need:
                need.add(s)
                stack.extend(defined[s].free_symbols)
        return [(s, e) for s, e in self.assignments if s in need]

    def inline(self, expr):
        """Substitute all intermediates back into ``expr`` (for display and tests only)."""
        for sym, e in reversed(self.assignments):
            if sym in expr.free_symbols:
                expr = expr.subs(sym, e)
        return expr

    def copy_empty(self):
        """A program with the same claimed names and no assignments (for folding)."""
        out = Program()
        out.names = self.names
        return out

    def assign_as(self, sym, quantity, expr):
        """Re-assign an existing symbol (folding keeps the symbols of the original)."""
        self.assignments.append((sym, expr))
        self.records[sym] = quantity
        self._value[quantity] = sym
        return sym


def block_triangular(A):
    """Permutations that bring a square sparse matrix into block lower-triangular form.

    Structural: an entry counts if it is not identically zero. Returns a list of blocks,
    each ``(rows, cols)``, in solve order: block ``k``'s unknowns depend only on blocks
    ``< k``. For a chain of dyads (Assur groups of class II) every block is 2 x 2.
    Raises ``ValueError`` if the matrix is structurally singular.
    """
    n = A.shape[0]
    cols_of = [[c for c in range(n) if A[r, c] != 0] for r in range(n)]
    match_col = {}  # col -> row

    def augment(r, seen):
        for c in cols_of[r]:
            if c in seen:
                continue
            seen.add(c)
            if c not in match_col or augment(match_col[c], seen):
                match_col[c] = r
                return True
        return False

    for r in range(n):
        if not augment(r, set()):
            raise ValueError("structurally singular")
    row_of = {c: r for c, r in match_col.items()}
    # Graph on columns: c -> c' when the row matched to c uses c'.
    succ = {c: [c2 for c2 in cols_of[row_of[c]] if c2 != c] for c in range(n)}
    index, low, onstack, stack, comps = {}, {}, set(), [], []
    counter = [0]

    def strongconnect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        onstack.add(v)
        for w in succ[v]:
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in onstack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                onstack.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(sorted(comp))

    for v in range(n):
        if v not in index:
            strongconnect(v)
    # Tarjan emits components in reverse topological order of "depends on": a component
    # is emitted after everything it depends on, which is the solve order we want.
    return [([row_of[c] for c in comp], comp) for comp in comps]


def solve_blocks(program, A, blocks, col_names, full=None):
    """Prepare the pivot-free block solve of ``A x = b`` in ``program``.

    For every diagonal block the determinant and its inverse are assigned
    (:attr:`Kind.BLOCK_DET`, :attr:`Kind.BLOCK_INVERSE`); a determinant's only zero is a
    truly singular block, unlike a symbolic LU whose pivots may vanish at regular poses
    (docs/method.md, section 10). Also assigned, per block, the squared singularity
    indicator ``det^2 / prod_j |b_j|^2`` (:attr:`Kind.BLOCK_INDICATOR`, ``b_j`` the
    block's columns): 0 at a singular block, 1 for orthogonal columns, invariant to the
    units of each coordinate. A 1 x 1 block's column-scaled entry is always 1, so its
    indicator is instead its share of its row in the column-equilibrated full Jacobian
    ``full`` (all coordinates, when given): ``(a_rc^2 / |a_c|^2) / sum_j a_rj^2 / |a_j|^2``,
    which vanishes where the entry does against the row's other coordinates (a slider
    crank driven by its rod, at the crank's dead centres).

    Returns ``(solve, indicators, dets)``: ``solve(b, quantity)`` assigns the solution
    entries of one right-hand side ``b``, entry ``c`` as ``quantity(col_names[c])``, and
    returns them in column order.
    """
    prepared, indicators, dets = [], [], []
    for k, (rows, cols) in enumerate(blocks):
        B = A.extract(rows, cols)
        part = str(k)
        det_expr = B.det(method="berkowitz") if B.shape[0] > 1 else B[0, 0]
        det = program.assign(Quantity(Kind.BLOCK_DET, part=part), det_expr)
        dets.append(det)
        if B.shape[0] == 1 and full is not None:
            indicator = _row_share(full, rows[0], cols[0], A)
        else:
            norms = sp.Mul(*[sum(B[i, j] ** 2 for i in range(B.shape[0])) for j in range(B.shape[1])])
            indicator = det**2 / norms
        indicators.append(program.assign(Quantity(Kind.BLOCK_INDICATOR, part=part), indicator))
        inv_det = program.assign(Quantity(Kind.BLOCK_INVERSE, part=part), 1 / det)
        adj = B.adjugate() if B.shape[0] > 1 else sp.Matrix([[1]])
        prepared.append((rows, cols, adj, inv_det))

    # The nonzero entries of each row, in column order (a row of a chain of loops has a few).
    row_entries = [[(c, A[r, c]) for c in range(A.shape[1]) if A[r, c] != 0] for r in range(A.shape[0])]

    def solve(b, quantity):
        x = [None] * A.shape[1]
        for rows, cols, adj, inv_det in prepared:
            rhs = []
            for r in rows:
                val = b[r]
                for c, a in row_entries[r]:
                    if x[c] is not None:
                        val -= a * x[c]
                rhs.append(val)
            sol = adj * sp.Matrix(rhs)
            for i, c in enumerate(cols):
                x[c] = program.assign(quantity(col_names[c]), sol[i] * inv_det)
        return x

    return solve, indicators, dets


def _row_share(full, row, col, A):
    """The squared share of ``A[row, col]`` in row ``row`` of ``full`` with its columns
    scaled to unit length (columns that vanish identically left out); ``A``'s columns are
    the last columns of ``full`` (the dependent coordinates follow the drivers)."""
    offset = full.shape[1] - A.shape[1]
    norm2 = [sum(full[i, j] ** 2 for i in range(full.shape[0])) for j in range(full.shape[1])]
    terms = [full[row, j] ** 2 / norm2[j] for j in range(full.shape[1])
             if full[row, j] != 0 and not full[:, j].is_zero_matrix]
    return (A[row, col] ** 2 / norm2[offset + col]) / sum(terms, sp.Integer(0))
