"""The static runtime of reducedmech's generated NumPy modules.

This file is the same, byte for byte, beside every generated module: the position
analysis (Newton's method), the forward dynamics and the fixed-step RK4 law of motion,
written once for every mechanism, and the helpers of the generated functions. A
generated module describes itself to it by a :class:`Mechanism` (its kernels, sizes,
tolerances and status codes) and calls it from thin wrappers. Needs numpy only.
"""

import math

import numpy as np

#: The interface version; a generated module refuses a runtime of another one.
API = 4


class SingularPoseError(ArithmeticError):
    """No answer within ACCURACY_BOUND: the loops lose a constraint at this pose, the
    drivers' rates do not determine the motion (moving, at a dead centre of the drivers),
    or the mass matrix on the constraint manifold is singular."""


class AssemblyError(ArithmeticError):
    """The position analysis did not converge: the loops cannot close."""


class Mechanism:
    """What the runtime needs of a generated module.

    The kernels are called as ``residual(x, p)``, ``newton_step(x, p)``,
    ``pose_check(x, p)``, ``accelerations_driver_chart(x, qd, p, t)``,
    ``constraint_jacobian(x, p)``, ``augmented(x, xd, p, t)`` and ``closed_form(x, p)``
    (``p`` is None in a folded build); ``n_closed`` counts the closed-form groups and
    ``closed_complete`` says whether they are every group; ``dep_is_angle`` marks the dependent coordinates that are angles; the
    tolerances are those of the module's constants; ``ok``, ``singular``, ``no_inertia``,
    ``assembly_failed`` and ``branch`` its status codes.
    """

    def __init__(self, **fields):
        self.__dict__.update(fields)
        self.dep_is_angle = np.array(self.dep_is_angle, dtype=bool).reshape(-1)
        self.dep_is_angle_1 = [bool(a) for a in self.dep_is_angle]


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
        raise SingularPoseError(
            "singular pose: the loops lose a constraint here, or the drivers' rates do not determine the motion "
            "to ACCURACY_BOUND (docs/method.md section 13)" if status == m.singular else
            "the mass matrix on the constraint manifold is singular here (a part moves without inertia)")


def one_state(arrays, scalars=()):
    """The inputs of one state as flat lists of numbers (1-D arrays, lists or tuples of
    numbers; scalars as numbers), or None for anything else (a batch: the NumPy path)."""
    out = []
    for a in arrays:
        kind = type(a)
        if kind is np.ndarray:
            if a.ndim != 1:
                return None
            out.append(a.tolist())
        elif (kind is list or kind is tuple) and a and type(a[0]) in _NUMBERS:
            out.append(a)
        else:
            return None
    for v in scalars:
        if type(v) in _NUMBERS:
            out.append(v)
        elif type(v) is np.ndarray and v.ndim == 0:
            out.append(float(v))
        else:
            return None
    return out


_NUMBERS = (float, int, np.float64)


def call_one(fn, args):
    """``fn(*args)`` on plain floats, or None where Python's floats refuse what NumPy's
    arrays allow (a division by zero, an overflow, a domain error, a wrong length): the
    NumPy path then gives the status of that state."""
    try:
        return fn(*args)
    except (ArithmeticError, ValueError, TypeError, IndexError):
        return None


def finish_one(m, out, shapes):
    """The results of a one-state call as the NumPy path gives them: arrays (NumPy
    scalars for a scalar field) and ``status``; a nonzero status raises."""
    values, status = out
    if status:
        raise_for(m, status)
    res = []
    for v, shape in zip(values, shapes):
        n = len(shape)
        res.append(np.array(v) if n == 1 else np.float64(v[0]) if n == 0 else np.array(v).reshape(shape))
    res.append(_OK)
    return tuple(res)


_OK = np.int32(0)


def _rows(a, batch, n):
    """``a`` (..., n) broadcast to ``batch`` and flattened to (count(batch), n)."""
    return np.broadcast_to(a, batch + (n,)).reshape(count(batch), n)


#: The closed form closes the loops to rounding while every coordinate is at most this in
#: magnitude [rad or m] (reducedmech.tolerances.CLOSED_FORM_MAX); beyond, the acceptance
#: test of the position analysis decides.
CLOSED_FORM_MAX = 1e4


