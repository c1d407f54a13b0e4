"""The symbolic derivation: influence coefficients, second partials, primary
accelerations, the partial reduced mechanisms and the exact coupled accelerations.

:func:`derive` returns a :class:`DerivedMechanism`, the one object that evaluation,
printing and code generation read.
"""

import time
from dataclasses import dataclass, field

import sympy as sp

from .kinematics import Chain, rot
from .loads import BodyMoment, lower
from .program import Program, solve_blocks
from .progress import staged, step
from .quantities import Kind, Quantity
from .reduced import reduce_partials, symmetric_solve
from .sparse import gradient, jacobian_rows, matvec

__all__ = ["DerivedMechanism", "derive"]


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
        """Every reported quantity, in a fixed order: :class:`Quantity` -> expression."""
        out = {}
        drv = self.driver_names
        for q, d in enumerate(drv):
            out[Quantity(Kind.ACC, driver=d, coordinate=d, label=self.coords[q].name)] = self.acc[q]
        for b in self.body_names:
            out[Quantity(Kind.OMEGA, body=b)] = self.omega[b]
        for b in self.body_names:
            out[Quantity(Kind.EPS, body=b)] = self.eps[b]
        for q, d in enumerate(drv):
            for b in self.body_names:
                out[Quantity(Kind.REDUCTION_FACTOR, body=b, driver=d)] = self.mu_body[(b, d)]
            out[Quantity(Kind.JSTAR, driver=d)] = self.partials["Jstar"][q]
            out[Quantity(Kind.MEXT, driver=d)] = self.partials["Mext"][q]
            out[Quantity(Kind.MIN, driver=d)] = self.partials["Min"][q]
            out[Quantity(Kind.EPS53, driver=d)] = self.partials["eps53"][q]
        for (q, r), v in self.partials["Jmix"].items():
            out[Quantity(Kind.JMIX, driver=q, other=r)] = v
        for (q, r), v in self.partials["coupling"].items():
            out[Quantity(Kind.COUPLING, driver=q, other=r)] = v
        for (j, q), v in self.K.items():
            out[Quantity(Kind.INFLUENCE, driver=q, coordinate=j)] = v
        for (j, q, r), v in self.H.items():
            out[Quantity(Kind.SECOND_PARTIAL, driver=q, other=r, coordinate=j)] = v
        for k, v in enumerate(self.singular):
            out[Quantity(Kind.BLOCK_INDICATOR, part=str(k))] = v
        out[Quantity(Kind.MASS_DET)] = self.mass_det
        rdet = Quantity(Kind.MASS_RDET)
        if rdet in self.program:
            out[rdet] = self.program.value(rdet)
        return out


class _DerivationKinematics:
    """The derivation's :class:`~reducedmech.loads.Kinematics`: expressions of the
    coordinates ``x`` and the driver rates. A point's velocity is ``sum_q dr/dphi_q qd_q``
    from its velocity coefficients (assigned once per point, as for the centres of mass);
    named terms become typed intermediates of the program."""

    def __init__(self, program, model, chain, point, qd, omega, state_subs):
        self.program, self.model, self.chain = program, model, chain
        self._point, self._qd, self._omega, self._subs = point, qd, omega, state_subs
        self._count = 0

    def _moving(self, pt):
        return pt.body in self.model.bodies

    def position(self, pt):
        if not self._moving(pt):
            return pt.local
        r, _, _ = self._point(pt.body, pt.local, pt.label)
        return (r[0], r[1])

    def velocity(self, pt):
        if not self._moving(pt):
            return (sp.Integer(0), sp.Integer(0))
        _, dr, _ = self._point(pt.body, pt.local, pt.label)
        return tuple(sum(dr[q][i] * self._qd[q] for q in range(len(self._qd))) for i in range(2))

    def angle(self, body):
        return self.chain.theta[body] if body in self.model.bodies else sp.Integer(0)

    def rate(self, body):
        return self._omega[body] if body in self.model.bodies else sp.Integer(0)

    def state(self, expr):
        return sp.sympify(expr).xreplace(self._subs)

    def named(self, kind, label, expr, key=None):
        P = self.program
        if key is not None:
            quantity = Quantity(kind, label=label, point=key)
            if quantity in P:
                return P.value(quantity)
        else:
            quantity = Quantity(kind, label=label, part=str(self._count))
            self._count += 1
        return P.assign(quantity, expr)


