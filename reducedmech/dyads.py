"""Closed-form position analysis of the loop groups that are dyads (docs/method.md section 14).

The block-triangular decomposition of ``Phi_d`` (:func:`~reducedmech.program.block_triangular`)
orders the dependent coordinates in groups, each solved from its own rows once the
drivers and the earlier groups are known. This module recognises, from a group's
symbolic rows alone, the forms that have a closed-form solution (``w(t) = (cos t, sin t)``;
``P``, ``M``, ``v`` free of the group's unknowns):

- ``linear``: the unknowns enter linearly with coefficients free of them (a gear pair, a
  slider's displacement, two lines): Cramer's rule, one solution;
- ``angle``: one angle in ``P + a cos t + b sin t = 0`` (a link's end on a line);
- ``rrr``: two angles in ``P + M1 w(t1) + M2 w(t2) = 0`` with ``M_i^T M_i = k_i I`` (two
  links, each a rotated or reflected vector of fixed length: two circles);
- ``rrp``: an angle and a displacement in ``P + M w(t) + s v = 0`` (a circle and a line);
- ``rpr``: an angle and a displacement in ``P + (M + s N) w(t) = 0`` with
  ``(M + s N)^T (M + s N) = k(s) I`` (a slider on a turning guide: ``k(s) = |P|^2`` is a
  quadratic in ``s``, taken where it has no linear term).

Each angle form reduces to ``A cos v + B sin v = C`` in one angle ``v``, solved as
``v = atan2(B C + A r, A C - B r)`` with ``r = sigma sqrt(A^2 + B^2 - C^2)``; the other
unknown follows from the vector equation. The assembly branch ``sigma`` is the sign of a
multiple of the group's Jacobian determinant at the guess: at a solution that
determinant is a constant multiple of ``F'(v)`` (``F = A cos v + B sin v - C``), and
``F'(v) = -sigma sqrt(A^2 + B^2 - C^2)``, so the branch with the guess's determinant sign
is the one taken. A group of another form, or one that depends on such a group, is left
to Newton's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .program import Program
from .quantities import Kind, Quantity
from .renaming import up_to_renaming

__all__ = ["copysign", "Group", "ClosedForm", "closed_form"]


class copysign(sp.Function):  # noqa: N801 - printed as C99's and Python's copysign
    """``|a|`` with the sign of ``b`` (``+|a|`` for ``b = +0``); the printers print it as
    ``copysign`` (C99, ``math``) and ``np.copysign``."""

    nargs = 2


@dataclass(frozen=True)
class Group:
    """One closed-form group: its ``form`` (``linear``, ``angle``, ``rrr``, ``rrp``), its
    rows of ``Phi`` and its columns (indices among the dependent coordinates)."""

    form: str
    rows: tuple
    cols: tuple


@dataclass
class ClosedForm:
    """The closed-form position analysis of a loop closure: the ``program`` that computes
    it from all coordinates (the dependent ones are the guess) and the parameters,
    ``solved`` (per dependent coordinate: its closed form, or its guess where its group is
    left to Newton), the closed-form ``groups``, whether they are all of them
    (``complete``) and ``trig``: for the angles solved from a vector, ``{coordinate: (cos,
    sin)}``, symbols of the program that give them without a call of cos or sin."""

    program: Program
    solved: list
    groups: list
    complete: bool
    trig: dict


def _linear_form(E, unknowns):
    """``(J, E0)`` with ``E = J x + E0`` and ``J`` free of the unknowns, else None."""
    J = E.jacobian(unknowns)
    if J.free_symbols & set(unknowns):
        return None
    E0 = E.xreplace({u: 0 for u in unknowns})
    return J, E0


def _trig_form(E, angles, lengths):
    """``E`` as ``P + sum_t M_t w(t) + sum_s v_s s`` (each row of degree one in the cosines and
    sines of ``angles`` and in ``lengths``, coefficients free of them): ``(P, {t: M_t},
    {s: v_s})``, or None."""
    gens, trig = [], {}
    for t in angles:
        c, s = sp.Dummy("c"), sp.Dummy("s")
        trig[sp.cos(t)], trig[sp.sin(t)] = c, s
        gens += [c, s]
    gens += list(lengths)
    P, coeff = [], [[] for _ in gens]
    for e in E:
        e = sp.expand(sp.expand_trig(sp.sympify(e))).xreplace(trig)
        if e.free_symbols & set(angles):
            return None
        try:
            poly = sp.Poly(e, *gens)
        except sp.PolynomialError:
            return None
        if poly.total_degree() > 1:
            return None
        P.append(poly.coeff_monomial(1))
        for k, g in enumerate(gens):
            coeff[k].append(poly.coeff_monomial(g))
    M = {t: sp.Matrix([[coeff[2 * i][r], coeff[2 * i + 1][r]] for r in range(len(E))])
         for i, t in enumerate(angles)}
    V = {s: sp.Matrix(coeff[2 * len(angles) + i]) for i, s in enumerate(lengths)}
    return sp.Matrix(P), M, V


@up_to_renaming
def _similarity(M):
    """``k`` where ``M^T M = k I`` with ``k`` not identically zero (a scaled rotation or
    reflection), else None."""
    G = (M.T * M).applyfunc(sp.expand)
    if sp.simplify(G[0, 1]) != 0 or sp.simplify(G[0, 0] - G[1, 1]) != 0:
        return None
    k = sp.simplify(G[0, 0])
    return None if k == 0 else k


def _half_turn(z):
    """``z`` reduced to ``[-pi, pi)``: it has the sign of ``sin z`` (but at its zeros)."""
    return z - 2 * sp.pi * sp.floor(z / (2 * sp.pi) + sp.Rational(1, 2))


def _nearest_turn(z, guess):
    """``z`` plus the whole turns that bring it within half a turn of ``guess``: a
    closed-form angle as the guess winds (an angle past ``pi``, or after turns)."""
    # Most often no whole turn lies between: the test spares the rounding call.
    return sp.Piecewise((z, sp.Abs(guess - z) <= sp.pi),
                        (z + 2 * sp.pi * sp.floor((guess - z) / (2 * sp.pi) + sp.Rational(1, 2)), True))


def _sine_factor(e):
    """``(k, z)`` for ``e = k sin z`` or ``k cos z = k sin(z + pi/2)`` with ``k`` free of
    sines and cosines, else None."""
    factors = sp.Mul.make_args(e)
    trig = [f for f in factors if isinstance(f, (sp.sin, sp.cos))]
    if len(trig) != 1 or any(f.has(sp.sin, sp.cos) for f in factors if f is not trig[0]):
        return None
    z = trig[0].args[0] + (sp.pi / 2 if isinstance(trig[0], sp.cos) else 0)
    return sp.Mul(*[f for f in factors if f is not trig[0]]), z


@up_to_renaming
def _ratio(det, dF):
    """The constant ``det / F'`` (a nonzero number), else None."""
    r = sp.simplify(sp.trigsimp(det / dF))
    return r if r.is_number and r != 0 and r.is_real else None


