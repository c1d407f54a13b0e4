"""The straight-line functions every generated module carries, as data: each a name, a
docstring, its input groups and its output fields (the derivation's expressions), in
the order of docs/method.md sections 1-6."""

from dataclasses import dataclass

import sympy as sp

from ..points import point_names

__all__ = ["Field", "FunctionSpec", "function_specs", "point_kinematics"]


@dataclass
class Field:
    """One output of a generated function: a name, a shape and its entries (row-major)."""

    name: str
    shape: tuple
    exprs: list
    doc: str


@dataclass
class FunctionSpec:
    name: str
    doc: str
    inputs: tuple  # subset of ("x", "qd", "qdd", "p")
    fields: list
    struct: str | None = None  # C: outputs through one struct pointer


def function_specs(d):
    """The straight-line functions generated for every mechanism (docs/method.md 1-6),
    built once per derived mechanism ``d`` (cached on it)."""
    cache = d.__dict__.setdefault("_function_specs_cache", {})
    if "specs" not in cache:
        cache["specs"] = _function_specs(d)
    return cache["specs"]


def _function_specs(d):
    s, nb, m = len(d.driver_names), len(d.body_names), len(d.dependent_names)
    drv, bodies, dep = d.driver_names, d.body_names, d.dependent_names
    ch = d.chain
    resid_doc = "sum of the squared loop-closure residuals [m^2]"
    scale_doc = "length scale of the spec's geometry [m]"
    specs = []
    specs.append(FunctionSpec(
        "residual", "Loop-closure residual Phi(x) [m, rad].", ("x", "p"),
        [Field("phi", (ch.n_rows,), list(ch.Phi), "loop-closure residual, one row per chord-joint equation")]))
    specs.append(FunctionSpec(
        "jacobian", "Loop-closure Jacobian Phi_d = dPhi/dx_dep (row-major).", ("x", "p"),
        [Field("jac", (ch.n_rows, m), list(ch.Phi_d), "dPhi/dx_dep, row-major")]))
    specs.append(FunctionSpec(
        "newton_step", "One Newton step dx_dep = -Phi_d^-1 Phi (block-wise, pivot-free).", ("x", "p"),
        [Field("step", (m,), list(d.newton_step), "Newton correction of the dependent coordinates"),
         Field("resid", (), [d.residual_norm], resid_doc),
         Field("scale", (), [d.length_scale], scale_doc)]))
    specs.append(FunctionSpec(
        "pose_check", "The loop-closure Jacobian's blocks at a pose: determinants (a sign change means another "
        "assembly branch), squared singularity indicators, and the residual and length scale of the loop closure.",
        ("x", "p"),
        [Field("dets", (len(d.block_dets),), list(d.block_dets), "determinants of the Jacobian's blocks"),
         Field("sing", (len(d.singular),), list(d.singular),
               "squared singularity indicators det^2 / prod |column|^2 (0: dead centre)"),
         Field("resid", (), [d.residual_norm], resid_doc),
         Field("scale", (), [d.length_scale], scale_doc)]))
    specs.append(FunctionSpec(
        "influence", "Influence coefficients K[j, q] = d(x_j)/d(phi_q), eq. (5)-(7).", ("x", "p"),
        [Field("K", (m, s), [d.K[(j, q)] for j in dep for q in drv], "dependent x driver, row-major")]))
    Hfull = []
    for j in dep:
        for q in range(s):
            for r in range(s):
                a, b = min(q, r), max(q, r)
                Hfull.append(d.H[(j, drv[a], drv[b])])
    specs.append(FunctionSpec(
        "second_partials", "Second partials H[j, q, r] = d2(x_j)/(dphi_q dphi_r), mixed ones included.", ("x", "p"),
        [Field("H", (m, s, s), Hfull, "dependent x driver x driver")]))
    specs.append(FunctionSpec(
        "velocities", "Velocity analysis: every coordinate's rate and every body's angular velocity.",
        ("x", "qd", "p"),
        [Field("xd", (len(d.coords),), list(d.coord_rates), "coordinate rates"),
         Field("omega", (nb,), [d.omega[b] for b in bodies], "body angular velocities [rad/s]")]))
    for q, name in enumerate(drv):
        specs.append(FunctionSpec(
            f"partial_{name}",
            f"Partial reduced mechanism {q + 1} (driver {name}; the other drivers blocked): "
            "reduction factors mu_{j,q} (eq. 3, 24), J*_q (eq. 48), M*_ext,q (eq. 33), M*_in,omega,q (eq. 34, 46), "
            "and eps_q by the paper's decoupled eq. (53).",
            ("x", "qd", "p"),
            [Field("mu", (nb,), [d.mu_body[(b, name)] for b in bodies], "reduction factors mu_{j,q} of every body"),
             Field("Jstar", (), [d.partials["Jstar"][q]], "reduced moment of inertia J*_q"),
             Field("Mext", (), [d.partials["Mext"][q]], "reduced moment of the external forces"),
             Field("Min", (), [d.partials["Min"][q]], "reduced moment of the primary inertial forces"),
             Field("eps53", (), [d.partials["eps53"][q]], "acceleration of the driver by eq. (53) alone")],
            struct="partial"))
    Jmix = []
    coup = []
    for q in range(s):
        for r in range(s):
            if q == r:
                Jmix.append(d.partials["Jstar"][q])
                coup.append(sp.Integer(1))
            else:
                key = (drv[min(q, r)], drv[max(q, r)])
                Jmix.append(d.partials["Jmix"][key])
                coup.append(d.partials["coupling"][key])
    specs.append(FunctionSpec(
        "reduced", "Every partial reduced mechanism, the mixed reduced inertias, the coupling ratios and the exact "
        "accelerations.",
        ("x", "qd", "p"),
        [Field("mu", (s, nb), [d.mu_body[(b, q)] for q in drv for b in bodies], "mu_{j,q}: driver x body"),
         Field("Jstar", (s,), list(d.partials["Jstar"]), "J*_q"),
         Field("Mext", (s,), list(d.partials["Mext"]), "M*_ext,q"),
         Field("Min", (s,), list(d.partials["Min"]), "M*_in,omega,q"),
         Field("eps53", (s,), list(d.partials["eps53"]), "eq. (53) accelerations"),
         Field("Jmix", (s, s), Jmix, "mixed reduced inertias J*_{q,r} (J*_q on the diagonal)"),
         Field("coupling", (s, s), coup, "coupling ratios |M_qr|/sqrt(M_qq M_rr) (1 on the diagonal)"),
         Field("acc", (s,), list(d.acc), "exact driver accelerations"),
         Field("omega", (nb,), [d.omega[b] for b in bodies], "body angular velocities"),
         Field("eps", (nb,), [d.eps[b] for b in bodies], "body angular accelerations (exact)")],
        struct="reduced"))
    specs.append(FunctionSpec(
        "inverse_dynamics", "Inverse dynamics: the driving moments (forces, for sliders) that the prescribed "
        "driver accelerations qdd need, beyond the spec's loads: tau = M qdd - Q - Q_in (eq. 41-46).",
        ("x", "qd", "qdd", "p"), [Field("tau", (s,), list(d.tau), "driving moments or forces [N m or N]")]))
    specs.append(FunctionSpec(
        "energy", "Kinetic energy T, potential energy V (gravity, springs) and the power of the "
        "non-conservative loads: dT/dt + dV/dt = power along the motion.", ("x", "qd", "p"),
        [Field("T", (), [d.kinetic], "kinetic energy [J]"), Field("V", (), [d.potential], "potential energy [J]"),
         Field("power", (), [d.power_nc], "power of the non-conservative loads [W]")]))
    specs.append(point_kinematics(d))
    specs.append(FunctionSpec(
        "accelerations_driver_chart", "Exact driver accelerations and every body's angular acceleration in the "
        "driver chart (the coupled Lagrange-d'Alembert equations, eq. 41-46 without eq. 49); status SINGULAR "
        "near a dead centre of the drivers, where the module's accelerations answer by the augmented route.",
        ("x", "qd", "p"),
        [Field("acc", (s,), list(d.acc), "driver accelerations [rad/s^2 or m/s^2]"),
         Field("eps", (nb,), [d.eps[b] for b in bodies], "body angular accelerations [rad/s^2]")]))
    return specs


