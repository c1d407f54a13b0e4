"""Peer: SymPy's ``KanesMethod`` built GENERICALLY from any reducedmech model with
revolute pairs — what a user of ``sympy.physics.mechanics`` would write for a planar
linkage, done by a program instead of by hand (compare ``sympy_mechanics.py``, the
hand-built paper five-bar).

The translation:

* one generalized coordinate per moving body, its absolute angle ``q_<body>`` (the angle
  of the body frame's x axis), and one speed ``u_<body> = q_<body>'``; the drivers are the
  independent coordinates and speeds, the other bodies' (in spec order) the dependent ones;
* each body frame rotated about the ground ``z`` axis (``orient_axis``, angular velocity
  ``u N.z``);
* the points located by walking a breadth-first spanning tree of the joint graph from the
  ground (each body hung on the joint point it shares with a body already placed), their
  velocities by ``v2pt_theory`` along the tree;
* each joint outside the tree (a chord) closes a loop: its point-to-point vector's ``x``
  and ``y`` components are two holonomic (configuration) constraints, and the same
  components of the points' relative velocity the two velocity constraints that make the
  dependent speeds;
* a ``RigidBody`` per body with mass at the centre of mass and the inertia about it;
  massless bodies are left out; a rotor (inertia, no mass) is a ``RigidBody`` of zero mass;
  a point mass a ``RigidBody`` of zero inertia;
* loads: every load of the model lowered to its primitives (:mod:`reducedmech.loads`:
  moments with their reaction on a second body, forces at points, world or body frame —
  gravity at every centre of mass, a spring's or damper's equal and opposite pull along
  the line of its points), in Kane's terms: the points' positions and velocities from
  their ``Point`` objects, ``t``, ``phi_<body>`` and ``dphi_<body>`` as in a spec;
* ``KanesMethod(...).kanes_equations(bodies, loads)``; its ``mass_matrix`` (``o x o``: the
  ``p`` Kane rows over all ``o`` speed derivatives, then the ``m`` differentiated velocity
  constraints) and ``forcing``. Prismatic pairs raise ``NotImplementedError``.

Constraint solvers (``solver=``), for KanesMethod's ``-B_dep^-1 B_ind``:

* ``"lu"``: SymPy's default ``constraint_solver="LU"``; its symbolic pivots may vanish at a
  particular pose (NaN there; ``sympy_mechanics.py``'s ordering of the paper five-bar hits
  one at the paper pose, this module's ordering does not);
* ``"adjugate"``: ``adj(B_dep) B_ind / det(B_dep)``, singular only where ``B_dep`` is;
  affordable for one or two loops;
* ``"auto"`` (default): ``"adjugate"`` for up to 2 dependent speeds (one loop: Cramer's
  rule), ``"lu"`` beyond.

The numerics (:func:`accelerations`): the dependent speeds by ``numpy.linalg.solve`` of the
velocity constraints, then ``numpy.linalg.solve(mass_matrix, forcing)`` with everything
lambdified (``cse=True``); the drivers' accelerations are the first ``p`` speed derivatives.

``python -m reducedmech.bench.peers.sympy_generic SPEC [--solver S] [--no-memory]``
measures one spec (``SPEC``: a file, a bundled name or ``stacked:N``) and prints JSON.
"""

import math
import time
import tracemalloc
import weakref

import numpy as np

NAME = "sympy_generic"
SOLVERS = ("auto", "lu", "adjugate")

__all__ = ["NAME", "SOLVERS", "available", "translate", "build", "derive", "accelerations"]


from .sympy_mechanics import _adjugate_solve, available  # noqa: E402,F401  (the same peer, generic)


def _model(mech):
    return getattr(mech, "model", mech)


class Translation:
    """The KanesMethod of a model and what the numerics need (see :func:`translate`)."""