def solve_position(m, drivers, guess, p, max_iter):
    """Position analysis (docs/codegen.md): the closed form of the groups that are dyads,
    on the assembly branch of ``guess`` (the kernel ``closed_form``), and where that does
    not answer (a group near its dead centre, a group without a closed form) Newton's
    method on the loop closure, from the guess or from the closed form of the other
    groups. The closed form's ASSEMBLY_FAILED (a dyad cannot reach) is final.

    Each Newton iteration takes the Newton step at ``x`` (``newton_step``: the step, the squared
    residual norm and the length scale) and stops when the residual's norm is at most
    NEWTON_STOP_TOL times the length scale, when the step is at most STEP_TOL (1 + max|x|),
    or when an unshortened step ``d`` after an unshortened step ``d_prev`` (both in rad, and
    in length scales for displacements) leaves an error ``d (d / d_prev)^2`` of quadratic
    convergence at most NEWTON_STOP_TOL. Angle steps are shortened to MAX_ANGLE_STEP.
    Then the acceptance test: every coordinate finite, every residual at most
    RESIDUAL_TOL times the length scale. Returns ``x`` and ``status``. One state runs on
    plain floats (:func:`_solve_position_1`), the same steps and tests.
    """
    one = one_state((drivers, guess) if p is None else (drivers, guess, p))
    if one is not None:
        out = _solve_position_1(m, one[0], one[1], None if p is None else one[2], max_iter)
        if out is not None:
            x, status = out
            raise_for(m, status)
            return np.array(x), _OK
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
    closed = np.zeros(n, dtype=bool)  # answered by the closed form alone
    if m.n_closed:
        solved, st = m.closed_form(x, pf)
        st = np.asarray(st).reshape(n)
        take = (st == m.ok) & np.all(np.isfinite(x[:, :s]), axis=-1)
        x[take, s:] = np.asarray(solved).reshape(n, ndep)[take]
        cannot = st == m.assembly_failed
        failed |= cannot
        active &= ~cannot
        if m.closed_complete:
            closed = take & np.all(np.abs(x) <= CLOSED_FORM_MAX, axis=-1)
            active &= ~closed
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for _ in range(max_iter if active.any() else 0):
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
    status = np.where(~failed & (closes | closed), m.ok, status).astype(np.int32)
    x[status != m.ok] = np.nan
    x = x.reshape(batch + (s + ndep,))
    status = status.reshape(batch)
    if batch == ():
        raise_for(m, status)
    return x, status[()]


_ndarray = np.ndarray
_array = np.array


def _flat(a):
    return np.asarray(a, dtype=float)


def accelerations(m, x, qd, p, t):
    """Exact driver and body accelerations at assembled poses: the driver chart's closed
    form, and where it reports SINGULAR, the augmented equations in all coordinates
    (:func:`augmented_accelerations`). Returns ``acc, eps, status``. One state (1-D
    inputs) runs on plain floats where the driver chart answers."""
    status = m.singular  # until the driver chart answers on plain floats
    try:
        if type(x) is _ndarray and type(qd) is _ndarray and type(t) is float and x.ndim == 1 and qd.ndim == 1 and (
                p is None or type(p) is _ndarray and p.ndim == 1):  # the common one-state call, checked cheaply
            values, status = m.accelerations_driver_chart_1(
                x.tolist(), qd.tolist(), None if p is None else p.tolist(), t)
        else:
            one = one_state((x, qd) if p is None else (x, qd, p), (t,))
            if one is not None:
                if p is None:
                    one.insert(2, None)
                values, status = m.accelerations_driver_chart_1(*one)
    except (ArithmeticError, ValueError, TypeError, IndexError):
        pass  # Python's floats refuse: the NumPy path gives the status
    if not status:
        return _array(values[0]), _array(values[1]), _OK
    if status != m.singular:
        raise_for(m, status)
    x, qd, t = _flat(x), _flat(qd), _flat(t)
    nd, nc = m.n_drivers, m.n_drivers + m.n_dep
    shapes = [x.shape[:-1], qd.shape[:-1], t.shape]
    if p is not None:
        p = _flat(p)
        shapes.append(p.shape[:-1])
    batch = np.broadcast_shapes(*shapes)
    n = count(batch)
    X, V = _rows(x, batch, nc), _rows(qd, batch, nd)
    P = None if p is None else _rows(p, batch, p.shape[-1])
    T = np.broadcast_to(t, batch).reshape(n)
    acc, eps, status = m.accelerations_driver_chart(X, V, P, T)
    acc = np.array(acc, dtype=float).reshape(n, nd)
    eps = np.array(eps, dtype=float).reshape(n, m.n_bodies)
    status = np.array(status, dtype=np.int32).reshape(n)
    redo = status == m.singular
    if redo.any():
        a2, e2, s2 = augmented_accelerations(m, X[redo], V[redo], None if P is None else P[redo], T[redo])
        acc[redo], eps[redo], status[redo] = a2, e2, s2
    acc[status != m.ok] = np.nan
    eps[status != m.ok] = np.nan
    status = status.reshape(batch)
    if batch == ():
        raise_for(m, status)
    return acc.reshape(batch + (nd,)), eps.reshape(batch + (m.n_bodies,)), status[()]


