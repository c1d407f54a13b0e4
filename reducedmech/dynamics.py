"""The symbolic derivation: influence coefficients, second partials, primary
accelerations, the partial reduced mechanisms and the exact coupled accelerations.

:func:`derive` returns a :class:`DerivedMechanism`, the one object that evaluation,
printing and code generation read.
"""

import time
from dataclasses import dataclass, field

import sympy as sp

from .errors import MobilityError, SpecError
from .kinematics import Chain, rot
from .model import Damper, Force, Gravity, Moment, Spring
from .program import Program, solve_blocks
from .reduced import reduce_partials, symmetric_solve

__all__ = ["DerivedMechanism", "derive"]


def _rate(sym):
    return sp.Symbol(f"d{sym.name}", real=True)


@dataclass
class DerivedMechanism:
    """The derived equations of a mechanism, as a straight-line :class:`Program`.

    Inputs are ``coords`` (all coordinates, drivers first), ``rates`` (the drivers'
    rates) and ``params`` (the spec's parameters, then the scales ``mu_q``). Every other
    attribute holds symbols (or expressions) defined by ``program``.
    """

    model: object
    chain: Chain
    program: Program
    coords: tuple
    rates: tuple
    params: tuple
    param_defaults: dict
    driver_names: tuple
    dependent_names: tuple
    body_names: tuple
    mu: tuple
    K: dict  # (dependent name, driver name) -> influence coefficient d(x_dep)/d(phi_q)
    H: dict  # (dependent name, q, r) -> second partial, q <= r
    Kb: dict  # (body, driver) -> d(theta_body)/d(phi_q)
    coord_rates: tuple
    omega: dict
    eps_omega: dict
    mu_body: dict  # (body, driver) -> mu_{j,q}
    M: sp.Matrix
    Q: list
    Qin: list
    partials: dict
    acc: list  # exact driver accelerations
    eps: dict  # every body's angular acceleration (exact)
    coord_acc: tuple  # all coordinates' accelerations (exact)
    mass_det: sp.Symbol
    singular: list  # squared singularity indicators of the Jacobian's blocks
    block_dets: list  # the blocks' determinants: a sign change marks a change of assembly branch
    blocks: list
    newton_step: tuple
    qdd: tuple  # inputs of the inverse dynamics: prescribed driver accelerations
    tau: list  # driving forces/moments (beyond the spec's loads) that the prescribed motion needs
    time: sp.Symbol
    kinetic: sp.Expr
    potential: sp.Expr
    power_nc: sp.Expr
    residual_norm: sp.Expr
    length_scale: sp.Expr
    derive_seconds: float = 0.0
    timings: dict = field(default_factory=dict)

    def outputs(self):
        """Named outputs, in a fixed order: name -> expression (symbol)."""
        out = {}
        for q, d in enumerate(self.driver_names):
            out[f"acc_{d}"] = self.acc[q]
        for b in self.body_names:
            out[f"omega_{b}"] = self.omega[b]
        for b in self.body_names:
            out[f"eps_{b}"] = self.eps[b]
        for q, d in enumerate(self.driver_names):
            for b in self.body_names:
                out[f"mu_{b}_{d}"] = self.mu_body[(b, d)]
            out[f"Jstar_{d}"] = self.partials["Jstar"][q]
            out[f"Mext_{d}"] = self.partials["Mext"][q]
            out[f"Min_{d}"] = self.partials["Min"][q]
            out[f"eps53_{d}"] = self.partials["eps53"][q]
        for (q, r), v in self.partials["Jmix"].items():
            out[f"Jmix_{q}_{r}"] = v
        for (q, r), v in self.partials["coupling"].items():
            out[f"coupling_{q}_{r}"] = v
        for (j, q), v in self.K.items():
            out[f"K_{j}_{q}"] = v
        for (j, q, r), v in self.H.items():
            out[f"H_{j}_{q}_{r}"] = v
        for k, v in enumerate(self.singular):
            out[f"sing{k}"] = v
        out["mass_det"] = self.mass_det
        rdet = [sym for sym, _ in self.program.assignments if sym.name == "acc_rdet"]
        if rdet:
            out["mass_rdet"] = rdet[0]
        return out