@staged("deriving", 7)
def derive(model, *, reduce=True):
    """Derive the partial reduced mechanisms of ``model`` symbolically.

    With ``reduce=False`` it stops at the mass matrix, the generalized forces and the
    energy (no partial reduced mechanisms, no solve): what the augmented route needs of
    the spanning tree.

    Implements docs/method.md sections 1-6: ``K = -Phi_d^{-1} Phi_i`` (eq. 5-7) by a
    pivot-free block solve, the full second partials ``H`` with the mixed terms, the
    primary accelerations ``eps^omega`` from the velocity-product term, the point
    velocity coefficients, the generalized mass matrix, the generalized forces of the
    loads lowered to primitives (:mod:`reducedmech.loads`), then
    :func:`reduced.reduce_partials` and the exact coupled solve. Every intermediate is a
    typed :class:`~reducedmech.quantities.Quantity` of the program.

    ``progress=True`` (a keyword of :func:`~reducedmech.progress.staged`): a bar over the
    phases on a terminal (also when an enclosing :func:`~reducedmech.progress.asked` asks).
    """
    t0 = time.perf_counter()
    step("loop closure")
    chain = Chain(model)
    x = list(chain.coords)
    tsym = sp.Symbol("t", real=True)
    P = Program(inputs=x + list(model.parameters) + [tsym])
    n, s = len(x), len(chain.drivers)
    drivers = [d.name for d in model.drivers]
    dep_names = list(chain.dependent_names)
    bodies = list(model.bodies)

    def input_symbol(request, **assumptions):
        sym = sp.Symbol(P.names.allocate(request), **assumptions)
        return sym

    mu = [input_symbol(f"mu_{d}", positive=True) for d in drivers]
    params = tuple(model.parameters) + tuple(mu)
    defaults = {**model.defaults, **{m.name: 1.0 for m in mu}}
    qd = [input_symbol(f"d{c.name}", real=True) for c in chain.drivers]
    qdd_in = [input_symbol(f"qdd_{d}", real=True) for d in drivers]

    # -- first order: K from Phi_d K = -Phi_i (eq. 5-7) -----------------------------
    step("influence coefficients")
    m = len(chain.dependent)
    if m:
        blocks = chain.blocks
        solve, singular, block_dets = solve_blocks(P, chain.Phi_d, blocks, dep_names, full=chain.Phi_x)
    else:
        blocks, singular, solve, block_dets = [], [], None, []
    K = {}
    # T = d(x)/d(phi_q), n x s, as one dict of nonzero entries per coordinate (row)
    T = [{a: sp.Integer(1)} for a in range(s)]
    Kcols = []
    for q in range(s):
        col = solve([-e for e in chain.Phi_i[:, q]],
                    lambda c, d=drivers[q]: Quantity(Kind.INFLUENCE, driver=d, coordinate=c)) if m else []
        Kcols.append(col)
        for i, j in enumerate(dep_names):
            K[(j, drivers[q])] = col[i]
    for i in range(m):
        T.append({q: Kcols[q][i] for q in range(s) if Kcols[q][i] != 0})
    Tcol = [[T[a].get(q, 0) for a in range(n)] for q in range(s)] if m else []

    # -- velocities ---------------------------------------------------------------------
    step("velocities")
    xd = list(qd) + [P.assign(Quantity(Kind.COORD_RATE, coordinate=dep_names[i], label=chain.dependent[i].name),
                              sum(v * qd[q] for q, v in T[s + i].items()))
                     for i in range(m)]
    index = {c: a for a, c in enumerate(x)}
    theta_grad = {b: gradient(chain.theta[b], x, index) for b in bodies}
    Kb, mu_body, omega = {}, {}, {}
    for b in bodies:
        g = theta_grad[b]
        kb = _times_T(g, T, s)
        for q, d in enumerate(drivers):
            Kb[(b, d)] = _nonzero(P, kb.get(q, 0), Kind.BODY_INFLUENCE, body=b, driver=d)
            # eq. (3), (24)
            mu_body[(b, d)] = _nonzero(P, mu[q] * Kb[(b, d)], Kind.REDUCTION_FACTOR, body=b, driver=d)
        omega[b] = P.assign(Quantity(Kind.OMEGA, body=b), sum(v * xd[a] for a, v in g.items()))

    # -- second order: primary accelerations (docs/method.md section 2) ---------------
    step("second partials")
    if m:
        gamma = chain.velocity_product(xd)
        acc0_dep = solve([-e for e in gamma], lambda c: Quantity(Kind.PRIMARY_COORD_ACC, coordinate=c))
        H = {}
        for q in range(s):
            for r in range(q, s):
                rhs = [-e for e in matvec(jacobian_rows(matvec(chain.Phi_x_rows, Tcol[q]), x), Tcol[r])]
                col = solve(rhs, lambda c, d=drivers[q], e=drivers[r]: Quantity(Kind.SECOND_PARTIAL, driver=d,
                                                                                 other=e, coordinate=c))
                for i, j in enumerate(dep_names):
                    H[(j, drivers[q], drivers[r])] = col[i]
    else:
        acc0_dep, H = [], {}
    acc0 = [sp.Integer(0)] * s + list(acc0_dep)
    newton_step = solve([-e for e in chain.Phi], lambda c: Quantity(Kind.NEWTON_STEP, coordinate=c)) if m else []
    residual_norm = P.assign(Quantity(Kind.RESIDUAL_NORM), sp.Add(*[e**2 for e in chain.Phi]), force=True)
    coords_all = [c for b in model.bodies.values() for pt in b.points.values() for c in pt]
    coords_all += [c for pt in model.ground.values() for c in pt]
    # The largest point coordinate, as the position analysis measures lengths (tolerances).
    length_scale = P.assign(Quantity(Kind.LENGTH_SCALE), _largest([sp.Abs(c) for c in coords_all if c != 0] or [1]),
                            force=True)
    eps_omega = {b: P.assign(Quantity(Kind.PRIMARY_EPS, body=b), sum(v * acc0[a] for a, v in theta_grad[b].items()))
                 for b in bodies}

    # -- points: velocity coefficients and primary accelerations -----------------------
    # Keyed by body and local coordinates: two labels never share kinematics.
    points = {}

    def point(body, local, label):
        key = (body, *(sp.sympify(c) for c in local))
        if key not in points:
            r = chain.world_local(body, local)
            Jp = jacobian_rows(r, x)
            JT = [_times_T(Jp[i], T, s) for i in range(2)]
            dr = [[_nonzero(P, JT[i].get(q, 0), Kind.POINT_VELOCITY_COEFF, point=key, label=label, driver=d, part=ax)
                   for i, ax in enumerate("xy")]
                  for q, d in enumerate(drivers)]
            a0 = [u + w for u, w in zip(matvec(Jp, acc0), matvec(jacobian_rows(matvec(Jp, xd), x), xd))]
            a0 = [P.assign(Quantity(Kind.POINT_PRIMARY_ACC, point=key, label=label, part=ax), a0[i])
                  for i, ax in enumerate("xy")]
            points[key] = (r, dr, a0)
        return points[key]

    # Loads may use t and the state: phi_/dphi_ of every body, s_/ds_ of every prismatic pair
    # (the spec's symbols, by the spec's names).
    state_subs = {}
    for b in bodies:
        state_subs[sp.Symbol(f"phi_{b}", real=True)] = chain.theta[b]
        state_subs[sp.Symbol(f"dphi_{b}", real=True)] = omega[b]
    for a, c in enumerate(x):
        state_subs.setdefault(c, c)
        state_subs[sp.Symbol(f"d{c.name}", real=True)] = xd[a]

    # -- generalized mass matrix, primary inertial forces -------------------------------
    step("mass matrix")
    # Summed over the drivers each body moves with (its terms vanish for the others).
    # Terms collected per entry and added once: a running sum re-sorts all its terms at every step.
    mass = {}  # (q, r) -> the terms of M_qr, q <= r
    Qin = [[] for _ in range(s)]
    for b, body in model.bodies.items():
        if body.massless:
            continue
        Jc = body.inertia if body.inertia is not None else sp.Integer(0)
        moves = [Kb[(b, d)] != 0 for d in drivers]
        if body.mass is not None:
            _, dr, a0 = point(b, body.com, f"C_{b}")
            moves = [mv or dr[q][0] != 0 or dr[q][1] != 0 for q, mv in enumerate(moves)]
        support = [q for q in range(s) if moves[q]]
        for i, q in enumerate(support):
            for r in support[i:]:
                term = Jc * Kb[(b, drivers[q])] * Kb[(b, drivers[r])]
                if body.mass is not None:
                    term += body.mass * (dr[q][0] * dr[r][0] + dr[q][1] * dr[r][1])
                mass.setdefault((q, r), []).append(term)
            qin = Jc * eps_omega[b] * Kb[(b, drivers[q])]
            if body.mass is not None:
                qin += body.mass * (a0[0] * dr[q][0] + a0[1] * dr[q][1])
            Qin[q].append(-qin)  # eq. (34), (46)

    # -- generalized forces of the loads' primitives (eq. 32-33) -----------------------
    step("loads")
    def body_kb(body, d):
        return Kb[(body, d)] if body in model.bodies else 0

    kin = _DerivationKinematics(P, model, chain, point, qd, omega, state_subs)
    lowering = lower(model, kin)
    Q = [[] for _ in range(s)]
    Qc = [[] for _ in range(s)]  # the conservative primitives' part: -dV/dphi_q
    for prim in lowering.primitives:
        if isinstance(prim, BodyMoment):
            gen = {q: prim.value * (body_kb(prim.on, d) - body_kb(prim.reacts, d)) for q, d in enumerate(drivers)
                   if body_kb(prim.on, d) != 0 or body_kb(prim.reacts, d) != 0}
        else:
            if prim.point.body not in model.bodies:
                continue  # a force on the ground does no work
            _, dr, _ = point(prim.point.body, prim.point.local, prim.point.label)
            f = sp.Matrix([prim.fx, prim.fy])
            if prim.frame == "body":
                f = rot(chain.theta[prim.point.body], f)
            gen = {q: f[0] * dr[q][0] + f[1] * dr[q][1] for q in range(s) if dr[q][0] != 0 or dr[q][1] != 0}
        for q, g in gen.items():
            Q[q].append(g)
            if prim.conservative:
                Qc[q].append(g)
    Q, Qc, Qin = ([sp.Add(*terms) for terms in sums] for sums in (Q, Qc, Qin))
    V = lowering.potential
    Mm = {}  # the nonzero entries, both triangles
    for q, r in sorted(mass):
        v = _nonzero(P, sp.Add(*mass[(q, r)]), Kind.MASS, driver=drivers[q], other=drivers[r])
        if v != 0:
            Mm[(q, r)] = Mm[(r, q)] = v
    Q = [P.assign(Quantity(Kind.FORCE, driver=d), Q[q]) for q, d in enumerate(drivers)]
    kinetic = P.assign(Quantity(Kind.KINETIC), sum(Mm[(q, r)] * qd[q] * qd[r] for q, r in sorted(Mm)) / 2)
    potential = P.assign(Quantity(Kind.POTENTIAL), V)
    power_nc = P.assign(Quantity(Kind.POWER_NC), sum((Q[q] - Qc[q]) * qd[q] for q in range(s)))
    Qin = [P.assign(Quantity(Kind.INERTIAL_FORCE, driver=d), Qin[q]) for q, d in enumerate(drivers)]

    Mm = sp.Matrix(sp.SparseMatrix(s, s, Mm))
    if reduce:
        # -- inverse dynamics: the driving forces a prescribed motion needs ----------
        tau = [P.assign(Quantity(Kind.DRIVING_FORCE, driver=d),
                        sum(Mm[q, r] * qdd_in[r] for r in range(s)) - Q[q] - Qin[q]) for q, d in enumerate(drivers)]

        # -- partial reduced mechanisms and the exact coupled accelerations -----------
        step("partial reduced mechanisms")
        partials = reduce_partials(P, drivers, mu, Mm, Q, Qin)
        acc, mass_det = symmetric_solve(P, Mm, [Q[q] + Qin[q] for q in range(s)], drivers, chain.drivers)
        coord_acc = tuple(acc) + tuple(
            P.assign(Quantity(Kind.COORD_ACC, coordinate=dep_names[i], label=chain.dependent[i].name),
                     acc0[s + i] + sum(v * acc[q] for q, v in T[s + i].items()))
            for i in range(m))
        eps = {b: P.assign(Quantity(Kind.EPS, body=b), sum(v * coord_acc[a] for a, v in theta_grad[b].items()))
               for b in bodies}
    else:  # the mass matrix and the forces only (the augmented route's tree, reducedmech.partition)
        tau, partials, acc, mass_det, coord_acc, eps = [], {}, [], sp.Integer(1), (), {}
    dm = DerivedMechanism(
        model=model, chain=chain, program=P, coords=tuple(x), rates=tuple(qd), params=params,
        param_defaults=defaults, driver_names=tuple(drivers), dependent_names=tuple(dep_names),
        body_names=tuple(bodies), mu=tuple(mu), K=K, H=H, Kb=Kb, coord_rates=tuple(xd), omega=omega,
        eps_omega=eps_omega, mu_body=mu_body, M=Mm, Q=Q, Qin=Qin, partials=partials, acc=acc, eps=eps,
        coord_acc=coord_acc, mass_det=mass_det, singular=singular, block_dets=block_dets, blocks=blocks,
        newton_step=tuple(newton_step), qdd=tuple(qdd_in), tau=tau, time=tsym, kinetic=kinetic,
        potential=potential, power_nc=power_nc, residual_norm=residual_norm, length_scale=length_scale,
    )
    dm.derive_seconds = time.perf_counter() - t0
    return dm


