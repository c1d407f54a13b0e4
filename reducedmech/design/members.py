"""Member contributions: each member's share of every partial reduced mechanism's
``J*_q`` (``m_j |dr_Cj/dphi_q|^2 + J_Cj K_jq^2``), of ``M*_ext,q`` and of
``M*_in,omega,q`` over a cycle. The member terms (:class:`MemberTerms`) are also what
:mod:`~reducedmech.design.prune` predicts its errors from."""

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .. import io
from ..kinematics import rot
from ..loads import BodyMoment, ProbeKinematics, lower
from ..model import GROUND
from .common import numpy_module
from .cycle import cycle

__all__ = ["MemberTerms", "MembersResult", "members"]


class MemberTerms:
    """Every member's terms of the generalized mass matrix, the primary inertial forces
    and the external forces, over a batch of states.

    The point kinematics come from the chain's SymPy expressions (lambdified for NumPy):
    the velocity coefficient of a point ``dr_P/dphi_q = (dr_P/dx) T[:, q]`` and its
    primary acceleration ``a0_P = (dr_P/dx) x''_0 + (d2r_P/dx2)[x', x']``, with ``T`` and
    ``x''_0`` from the generated module's influence coefficients ``K`` and second partials
    ``H``. Per member ``j`` and drivers ``q, r``:

    ``M_j[q, r] = m_j dr_Cj/dphi_q . dr_Cj/dphi_r + J_Cj K_jq K_jr``,
    ``Qin_j[q] = -(m_j a0_Cj . dr_Cj/dphi_q + J_Cj eps0_j K_jq)``, ``Qg_j[q] = m_j g . dr_Cj/dphi_q``
    and ``Qext_j[q]`` the generalized force of the loads' primitives acting on the member
    (:mod:`reducedmech.loads`: a moment on it or its reaction, a force at one of its
    points: a spring's or damper's pull on its end, its weight), ``Qg_j`` the part of its
    weight. Summed over the members they give ``M``, ``Q_in`` and ``Q``.
    """

    def __init__(self, mech):
        self.mech = mech
        model, chain = mech.model, mech.chain
        self.model, self.chain = model, chain
        self.coords = tuple(chain.coords)
        self.n, self.s = len(self.coords), len(model.drivers)
        self.bodies = tuple(model.bodies)
        self.params = tuple(model.parameters)
        self.rates = tuple(sp.Symbol(f"d{c.name}", real=True) for c in self.coords)
        self.tsym = sp.Symbol("t", real=True)
        self.theta_grad = {b: np.array([float(sp.diff(chain.theta[b], c)) for c in self.coords]) for b in self.bodies}
        self._points = {}
        # Mass properties as functions of the parameters.
        masses = [model.bodies[b].mass if model.bodies[b].mass is not None else 0 for b in self.bodies]
        inertias = [model.bodies[b].inertia if model.bodies[b].inertia is not None else 0 for b in self.bodies]
        self._mass_fn = sp.lambdify((self.params,), [sp.sympify(e) for e in masses + inertias], dummify=True,
                                    modules="math")
        # The loads' primitives, their values as functions of the state: the spec's state
        # symbols (as dynamics.derive reads them) and the probed points' positions and
        # velocities, which terms() fills; forces in the world frame.
        subs = {}
        for b in self.bodies:
            subs[sp.Symbol(f"phi_{b}", real=True)] = chain.theta[b]
            subs[sp.Symbol(f"dphi_{b}", real=True)] = sum(float(g) * r for g, r in zip(self.theta_grad[b], self.rates))
        for c, r in zip(self.coords, self.rates):
            subs.setdefault(c, c)
            subs[sp.Symbol(f"d{c.name}", real=True)] = r
        self._probe = ProbeKinematics(self.bodies)
        self.primitives = lower(model, self._probe).primitives
        exprs = []
        for prim in self.primitives:
            if isinstance(prim, BodyMoment):
                exprs.append(prim.value)
            else:
                f = sp.Matrix([prim.fx, prim.fy])
                if prim.frame == "body" and prim.point.body != GROUND:
                    f = rot(chain.theta[prim.point.body], f)
                exprs += list(f)
        exprs = [sp.sympify(e).xreplace(subs) for e in exprs]
        args = (self.coords, self.rates, self.params, self.tsym, self._probe.symbols())
        self._load_fn = sp.lambdify(args, exprs, dummify=True, modules="numpy")

    def mass_properties(self, pvals):
        """``{body: (m, J_C)}`` at the parameter values [kg, kg m^2]."""
        vals = self._mass_fn(tuple(pvals[:len(self.params)]))
        nb = len(self.bodies)
        return {b: (float(vals[k]), float(vals[nb + k])) for k, b in enumerate(self.bodies)}

    def _point_fn(self, body, local):
        key = (body, tuple(local))
        if key not in self._points:
            r = self.chain.world_local(body, local)
            Jp = r.jacobian(self.coords)
            hess = [sp.diff(Jp[i, a], c) for i in range(2) for a in range(self.n) for c in self.coords]
            exprs = list(r) + list(Jp) + hess
            self._points[key] = sp.lambdify((self.coords, self.params), exprs, dummify=True, modules="numpy", cse=True)
        return self._points[key]

    def point(self, body, local, X, pv):
        """Position (N, 2), Jacobian (N, 2, n) and Hessian (N, 2, n, n) of a body point."""
        N = X.shape[0]
        if body == GROUND:
            z = np.zeros
            return (np.broadcast_to(np.array([float(sp.sympify(v).subs(dict(zip(self.params, pv)))) for v in local]),
                                    (N, 2)), z((N, 2, self.n)), z((N, 2, self.n, self.n)))
        vals = self._point_fn(body, local)(tuple(X.T), tuple(pv[:len(self.params)]))
        arr = np.stack([np.broadcast_to(np.asarray(v, float), (N,)) for v in vals], axis=1)
        n = self.n
        return arr[:, :2], arr[:, 2:2 + 2 * n].reshape(N, 2, n), arr[:, 2 + 2 * n:].reshape(N, 2, n, n)

    def terms(self, X, QD, pvec, t=0.0):
        """Per member, over the states ``X`` (N, n) with driver rates ``QD`` (N, s):
        ``{body: dict(M=(N, s, s), MJ=(N, s, s), Qin=(N, s), QinJ=(N, s), Qg=(N, s), Qext=(N, s))}``
        (``MJ``, ``QinJ``: the parts of the rotational inertia ``J_C``), unscaled (``mu = 1``)."""
        mod = numpy_module(self.mech)
        X = np.asarray(X, float)
        N, n, s = X.shape[0], self.n, self.s
        QD = np.broadcast_to(np.asarray(QD, float), (N, s))
        pv = np.asarray(pvec, float)
        K, st1 = mod.influence(X, pv) if n > s else (np.zeros((N, 0, s)), 0)
        H, st2 = mod.second_partials(X, pv) if n > s else (np.zeros((N, 0, s, s)), 0)
        K = np.asarray(K, float).reshape(N, n - s, s)
        H = np.asarray(H, float).reshape(N, n - s, s, s)
        T = np.zeros((N, n, s))
        T[:, :s, :] = np.eye(s)
        T[:, s:, :] = K
        XD = np.einsum("nas,ns->na", T, QD)
        XDD0 = np.zeros((N, n))
        XDD0[:, s:] = np.einsum("njab,na,nb->nj", H, QD, QD)
        tt = np.broadcast_to(np.asarray(t, float), (N,))
        Kb = {b: np.einsum("a,nas->ns", self.theta_grad[b], T) for b in self.bodies}
        eps0 = {b: XDD0 @ self.theta_grad[b] for b in self.bodies}
        props = self.mass_properties(pv)
        z1, z2 = np.zeros((N, s)), np.zeros((N, s, s))
        out = {b: {"M": z2.copy(), "MJ": z2.copy(), "Qin": z1.copy(), "QinJ": z1.copy(), "Qg": z1.copy(),
                   "Qext": z1.copy()} for b in self.bodies}
        cache = {}

        def kin(body, local):
            key = (body, tuple(map(str, local)))
            if key not in cache:
                r, Jp, Hp = self.point(body, local, X, pv)
                dr = np.einsum("nia,nas->nis", Jp, T)
                v = np.einsum("nia,na->ni", Jp, XD)
                a0 = np.einsum("nia,na->ni", Jp, XDD0) + np.einsum("niab,na,nb->ni", Hp, XD, XD)
                cache[key] = (r, dr, v, a0)
            return cache[key]

        for b, body in self.model.bodies.items():
            m, J = props[b]
            o = out[b]
            o["MJ"] = J * np.einsum("nq,nr->nqr", Kb[b], Kb[b])
            o["QinJ"] = -J * eps0[b][:, None] * Kb[b]
            o["M"] = o["MJ"].copy()
            o["Qin"] = o["QinJ"].copy()
            if body.mass is not None:
                _, dr, _, a0 = kin(b, body.com)
                o["M"] += m * np.einsum("niq,nir->nqr", dr, dr)
                o["Qin"] -= m * np.einsum("ni,niq->nq", a0, dr)
        probed = []
        for pt, _, _ in self._probe.points.values():
            r, _, v, _ = kin(pt.body, pt.local)
            probed += [r[:, 0], r[:, 1], v[:, 0], v[:, 1]]
        vals = self._load_fn(tuple(X.T), tuple(XD.T), tuple(pv[:len(self.params)]), tt, probed)
        vals = iter([np.broadcast_to(np.asarray(v, float), (N,)) for v in vals])
        for prim in self.primitives:
            if isinstance(prim, BodyMoment):
                M = next(vals)
                for b, sign in ((prim.on, 1.0), (prim.reacts, -1.0)):
                    if b in out:
                        out[b]["Qext"] += sign * M[:, None] * Kb[b]
                continue
            fx, fy = next(vals), next(vals)
            b = prim.point.body
            if b not in out:
                continue  # a force on the ground does no work
            _, dr, _, _ = kin(b, prim.point.local)
            gen = fx[:, None] * dr[:, 0, :] + fy[:, None] * dr[:, 1, :]
            out[b]["Qext"] += gen
            if prim.weight:
                out[b]["Qg"] += gen
        return out


