"""Independent reference solver: planar constrained dynamics in absolute coordinates.

This module is the independent route against which the test suite and the benchmark
check reducedmech. It shares no code with the derivation, and must not: it and the other
modules of :mod:`reducedmech.reference` import only mpmath, the standard library and each
other (never another reducedmech module; a test checks that). It reads the spec file
itself (``docs/spec.md`` schema, :mod:`.spec`), evaluates the parameter expressions with
its own whitelist evaluator (:mod:`.evaluator`), and solves one instant of the mechanism
in absolute (Cartesian) coordinates with mpmath at a configurable precision (here: the
position Newton, the velocity and the KKT solves; the rows per joint kind in
:mod:`.constraints`, the loads in :mod:`.forces`, the eliminations in :mod:`.linear`). It
lives in the package only so that the benchmark can run from an installed copy; nothing
else in the package calls it, and it calls nothing in the package.

Formulation
-----------
Every moving body ``b`` has the absolute coordinates ``z_b = (x_b, y_b, theta_b)``: the world
position of its frame origin and the angle of its frame ``x`` axis. The ground is the world
frame (fixed). A body point ``p`` (body frame) is at ``X_b + R(theta_b) p`` in the world.

Constraint rows ``Phi(z) = 0``:

* revolute ``["a.P", "b.Q"]``: ``P_w - Q_w = 0`` (2 rows);
* prismatic ``["s.P", "g.Q"]`` with unit axis ``u`` (guide frame) and offset ``angle``:
  ``theta_s - theta_g - angle = 0`` and ``n . (P_w - Q_w) = 0`` with ``n = R(theta_g) J u``
  the world normal of the axis (``J`` = rotation by +90 deg) (2 rows);
* gear ``["a.O", "b.O"]`` with ``ratio``, ``carrier`` ``c`` (default the ground) and
  ``offset``: ``(theta_a - theta_c) + ratio (theta_b - theta_c) - offset = 0`` (1 row).

Driver rows (position and velocity analysis only): ``theta_b - value`` for a body driver,
``u_w . (P_w - Q_w) - value`` for a prismatic-joint driver.

Dynamics: with ``C = dPhi/dz`` and ``gamma = dC/dt zdot`` (the velocity-product term of
``Phi'' = C zdd + gamma``, derived by hand in :mod:`.constraints`, no finite differences) the KKT system

    [[M, C^T], [C, 0]] [zdd; lambda] = [Q; -gamma]

is solved directly (Gaussian elimination with partial pivoting in mpmath), so massless
bodies (zero blocks of ``M``) are fine as long as the mechanism is well posed. ``M`` is the
mass matrix in frame-origin coordinates: for a body with mass ``m`` at ``c`` (body frame,
``r = R c``) and ``J_C``::

    M_b = [[m I, m J r], [m (J r)^T, J_C + m |c|^2]]

and the centripetal acceleration of the offset, ``-omega^2 r``, moves to the force side as
``Q_b += (m omega^2 r_x, m omega^2 r_y, 0)``. ``Q`` are the generalized loads by virtual
work: a force ``f`` at world point ``P_w`` of body ``b`` gives ``(f_x, f_y, (P_w - X_b) x f)``.

Sign conventions of the result
------------------------------
Constraint forces on the coordinates are ``-C^T lambda``. The reaction of a joint
``[first, second]`` is the force the SECOND body exerts on the FIRST body, world frame:

* revolute: ``(Fx, Fy) = -(lambda_x, lambda_y)``;
* prismatic: ``(Fx, Fy, Mz)`` with ``F = -lambda_2 n`` (normal to the axis, acting at the
  slider point ``P``) and ``Mz = -lambda_1`` the couple, i.e. the moment about the
  slider point ``P`` (counter-clockwise positive);
* gear: ``(Fx, Fy, Fn)``, the tooth force at the pitch point. The row's multiplier is a
  pure couple ``-lambda`` on ``a`` (``-ratio lambda`` on ``b``); the teeth instead push
  with a force ``F`` at the pitch point ``P = O_a + rho e`` (``O_a``, ``O_b`` the
  centres, ``d = |O_b - O_a|``, ``e = (O_b - O_a) / d``, ``rho = d / (1 + ratio)``), and
  ``F`` at ``P`` is the same couple about ``O_a`` plus the force ``F`` at ``O_a``, which
  the pin of ``a`` on the carrier carries. So the tangential component (along
  ``t = J e``) is ``Ft = -lambda / rho``; the normal force along the line of action at the
  pressure angle ``alpha`` is ``Fn = |Ft| / cos(alpha)`` (the teeth push), its radial
  component ``-sign(ratio) Fn sin(alpha)`` along ``e``; and the reactions of the revolute
  joints that pin the two centres to the carrier are corrected by ``F`` (on ``a``) and
  ``-F`` (on ``b``).

Numbers
-------
All arithmetic is done with ``mp.dps = dps + GUARD_DIGITS``. TOML/JSON floats are read as
their decimal text (``0.1`` is exactly one tenth, not the nearest binary double); python
floats passed in are converted through ``repr`` for the same reason. Values passed to
:func:`solve` may also be expression strings (``"pi/2"``, ``"3*L"``) evaluated with the
spec's parameters.
"""


