"""The applied loads as generalized forces (by virtual work), and a gear pair's tooth
force from its multiplier (the sign conventions of :mod:`reducedmech.reference.absolute`)."""

import mpmath
from mpmath import mpf

from .errors import SingularSystemError
from .state import cross, dot, perp, rot

__all__ = ["gear_reaction", "generalized_loads"]


def generalized_loads(model, st, index, N):
    """Generalized applied forces ``Q`` (length N) by virtual work."""
    Q = [mpf(0)] * N

    def force(b, p_world_rel, f):
        # force f at the world point X_b + p_world_rel of body b
        if b == "ground":
            return
        i = index[b]
        Q[i] += f[0]
        Q[i + 1] += f[1]
        Q[i + 2] += cross(p_world_rel, f)

    def moment(b, M):
        if b != "ground":
            Q[index[b] + 2] += M

    def two_point(ld):
        a, P, b, Qp = ld["a"], ld["P"], ld["b"], ld["Q"]
        Pw, Qw = st.pos(a, P), st.pos(b, Qp)
        d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
        return a, st.r(a, P), b, st.r(b, Qp), d

    for ld in model.loads:
        kind = ld["type"]
        if kind == "moment":
            moment(ld["on"], ld["M"])
            moment(ld["reacts"], -ld["M"])
        elif kind == "force":
            b = ld["body"]
            f = ld["f"]
            if ld["frame"] == "body" and b != "ground":
                f = rot(st.cs[b], f)
            force(b, st.r(b, ld["p"]), f)
        elif kind == "gravity":
            g = ld["g"]
            for b, body in model.bodies.items():
                if body.m != 0:
                    force(b, st.r(b, body.c), (body.m * g[0], body.m * g[1]))
        elif kind in ("spring", "damper"):
            a, ra, b, rb, d = two_point(ld)
            l = mpmath.sqrt(dot(d, d))
            if kind == "spring":
                if l == 0:
                    if ld["length"] != 0:
                        raise SingularSystemError("spring of non-zero free length has zero length")
                    fa = (-ld["k"] * d[0], -ld["k"] * d[1])  # = 0
                else:
                    tension = ld["k"] * (l - ld["length"])
                    fa = (-tension * d[0] / l, -tension * d[1] / l)
            else:
                if l == 0:
                    raise SingularSystemError("damper of zero length: direction undefined")
                vP, vQ = st.vel(a, ld["P"]), st.vel(b, ld["Q"])
                ldot = dot(d, (vP[0] - vQ[0], vP[1] - vQ[1])) / l
                tension = ld["c"] * ldot
                fa = (-tension * d[0] / l, -tension * d[1] / l)
            force(a, ra, fa)
            force(b, rb, (-fa[0], -fa[1]))
    return Q


def gear_reaction(st, jt, lam, reactions):
    """The tooth force of a gear pair from its multiplier, and the reactions of the pins
    of its centres corrected from the multiplier's pure couples to the force at the
    pitch point (the module's docstring)."""
    Oa, Ob = st.pos(jt.a, jt.P), st.pos(jt.b, jt.Q)
    d = mpmath.sqrt((Ob[0] - Oa[0]) ** 2 + (Ob[1] - Oa[1]) ** 2)
    e = ((Ob[0] - Oa[0]) / d, (Ob[1] - Oa[1]) / d)
    t = perp(e)
    rho = d / (1 + jt.ratio)
    Ft = -lam / rho
    Fn = abs(Ft) / mpmath.cos(jt.alpha)
    Fr = -mpmath.sign(jt.ratio) * Fn * mpmath.sin(jt.alpha)
    F = (Ft * t[0] + Fr * e[0], Ft * t[1] + Fr * e[1])
    reactions[jt.name] = (F[0], F[1], Fn)
    # The carrier's force on gear a is smaller by F, on gear b larger by F.
    for centre, pin, on_gear in ((jt.refs[0], jt.pins[0], (-F[0], -F[1])), (jt.refs[1], jt.pins[1], F)):
        sign = 1 if pin.refs[0] == centre else -1  # the pin's reaction is the force on its first body
        R = reactions[pin.name]
        reactions[pin.name] = (R[0] + sign * on_gear[0], R[1] + sign * on_gear[1])