@dataclass
class MembersResult:
    """Member contributions over a cycle (SI units; ``mu_q`` applied).

    ``values`` (N,) the swept driver; for each member ``b`` and partial mechanism (driver)
    ``q``: ``Jstar[b][:, q]`` its share of ``J*_q``, ``Mext[b][:, q]`` of ``M*_ext,q`` (the
    loads acting on it, its weight included; ``gravity[b]`` the weight alone), ``Min[b][:, q]``
    of ``M*_in,omega,q``; ``total`` the sums (``Jstar``, ``Mext``, ``Min``), which equal
    the generated module's values (``check``: their largest relative difference).
    """

    name: str
    driver: str
    driver_names: tuple
    bodies: tuple
    values: np.ndarray
    omega: float
    Jstar: dict
    Mext: dict
    Min: dict
    gravity: dict
    total: dict
    check: float
    unit: str = "rad"

    def shares(self, q=None):
        """Per member: mean ``J*`` share and its fraction, and for the reduced moments the
        mean of their magnitude and its fraction of the sum over the members."""
        qi = self.driver_names.index(q) if q is not None else self.driver_names.index(self.driver)
        rows = []
        tot = {k: sum(np.mean(np.abs(getattr(self, k)[b][:, qi])) for b in self.bodies)
               for k in ("Jstar", "Mext", "Min")}
        for b in self.bodies:
            row = {"member": b}
            for k in ("Jstar", "Mext", "Min"):
                v = getattr(self, k)[b][:, qi]
                row[f"{k}_mean_abs"] = float(np.mean(np.abs(v)))
                row[f"{k}_max_abs"] = float(np.max(np.abs(v)))
                row[f"{k}_share"] = float(np.mean(np.abs(v)) / tot[k]) if tot[k] > 0 else 0.0
            rows.append(row)
        return rows

    def table(self, q=None):
        q = q or self.driver
        lines = [f"{self.name}: member contributions to partial mechanism {q} over the cycle of {self.driver} "
                 f"({len(self.values)} poses, speed {self.omega:g})",
                 f"  {'member':<12} {'J* mean':>12} {'share':>7} {'J* max':>12} {'|M*ext| mean':>13} {'share':>7} "
                 f"{'|M*in| mean':>13} {'share':>7}"]
        for r in self.shares(q):
            lines.append(f"  {r['member']:<12} {r['Jstar_mean_abs']:12.5g} {100 * r['Jstar_share']:6.2f}% "
                         f"{r['Jstar_max_abs']:12.5g} {r['Mext_mean_abs']:13.5g} {100 * r['Mext_share']:6.2f}% "
                         f"{r['Min_mean_abs']:13.5g} {100 * r['Min_share']:6.2f}%")
        qi = self.driver_names.index(q)
        lines.append(f"  {'total':<12} {np.mean(self.total['Jstar'][:, qi]):12.5g} {'':7} "
                     f"{np.max(self.total['Jstar'][:, qi]):12.5g} {np.mean(np.abs(self.total['Mext'][:, qi])):13.5g} "
                     f"{'':7} {np.mean(np.abs(self.total['Min'][:, qi])):13.5g}")
        lines.append(f"  (sum of the members = the generated module's J*, M*ext, M*in to {self.check:.1e}; shares of "
                     "the moments: of the mean magnitudes)")
        return "\n".join(lines)

    def columns(self):
        cols = {self.driver: self.values}
        for qi, q in enumerate(self.driver_names):
            for k in ("Jstar", "Mext", "Min"):
                for b in self.bodies:
                    cols[f"{k}_{q}_{b}"] = getattr(self, k)[b][:, qi]
                cols[f"{k}_{q}_total"] = self.total[k][:, qi]
        return cols

    def to_csv(self, path):
        io.write_csv(path, self.columns())


