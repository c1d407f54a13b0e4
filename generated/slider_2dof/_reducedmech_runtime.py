"""The static runtime of reducedmech's generated NumPy modules.

This file is the same, byte for byte, beside every generated module: the position
analysis (Newton's method), the forward dynamics and the fixed-step RK4 law of motion,
written once for every mechanism, and the helpers of the generated functions. A
generated module describes itself to it by a :class:`Mechanism` (its kernels, sizes,
tolerances and status codes) and calls it from thin wrappers. Needs numpy only.
"""

import numpy as np

#: The interface version; a generated module refuses a runtime of another one.
API = 1


class SingularPoseError(ArithmeticError):
    """The loop-closure Jacobian is singular (dead centre), or the drivers carry no inertia."""


class AssemblyError(ArithmeticError):
    """The position analysis did not converge: the loops cannot close."""


class Mechanism:
    """What the runtime needs of a generated module.

    The kernels are called as ``residual(x, p)``, ``newton_step(x, p)``,
    ``pose_check(x, p)`` and ``accelerations(x, qd, p, t)`` (``p`` is None in a folded
    build); ``dep_is_angle`` marks the dependent coordinates that are angles; the
    tolerances are those of the module's constants; ``ok``, ``singular``,
    ``assembly_failed`` and ``branch`` its status codes.
    """

    def __init__(self, **fields):
        self.__dict__.update(fields)
        self.dep_is_angle = np.array(self.dep_is_angle, dtype=bool).reshape(-1)


def count(batch):
    """The number of states in a batch shape (1 for one state)."""
    n = 1
    for k in batch:
        n *= k
    return n


