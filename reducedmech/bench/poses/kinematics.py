"""Absolute-coordinate kinematics of a spec for the dead-centre finder, in floats (fast
scans) or in mpmath (exact)."""

import math
from pathlib import Path

import mpmath
import numpy as np
from mpmath import mp, mpf

from ...reference import absolute

#: Decimal digits of the finder and the pose builder (the reference closes the loops again at its own 50).
DPS = 40


class Floats:
    cos, sin, sqrt = staticmethod(math.cos), staticmethod(math.sin), staticmethod(math.sqrt)

    @staticmethod
    def num(v):
        return float(v)

    @staticmethod
    def solve(A, b):
        return [float(v) for v in np.linalg.solve(np.array(A, dtype=float), np.array(b, dtype=float))]

    @staticmethod
    def det(A):
        return float(np.linalg.det(np.array(A, dtype=float)))


def _eliminate(A, b=None):
    """Gaussian elimination with partial pivoting on lists of mpf (sparse rows skip
    zeros): the solution of ``A x = b`` (``b`` given) or the determinant."""
    n = len(A)
    A = [list(row) + ([b[i]] if b is not None else []) for i, row in enumerate(A)]
    det = mpf(1)
    for j in range(n):
        p = max(range(j, n), key=lambda i: abs(A[i][j]))
        if A[p][j] == 0:
            if b is None:
                return mpf(0)
            raise ZeroDivisionError("singular linear system")
        if p != j:
            A[j], A[p] = A[p], A[j]
            det = -det
        rowj, piv = A[j], A[j][j]
        det *= piv
        nz = [k for k in range(j + 1, len(rowj)) if rowj[k] != 0]
        for i in range(j + 1, n):
            f = A[i][j]
            if f != 0:
                f /= piv
                rowi = A[i]
                for k in nz:
                    rowi[k] -= f * rowj[k]
    if b is None:
        return det
    x = [mpf(0)] * n
    for i in range(n - 1, -1, -1):
        x[i] = (A[i][n] - mpmath.fsum(A[i][k] * x[k] for k in range(i + 1, n) if A[i][k] != 0)) / A[i][i]
    return x


class _Mp:
    cos, sin, sqrt = staticmethod(mpmath.cos), staticmethod(mpmath.sin), staticmethod(mpmath.sqrt)

    @staticmethod
    def num(v):
        return mpf(v)

    @staticmethod
    def solve(A, b):
        return _eliminate(A, b)

    @staticmethod
    def det(A):
        return _eliminate(A)


def root(f, a, b, fa=None, fb=None, max_iter=200):
    """A root of ``f`` in the bracket ``[a, b]`` (``f(a) f(b) <= 0``) to the working
    precision: the Illinois variant of regula falsi, with a bisection whenever it
    stalls."""
    fa = f(a) if fa is None else fa
    fb = f(b) if fb is None else fb
    if fa == 0:
        return a
    if fb == 0:
        return b
    if fa * fb > 0:
        raise ArithmeticError("the root is not bracketed")
    tol = mpf(2) ** (-mp.prec + 4) * max(abs(a), abs(b), mpf(1))
    side = 0
    for _ in range(max_iter):
        width = abs(b - a)
        c = b - fb * (b - a) / (fb - fa)
        fc = f(c)
        if fc == 0:
            return c
        if fc * fb < 0:
            a, fa = b, fb
            side = 0
        else:
            fa = fa / 2 if side == -1 else fa
            side = -1
        b, fb = c, fc
        if abs(b - a) <= tol:
            return b
        if abs(b - a) > width / 2:  # slow: bisect once
            m = (a + b) / 2
            fm = f(m)
            if fm * fb < 0:
                a, fa = b, fb
            b, fb = m, fm
            side = 0
    raise ArithmeticError("no convergence")


def double(x):
    """The double nearest to an mpf (one rounding), as an exact mpf."""
    return mpf(float(x))