def translate(mech, solver="auto"):
    """Build the KanesMethod of ``mech`` (a :class:`reducedmech.Mechanism` or a Model) and
    form Kane's equations. Returns a :class:`Translation` with ``kane``, ``M``
    (``kane.mass_matrix``), ``F`` (``kane.forcing``), the coordinates ``q``, speeds ``u``
    (independent first), the velocity constraints ``vel`` and the parameter symbols."""
    import sympy as sp
    import sympy.physics.mechanics as me

    from ...loads import BodyMoment, lower
    from ...model import GROUND

    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    model = _model(mech)
    for j in model.joints:
        if j.kind != "revolute":
            raise NotImplementedError(f"sympy_generic translates revolute pairs only; joint {j.name!r} is {j.kind}")
    drivers = [d.name for d in model.drivers]
    for d in model.drivers:
        if d.kind != "angle":
            raise NotImplementedError(f"driver {d.name!r} is a displacement: prismatic pairs are not translated")
    bodies = list(model.bodies)
    dependent = [b for b in bodies if b not in drivers]
    order = drivers + dependent
    q = {b: me.dynamicsymbols(f"q_{b}") for b in order}
    u = {b: me.dynamicsymbols(f"u_{b}") for b in order}
    t = me.dynamicsymbols._t

    N = me.ReferenceFrame("N")
    frame = {GROUND: N}
    for b in order:
        F = me.ReferenceFrame(f"F_{b}")
        F.orient_axis(N, N.z, q[b])
        F.set_ang_vel(N, u[b] * N.z)
        frame[b] = F
    origin = me.Point("N_o")
    origin.set_vel(N, 0)
    points = {}  # (body, point name) -> Point

    def vec(F, xy):
        return xy[0] * F.x + xy[1] * F.y

    def place_ground():
        for name, xy in model.ground.items():
            P = origin.locatenew(f"ground_{name}", vec(N, xy))
            P.set_vel(N, 0)
            points[(GROUND, name)] = P

    body_origin = {}

    def place_body(b, joint_pt, local):
        """Hang body ``b`` on the Point ``joint_pt`` (its own point at ``local``)."""
        F = frame[b]
        O = joint_pt.locatenew(f"{b}_o", -vec(F, local))
        O.v2pt_theory(joint_pt, N, F)
        body_origin[b] = O
        for name, xy in model.bodies[b].points.items():
            P = O.locatenew(f"{b}_{name}", vec(F, xy))
            P.v2pt_theory(O, N, F)
            points[(b, name)] = P

    # breadth-first spanning tree of the joint graph from the ground
    place_ground()
    placed, queue, tree = {GROUND}, [GROUND], set()
    while queue:
        k = queue.pop(0)
        for j in model.joints:
            ends = {j.first.body: j.first, j.second.body: j.second}
            if k not in ends or j.name in tree:
                continue
            other = j.second if j.first.body == k else j.first
            if other.body in placed:
                continue
            place_body(other.body, points[(k, ends[k].point)], model.point_local(other))
            placed.add(other.body)
            queue.append(other.body)
            tree.add(j.name)
    missing = [b for b in bodies if b not in placed]
    if missing:
        raise ValueError(f"bodies not connected to the ground: {missing}")
    chords = [j for j in model.joints if j.name not in tree]

    config, vel = [], []
    for j in chords:
        A, B = points[(j.first.body, j.first.point)], points[(j.second.body, j.second.point)]
        r = A.pos_from(B)
        v = A.vel(N) - B.vel(N)
        config += [r.dot(N.x), r.dot(N.y)]
        vel += [v.dot(N.x), v.dot(N.y)]
    if len(config) != len(dependent):
        raise ValueError(f"{len(config)} loop-closure equations for {len(dependent)} dependent coordinates: "
                         f"the mechanism's mobility is not the number of drivers")

    # bodies
    rigid = []
    material = {}  # BodyPoint key -> Point: the centres of mass, then the loads' points
    for b, body in model.bodies.items():
        if body.massless:
            continue
        F = frame[b]
        if body.mass is not None:
            C = body_origin[b].locatenew(f"{b}_com", vec(F, body.com))
            C.v2pt_theory(body_origin[b], N, F)
            m = body.mass
        else:  # a rotor: inertia, no mass; any point of the body will do
            C, m = body_origin[b], sp.Integer(0)
        J = body.inertia if body.inertia is not None else sp.Integer(0)
        rigid.append(me.RigidBody(b, C, F, m, (me.inertia(F, 0, 0, J), C)))
        if body.mass is not None:
            material[(b, *(sp.sympify(c) for c in body.com))] = C

    # loads, as primitives (their expressions may use t and the state)
    state = {sp.Symbol("t", real=True): t}
    for b in bodies:
        state[sp.Symbol(f"phi_{b}", real=True)] = q[b]
        state[sp.Symbol(f"dphi_{b}", real=True)] = u[b]

    def material_point(pt):
        """The Point of a material point (a body's, or the ground's at its world coordinates)."""
        if pt.key not in material:
            if pt.body == GROUND:
                P = origin.locatenew(f"ground_{pt.label}", vec(N, pt.local))
                P.set_vel(N, 0)
            else:
                P = body_origin[pt.body].locatenew(pt.label, vec(frame[pt.body], pt.local))
                P.v2pt_theory(body_origin[pt.body], N, frame[pt.body])
            material[pt.key] = P
        return material[pt.key]

    class KaneKinematics:
        """reducedmech.loads.Kinematics in Kane's terms (q, u and their Points)."""

        def position(self, pt):
            r = material_point(pt).pos_from(origin)
            return (r.dot(N.x), r.dot(N.y))

        def velocity(self, pt):
            v = material_point(pt).vel(N)
            return (v.dot(N.x), v.dot(N.y))

        def angle(self, body):
            return q[body] if body in q else sp.Integer(0)

        def rate(self, body):
            return u[body] if body in u else sp.Integer(0)

        def state(self, expr):
            return sp.sympify(expr).xreplace(state)

        def named(self, kind, label, expr, key=None):
            return expr

    loads = []
    for prim in lower(model, KaneKinematics()).primitives:
        if isinstance(prim, BodyMoment):
            for body, sign in ((prim.on, 1), (prim.reacts, -1)):
                if body in model.bodies:
                    loads.append((frame[body], sign * prim.value * N.z))
        elif prim.point.body != GROUND:  # a force on the ground does no work
            Fr = N if prim.frame == "world" else frame[prim.point.body]
            loads.append((material_point(prim.point), prim.fx * Fr.x + prim.fy * Fr.y))

    kd = [q[b].diff(t) - u[b] for b in order]
    m = len(dependent)
    kind = ("adjugate" if m <= 2 else "lu") if solver == "auto" else solver
    csolver = _adjugate_solve if kind == "adjugate" else "LU"
    kane = me.KanesMethod(
        N, q_ind=[q[b] for b in drivers], u_ind=[u[b] for b in drivers], kd_eqs=kd,
        q_dependent=[q[b] for b in dependent], configuration_constraints=config,
        u_dependent=[u[b] for b in dependent], velocity_constraints=vel, constraint_solver=csolver)
    kane.kanes_equations(rigid, loads)
    tr = Translation()
    tr.kane, tr.M, tr.F = kane, kane.mass_matrix, kane.forcing
    tr.q = [q[b] for b in order]
    tr.u = [u[b] for b in order]
    tr.names = order
    tr.drivers, tr.dependent = drivers, dependent
    tr.vel, tr.config = vel, config
    tr.params = tuple(model.parameters)
    tr.t = t
    tr.solver = kind
    tr.chords = tuple(j.name for j in chords)
    tr.n_bodies = len(rigid)
    tr.n_loads = len(loads)
    return tr