@up_to_renaming
def _trigsimp(e):
    """``sympy.trigsimp``, memoised: each loop of a chain asks it of its determinant."""
    return sp.trigsimp(e)


class _Builder:
    """Assigns the closed forms of the groups, in solve order, into one program."""

    def __init__(self, chain, params, taken):
        self.chain = chain
        self.program = Program(inputs=list(chain.coords) + list(params))
        for name in taken:
            self.program.names.claim(name)
        self.dep = list(chain.dependent)
        self.solved = {}  # dependent coordinate symbol -> its closed-form symbol
        self.unsolved = set()
        self.groups = []
        self.trig = {}  # dependent angle -> (cos, sin) symbols

    def known(self, expr):
        trig = {}
        for q, (c, s) in self.trig.items():
            trig[sp.cos(q)], trig[sp.sin(q)] = c, s
        return sp.sympify(expr).xreplace(trig).xreplace(self.solved)

    def assign(self, kind, k, expr):
        return self.program.assign(Quantity(kind, part=str(k)), expr, force=True)

    def coordinate(self, col, expr, direction=None):
        """Assign the closed form of dependent coordinate ``col``; for an angle solved as
        ``atan2(y, x)``, ``direction = (x, y, r)`` gives its cosine ``x / r`` and sine ``y / r``."""
        sym = self.dep[col]
        name = self.chain.dependent_names[col]
        if direction is not None:  # atan2's principal value, moved to the guess's turn
            expr = _nearest_turn(expr, sym)
        self.solved[sym] = self.program.assign(Quantity(Kind.CLOSED_COORD, coordinate=name, label=sym.name), expr,
                                               force=True)
        if direction is not None:
            x, y, r = direction
            self.trig[sym] = tuple(self.program.assign(Quantity(kind, coordinate=name, label=sym.name), e, force=True)
                                   for kind, e in ((Kind.CLOSED_COS, x / r), (Kind.CLOSED_SIN, y / r)))

    def group(self, k, rows, cols):
        chain = self.chain
        unknowns = [self.dep[c] for c in cols]
        E = sp.Matrix([self.known(chain.Phi[r]) for r in rows])
        if E.free_symbols & self.unsolved:
            return False
        det = self.known(chain.Phi_d.extract(list(rows), list(cols)).det(method="berkowitz"))
        angle = [chain.coord_is_angle[chain.coords.index(u)] for u in unknowns]
        if len(cols) <= 2 and self._linear(k, E, cols, unknowns):
            form = "linear"
        elif len(cols) == 1 and angle[0] and self._angle(k, E, det, cols, unknowns):
            form = "angle"
        elif len(cols) == 2 and all(angle) and self._rrr(k, E, det, cols, unknowns):
            form = "rrr"
        elif len(cols) == 2 and any(angle) and not all(angle) and self._rrp(k, E, det, cols, unknowns, angle):
            form = "rrp"
        elif len(cols) == 2 and any(angle) and not all(angle) and self._rpr(k, E, det, cols, unknowns, angle):
            form = "rpr"
        else:
            return False
        self.groups.append(Group(form, tuple(rows), tuple(cols)))
        return True

    def _linear(self, k, E, cols, unknowns):
        lin = _linear_form(E, unknowns)
        if lin is None:
            return False
        J, E0 = lin
        det = sp.factor(J.det(method="berkowitz"))
        if det == 0:
            return False
        x = (-J.adjugate() * E0 / det) if len(cols) > 1 else sp.Matrix([-E0[0] / J[0, 0]])
        for c, e in zip(cols, x):
            self.coordinate(c, e)
        return True

    def _solve_angle(self, k, A, B, C, ratio, det):
        """Assign the quantities of ``A cos v + B sin v = C`` on the guess's branch; returns
        the scaled cosine and sine ``(h2 cos v, h2 sin v)`` and ``h2 = A^2 + B^2``."""
        A = self.assign(Kind.DYAD_A, k, A)
        B = self.assign(Kind.DYAD_B, k, B)
        C = self.assign(Kind.DYAD_C, k, C)
        h2 = self.assign(Kind.DYAD_H2, k, A**2 + B**2)
        reach = self.assign(Kind.DYAD_REACH, k, 1 - C**2 / h2)
        self.assign(Kind.DYAD_MARGIN, k, sp.sqrt(sp.Max(reach, 0)))
        # F'(v) = -sigma sqrt(A^2 + B^2 - C^2) and det = ratio F'(v): sigma = -sign(ratio det).
        # A determinant k sin z has the sign of k times z reduced to half a turn: no call of sin.
        signed = _trigsimp(-sp.sign(ratio) * det)
        factor = _sine_factor(signed)
        if factor is not None:
            signed = factor[0] * self.assign(Kind.DYAD_TURN, k, _half_turn(factor[1]))
        branch = self.assign(Kind.DYAD_BRANCH, k, signed)
        # From h2 - C^2 directly, off the path of the checks (GUARDS brings them in).
        root = self.assign(Kind.DYAD_ROOT, k, copysign(sp.sqrt(sp.Max(h2 - C**2, 0)), branch))
        return A * C - B * root, B * C + A * root, h2

    def _angle(self, k, E, det, cols, unknowns):
        (t,) = unknowns
        form = _trig_form(E, [t], [])
        if form is None:
            return False
        P, M, _ = form
        a, b = M[t][0, 0], M[t][0, 1]
        if a == 0 and b == 0:
            return False
        ratio = _ratio(det, -a * sp.sin(t) + b * sp.cos(t))
        if ratio is None:
            return False
        cv, sv, h2 = self._solve_angle(k, a, b, -P[0], ratio, det)
        self.coordinate(cols[0], sp.atan2(sv, cv), (cv, sv, h2))
        return True

    def _rrr(self, k, E, det, cols, unknowns):
        t1, t2 = unknowns
        form = _trig_form(E, [t1, t2], [])
        if form is None:
            return False
        P, M, _ = form
        M1, M2 = M[t1], M[t2]
        k1, k2 = _similarity(M1), _similarity(M2)
        if k1 is None or k2 is None:
            return False
        # |P + M2 w(t2)|^2 = k1: (M2^T P) . w(t2) = (k1 - |P|^2 - k2) / 2.
        w = sp.Matrix([sp.cos(t2), sp.sin(t2)])
        dw = sp.Matrix([-sp.sin(t2), sp.cos(t2)])
        at_solution = -(M1 * sp.Matrix([sp.cos(t1), sp.sin(t1)]) + M2 * w)
        ratio = _ratio(det, ((M2.T * at_solution).T * dw)[0])
        if ratio is None:
            return False
        Pv = sp.Matrix([self.program.assign(Quantity(Kind.DYAD_P, part=f"{k}_P{i}"), P[i]) for i in range(2)])
        Px, Py = Pv
        AB = M2.T * Pv
        cv, sv, h2 = self._solve_angle(k, AB[0], AB[1], (k1 - Px**2 - Py**2 - k2) / 2, ratio, det)
        self.coordinate(cols[1], sp.atan2(sv, cv), (cv, sv, h2))
        # M1 w(t1) = -(P + M2 w(t2)): w(t1) is a positive multiple of M1^T (-(h2 P + M2 h2 w(t2))).
        q = -(h2 * Pv + M2 * sp.Matrix([cv, sv]))
        u = M1.T * sp.Matrix([self.program.assign(Quantity(Kind.DYAD_P, part=f"{k}_Q{i}"), q[i]) for i in range(2)])
        self.coordinate(cols[0], sp.atan2(u[1], u[0]), (u[0], u[1], k1 * h2))  # |u| = k1 h2 at the solution
        return True

    def _rpr(self, k, E, det, cols, unknowns, angle):
        t, s = (unknowns[0], unknowns[1]) if angle[0] else (unknowns[1], unknowns[0])
        ct, cs = (cols[0], cols[1]) if angle[0] else (cols[1], cols[0])
        form = _bilinear_form(E, t, s)
        if form is None:
            return False
        P, M, N = form
        if N.is_zero_matrix:
            return False
        G = ((M + s * N).T * (M + s * N)).applyfunc(sp.expand)
        if sp.simplify(G[0, 1]) != 0 or sp.simplify(G[0, 0] - G[1, 1]) != 0:
            return False
        poly = sp.Poly(G[0, 0], s)
        a2, a1, a0 = (poly.coeff_monomial(s**i) for i in (2, 1, 0))
        if poly.degree() != 2 or a1 != 0:  # a1 != 0: (root - a1) / (2 a2) would cancel near s = 0
            return False
        # |P|^2 = k(s) = a2 s^2 + a1 s + a0; F(s) = k(s) - |P|^2, F'(s) = sigma sqrt(disc).
        ratio = _ratio(det, sp.diff(G[0, 0], s))
        if ratio is None:
            return False
        Pv = sp.Matrix([self.program.assign(Quantity(Kind.DYAD_P, part=f"{k}_P{i}"), P[i]) for i in range(2)])
        A = self.assign(Kind.DYAD_A, k, a2)
        B = self.assign(Kind.DYAD_B, k, a1)
        C = self.assign(Kind.DYAD_C, k, a0 - Pv.dot(Pv))
        h2 = self.assign(Kind.DYAD_H2, k, B**2 + 4 * A * Pv.dot(Pv))
        reach = self.assign(Kind.DYAD_REACH, k, (B**2 - 4 * A * C) / h2)
        margin = self.assign(Kind.DYAD_MARGIN, k, sp.sqrt(sp.Max(reach, 0)))
        branch = self.assign(Kind.DYAD_BRANCH, k, sp.sign(ratio) * _trigsimp(det))
        root = self.assign(Kind.DYAD_ROOT, k, copysign(sp.sqrt(h2) * margin, branch))
        self.coordinate(cs, (root - B) / (2 * A))
        sol = self.solved[s]
        w = (M + sol * N).T * (-Pv)  # (M + s N) w(t) = -P: w(t) = (M + s N)^T (-P) / |P|^2
        self.coordinate(ct, sp.atan2(w[1], w[0]), (w[0], w[1], Pv.dot(Pv)))
        return True

    def _rrp(self, k, E, det, cols, unknowns, angle):
        t, s = (unknowns[0], unknowns[1]) if angle[0] else (unknowns[1], unknowns[0])
        ct, cs = (cols[0], cols[1]) if angle[0] else (cols[1], cols[0])
        form = _trig_form(E, [t], [s])
        if form is None:
            return False
        P, M, V = form
        M, v = M[t], V[s]
        if v.free_symbols & {t, s} or sp.simplify(v.dot(v)) == 0:
            return False
        n = sp.Matrix([-v[1], v[0]])  # normal to the line: n . (P + M w(t)) = 0
        AB = (M.T * n).applyfunc(sp.expand)
        if AB[0] == 0 and AB[1] == 0:
            return False
        ratio = _ratio(det, (AB.T * sp.Matrix([-sp.sin(t), sp.cos(t)]))[0])
        if ratio is None:
            return False
        cv, sv, h2 = self._solve_angle(k, AB[0], AB[1], sp.expand(-n.dot(P)), ratio, det)
        self.coordinate(ct, sp.atan2(sv, cv), (cv, sv, h2))
        # s v = -(P + M w(t)), projected on v.
        self.coordinate(cs, -(v.dot(h2 * P + M * sp.Matrix([cv, sv]))) / (h2 * v.dot(v)))
        return True