def broadcast(arrays, scalars):
    """The inputs as float arrays and their common batch shape: returns
    ``(*arrays, *scalars, batch)``; arrays carry their last axis, scalars none."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    scalars = [np.asarray(s, dtype=float) for s in scalars]
    batch = np.broadcast_shapes(*[a.shape[:-1] for a in arrays], *[s.shape for s in scalars])
    return (*arrays, *scalars, batch)


def pack(values, batch, shape):
    """Stack scalar-or-array entries into an array of shape batch + shape."""
    out = np.empty(batch + (len(values),))
    for i, v in enumerate(values):
        out[..., i] = v
    return out.reshape(batch + shape)[()]


def finish(m, status, fields):
    """The results of a generated function: ``(*fields, status)``. For a batch the
    states with a nonzero status hold NaN; for one state a nonzero status raises."""
    if status.ndim == 0:
        raise_for(m, status)
    elif status.any():
        bad = status != m.ok
        for f in fields:
            f[bad] = np.nan
    return (*fields, status[()])


def raise_for(m, status):
    """Raise the error of a nonzero status of one state."""
    if status != m.ok:
        if status == m.assembly_failed:
            raise AssemblyError("the loops cannot close at these driver values")
        raise SingularPoseError("singular pose" if status == m.singular else "the drivers carry no inertia")


def _rows(a, batch, n):
    """``a`` (..., n) broadcast to ``batch`` and flattened to (count(batch), n)."""
    return np.broadcast_to(a, batch + (n,)).reshape(count(batch), n)


def solve_position(m, drivers, guess, p, max_iter):
    """Position analysis: Newton's method on the loop closure from ``guess`` (docs/codegen.md).

    Each iteration takes the Newton step at ``x`` (``newton_step``: the step, the squared
    residual norm and the length scale) and stops when the residual's norm is at most
    NEWTON_STOP_TOL times the length scale, when the step is at most STEP_TOL (1 + max|x|),
    or when an unshortened step ``d`` after an unshortened step ``d_prev`` (both in rad, and
    in length scales for displacements) leaves an error ``d (d / d_prev)^2`` of quadratic
    convergence at most NEWTON_STOP_TOL. Angle steps are shortened to MAX_ANGLE_STEP.
    Then the acceptance test: every coordinate finite, every residual at most
    RESIDUAL_TOL times the length scale. Returns ``x`` and ``status``.
    """
    drivers = np.asarray(drivers, dtype=float)
    guess = np.asarray(guess, dtype=float)
    s, ndep = drivers.shape[-1], guess.shape[-1]
    shapes = [drivers.shape[:-1], guess.shape[:-1]]
    if p is not None:
        p = np.asarray(p, dtype=float)
        shapes.append(p.shape[:-1])
    batch = np.broadcast_shapes(*shapes)
    n = count(batch)
    pf = None if p is None else _rows(p, batch, p.shape[-1])
    x = np.concatenate([_rows(drivers, batch, s), _rows(guess, batch, ndep)], axis=-1)
    status = np.full(n, m.assembly_failed, dtype=np.int32)
    failed = np.zeros(n, dtype=bool)  # a kernel reported a nonzero status
    active = np.ones(n, dtype=bool)
    scale = np.full(n, np.nan)
    prev = np.zeros(n)  # the last unshortened weighted step; 0: none
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(max_iter):
            step, resid, sc, st = m.newton_step(x, pf)
            kernel = active & (st != m.ok)
            status = np.where(kernel, st, status)
            failed |= kernel
            active &= ~kernel
            scale = np.where(active, sc, scale)
            stop = m.newton_stop_tol * sc
            # The residual at rounding level, or not finite (NaN or infinite input).
            active &= resid > stop * stop
            big = np.max(np.abs(np.where(m.dep_is_angle, step, 0.0)), axis=-1, initial=0.0)
            factor = np.where(big > m.max_angle_step, m.max_angle_step / np.where(big > 0.0, big, 1.0), 1.0)
            step = np.where(active[:, None], step * factor[:, None], 0.0)
            x[:, s:] += step
            w = np.where(m.dep_is_angle, 1.0, scale[:, None])  # rad, or length scales
            d = np.max(np.abs(step) / w, axis=-1, initial=0.0)
            dmax = np.max(np.abs(step), axis=-1, initial=0.0)
            xmax = np.max(np.abs(x), axis=-1, initial=0.0)
            quadratic = (factor == 1.0) & (prev > 0.0) & (d * (d / np.where(prev > 0.0, prev, 1.0)) ** 2
                                                          <= m.newton_stop_tol)
            active &= ~((dmax <= m.step_tol * (1.0 + xmax)) | quadratic)
            prev = np.where(factor == 1.0, d, 0.0)
            if not active.any():
                break
        phi = np.asarray(m.residual(x, pf)[0]).reshape(n, -1)
        closes = (np.all(np.abs(phi) <= m.residual_tol * scale[:, None], axis=-1) & np.isfinite(scale)
                  & np.all(np.isfinite(x), axis=-1))
    status = np.where(~failed & closes, m.ok, status).astype(np.int32)
    x[status != m.ok] = np.nan
    x = x.reshape(batch + (s + ndep,))
    status = status.reshape(batch)
    if batch == ():
        raise_for(m, status)
    return x, status[()]


def forward(m, drivers, qd, guess, p, t):
    """Forward dynamics from the drivers alone: position analysis, then the exact
    accelerations. Returns ``x, acc, eps, status``."""
    x, status = solve_position(m, drivers, guess, p, m.newton_max_iter)
    acc, eps, st = m.accelerations(x, qd, p, t)
    status = np.where(np.asarray(status) != m.ok, status, st)
    if np.ndim(status) and np.ndim(x) > 1:
        x = np.where((np.asarray(status) != m.ok)[..., None], np.nan, x)
    return x, acc, eps, status[()]


def simulate_rk4(m, drivers0, qd0, guess, p, t0, dt, nsteps):
    """Law of motion by the classical fixed-step Runge-Kutta method (order 4): every
    stage does the position analysis (warm-started from the last dependent coordinates)
    and the exact accelerations; a state whose status turns nonzero (singular pose,
    failed assembly, a change of sign of a Jacobian block's determinant: another assembly
    branch) stops there. Returns ``t, x, qd, acc, status, done``."""
    q = np.asarray(drivers0, dtype=float)
    v = np.asarray(qd0, dtype=float)
    g = np.asarray(guess, dtype=float)
    s, ndep = q.shape[-1], g.shape[-1]
    nc = s + ndep
    batch = np.broadcast_shapes(q.shape[:-1], v.shape[:-1], g.shape[:-1])
    q, v, g = _rows(q, batch, s).copy(), _rows(v, batch, s).copy(), _rows(g, batch, ndep).copy()
    k = q.shape[0]
    X = np.full((nsteps + 1, k, nc), np.nan)
    QD = np.full((nsteps + 1, k, s), np.nan)
    ACC = np.full((nsteps + 1, k, s), np.nan)
    status = np.zeros(k, dtype=np.int32)
    done = np.zeros(k, dtype=np.int64)

    def stage(t, q, v, g):
        x, st = solve_position(m, q, g, p, m.newton_max_iter)
        acc, _, st2 = m.accelerations(x, v, p, t)
        return x, acc, np.where(st != m.ok, st, st2)

    def signs(x):
        return np.sign(m.pose_check(x, p)[0])

    x, acc, st = stage(t0, q, v, g)
    status = np.where(status == m.ok, st, status)
    X[0], QD[0], ACC[0] = x, v, acc
    sign0 = signs(x)
    for n in range(nsteps):
        active = status == m.ok
        if not active.any():
            break
        t = t0 + n * dt
        x2, a2, s2 = stage(t + dt / 2, q + dt / 2 * v, v + dt / 2 * acc, x[:, s:])
        v2 = v + dt / 2 * acc
        x3, a3, s3 = stage(t + dt / 2, q + dt / 2 * v2, v + dt / 2 * a2, x2[:, s:])
        v3 = v + dt / 2 * a2
        x4, a4, s4 = stage(t + dt, q + dt * v3, v + dt * a3, x3[:, s:])
        v4 = v + dt * a3
        q_new = q + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v_new = v + dt / 6 * (acc + 2 * a2 + 2 * a3 + a4)
        x_new, acc_new, s1 = stage(t + dt, q_new, v_new, x4[:, s:])
        st = s2
        for s_ in (s3, s4, s1):
            st = np.where(st != m.ok, st, s_)
        flipped = (st == m.ok) & np.any(signs(x_new) != sign0, axis=-1)
        st = np.where(flipped, m.branch, st)
        status = np.where(active, st, status)
        ok = active & (st == m.ok)
        q = np.where(ok[:, None], q_new, q)
        v = np.where(ok[:, None], v_new, v)
        x = np.where(ok[:, None], x_new, x)
        acc = np.where(ok[:, None], acc_new, acc)
        X[n + 1][ok], QD[n + 1][ok], ACC[n + 1][ok] = x_new[ok], v_new[ok], acc_new[ok]
        done += ok
    t = t0 + dt * np.arange(nsteps + 1)
    return (t, X.reshape((nsteps + 1,) + batch + (nc,)), QD.reshape((nsteps + 1,) + batch + (s,)),
            ACC.reshape((nsteps + 1,) + batch + (s,)), status.reshape(batch)[()], done.reshape(batch)[()])