class Model:
    """A derived and lambdified KanesMethod model (see :func:`build`)."""


def _clear_cache():
    from sympy.core.cache import clear_cache

    clear_cache()


def derive(mech, solver="auto", memory=True):
    """Derive Kane's equations of ``mech`` and measure it.

    Returns ``dict(seconds, peak_bytes, ops_mass, ops_forcing, solver, ...)``: ``seconds``
    the wall time (``time.perf_counter``) of the whole translation — frames, points,
    constraints, bodies, loads, ``KanesMethod`` and ``kanes_equations`` — with SymPy's cache
    cleared first; ``peak_bytes`` the peak of ``tracemalloc`` over a second, traced run
    (cache cleared again; the trace slows SymPy down, so the two are measured apart;
    ``None`` with ``memory=False``); ``ops_mass`` and ``ops_forcing`` the ``count_ops`` of
    ``kane.mass_matrix`` and ``kane.forcing``. ``translation`` holds the result.
    """
    import sympy as sp
    import sympy.physics.mechanics  # noqa: F401 - imported before the clock starts

    _clear_cache()
    t0 = time.perf_counter()
    tr = translate(mech, solver)
    seconds = time.perf_counter() - t0
    peak = None
    if memory:
        _clear_cache()
        was_tracing = tracemalloc.is_tracing()
        if not was_tracing:
            tracemalloc.start()
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        translate(mech, solver)
        peak = tracemalloc.get_traced_memory()[1] - base
        if not was_tracing:
            tracemalloc.stop()
    return {
        "seconds": seconds,
        "peak_bytes": peak,
        "ops_mass": int(sp.count_ops(tr.M)),
        "ops_forcing": int(sp.count_ops(tr.F)),
        "solver": tr.solver,
        "shape": tuple(tr.M.shape),
        "translation": tr,
    }


_BUILT = weakref.WeakKeyDictionary()


