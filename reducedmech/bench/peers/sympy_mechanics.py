"""Peer: ``sympy.physics.mechanics.KanesMethod`` on the paper five-bar.

Generalized coordinates are the four absolute body angles, ``q = [phi1, phi4, phi_rod,
phi_beam]`` with ``u = q'``; the loop closure ``B + BD + DE = H + HE`` gives two holonomic
(configuration) constraints, its time derivative the two velocity constraints, and
``phi_rod, phi_beam`` with their speeds are the dependent ones. The massless rod is left
out of the body list; the crank and the rocker are rigid bodies of zero mass with their
pivot inertias (their mass would not enter: fixed pivots, no gravity).

``kane.mass_matrix`` (4x4: two dynamic rows, two acceleration-constraint rows) and
``kane.forcing`` are lambdified with ``cse=True``; the dependent speeds come from the
velocity constraints solved by the same linear solver as KanesMethod's. Two variants:

* ``"lu"``: SymPy's default ``constraint_solver="LU"``. Its symbolic pivot is
  ``-4L sin(phi_rod)``, zero at the paper pose (rod horizontal), so it gives NaN there.
* ``"adjugate"``: ``constraint_solver = adj(A) b / det(A)``; ``det = 16 L^2 sin(phi_beam -
  phi_rod)`` vanishes only at the true singular poses.

The numerical 4x4 solve is ``numpy.linalg.solve`` (LAPACK, partial pivoting), batched
over the states.
"""

import time

import numpy as np

from ._common import as_states, parameters

NAME = "sympy_mechanics"
VARIANTS = ("lu", "adjugate")


def available():
    try:
        import sympy
        from sympy.physics import mechanics  # noqa: F401
    except Exception as exc:  # noqa: BLE001
        return False, f"sympy.physics.mechanics does not import: {exc!r}"
    return True, f"sympy {sympy.__version__}"


def _adjugate_solve(A, b):
    return A.adjugate() * b / A.det()


def derive(variant="adjugate"):
    """Run KanesMethod symbolically. Returns a dict with the symbols, ``M``, ``F``
    (mass matrix and forcing in ``u' = [u1, u4, u_rod, u_beam]'``), the dependent-speed
    solution ``udep`` and ``derive_seconds``."""
    import sympy as sp
    import sympy.physics.mechanics as me

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    t0 = time.perf_counter()
    L, J1A, m3, JC3, J4H, M1, M4 = sp.symbols("L J1A m3 JC3 J4H M1 M4", positive=True)
    q1, q4, q2, q3 = me.dynamicsymbols("q1 q4 q2 q3")
    u1, u4, u2, u3 = me.dynamicsymbols("u1 u4 u2 u3")
    t = me.dynamicsymbols._t

    N = me.ReferenceFrame("N")
    C1 = N.orientnew("C1", "Axis", (q1, N.z))   # crank, A -> B
    C2 = N.orientnew("C2", "Axis", (q2, N.z))   # rod, B -> D
    C3 = N.orientnew("C3", "Axis", (q3, N.z))   # beam, D -> E
    C4 = N.orientnew("C4", "Axis", (q4, N.z))   # rocker, H -> E
    A = me.Point("A")
    A.set_vel(N, 0)
    H = A.locatenew("H", 8 * L * N.x - L * N.y)
    H.set_vel(N, 0)
    B = A.locatenew("B", 3 * L * C1.x)
    D = B.locatenew("D", 4 * L * C2.x)
    G3 = D.locatenew("G3", 2 * L * C3.x)
    E = D.locatenew("E", 4 * L * C3.x)
    E4 = H.locatenew("E4", 4 * L * C4.x)

    loop = E.pos_from(A) - E4.pos_from(A)
    config = [loop.dot(N.x), loop.dot(N.y)]
    kd = [q1.diff(t) - u1, q4.diff(t) - u4, q2.diff(t) - u2, q3.diff(t) - u3]
    qdot_u = {q1.diff(t): u1, q4.diff(t): u4, q2.diff(t): u2, q3.diff(t): u3}
    vel = [sp.diff(c, t).xreplace(qdot_u) for c in config]

    crank = me.RigidBody("crank", A, C1, 0, (me.inertia(C1, 0, 0, J1A), A))
    beam = me.RigidBody("beam", G3, C3, m3, (me.inertia(C3, 0, 0, JC3), G3))
    rocker = me.RigidBody("rocker", H, C4, 0, (me.inertia(C4, 0, 0, J4H), H))
    for body in (crank, beam, rocker):
        body.masscenter.vel(N)  # velocities by differentiation of the positions
    loads = [(C1, M1 * N.z), (C4, M4 * N.z)]

    solver = "LU" if variant == "lu" else _adjugate_solve
    kane = me.KanesMethod(N, q_ind=[q1, q4], u_ind=[u1, u4], kd_eqs=kd, q_dependent=[q2, q3],
                          configuration_constraints=config, u_dependent=[u2, u3],
                          velocity_constraints=vel, constraint_solver=solver)
    kane.kanes_equations([crank, beam, rocker], loads)
    M, F = kane.mass_matrix, kane.forcing
    # the dependent speeds from the velocity constraints, by the same solver
    Bm, c = sp.linear_eq_to_matrix(vel, [u2, u3])
    udep = Bm.LUsolve(c) if variant == "lu" else _adjugate_solve(Bm, c)
    seconds = time.perf_counter() - t0

    qs, us = [q1, q4, q2, q3], [u1, u4, u2, u3]
    plain_q = sp.symbols("phi1 phi4 phi_rod phi_beam")
    plain_u = sp.symbols("omega1 omega4 omega_rod omega_beam")
    rep = dict(zip(qs + us, plain_q + plain_u))
    return {
        "M": M.xreplace(rep), "F": F.xreplace(rep), "udep": udep.xreplace(rep),
        "q": plain_q, "u": plain_u, "p": (L, J1A, m3, JC3, J4H, M1, M4),
        "derive_seconds": seconds, "kane": kane,
    }