def _bilinear_form(E, t, s):
    """``E`` as ``P + (M + s N) w(t)`` (``P``, ``M``, ``N`` free of ``t`` and ``s``):
    ``(P, M, N)``, or None."""
    c, sn = sp.Dummy("c"), sp.Dummy("s")
    P, M, N = [], [], []
    for e in E:
        e = sp.expand(sp.expand_trig(sp.sympify(e))).xreplace({sp.cos(t): c, sp.sin(t): sn})
        if t in e.free_symbols:
            return None
        try:
            poly = sp.Poly(e, c, sn, s)
        except sp.PolynomialError:
            return None
        if set(poly.monoms()) - {(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 0, 1), (0, 1, 1)}:
            return None
        P.append(poly.coeff_monomial(1))
        M.append([poly.coeff_monomial(c), poly.coeff_monomial(sn)])
        N.append([poly.coeff_monomial(c * s), poly.coeff_monomial(sn * s)])
    return sp.Matrix(P), sp.Matrix(M), sp.Matrix(N)


def closed_form(chain, params=(), taken=()) -> ClosedForm:
    """The closed-form position analysis of ``chain`` (a
    :class:`~reducedmech.kinematics.Chain`) for the groups that are dyads, in the solve
    order of its block-triangular decomposition; ``params`` are the parameter symbols
    (claimed as names of the program's inputs), ``taken`` names its intermediates may
    not take (those of a program it is combined with)."""
    b = _Builder(chain, params, taken)
    for k, (rows, cols) in enumerate(chain.blocks):
        if not b.group(k, rows, cols):
            b.unsolved |= {b.dep[c] for c in cols}
    solved = [b.solved.get(sym, sym) for sym in b.dep]
    return ClosedForm(b.program, solved, b.groups, not b.unsolved, b.trig)