def derive(model):
    """Derive the partial reduced mechanisms of ``model`` symbolically.

    Implements method.md sections 1-6: ``K = -Phi_d^{-1} Phi_i`` (eq. 5-7) by a
    pivot-free block solve, the full second partials ``H`` with the mixed terms, the
    primary accelerations ``eps^omega`` from the velocity-product term, the point
    velocity coefficients, the generalized mass matrix and forces, then
    :func:`reduced.reduce_partials` and the exact coupled solve.
    """
    t0 = time.perf_counter()
    chain = Chain(model)
    P = Program()
    x = list(chain.coords)
    n, s = len(x), len(chain.drivers)
    drivers = [d.name for d in model.drivers]
    dep_names = list(chain.dependent_names)
    bodies = list(model.bodies)
    reserved = {p.name for p in model.parameters}
    mu = []
    for d in drivers:
        if f"mu_{d}" in reserved:
            raise MobilityError(f"parameter name mu_{d} is reserved for the scale of partial mechanism {d}",
                                source=model.source, where=f"parameters.mu_{d}")
        mu.append(sp.Symbol(f"mu_{d}", positive=True))
    params = tuple(model.parameters) + tuple(mu)
    defaults = {**model.defaults, **{m.name: 1.0 for m in mu}}
    qd = [_rate(c) for c in chain.drivers]

    # -- first order: K from Phi_d K = -Phi_i (eq. 5-7) -----------------------------
    m = len(chain.dependent)
    if m:
        blocks = chain.blocks
        solve, singular, block_dets = solve_blocks(P, chain.Phi_d, blocks, "Jd", dep_names)
    else:
        blocks, singular, solve, block_dets = [], [], None, []
    K = {}
    T = [[sp.Integer(1 if a == q else 0) for q in range(s)] for a in range(s)]
    Kcols = []
    for q in range(s):
        col = solve([-e for e in chain.Phi_i[:, q]], f"K_{drivers[q]}") if m else []
        Kcols.append(col)
        for i, j in enumerate(dep_names):
            K[(j, drivers[q])] = col[i]
    for i in range(m):
        T.append([Kcols[q][i] for q in range(s)])
    Tm = sp.Matrix(T)  # n x s: d(x)/d(phi_q)

    # -- velocities ---------------------------------------------------------------------
    xd = list(qd) + [P.assign(f"d{chain.dependent[i].name}", sum(Tm[s + i, q] * qd[q] for q in range(s)))
                     for i in range(m)]
    xdv = sp.Matrix(xd)
    theta_grad = {b: [sp.diff(chain.theta[b], c) for c in x] for b in bodies}
    Kb, mu_body, omega = {}, {}, {}
    for b in bodies:
        g = theta_grad[b]
        for q, d in enumerate(drivers):
            Kb[(b, d)] = P.assign(f"Kb_{b}_{d}", sum(g[a] * Tm[a, q] for a in range(n)))
            mu_body[(b, d)] = P.assign(f"mu_{b}_{d}", mu[q] * Kb[(b, d)])  # eq. (3), (24)
        omega[b] = P.assign(f"omega_{b}", sum(g[a] * xd[a] for a in range(n)))

    # -- second order: primary accelerations (method.md section 2) -------------------
    if m:
        Phi_x = chain.Phi.jacobian(x)
        gamma = (Phi_x * xdv).jacobian(x) * xdv
        acc0_dep = solve([-e for e in gamma], "acc0")
        H = {}
        for q in range(s):
            for r in range(q, s):
                rhs = -((Phi_x * Tm[:, q]).jacobian(x) * Tm[:, r])
                col = solve(list(rhs), f"H_{drivers[q]}_{drivers[r]}")
                for i, j in enumerate(dep_names):
                    H[(j, drivers[q], drivers[r])] = col[i]
    else:
        acc0_dep, H = [], {}
    acc0 = sp.Matrix([0] * s + list(acc0_dep))
    newton_step = solve([-e for e in chain.Phi], "newton") if m else []
    residual_norm = P.assign("resid2", sum((e**2 for e in chain.Phi), sp.Integer(0)))
    coords_all = [c for b in model.bodies.values() for pt in b.points.values() for c in pt]
    coords_all += [c for pt in model.ground.values() for c in pt]
    length_scale = P.assign("length_scale", sp.sqrt(sum((c**2 for c in coords_all), sp.Integer(0))))
    eps_omega = {b: P.assign(f"eps0_{b}", sum(theta_grad[b][a] * acc0[a] for a in range(n))) for b in bodies}

    # -- points: velocity coefficients and primary accelerations -----------------------
    points = {}

    def point(label, r):
        if label not in points:
            Jp = r.jacobian(x)
            dr = [[P.assign(f"dr_{label}_{d}_{ax}", (Jp[i, :] * Tm[:, q])[0]) for i, ax in enumerate("xy")]
                  for q, d in enumerate(drivers)]
            a0 = Jp * acc0 + (Jp * xdv).jacobian(x) * xdv
            a0 = [P.assign(f"a0_{label}_{ax}", a0[i]) for i, ax in enumerate("xy")]
            points[label] = (r, dr, a0)
        return points[label]

    # Loads may use t and the state: phi_/dphi_ of every body, s_/ds_ of every prismatic pair.
    state_subs = {}
    for b in bodies:
        state_subs[sp.Symbol(f"phi_{b}", real=True)] = chain.theta[b]
        state_subs[sp.Symbol(f"dphi_{b}", real=True)] = omega[b]
    for a, c in enumerate(x):
        state_subs.setdefault(c, c)
        state_subs[_rate(c)] = xd[a]

    def load_value(e):
        return sp.sympify(e).xreplace(state_subs)

    # -- generalized mass matrix, forces, primary inertial forces ---------------------
    Mm = sp.zeros(s, s)
    Q = [sp.Integer(0)] * s
    Qc = [sp.Integer(0)] * s  # the conservative part (gravity, springs): -dV/dphi_q
    V = sp.Integer(0)
    Qin = [sp.Integer(0)] * s
    gravity = [ld for ld in model.loads if isinstance(ld, Gravity)]
    for b, body in model.bodies.items():
        if body.massless:
            continue
        Jc = body.inertia if body.inertia is not None else sp.Integer(0)
        if body.mass is not None:
            _, dr, a0 = point(f"C_{b}", chain.world_local(b, body.com))
        for q in range(s):
            for r in range(q, s):
                term = Jc * Kb[(b, drivers[q])] * Kb[(b, drivers[r])]
                if body.mass is not None:
                    term += body.mass * (dr[q][0] * dr[r][0] + dr[q][1] * dr[r][1])
                Mm[q, r] += term
            qin = Jc * eps_omega[b] * Kb[(b, drivers[q])]
            if body.mass is not None:
                qin += body.mass * (a0[0] * dr[q][0] + a0[1] * dr[q][1])
                for g in gravity:
                    Q[q] += body.mass * (g.gx * dr[q][0] + g.gy * dr[q][1])
                    Qc[q] += body.mass * (g.gx * dr[q][0] + g.gy * dr[q][1])
            Qin[q] -= qin  # eq. (34), (46)
        if body.mass is not None:
            rc = chain.world_local(b, body.com)
            for g in gravity:
                V -= body.mass * (g.gx * rc[0] + g.gy * rc[1])
    for ld in model.loads:
        if isinstance(ld, Moment):
            for q, d in enumerate(drivers):
                react = Kb[(ld.reacts, d)] if ld.reacts in model.bodies else 0
                Q[q] += load_value(ld.value) * (Kb[(ld.on, d)] - react)
        elif isinstance(ld, Force):
            _, dr, _ = point(f"{ld.at.body}_{ld.at.point}", chain.world(ld.at))
            f = sp.Matrix([load_value(ld.fx), load_value(ld.fy)])
            if ld.frame == "body":
                f = rot(chain.theta[ld.at.body], f)
            for q in range(s):
                Q[q] += f[0] * dr[q][0] + f[1] * dr[q][1]
        elif isinstance(ld, (Spring, Damper)):
            ends = []
            for ref in (ld.a, ld.b):
                if ref.body == "ground":
                    ends.append((chain.world(ref), [[0, 0]] * s))
                else:
                    r, dr, _ = point(f"{ref.body}_{ref.point}", chain.world(ref))
                    ends.append((r, dr))
            delta = ends[0][0] - ends[1][0]
            tag = f"{ld.a.body}_{ld.a.point}_{ld.b.body}_{ld.b.point}"
            length = P.assign(f"len_{tag}", sp.sqrt(delta[0] ** 2 + delta[1] ** 2))
            dl = [P.assign(f"dlen_{tag}_{d}", sum(delta[i] * (ends[0][1][q][i] - ends[1][1][q][i]) for i in range(2)) / length)
                  for q, d in enumerate(drivers)]
            if isinstance(ld, Spring):
                tension = P.assign(f"tension_{tag}", ld.k * (length - ld.length))
                V += ld.k * (length - ld.length) ** 2 / 2
            else:
                tension = P.assign(f"damping_{tag}", ld.c * sum(dl[q] * qd[q] for q in range(s)))
            for q in range(s):
                Q[q] -= tension * dl[q]
                if isinstance(ld, Spring):
                    Qc[q] -= tension * dl[q]
    for q in range(s):
        for r in range(q, s):
            Mm[q, r] = P.assign(f"M_{drivers[q]}_{drivers[r]}", Mm[q, r])
            Mm[r, q] = Mm[q, r]
    Q = [P.assign(f"Q_{d}", Q[q]) for q, d in enumerate(drivers)]
    kinetic = P.assign("kinetic", sum(Mm[q, r] * qd[q] * qd[r] for q in range(s) for r in range(s)) / 2)
    potential = P.assign("potential", V)
    power_nc = P.assign("power_nc", sum((Q[q] - Qc[q]) * qd[q] for q in range(s)))
    Qin = [P.assign(f"Qin_{d}", Qin[q]) for q, d in enumerate(drivers)]

    # -- inverse dynamics: the driving forces a prescribed motion needs --------------
    qdd_in = [sp.Symbol(f"qdd_{d}", real=True) for d in drivers]
    tau = [P.assign(f"tau_{d}", sum(Mm[q, r] * qdd_in[r] for r in range(s)) - Q[q] - Qin[q])
           for q, d in enumerate(drivers)]

    # -- partial reduced mechanisms and the exact coupled accelerations ---------------
    partials = reduce_partials(P, drivers, mu, Mm, Q, Qin)
    acc, mass_det = symmetric_solve(P, Mm, [Q[q] + Qin[q] for q in range(s)], [f"dd{c.name}" for c in chain.drivers])
    coord_acc = tuple(acc) + tuple(
        P.assign(f"dd{chain.dependent[i].name}", acc0[s + i] + sum(Tm[s + i, q] * acc[q] for q in range(s)))
        for i in range(m))
    eps = {b: P.assign(f"eps_{b}", sum(theta_grad[b][a] * coord_acc[a] for a in range(n))) for b in bodies}
    dm = DerivedMechanism(
        model=model, chain=chain, program=P, coords=tuple(x), rates=tuple(qd), params=params,
        param_defaults=defaults, driver_names=tuple(drivers), dependent_names=tuple(dep_names),
        body_names=tuple(bodies), mu=tuple(mu), K=K, H=H, Kb=Kb, coord_rates=tuple(xd), omega=omega,
        eps_omega=eps_omega, mu_body=mu_body, M=Mm, Q=Q, Qin=Qin, partials=partials, acc=acc, eps=eps,
        coord_acc=coord_acc, mass_det=mass_det, singular=singular, block_dets=block_dets, blocks=blocks,
        newton_step=tuple(newton_step), qdd=tuple(qdd_in), tau=tau, time=sp.Symbol("t", real=True), kinetic=kinetic, potential=potential, power_nc=power_nc, residual_norm=residual_norm, length_scale=length_scale,
    )
    clash = sorted({sym.name for sym, _ in P.assignments} & {p.name for p in model.parameters})
    if clash:
        raise SpecError(f"parameter {clash[0]!r} has the name of a derived quantity", source=model.source,
                        where=f"parameters.{clash[0]}", hint="rename the parameter")
    dm.derive_seconds = time.perf_counter() - t0
    return dm