from __future__ import annotations

import mpmath
from mpmath import mp, mpf

from .constraints import constraint_rows, driver_rows
from .errors import ConvergenceError, ReferenceError_, SingularSystemError, SpecFormatError
from .evaluator import Evaluator, to_mpf
from .forces import gear_reaction, generalized_loads
from .linear import dense, solve_linear
from .spec import Model, load_model
from .state import State, dot, perp

__all__ = [
    "ReferenceError_",
    "SpecFormatError",
    "ConvergenceError",
    "SingularSystemError",
    "Evaluator",
    "Model",
    "load_model",
    "solve",
]

GUARD_DIGITS = 10
"""Decimal digits carried beyond the ``dps`` asked for."""


def _driver_values(model, ev, values, what):
    out = {}
    joints = {j.name: j for j in model.joints}
    for name, v in values.items():
        if name not in model.bodies and not (name in joints and joints[name].kind == "prismatic"):
            raise SpecFormatError(f"{what}: {name!r} is neither a body nor a prismatic joint")
        out[name] = ev.value(v, f"{what}.{name}")
    return out


def solve(spec_path, pose_guess, drivers, rates, params=None, dps=50, max_iter=60):
    """Solve one instant of a mechanism in absolute coordinates.

    Parameters
    ----------
    spec_path : str or Path
        The spec (``.toml`` or ``.json``, schema of ``docs/spec.md``). Its ``[instant]``
        section is not used; the caller gives the state.
    pose_guess : dict
        body -> (x, y, theta): an approximate pose of every moving body (frame origin
        [m] and frame angle [rad]); it picks the assembly branch.
    drivers : dict
        driver -> value: a body's angle [rad] or a prismatic joint's displacement ``s`` [m]
        (``P = Q + s u``). Numbers or expression strings (``"pi/2"``). If the spec has a
        ``[drivers] list`` the keys must be exactly those drivers.
    rates : dict
        driver -> rate [rad/s or m/s], same keys as ``drivers``.
    params : dict, optional
        Parameter overrides, name -> number or expression string.
    dps : int
        Decimal digits wanted; the work is done with ``dps + GUARD_DIGITS``.
    max_iter : int
        Maximum Newton iterations for the position analysis.

    Returns
    -------
    dict
        ``theta``, ``omega``, ``alpha``: body -> angle [rad], angular velocity [rad/s],
        angular acceleration [rad/s^2] (angles stay near the guess: not wrapped);
        ``driver_acc``: driver -> acceleration (the body's alpha, or ``s''`` [m/s^2]);
        ``reactions``: joint name -> (Fx, Fy) for a revolute, (Fx, Fy, Mz) for a prismatic
        joint, (Fx, Fy, Fn) for a gear: what the second-listed body exerts on the
        first-listed body, world frame [N, N m]; a prismatic ``Mz`` is the moment about
        the slider point ``P``; a gear's force acts at the pitch point, ``Fn`` its normal
        magnitude (see the module's docstring);
        ``kinetic_energy`` [J];
        ``pose``: body -> (x, y, theta); ``velocity``: body -> (xdot, ydot, omega);
        ``acceleration``: body -> (xddot, yddot, alpha) (frame origin);
        ``centre``: body -> world (x, y) of the centre of mass;
        ``driver_pos``, ``driver_rate``: driver -> value, rate;
        ``multipliers``: joint name -> tuple of its Lagrange multipliers;
        ``params``: name -> value. All numbers are mpf carrying ``dps + GUARD_DIGITS``
        digits (compare them inside ``mp.workdps(...)``: mpmath rounds even a unary minus
        to the current global precision).

    Raises
    ------
    ConvergenceError, SingularSystemError, SpecFormatError, ValueError
    """
    with mp.workdps(dps + GUARD_DIGITS):
        model = load_model(spec_path, params)
        ev = model.evaluator
        if set(drivers) != set(rates):
            raise ValueError(f"drivers {sorted(drivers)} and rates {sorted(rates)} differ")
        if model.drivers is not None and set(model.drivers) != set(drivers):
            raise ValueError(f"the spec's drivers are {model.drivers}, got {sorted(drivers)}")
        drv = _driver_values(model, ev, drivers, "drivers")
        rts = _driver_values(model, ev, {k: rates[k] for k in drivers}, "rates")

        index = {b: 3 * i for i, b in enumerate(model.bodies)}
        missing = set(model.bodies) - set(pose_guess)
        if missing:
            raise ValueError(f"pose_guess lacks bodies {sorted(missing)}")
        z = [mpf(0)] * (3 * len(index))
        for b, i in index.items():
            g = pose_guess[b]
            for k in range(3):
                z[i + k] = to_mpf(g[k])

        tol_rel = mpf(10) ** (-(dps + GUARD_DIGITS - 8))
        z = _position(model, index, z, drv, dps, max_iter, tol_rel)
        zd = _velocity(model, index, z, drv, rts, tol_rel)
        st = State(model, index, z, zd)
        zdd, lam = _accelerations(model, index, st, tol_rel)
        out = _outputs(model, index, st, drv, z, zd, zdd, lam)
        out["params"] = ev.params()
        return out