def _times_T(row, T, s):
    """``row T`` for a row (dict ``coordinate -> entry``) and ``T = dx/dphi`` (one dict
    per coordinate): ``{driver: entry}``, each entry summed in coordinate order."""
    terms = {}
    for a, v in row.items():
        for q, t in T[a].items():
            terms.setdefault(q, []).append(v * t)
    return {q: sum(terms[q]) for q in sorted(terms) if q < s}


def _largest(args):
    """``Max(*args)`` of non-negative ``args`` (absolute values) without SymPy's comparison
    of every two arguments (quadratic in their number, each comparison an assumptions
    query): of the multiples ``k |X|`` of one ``|X|`` the largest ``k`` stays, the numbers
    collapse to the largest, and only what remains of one set of free symbols goes to
    ``Max``. The maximum is the same; an argument only another set dominates stays."""
    args = [sp.sympify(a) for a in args]
    numbers = [a for a in args if a.is_number]
    top = [sp.Max(*numbers)] if numbers else []
    groups = {}
    for a in args:
        if not a.is_number:
            k, X = a.as_coeff_Mul()
            key = frozenset(a.free_symbols)
            best = groups.setdefault(key, {})
            if k.is_positive and (X not in best or k > best[X]):
                best[X] = k
            elif not k.is_positive:
                best[a] = sp.Integer(1)
    out = []
    for best in groups.values():
        parts = [k * X for X, k in best.items()]
        res = sp.Max(*parts) if len(parts) > 1 else parts[0]
        out += list(res.args) if isinstance(res, sp.Max) else [res]
    out = list(dict.fromkeys(out + top))
    return out[0] if len(out) == 1 else _Largest(*out)


class _Largest(sp.Max):
    """A ``Max`` whose rebuilds (common-subexpression elimination, substitution) do not
    compare its arguments pairwise again: :func:`_largest` reduced them once. Arguments
    that are all numbers (a folded module) still evaluate to the largest."""

    def __new__(cls, *args, **assumptions):
        args = [sp.sympify(a) for a in args]
        if all(a.is_number for a in args):
            return sp.Max(*args)
        return super().__new__(cls, *args, evaluate=False)


_Largest.__name__ = "Max"  # printers and canonical orderings look a function up by its name


def _nonzero(program, expr, kind, **keys):
    """``program.assign(Quantity(kind, **keys), expr)``, but an entry that is zero stays a
    plain 0 (not recorded: of the tree's ``n^2`` mass-matrix entries and ``n`` velocity
    coefficients per point most are)."""
    if expr == 0:
        return sp.Integer(0)
    return program.assign(Quantity(kind, **keys), expr)