def equilibrated_cond(A):
    """2-norm condition numbers of the matrices ``A`` (k, r, c) with their columns scaled
    to unit length (``inf`` where singular)."""
    if A.shape[-1] == 0 or A.shape[-2] == 0:
        return np.ones(A.shape[0])
    norms = np.linalg.norm(A, axis=-2)
    B = A / np.where(norms > 0, norms, 1.0)[:, None, :]
    B = np.where(np.isfinite(B), B, 0.0)
    sv = np.linalg.svd(B, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = sv[:, 0] / sv[:, -1]
    return np.where((norms > 0).all(axis=-1) & np.isfinite(k), k, np.inf)


def _symmetric_scaling(M, J):
    """The diagonal scaling of the augmented system (docs/method.md section 13): each
    coordinate by its mass matrix row, ``1 / sqrt(max_j |M_cj|)`` (a coordinate without
    inertia takes the median of the others), each constraint row by its largest scaled
    Jacobian entry."""
    k, n = M.shape[0], M.shape[-1]
    mrow = np.max(np.abs(M), axis=-1, initial=0.0)
    good = mrow > 0
    dc = 1.0 / np.sqrt(np.where(good, mrow, 1.0))
    med = np.array([np.median(dc[i][good[i]]) if good[i].any() else 1.0 for i in range(k)])
    dc = np.where(good, dc, med[:, None])
    jr = np.max(np.abs(J) * dc[:, None, :], axis=-1, initial=0.0)
    dr = np.where(jr > 0, 1.0 / np.where(jr > 0, jr, 1.0), 1.0)
    return np.concatenate([dc, dr], axis=-1)


def _relative(err, values):
    """The largest error over the largest value, row-wise (0 for no error; inf where
    every value vanishes)."""
    e = np.max(err, axis=-1, initial=0.0)
    v = np.max(np.abs(values), axis=-1, initial=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(e == 0, 0.0, np.where(v > 0, e / np.where(v > 0, v, 1.0), np.inf))


def _solve(A, b, ok):
    """``A y = b`` row-wise where ``ok`` (NaN elsewhere)."""
    y = np.full(b.shape, np.nan)
    if ok.any():
        y[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
    return y


def _equilibrated(M, J):
    """The augmented matrix ``[M J^T; J 0]`` row-wise with its symmetric scaling applied
    (:func:`_symmetric_scaling`): ``As``, the scaling ``d`` and ``cond(As)``."""
    k, n, r = M.shape[0], M.shape[-1], J.shape[1]
    A = np.zeros((k, n + r, n + r))
    A[:, :n, :n] = M
    A[:, :n, n:] = np.swapaxes(J, -1, -2)
    A[:, n:, :n] = J
    d = _symmetric_scaling(M, J)
    As = A * d[:, :, None] * d[:, None, :]
    return As, d, equilibrated_cond(As)


def augmented_accelerations(m, x, qd, p, t):
    """The augmented route at ``k`` assembled poses ``x`` (k, n) with driver rates ``qd``
    (docs/method.md section 13): the dependent rates from ``Phi_D xd_D = -Phi_I qd``, the
    augmented system equilibrated and solved by LU, and its error estimate: ``u cond
    AUGMENTED_ERROR_FACTOR`` for the solve, plus (moving) twice the change of the answer
    when the dependent rates move by their own uncertainty along the worst direction of
    ``Phi_D``, and twice the change when every position moves by one unit of rounding
    (alternating signs). OK where the estimate is within ACCURACY_BOUND.
    Returns ``acc, eps, status``."""
    k, nd = x.shape[0], m.n_drivers
    n, r = nd + m.n_dep, m.n_rows
    u = m.unit_roundoff
    J = np.asarray(m.constraint_jacobian(x, p)[0], dtype=float).reshape(k, r, n)
    moving = np.any(qd != 0, axis=-1)
    xd = np.zeros((k, n))
    xd[:, :nd] = qd
    dep_cond = equilibrated_cond(J[:, :, nd:])
    rates_ok = ~moving | (dep_cond * u < 1.0)
    with np.errstate(all="ignore"):
        xd[:, nd:] = _solve(J[:, :, nd:], -(J[:, :, :nd] @ qd[..., None])[..., 0], moving & rates_ok)
    xd[~moving, nd:] = 0.0
    xd[~rates_ok] = 0.0

    M, h, gamma, grad, _ = m.augmented(x, xd, p, t)
    M, grad = np.asarray(M, dtype=float).reshape(k, n, n), np.asarray(grad, dtype=float).reshape(k, -1, n)
    As, d, cond = _equilibrated(M, J)
    solvable = rates_ok & (m.augmented_error_factor * u * cond <= m.accuracy_bound)

    def rhs(h, gamma):
        return np.concatenate([np.asarray(h, dtype=float).reshape(k, n), -np.asarray(gamma, dtype=float).reshape(k, r)],
                              axis=-1) * d

    def change(x2, xd2, rows):
        """Twice the relative change of the answer at ``rows`` when the state moves to
        (x2, xd2), through the same factored system."""
        _, h2, gamma2, _, _ = m.augmented(x2, xd2, p, t)
        xdd2 = (_solve(As, rhs(h2, gamma2), rows) * d)[:, :n]
        eps2 = (grad @ xdd2[..., None])[..., 0]
        return np.where(rows, 2 * np.maximum(_relative(np.abs(xdd2[:, :nd] - xdd[:, :nd]), xdd[:, :nd]),
                                             _relative(np.abs(eps2 - eps), eps)), 0.0)

    with np.errstate(all="ignore"):
        ys = _solve(As, rhs(h, gamma), solvable)
        xdd = (ys * d)[:, :n]
        eps = (grad @ xdd[..., None])[..., 0]
        err = (m.augmented_error_factor * u * cond * np.max(np.abs(ys), axis=-1, initial=0.0))[:, None] * d[:, :n]
        est = np.maximum(_relative(err[:, :nd], xdd[:, :nd]), _relative((np.abs(grad) @ err[..., None])[..., 0], eps))
        if r and (moving & solvable).any():
            Jd = J[:, :, nd:]
            norms = np.linalg.norm(Jd, axis=-2)
            norms = np.where(norms > 0, norms, 1.0)
            vt = np.linalg.svd(np.where(np.isfinite(Jd), Jd, 0.0) / norms[:, None, :])[2]
            worst = vt[:, -1, :] / norms
            size = u * dep_cond * np.linalg.norm(xd[:, nd:], axis=-1) / np.maximum(np.linalg.norm(worst, axis=-1),
                                                                                  1e-300)
            xd2 = xd.copy()
            xd2[:, nd:] += np.where(moving, size, 0.0)[:, None] * worst
            est = est + change(x, xd2, moving & solvable)
        # the rounding of the positions (as received, and in every sine and length
        # computed from them): every coordinate moved by one unit, alternating signs
        check = solvable & (est <= m.accuracy_bound)
        if check.any():
            x2 = x + u * np.maximum(np.abs(x), 1.0) * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
            est = est + change(x2, xd, check)
    status = np.where(est <= m.accuracy_bound, m.ok, m.singular).astype(np.int32)
    full_rank = equilibrated_cond(J) * 1e3 * u < 1.0 if r else np.ones(k, dtype=bool)
    status = np.where(rates_ok & ~solvable & full_rank, m.no_inertia, status)
    return xdd[:, :nd], eps, status


def _solve_position_1(m, drivers, guess, p, max_iter):
    """:func:`solve_position` for one state on plain floats: ``(x, status)``, or None
    where Python's floats refuse (the NumPy path then answers)."""
    nd = len(drivers)
    x = [float(v) for v in drivers] + [float(v) for v in guess]
    status, failed, scale, prev = m.assembly_failed, False, math.nan, 0.0
    angle = m.dep_is_angle_1
    if m.n_closed:
        out = call_one(m.closed_form_1, (x, p))
        if out is None:
            return None
        values, st = out
        if st == m.assembly_failed:
            return [math.nan] * len(x), st
        if st == m.ok and all(abs(v) < math.inf for v in x[:nd]):
            x[nd:] = values[0]
            if m.closed_complete and all(abs(v) <= CLOSED_FORM_MAX for v in x):
                return x, m.ok
    for _ in range(max_iter):
        out = call_one(m.newton_step_1, (x, p))
        if out is None:
            return None
        values, st = out
        if st:
            status, failed = st, True
            break
        step, resid, scale = values[0], values[1][0], values[2][0]
        stop = m.newton_stop_tol * scale
        if not resid > stop * stop:  # at rounding level, or not finite
            break
        big = 0.0
        for a, v in zip(angle, step):
            if a and abs(v) > big:
                big = abs(v)
        factor = m.max_angle_step / big if big > m.max_angle_step else 1.0
        d = dmax = 0.0
        for i, v in enumerate(step):
            di = abs(factor * v)
            x[nd + i] += factor * v
            if not di <= dmax:  # NaN-safe
                dmax = di
            w = di if angle[i] else di / scale
            if not w <= d:
                d = w
        xmax = 0.0
        for v in x:
            if abs(v) > xmax:
                xmax = abs(v)
        if dmax <= m.step_tol * (1.0 + xmax):
            break
        if factor == 1.0 and prev > 0.0 and d * (d / prev) * (d / prev) <= m.newton_stop_tol:
            break
        prev = d if factor == 1.0 else 0.0
    if not failed:
        out = call_one(m.residual_1, (x, p))
        if out is None:
            return None
        phi = out[0][0]
        status = m.ok if (abs(scale) < math.inf and all(abs(v) <= m.residual_tol * scale for v in phi)
                          and all(abs(v) < math.inf for v in x)) else m.assembly_failed
    if status != m.ok:
        x = [math.nan] * len(x)
    return x, status


def forward(m, drivers, qd, guess, p, t):
    """Forward dynamics from the drivers alone: position analysis, then the exact
    accelerations. Returns ``x, acc, eps, status``."""
    x, status = solve_position(m, drivers, guess, p, m.newton_max_iter)
    acc, eps, st = accelerations(m, x, qd, p, t)
    if status is _OK and st is _OK:  # one state (a nonzero status raised)
        return x, acc, eps, _OK
    status = np.where(np.asarray(status) != m.ok, status, st)
    if np.ndim(status) and np.ndim(x) > 1:
        x = np.where((np.asarray(status) != m.ok)[..., None], np.nan, x)
    return x, acc, eps, status[()]


def _jacobian(m, x, p):
    k, n = x.shape[0], m.n_drivers + m.n_dep
    return np.asarray(m.constraint_jacobian(x, p)[0], dtype=float).reshape(k, m.n_rows, n)


def _rates(m, x, qd, p):
    """All coordinates' rates from the drivers' (``Phi_D xd_D = -Phi_I qd``) and the
    equilibrated condition number of ``Phi_D`` (inf where singular), row-wise."""
    nd, k = m.n_drivers, x.shape[0]
    xd = np.zeros((k, nd + m.n_dep))
    xd[:, :nd] = qd
    if not m.n_rows:
        return xd, np.ones(k)
    J = _jacobian(m, x, p)
    cond = equilibrated_cond(J[:, :, nd:])
    ok = cond * m.unit_roundoff < 1.0
    with np.errstate(all="ignore"):
        xd[:, nd:] = _solve(J[:, :, nd:], -(J[:, :, :nd] @ qd[..., None])[..., 0], ok)
    return xd, np.where(ok, cond, np.inf)


def _all_accelerations(m, t, x, xd, p):
    """All coordinates' accelerations from the augmented system at (x, xd), row-wise,
    and where they exist (the solve meets ACCURACY_BOUND)."""
    k, n, r = x.shape[0], m.n_drivers + m.n_dep, m.n_rows
    J = _jacobian(m, x, p)
    M, h, gamma, _, _ = m.augmented(x, xd, p, t)
    As, d, cond = _equilibrated(np.asarray(M, dtype=float).reshape(k, n, n), J)
    ok = m.augmented_error_factor * m.unit_roundoff * cond <= m.accuracy_bound
    b = np.concatenate([np.asarray(h, dtype=float).reshape(k, n), -np.asarray(gamma, dtype=float).reshape(k, r)],
                       axis=-1)
    with np.errstate(all="ignore"):
        return (_solve(As, b * d, ok) * d)[:, :n], ok


def _project(m, x, xd, p, scale):
    """Back onto the constraint manifold after a step in all coordinates: positions by
    minimum-norm Newton steps ``x -= Phi_x^T (Phi_x Phi_x^T)^-1 Phi``, then rates by
    ``xd -= Phi_x^T (Phi_x Phi_x^T)^-1 Phi_x xd``; returns where the loops close."""
    k = x.shape[0]
    if not m.n_rows:
        return x, xd, np.ones(k, dtype=bool)
    x, xd = x.copy(), xd.copy()
    active = np.ones(k, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(m.newton_max_iter):
            phi = np.asarray(m.residual(x, p)[0], dtype=float).reshape(k, -1)
            active &= ~(np.max(np.abs(phi), axis=-1) <= m.newton_stop_tol * scale)
            if not active.any():
                break
            J = _jacobian(m, x, p)
            G = J @ np.swapaxes(J, -1, -2)
            ok = active & np.isfinite(G).all(axis=(-1, -2)) & (np.abs(np.linalg.det(np.where(
                np.isfinite(G), G, 0.0))) > 0)
            z = _solve(G, phi, ok)
            x = np.where(ok[:, None], x - (np.swapaxes(J, -1, -2) @ np.nan_to_num(z)[..., None])[..., 0], x)
            active &= ok
        phi = np.asarray(m.residual(x, p)[0], dtype=float).reshape(k, -1)
        closed = np.max(np.abs(phi), axis=-1) <= m.residual_tol * scale
        J = _jacobian(m, x, p)
        G = J @ np.swapaxes(J, -1, -2)
        z = _solve(G, (J @ xd[..., None])[..., 0], closed)
        xd = xd - (np.swapaxes(J, -1, -2) @ np.nan_to_num(z)[..., None])[..., 0]
    return x, xd, closed


def _step_all(m, t, dt, X, XD, A0, p, scale):
    """One RK4 step of ``dt`` in all coordinates (the augmented accelerations at every
    stage), then back onto the manifold. Returns ``X, XD, ok``."""
    v2 = XD + dt / 2 * A0
    a2, ok2 = _all_accelerations(m, t + dt / 2, X + dt / 2 * XD, v2, p)
    v3 = XD + dt / 2 * a2
    a3, ok3 = _all_accelerations(m, t + dt / 2, X + dt / 2 * v2, v3, p)
    v4 = XD + dt * a3
    a4, ok4 = _all_accelerations(m, t + dt, X + dt * v3, v4, p)
    X1 = X + dt / 6 * (XD + 2 * v2 + 2 * v3 + v4)
    XD1 = XD + dt / 6 * (A0 + 2 * a2 + 2 * a3 + a4)
    X1, XD1, closed = _project(m, X1, XD1, p, scale)
    return X1, XD1, ok2 & ok3 & ok4 & closed


def simulate_rk4(m, drivers0, qd0, guess, p, t0, dt, nsteps, progress=None):
    """Law of motion by the classical fixed-step Runge-Kutta method (order 4). In the
    drivers' chart (every stage does the position analysis, warm-started from the last
    dependent coordinates, and the exact accelerations) while the condition number of its
    dependent block stays below RK4_SWITCH_COND and no block's determinant changes
    sign; else, from the step's start, in all coordinates (the augmented accelerations,
    a projection back onto the loop closure after each step) until that condition is
    below RETURN_COND, when the drivers' chart takes over again with its determinants'
    signs as they are then. A state whose status turns nonzero stops there. Returns ``t,
    x, xd, acc, chart, status, done`` (``xd``: all coordinates' rates; chart: 0 the
    drivers', 1 all coordinates). ``progress``: None, or a callable given the time
    reached after every step (a progress bar's; it does not change the steps)."""
    q = np.asarray(drivers0, dtype=float)
    v = np.asarray(qd0, dtype=float)
    g = np.asarray(guess, dtype=float)
    s, ndep = q.shape[-1], g.shape[-1]
    nc = s + ndep
    batch = np.broadcast_shapes(q.shape[:-1], v.shape[:-1], g.shape[:-1])
    q, v, g = _rows(q, batch, s).copy(), _rows(v, batch, s).copy(), _rows(g, batch, ndep).copy()
    k = q.shape[0]
    X = np.full((nsteps + 1, k, nc), np.nan)
    XD = np.full((nsteps + 1, k, nc), np.nan)
    ACC = np.full((nsteps + 1, k, s), np.nan)
    CHART = np.full((nsteps + 1, k), np.nan)
    status = np.zeros(k, dtype=np.int32)
    done = np.zeros(k, dtype=np.int64)

    def stage(t, q, v, g):
        x, st = solve_position(m, q, g, p, m.newton_max_iter)
        acc, _, st2 = accelerations(m, x, v, p, t)
        return x, acc, np.where(st != m.ok, st, st2)

    def signs(x):
        return np.sign(m.pose_check(x, p)[0])

    x, acc, st = stage(t0, q, v, g)
    status = np.where(status == m.ok, st, status)
    sign0 = signs(x)
    scale = np.asarray(m.pose_check(x, p)[3], dtype=float).reshape(k)
    xd, cond = _rates(m, np.nan_to_num(x), v, p)
    chart = (cond > m.chart_switch_cond) & (status == m.ok)
    xdd = np.zeros((k, nc))
    if chart.any():
        xdd[chart], ok = _all_accelerations(m, t0, x[chart], xd[chart], p)
        status[chart] = np.where(ok, status[chart], m.singular)
    X[0], XD[0], ACC[0], CHART[0] = x, xd, acc, chart
    for n in range(nsteps):
        active = status == m.ok
        if not active.any():
            break
        t = t0 + n * dt
        # The drivers' chart.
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
        xd_new, cond = _rates(m, np.nan_to_num(x_new), v_new, p)
        good = (st == m.ok) & np.all(signs(x_new) == sign0, axis=-1) & (cond <= m.chart_switch_cond)
        # Where the drivers' chart fails or is about to: the step again in all coordinates.
        redo = active & (chart | ~good)
        enter = redo & ~chart
        if enter.any():
            xdd[enter], ok = _all_accelerations(m, t, x[enter], xd[enter], p)
            status[enter] = np.where(ok, status[enter], m.singular)
            redo &= status == m.ok
        if redo.any():
            X1, XD1, ok = _step_all(m, t, dt, x[redo], xd[redo], xdd[redo], p, scale[redo])
            A1, ok1 = _all_accelerations(m, t + dt, X1, XD1, p)
            ok &= ok1
            x_new[redo], xd_new[redo], acc_new[redo] = X1, XD1, A1[:, :s]
            q_new[redo], v_new[redo] = X1[:, :s], XD1[:, :s]
            xdd[redo] = A1
            status[redo] = np.where(ok, m.ok, m.singular)
        chart = np.where(redo, True, chart)
        ok = active & (status == m.ok)
        back = ok & chart & (_rates(m, np.nan_to_num(x_new), v_new, p)[1] < m.return_cond)
        if back.any():
            sign0[back] = signs(x_new[back])
        chart = chart & ~back
        status = np.where(active & ~redo, st, status)
        ok = active & (status == m.ok)
        q = np.where(ok[:, None], q_new, q)
        v = np.where(ok[:, None], v_new, v)
        x = np.where(ok[:, None], x_new, x)
        xd = np.where(ok[:, None], xd_new, xd)
        acc = np.where(ok[:, None], acc_new, acc)
        X[n + 1][ok], XD[n + 1][ok], ACC[n + 1][ok] = x_new[ok], xd_new[ok], acc_new[ok]
        CHART[n + 1][ok] = chart[ok]
        done += ok
        if progress is not None:
            progress(t + dt)
    t = t0 + dt * np.arange(nsteps + 1)
    return (t, X.reshape((nsteps + 1,) + batch + (nc,)), XD.reshape((nsteps + 1,) + batch + (nc,)),
            ACC.reshape((nsteps + 1,) + batch + (s,)), CHART.reshape((nsteps + 1,) + batch)[()],
            status.reshape(batch)[()], done.reshape(batch)[()])