def _position(model, index, z, drv, dps, max_iter, tol_rel):
    """The pose: Newton's method on the constraint and driver rows from the guess ``z``."""
    N = len(z)

    def residual(zz):
        st = State(model, index, zz)
        return constraint_rows(model, st, index) + driver_rows(model, st, index, drv)

    rows = residual(z)
    if len(rows) != N:
        raise SingularSystemError(
            f"{len(rows)} constraint + driver rows for {N} coordinates: not a square system")
    lengths = [abs(x) for p in model.ground.values() for x in p]
    lengths += [abs(x) for b in model.bodies.values() for p in b.points.values() for x in p]
    Lscale = max(lengths + [abs(x) for x in z] + [mpf(1)])
    step_tol = mpf(10) ** (-(dps + 2)) * Lscale
    res_tol = mpf(10) ** (-(dps + 4)) * Lscale

    def rnorm(rr):
        return max(abs(r[0]) for r in rr)

    for _it in range(max_iter):
        r0 = rnorm(rows)
        A = dense(rows, N)
        dz = solve_linear(A, [-r[0] for r in rows], "position Newton step", tol_rel)
        t = mpf(1)
        for _ls in range(30):
            z_new = [z[i] + t * dz[i] for i in range(N)]
            rows_new = residual(z_new)
            if rnorm(rows_new) < r0 or r0 <= res_tol:
                break
            t /= 2
        z, rows = z_new, rows_new
        # Near a dead centre rounding noise in the residual is amplified into the
        # steps by the Jacobian's condition number: a residual deep below the
        # tolerance is converged even when the last step is not below step_tol.
        if rnorm(rows) <= res_tol and (max(abs(x) for x in dz) * t <= step_tol
                                       or rnorm(rows) <= res_tol * mpf(10) ** -6):
            return z
    raise ConvergenceError(
        f"position Newton did not converge in {max_iter} iterations "
        f"(residual {mpmath.nstr(rnorm(rows), 5)})")