class Model:
    pass


def build(params=None, variant="adjugate"):
    """Derive and lambdify. ``variant``: ``"adjugate"`` (default, works at the paper pose)
    or ``"lu"`` (SymPy's default solver, NaN at the paper pose)."""
    import sympy as sp

    t0 = time.perf_counter()
    d = derive(variant)
    p = parameters(params)
    pvals = [p[str(s)] for s in d["p"]]
    q, u = d["q"], d["u"]
    M, F, udep = d["M"], d["F"], d["udep"]
    model = Model()
    model.variant = variant
    model.derive_seconds = d["derive_seconds"]
    model.ops = {"mass_matrix": int(sp.count_ops(M)), "forcing": int(sp.count_ops(F)),
                 "dependent_speeds": int(sp.count_ops(udep))}
    args_u = (q, u[:2], d["p"])
    args_f = (q, u, d["p"])
    # vectorised: every entry as an array over the states
    model._udep = sp.lambdify(args_u, list(udep), modules="numpy", cse=True)
    model._MF = sp.lambdify(args_f, list(M) + list(F), modules="numpy", cse=True)
    # one state: plain math, the usual per-call route
    model._udep1 = sp.lambdify(args_u, list(udep), modules="math", cse=True)
    model._MF1 = sp.lambdify(args_f, list(M) + list(F), modules="math", cse=True)
    model.pvals = pvals
    model.build_seconds = time.perf_counter() - t0
    model.notes = (f"KanesMethod, 4 absolute angles, 2 configuration + 2 velocity constraints, "
                   f"constraint_solver={'LU (SymPy default)' if variant == 'lu' else 'adjugate/det'}; "
                   f"massless rod left out of the bodies, crank and rocker as zero-mass rigid bodies "
                   f"with their pivot inertias; lambdify(cse=True) of mass_matrix (4x4) and forcing, "
                   f"numpy.linalg.solve batched; derivation {model.derive_seconds:.2f} s; "
                   f"count_ops: mass matrix {model.ops['mass_matrix']}, forcing {model.ops['forcing']}, "
                   f"dependent speeds {model.ops['dependent_speeds']}")
    if variant == "lu":
        model.notes += "; NaN at the paper pose (LU pivot -4L sin(phi_rod) = 0)"
    return model


def accelerations(model, states):
    """Driver accelerations ``(n, 2)``: one vectorised lambdified call over all states and a
    stacked ``numpy.linalg.solve``."""
    s = as_states(states)
    n = len(s)
    q = (s[:, 0], s[:, 1], s[:, 2], s[:, 3])
    w1, w4 = s[:, 4], s[:, 5]
    with np.errstate(all="ignore"):
        w2, w3 = (np.broadcast_to(v, (n,)) for v in model._udep(q, (w1, w4), model.pvals))
        vals = model._MF(q, (w1, w4, w2, w3), model.pvals)
        vals = np.stack([np.broadcast_to(np.asarray(v, float), (n,)) for v in vals], axis=1)
        M = vals[:, :16].reshape(n, 4, 4)
        F = vals[:, 16:20]
        bad = ~np.isfinite(M).all(axis=(1, 2)) | ~np.isfinite(F).all(axis=1)
        out = np.full((n, 2), np.nan)
        ok = ~bad
        if ok.any():
            ud = np.linalg.solve(M[ok], F[ok][:, :, None])[:, :, 0]
            out[ok] = ud[:, :2]
    return out


def accelerations_single(model, state):
    """One state, the usual per-call route (math-module lambdify, 4x4 solve)."""
    p1, p4, p2, p3, w1, w4 = (float(v) for v in state)
    q = (p1, p4, p2, p3)
    try:
        w2, w3 = model._udep1(q, (w1, w4), model.pvals)
        vals = model._MF1(q, (w1, w4, w2, w3), model.pvals)
    except (ZeroDivisionError, ValueError):
        return np.array([np.nan, np.nan])
    M = np.array(vals[:16], dtype=float).reshape(4, 4)
    F = np.array(vals[16:20], dtype=float)
    if not (np.isfinite(M).all() and np.isfinite(F).all()):
        return np.array([np.nan, np.nan])
    return np.linalg.solve(M, F)[:2]