def build(mech, solver="auto", translation=None):
    """Derive (or take ``translation``) and lambdify: a :class:`Model` for
    :func:`accelerations`. Cached per mechanism and solver."""
    import sympy as sp

    try:
        cache = _BUILT.setdefault(mech, {})
    except TypeError:  # not weak-referenceable or not hashable: no cache
        cache = {}
    if solver in cache and translation is None:
        return cache[solver]
    t0 = time.perf_counter()
    tr = translation or translate(mech, solver)
    plain_q = sp.symbols([f"x_{b}" for b in tr.names], real=True)
    plain_u = sp.symbols([f"w_{b}" for b in tr.names], real=True)
    tt = sp.Symbol("t_", real=True)
    rep = {**dict(zip(tr.q, plain_q)), **dict(zip(tr.u, plain_u)), tr.t: tt}
    M, F = tr.M.xreplace(rep), tr.F.xreplace(rep)
    left = [a for a in (M.atoms(sp.Derivative) | F.atoms(sp.Derivative))]
    if left:
        raise RuntimeError(f"time derivatives left in Kane's equations: {left[:3]}")
    p = len(tr.drivers)
    vel = sp.Matrix(tr.vel).xreplace(rep)
    Bd, c = sp.linear_eq_to_matrix(list(vel), list(plain_u[p:])) if tr.dependent else (sp.zeros(0, 0), sp.zeros(0, 1))
    args = (plain_q, plain_u, tr.params, (tt,))
    model = Model()
    model.translation = tr
    model.n, model.p = len(tr.names), p
    model.names = tr.names
    model._MF = sp.lambdify(args, list(M) + list(F), modules="numpy", cse=True)
    model._vel = sp.lambdify((plain_q, plain_u[:p], tr.params, (tt,)), list(Bd) + list(c), modules="numpy", cse=True)
    model.build_seconds = time.perf_counter() - t0
    model.solver = tr.solver
    if translation is None:
        cache[solver] = model
    return model


def accelerations(mech, state, solver="auto", model=None):
    """The drivers' accelerations (driver -> value) by Kane's equations at a reducedmech
    :class:`~reducedmech.State` (assembled; ``state.coords`` in the chain's coordinate
    order)."""
    if not hasattr(mech, "chain"):
        raise TypeError("accelerations needs a reducedmech.Mechanism (for the coordinate order of the state)")
    model = model or build(mech, solver)
    mdl = mech.model
    by_name = dict(zip(mech.chain.coord_names, state.coords))
    x = [float(by_name[b]) for b in model.names]
    npar = len(mdl.parameters)
    pv = [float(v) for v in state.params[:npar]]
    ui = [float(v) for v in state.rates]
    n, p = model.n, model.p
    m = n - p
    tt = (float(state.t),)
    if m:
        vals = np.array(model._vel(x, ui, pv, tt), dtype=float)
        Bd, c = vals[:m * m].reshape(m, m), vals[m * m:]
        ud = np.linalg.solve(Bd, c)
    else:
        ud = np.zeros(0)
    w = ui + [float(v) for v in ud]
    vals = np.array(model._MF(x, w, pv, tt), dtype=float)
    M, F = vals[:n * n].reshape(n, n), vals[n * n:]
    udot = np.linalg.solve(M, F)
    return {d: float(udot[i]) for i, d in enumerate(model.names[:p])}


# ------------------------------------------------------------------ command line

def _load_spec(spec):
    import reducedmech
    from reducedmech.spec import parse_spec

    if spec.startswith("stacked:"):
        from ..chains import stacked_fourbars

        n = int(spec.split(":", 1)[1])
        return reducedmech.Mechanism(parse_spec(stacked_fourbars(n), source=f"stacked_fourbars({n})"))
    return reducedmech.load(spec)


def main(argv=None):
    import argparse
    import json

    ap = argparse.ArgumentParser(description="Kane derivation of one reducedmech spec, measured")
    ap.add_argument("spec", help="a spec file, a bundled name, or stacked:N")
    ap.add_argument("--solver", default="auto", choices=SOLVERS)
    ap.add_argument("--no-memory", action="store_true", help="skip the traced (peak memory) run")
    ap.add_argument("--check", action="store_true", help="also compare the accelerations with reducedmech's")
    a = ap.parse_args(argv)
    mech = _load_spec(a.spec)
    d = derive(mech, a.solver, memory=not a.no_memory)
    tr = d.pop("translation")
    out = {"spec": a.spec, **d, "bodies": tr.n_bodies, "chords": list(tr.chords)}
    if a.check:
        st = mech.assemble()
        kane = accelerations(mech, st, model=build(mech, a.solver, translation=tr))
        ref = mech.derive().evaluate(st).accelerations
        out["rel_err"] = max(abs(kane[k] - ref[k]) / max(abs(ref[k]), 1e-300) for k in ref)
        out["accelerations"] = kane
    print(json.dumps(out, default=lambda o: o if not isinstance(o, float) or math.isfinite(o) else str(o)))


if __name__ == "__main__":
    main()
