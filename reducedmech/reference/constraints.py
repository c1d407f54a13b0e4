"""The constraint rows per joint kind and the driver rows, in absolute coordinates.

A row is ``(value, {column: coefficient}, gamma)``: the constraint's value, its
Jacobian's nonzero entries, and (when asked for) the velocity-product term ``gamma`` of
``Phi'' = C zdd + gamma``, derived by hand (the formulas of
:mod:`reducedmech.reference.absolute`'s docstring).
"""

from mpmath import mpf

from .state import dot, perp

__all__ = ["constraint_rows", "driver_rows"]


def _add(jac, index, body, k, coef):
    """Add ``coef`` to the column ``k`` (0 x, 1 y, 2 theta) of ``body`` (ground: nothing)."""
    if body != "ground":
        col = index[body] + k
        jac[col] = jac.get(col, 0) + coef


def _revolute_rows(st, index, jt, with_gamma):
    a, P, b, Q = jt.a, jt.P, jt.b, jt.Q
    ra, rb = st.r(a, P), st.r(b, Q)
    Pw, Qw = st.pos(a, P), st.pos(b, Q)
    Jra, Jrb = perp(ra), perp(rb)
    rows = []
    for k in (0, 1):
        jac = {}
        _add(jac, index, a, k, 1)
        _add(jac, index, a, 2, Jra[k])
        _add(jac, index, b, k, -1)
        _add(jac, index, b, 2, -Jrb[k])
        gamma = None
        if with_gamma:
            gamma = -st.w[a] ** 2 * ra[k] + st.w[b] ** 2 * rb[k]
        rows.append((Pw[k] - Qw[k], jac, gamma))
    return rows


def _line_row(st, index, s, P, g, Q, vloc, with_gamma):
    """Row ``v . (P_w - Q_w)`` with ``v = R(theta_g) vloc`` turning with the guide ``g``."""
    v = st.r(g, vloc)
    Jv = perp(v)
    rs, rg = st.r(s, P), st.r(g, Q)
    Pw, Qw = st.pos(s, P), st.pos(g, Q)
    d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
    jac = {}
    _add(jac, index, s, 0, v[0])
    _add(jac, index, s, 1, v[1])
    _add(jac, index, s, 2, dot(v, perp(rs)))
    _add(jac, index, g, 0, -v[0])
    _add(jac, index, g, 1, -v[1])
    _add(jac, index, g, 2, dot(Jv, d) - dot(v, perp(rg)))
    gamma = None
    if with_gamma:
        ws, wg = st.w[s], st.w[g]
        vP, vQ = st.vel(s, P), st.vel(g, Q)
        dd = (vP[0] - vQ[0], vP[1] - vQ[1])
        # d'' = [terms in zdd] + gd,  v' = wg J v,  v'' = alpha_g J v - wg^2 v
        gd = (-ws ** 2 * rs[0] + wg ** 2 * rg[0], -ws ** 2 * rs[1] + wg ** 2 * rg[1])
        gamma = -wg ** 2 * dot(v, d) + 2 * wg * dot(Jv, dd) + dot(v, gd)
    return (dot(v, d), jac, gamma)


def constraint_rows(model, st, index, with_gamma=False):
    rows = []
    for jt in model.joints:
        if jt.kind == "revolute":
            rows.extend(_revolute_rows(st, index, jt, with_gamma))
        elif jt.kind == "gear":
            a, b, c = jt.a, jt.b, jt.carrier
            jac = {}
            _add(jac, index, a, 2, 1)
            _add(jac, index, b, 2, jt.ratio)
            _add(jac, index, c, 2, -(1 + jt.ratio))
            value = (st.th[a] - st.th[c]) + jt.ratio * (st.th[b] - st.th[c]) - jt.offset
            rows.append((value, jac, mpf(0) if with_gamma else None))
        else:
            jac = {}
            _add(jac, index, jt.a, 2, 1)
            _add(jac, index, jt.b, 2, -1)
            rows.append((st.th[jt.a] - st.th[jt.b] - jt.offset, jac, mpf(0) if with_gamma else None))
            rows.append(_line_row(st, index, jt.a, jt.P, jt.b, jt.Q, jt.n, with_gamma))
    return rows


def driver_rows(model, st, index, drivers, with_gamma=False):
    """Rows ``coordinate(driver) - value`` (value, jac, gamma) in the order of ``drivers``."""
    rows = []
    joints = {j.name: j for j in model.joints}
    for name, value in drivers.items():
        if name in model.bodies:
            rows.append((st.th[name] - value, {index[name] + 2: mpf(1)}, mpf(0)))
        else:
            jt = joints[name]
            val, jac, gamma = _line_row(st, index, jt.a, jt.P, jt.b, jt.Q, jt.u, with_gamma)
            rows.append((val - value, jac, gamma))
    return rows