class Kinematics:
    """A spec's bodies in absolute coordinates ``z = (x_b, y_b, theta_b)`` per moving body
    (frame origin and angle), read with the reference's own spec reader: joint rows, the
    coordinates of reducedmech's charts (a body's angle, a prismatic pair's displacement)
    and their gradients, position closure (Newton) and chart determinants.

    ``params`` overrides the spec's parameters (numbers are taken exactly, so doubles
    give the geometry a double-precision code receives).
    """

    def __init__(self, spec, params=None, dps=DPS):
        self.spec = Path(spec)
        self.dps = dps
        with mp.workdps(dps):
            self.model = absolute.load_model(self.spec, {k: mpf(v) for k, v in (params or {}).items()})
        self.bodies = list(self.model.bodies)
        self.index = {b: 3 * i for i, b in enumerate(self.bodies)}
        self.n = 3 * len(self.bodies)
        self.joints = {j.name: j for j in self.model.joints}
        for j in self.model.joints:
            if j.kind not in ("revolute", "prismatic"):
                raise ValueError(f"{spec}: joint {j.name!r} of kind {j.kind!r} is not supported here")
        self.drivers = list(self.model.drivers or [])
        pts = [abs(v) for p in self.model.ground.values() for v in p]
        pts += [abs(v) for b in self.model.bodies.values() for p in b.points.values() for v in p]
        self.length = float(max(pts + [mpf(0)])) or 1.0

    # -- frames and rows ---------------------------------------------------------------
    def _frame(self, F, z, b):
        if b == "ground":
            return F.num(0), F.num(0), F.num(1), F.num(0)
        i = self.index[b]
        return z[i], z[i + 1], F.cos(z[i + 2]), F.sin(z[i + 2])

    def _arm(self, F, z, b, p):
        _, _, c, s = self._frame(F, z, b)
        return (c * F.num(p[0]) - s * F.num(p[1]), s * F.num(p[0]) + c * F.num(p[1]))

    def _world(self, F, z, b, p):
        X, Y, _, _ = self._frame(F, z, b)
        r = self._arm(F, z, b, p)
        return (X + r[0], Y + r[1])

    def _add(self, row, b, k, coef):
        if b != "ground":
            row[self.index[b] + k] += coef

    def _line(self, F, z, jt, vloc):
        """``v . (P_w - Q_w)`` with ``v = R(theta_guide) vloc``, and its gradient."""
        v = self._arm(F, z, jt.b, vloc)
        rs, rg = self._arm(F, z, jt.a, jt.P), self._arm(F, z, jt.b, jt.Q)
        Pw, Qw = self._world(F, z, jt.a, jt.P), self._world(F, z, jt.b, jt.Q)
        d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
        row = [F.num(0)] * self.n
        self._add(row, jt.a, 0, v[0])
        self._add(row, jt.a, 1, v[1])
        self._add(row, jt.a, 2, -v[0] * rs[1] + v[1] * rs[0])
        self._add(row, jt.b, 0, -v[0])
        self._add(row, jt.b, 1, -v[1])
        self._add(row, jt.b, 2, (-v[1] * d[0] + v[0] * d[1]) - (-v[0] * rg[1] + v[1] * rg[0]))
        return v[0] * d[0] + v[1] * d[1], row

    def joint_rows(self, z, F=_Mp):
        """The joint constraints ``Phi(z)``: a list of (value, gradient)."""
        out = []
        for jt in self.model.joints:
            if jt.kind == "revolute":
                ra, rb = self._arm(F, z, jt.a, jt.P), self._arm(F, z, jt.b, jt.Q)
                Pw, Qw = self._world(F, z, jt.a, jt.P), self._world(F, z, jt.b, jt.Q)
                for k in (0, 1):
                    row = [F.num(0)] * self.n
                    self._add(row, jt.a, k, 1)
                    self._add(row, jt.a, 2, -ra[1] if k == 0 else ra[0])
                    self._add(row, jt.b, k, -1)
                    self._add(row, jt.b, 2, rb[1] if k == 0 else -rb[0])
                    out.append((Pw[k] - Qw[k], row))
            else:
                row = [F.num(0)] * self.n
                self._add(row, jt.a, 2, 1)
                self._add(row, jt.b, 2, -1)
                th = lambda b: F.num(0) if b == "ground" else z[self.index[b] + 2]  # noqa: E731
                out.append((th(jt.a) - th(jt.b) - F.num(jt.offset), row))
                out.append(self._line(F, z, jt, jt.n))
        return out

    def coordinate(self, z, name, F=_Mp):
        """A chart coordinate (a body's angle, a prismatic pair's displacement) and its gradient."""
        if name in self.index:
            row = [F.num(0)] * self.n
            row[self.index[name] + 2] = F.num(1)
            return z[self.index[name] + 2], row
        jt = self.joints.get(name)
        if jt is None or jt.kind != "prismatic":
            raise KeyError(f"{name!r} is neither a moving body nor a prismatic joint")
        return self._line(F, z, jt, jt.u)

    def jacobian(self, z, F=_Mp):
        return [row for _, row in self.joint_rows(z, F)]

    def velocity(self, z, rates):
        """The velocity ``z'`` at the pose ``z`` with the rates of the chart coordinates
        ``rates`` (name -> rate) given (mpmath)."""
        rows = self.jacobian(z) + [self.coordinate(z, n)[1] for n in rates]
        return _eliminate(rows, [mpf(0)] * (self.n - len(rates)) + [mpf(r) for r in rates.values()])

    def coordinate_bias(self, z, zd, name):
        """The velocity-product part ``b`` of a chart coordinate's second derivative,
        ``coordinate'' = gradient . z'' + b`` (zero for an angle)."""
        if name in self.index:
            return mpf(0)
        jt = self.joints[name]
        F = _Mp

        def motion(b, p):
            if b == "ground":
                return (mpf(0), mpf(0)), mpf(0), (mpf(0), mpf(0))
            i = self.index[b]
            r = self._arm(F, z, b, p)
            return r, zd[i + 2], (zd[i] - zd[i + 2] * r[1], zd[i + 1] + zd[i + 2] * r[0])

        v = self._arm(F, z, jt.b, jt.u)
        rs, ws, vP = motion(jt.a, jt.P)
        rg, wg, vQ = motion(jt.b, jt.Q)
        Pw, Qw = self._world(F, z, jt.a, jt.P), self._world(F, z, jt.b, jt.Q)
        d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
        dd = (vP[0] - vQ[0], vP[1] - vQ[1])
        dot = lambda a, b: a[0] * b[0] + a[1] * b[1]  # noqa: E731
        return (-wg ** 2 * dot(v, d) + 2 * wg * dot((-v[1], v[0]), dd)
                + dot(v, (-ws ** 2 * rs[0] + wg ** 2 * rg[0], -ws ** 2 * rs[1] + wg ** 2 * rg[1])))

    def chart_det(self, z, names, F=_Mp):
        """det of ``C`` bordered by the gradients of the chart's coordinates ``names``: zero
        exactly where that chart fails (for the drivers: where ``Phi_d`` is singular)."""
        A = self.jacobian(z, F) + [self.coordinate(z, n, F)[1] for n in names]
        return F.det(A)

    def close(self, z0, fixed, F=_Mp, max_iter=60):
        """Newton on the joint rows and ``coordinate(name) = value`` for ``fixed``."""
        z = [F.num(v) for v in z0]
        tol = (1e-13 if F is Floats else mpf(10) ** (-(mp.dps - 6))) * self.length
        for _ in range(max_iter):
            rows = self.joint_rows(z, F) + [(v - F.num(fixed[n]), g) for n, (v, g) in
                                             ((n, self.coordinate(z, n, F)) for n in fixed)]
            if len(rows) != self.n:
                raise ValueError(f"{len(rows)} rows for {self.n} coordinates: fix {self.n - len(rows) + len(fixed)} "
                                 "coordinates")
            res = max(abs(r[0]) for r in rows)
            dz = F.solve([r[1] for r in rows], [-r[0] for r in rows])
            z = [a + b for a, b in zip(z, dz)]
            if res <= tol and max(abs(v) for v in dz) <= tol:
                return z
        raise ArithmeticError(f"{self.spec.name}: the loops do not close (residual {float(res):.3g})")

    def mass_matrix(self, z):
        """The mass matrix in frame-origin coordinates (mpmath)."""
        M = mpmath.zeros(self.n, self.n)
        for b, i in self.index.items():
            body = self.model.bodies[b]
            m, r = body.m, self._arm(_Mp, z, b, body.c)
            Jr = (-r[1], r[0])
            M[i, i] += m
            M[i + 1, i + 1] += m
            for k in (0, 1):
                M[i + k, i + 2] += m * Jr[k]
                M[i + 2, i + k] += m * Jr[k]
            M[i + 2, i + 2] += body.JC + m * (r[0] ** 2 + r[1] ** 2)
        return M

    def pose(self, z):
        """``{body: (x, y, theta)}``, the form the reference takes as its pose guess."""
        return {b: (z[i], z[i + 1], z[i + 2]) for b, i in self.index.items()}