def members(mech, driver=None, points=360, *, rate=None, params=None, instant=None, hold=None, cyc=None):
    """Each member's share of every partial mechanism's ``J*_q``, ``M*_ext,q`` and
    ``M*_in,omega,q`` over the cycle of ``driver`` (see :func:`~reducedmech.design.cycle.cycle`;
    pass ``cyc`` to reuse one). Returns a :class:`MembersResult`."""
    model = mech.model
    cyc = cyc or cycle(mech, driver, points, rate=rate, params=params, instant=instant, hold=hold)
    sw = cyc.sweep
    s = len(model.drivers)
    N = len(sw.values)
    qd = np.zeros((N, s))
    qd[:, sw.index] = cyc.omega
    p = np.array(sw.params)
    mu = p[len(model.parameters):]
    terms = MemberTerms(mech).terms(sw.coords, qd, p)
    bodies = tuple(model.bodies)
    J = {b: np.einsum("nqq->nq", terms[b]["M"]) * mu ** 2 for b in bodies}
    Me = {b: terms[b]["Qext"] * mu for b in bodies}
    Mi = {b: terms[b]["Qin"] * mu for b in bodies}
    G = {b: terms[b]["Qg"] * mu for b in bodies}
    total = {"Jstar": sum(J.values()), "Mext": sum(Me.values()), "Min": sum(Mi.values())}
    ref = {"Jstar": cyc.Jstar, "Mext": cyc.Mext, "Min": cyc.Min}
    check = max(float(np.max(np.abs(total[k] - ref[k])) / max(np.max(np.abs(ref[k])), 1e-300)) for k in ref)
    return MembersResult(model.name, sw.driver, tuple(d.name for d in model.drivers), bodies, sw.values, cyc.omega,
                         J, Me, Mi, G, total, check, cyc.unit)