def point_kinematics(d):
    """Position, velocity and acceleration of every named body point, from the driver
    rates ``qd`` and prescribed driver accelerations ``qdd``: with ``r(x)`` the point's
    world position, ``v = r_x xd`` and ``a = r_x xdd + (r_x xd)_x xd``, where ``xd`` are
    the coordinate rates (``K qd``, eq. 5-7) and the dependent accelerations are
    ``K qdd + H[qd, qd]`` (eq. 8-11, the mixed second partials included)."""
    model, ch = d.model, d.chain
    x = list(d.coords)
    drv, dep = d.driver_names, d.dependent_names
    s = len(drv)
    xd = list(d.coord_rates)
    xdd = list(d.qdd) + [sum(d.K[(j, q)] * d.qdd[a] for a, q in enumerate(drv))
                         + sum(d.H[(j, drv[min(a, b)], drv[max(a, b)])] * d.rates[a] * d.rates[b]
                               for a in range(s) for b in range(s)) for j in dep]
    pos, vel, acc = [], [], []
    for b, body in model.bodies.items():
        for local in body.points.values():
            r = ch.world_local(b, local)
            # Only the coordinates r reads: the other columns of r_x are zeros (a point of
            # a long chain reads a few), and a dense r_x makes the chain's points cubic.
            reads = r.free_symbols
            cols = [k for k, c in enumerate(x) if c in reads]
            J = [[e.diff(x[k]) for k in cols] for e in r]
            rate = [[sp.Add(*[Jik.diff(x[c]) * xd[c] for c in cols]) for Jik in row] for row in J]
            pos += list(r)
            vel += [_dot(row, [xd[k] for k in cols]) for row in J]
            acc += [_dot(row, [xdd[k] for k in cols]) + _dot(rrow, [xd[k] for k in cols])
                    for row, rrow in zip(J, rate)]
    names = ", ".join(point_names(model))
    n = len(pos) // 2
    return FunctionSpec(
        "points", f"Point kinematics: world position, velocity and acceleration of every named body point ({names}), "
        "from the driver rates and prescribed driver accelerations.", ("x", "qd", "qdd", "p"),
        [Field("point_pos", (n, 2), pos, f"positions [m], one row per point: {names}"),
         Field("point_vel", (n, 2), vel, "velocities [m/s]"),
         Field("point_acc", (n, 2), acc, "accelerations [m/s^2]")])


def _dot(row, v):
    """``sum_k row[k] v[k]`` over the nonzero entries, as one Add (as the dense product sums)."""
    terms = [a * b for a, b in zip(row, v) if a != 0]
    return sp.Add(*terms) if terms else sp.Integer(0)