def _velocity(model, index, z, drv, rts, tol_rel):
    """The velocities: the constraint rows' Jacobian with the driver rows, times ``zd``,
    equals the drivers' rates."""
    st = State(model, index, z)
    crow = constraint_rows(model, st, index)
    drow = driver_rows(model, st, index, drv)
    A = dense(crow + drow, len(z))
    rhs = [mpf(0)] * len(crow) + [rts[k] for k in drv]
    return solve_linear(A, rhs, "velocity analysis", tol_rel)


def _accelerations(model, index, st, tol_rel):
    """The accelerations and multipliers from the KKT system (the module's docstring)."""
    N = 3 * len(index)
    crow = constraint_rows(model, st, index, with_gamma=True)
    mrows = len(crow)
    C = dense(crow, N)
    K = N + mrows
    KKT = [[mpf(0)] * K for _ in range(K)]
    Q = generalized_loads(model, st, index, N)
    for b, i in index.items():
        body = model.bodies[b]
        m, JC = body.m, body.JC
        r = st.r(b, body.c)
        Jr = perp(r)
        KKT[i][i] += m
        KKT[i + 1][i + 1] += m
        KKT[i][i + 2] += m * Jr[0]
        KKT[i + 1][i + 2] += m * Jr[1]
        KKT[i + 2][i] += m * Jr[0]
        KKT[i + 2][i + 1] += m * Jr[1]
        KKT[i + 2][i + 2] += JC + m * dot(r, r)
        w2 = st.w[b] ** 2
        Q[i] += m * w2 * r[0]
        Q[i + 1] += m * w2 * r[1]
    for ri in range(mrows):
        for col in range(N):
            if C[ri][col] != 0:
                KKT[N + ri][col] = C[ri][col]
                KKT[col][N + ri] = C[ri][col]
    rhs = Q + [-row[2] for row in crow]
    sol = solve_linear(KKT, rhs, "KKT system (accelerations and multipliers)", tol_rel)
    return sol[:N], sol[N:]


def _outputs(model, index, st, drv, z, zd, zdd, lam):
    """The result dictionary of :func:`solve` (without ``params``)."""
    out = {"theta": {}, "omega": {}, "alpha": {}, "pose": {}, "velocity": {},
           "acceleration": {}, "centre": {}, "driver_acc": {}, "driver_pos": {},
           "driver_rate": {}, "reactions": {}, "multipliers": {}}
    T = mpf(0)
    for b, i in index.items():
        out["theta"][b], out["omega"][b], out["alpha"][b] = z[i + 2], zd[i + 2], zdd[i + 2]
        out["pose"][b] = (z[i], z[i + 1], z[i + 2])
        out["velocity"][b] = (zd[i], zd[i + 1], zd[i + 2])
        out["acceleration"][b] = (zdd[i], zdd[i + 1], zdd[i + 2])
        body = model.bodies[b]
        out["centre"][b] = st.pos(b, body.c)
        vc = st.vel(b, body.c)
        T += (body.m * dot(vc, vc) + body.JC * st.w[b] ** 2) / 2
    out["kinetic_energy"] = T

    drow = driver_rows(model, st, index, drv, with_gamma=True)
    for (name, value), (val, jac, gamma) in zip(drv.items(), drow):
        out["driver_pos"][name] = val + value
        out["driver_rate"][name] = mpmath.fsum(c * zd[k] for k, c in jac.items())
        out["driver_acc"][name] = mpmath.fsum(c * zdd[k] for k, c in jac.items()) + gamma

    pos = 0
    for jt in model.joints:
        mult = tuple(lam[pos:pos + jt.rows])
        pos += jt.rows
        out["multipliers"][jt.name] = mult
        if jt.kind == "revolute":
            out["reactions"][jt.name] = (-mult[0], -mult[1])
        elif jt.kind == "prismatic":
            n = st.r(jt.b, jt.n)
            out["reactions"][jt.name] = (-mult[1] * n[0], -mult[1] * n[1], -mult[0])
    for jt in model.joints:
        if jt.kind == "gear":
            gear_reaction(st, jt, out["multipliers"][jt.name][0], out["reactions"])
    return out
