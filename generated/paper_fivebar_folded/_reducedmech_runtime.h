/* _reducedmech_runtime.h: the static runtime of reducedmech's generated C modules.
 *
 * This file is the same, byte for byte, beside every generated module: the position
 * analysis (Newton's method), the forward dynamics, the batches and the fixed-step RK4
 * law of motion, written once for every mechanism. A generated NAME.c includes it and
 * calls it with a table of its own kernels, sizes, tolerances and status codes
 * (reducedmech_mechanism). Every function is static inline: modules linked into one
 * program share no symbol. C99, and C++ (the generated source compiles as both).
 * No allocation: the caller passes REDUCEDMECH_WORK(...) doubles of scratch space.
 */
#ifndef REDUCEDMECH_RUNTIME
/* The interface version; a generated module refuses a runtime of another one. */
#define REDUCEDMECH_RUNTIME 1

#include <math.h>
#include <stddef.h>

/* Scratch doubles for any entry point of a module with nd drivers, ndep dependent
 * coordinates, nb bodies, nr residual rows and nbl Jacobian blocks. */
#define REDUCEDMECH_WORK(nd, ndep, nb, nr, nbl) (13 * (nd) + 4 * (ndep) + (nb) + (nr) + 4 * (nbl) + 1)

/* What the runtime needs of a generated module. The kernels take p = NULL in a folded
 * build; accelerations takes t (0.0 for a mechanism without time). */
typedef struct reducedmech_mechanism {
    int (*residual)(const double *x, const double *p, double *phi);
    int (*newton_step)(const double *x, const double *p, double *step, double *resid, double *scale);
    int (*pose_check)(const double *x, const double *p, double *dets, double *sing, double *resid, double *scale);
    int (*accelerations)(const double *x, const double *qd, const double *p, double t, double *acc, double *eps);
    const int *dep_is_angle; /* per dependent coordinate: 1 an angle [rad], 0 a displacement [m] */
    int n_drivers, n_dep, n_bodies, n_rows, n_blocks;
    double residual_tol, newton_stop_tol, step_tol, max_angle_step;
    int newton_max_iter;
    int ok, singular, assembly_failed, branch; /* status codes */
} reducedmech_mechanism;

static inline void reducedmech_fill_nan(double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) v[i] = NAN;
}

/* Position analysis: Newton's method on the loop closure from guess (docs/codegen.md).
 * Each iteration takes the Newton step at x (newton_step: the step, the squared residual
 * norm, the length scale) and stops when the residual's norm is at most NEWTON_STOP_TOL
 * times the length scale, when the step is at most STEP_TOL (1 + max|x|), or when an
 * unshortened step d after an unshortened step d_prev (both in rad, and in length scales
 * for displacements) leaves an error d (d / d_prev)^2 of quadratic convergence at most
 * NEWTON_STOP_TOL. Angle steps are shortened to MAX_ANGLE_STEP. Then the acceptance
 * test: every coordinate finite, every residual at most RESIDUAL_TOL times the length
 * scale. Work: ndep + nr doubles. */
static inline int reducedmech_solve_position(const reducedmech_mechanism *m, const double *drivers,
                                             const double *guess, const double *p, double *x, double *work)
{
    const int nd = m->n_drivers, ndep = m->n_dep, nc = nd + ndep;
    double *step = work, *phi = work + ndep;
    double resid = 0.0, scale = NAN, prev = 0.0; /* prev: the last unshortened weighted step; 0: none */
    int i, it, status = m->assembly_failed, failed = 0;
    for (i = 0; i < nd; ++i) x[i] = drivers[i];
    for (i = 0; i < ndep; ++i) x[nd + i] = guess[i];
    for (it = 0; it < m->newton_max_iter; ++it) {
        double big = 0.0, factor = 1.0, d = 0.0, dmax = 0.0, xmax = 0.0, stop;
        const int st = m->newton_step(x, p, step, &resid, &scale);
        if (st != m->ok) {
            status = st;
            failed = 1;
            break;
        }
        stop = m->newton_stop_tol * scale;
        /* The residual at rounding level, or not finite (NaN or infinite input). */
        if (!(resid > stop * stop)) break;
        for (i = 0; i < ndep; ++i)
            if (m->dep_is_angle[i] && fabs(step[i]) > big) big = fabs(step[i]);
        if (big > m->max_angle_step) factor = m->max_angle_step / big;
        for (i = 0; i < ndep; ++i) {
            const double di = fabs(factor * step[i]);
            const double w = m->dep_is_angle[i] ? 1.0 : scale; /* rad, or length scales */
            x[nd + i] += factor * step[i];
            if (!(di <= dmax)) dmax = di; /* NaN-safe */
            if (!(di / w <= d)) d = di / w;
        }
        for (i = 0; i < nc; ++i)
            if (fabs(x[i]) > xmax) xmax = fabs(x[i]);
        if (dmax <= m->step_tol * (1.0 + xmax)) break;
        if (factor == 1.0 && prev > 0.0 && d * (d / prev) * (d / prev) <= m->newton_stop_tol) break;
        prev = factor == 1.0 ? d : 0.0;
    }
    /* The acceptance test. */
    if (!failed && m->residual(x, p, phi) == m->ok && scale < HUGE_VAL) {
        status = m->ok;
        for (i = 0; i < m->n_rows; ++i)
            if (!(fabs(phi[i]) <= m->residual_tol * scale)) status = m->assembly_failed;
        for (i = 0; i < nc; ++i)
            if (!(fabs(x[i]) < HUGE_VAL)) status = m->assembly_failed;
    }
    if (status != m->ok) reducedmech_fill_nan(x, nc);
    return status;
}

/* Forward dynamics from the drivers alone: position analysis, then the exact
 * accelerations; every output NaN on a nonzero status. Work: as solve_position. */
static inline int reducedmech_forward(const reducedmech_mechanism *m, const double *drivers, const double *qd,
                                      const double *guess, const double *p, double t, double *x, double *acc,
                                      double *eps, double *work)
{
    int status = reducedmech_solve_position(m, drivers, guess, p, x, work);
    if (status != m->ok) {
        reducedmech_fill_nan(acc, m->n_drivers);
        reducedmech_fill_nan(eps, m->n_bodies);
        return status;
    }
    status = m->accelerations(x, qd, p, t, acc, eps);
    if (status != m->ok) reducedmech_fill_nan(x, m->n_drivers + m->n_dep);
    return status;
}

/* accelerations over n states (row-major); returns the number of nonzero statuses. */
static inline size_t reducedmech_accelerations_batch(const reducedmech_mechanism *m, size_t n, const double *x,
                                                     const double *qd, const double *p, double t, double *acc,
                                                     double *eps, int *status)
{
    const size_t nc = (size_t)(m->n_drivers + m->n_dep), nd = (size_t)m->n_drivers, nb = (size_t)m->n_bodies;
    size_t k, bad = 0;
    for (k = 0; k < n; ++k) {
        status[k] = m->accelerations(x + k * nc, qd + k * nd, p, t, acc + k * nd, eps + k * nb);
        bad += status[k] != m->ok;
    }
    return bad;
}

/* forward over n states (row-major); returns the number of nonzero statuses. */
static inline size_t reducedmech_forward_batch(const reducedmech_mechanism *m, size_t n, const double *drivers,
                                               const double *qd, const double *guess, const double *p, double t,
                                               double *x, double *acc, double *eps, int *status, double *work)
{
    const size_t nc = (size_t)(m->n_drivers + m->n_dep), nd = (size_t)m->n_drivers, nb = (size_t)m->n_bodies;
    const size_t ndep = (size_t)m->n_dep;
    size_t k, bad = 0;
    for (k = 0; k < n; ++k) {
        status[k] = reducedmech_forward(m, drivers + k * nd, qd + k * nd, guess + k * ndep, p, t, x + k * nc,
                                        acc + k * nd, eps + k * nb, work);
        bad += status[k] != m->ok;
    }
    return bad;
}

/* One stage of the law of motion: position analysis from the dependent guess gdep (it
 * may point into x: it is copied first), then the exact accelerations. Work: nb + ndep,
 * then as solve_position. */
static inline int reducedmech_stage(const reducedmech_mechanism *m, double t, const double *q, const double *v,
                                    const double *gdep, const double *p, double *x, double *acc, double *work)
{
    double *eps = work, *guess = work + m->n_bodies;
    int i, status;
    for (i = 0; i < m->n_dep; ++i) guess[i] = gdep[i];
    status = reducedmech_solve_position(m, q, guess, p, x, guess + m->n_dep);
    if (status != m->ok) return status;
    return m->accelerations(x, v, p, t, acc, eps);
}

/* The signs of the Jacobian blocks' determinants at x (a change: another assembly
 * branch). Work: 2 nbl doubles. */
static inline void reducedmech_det_signs(const reducedmech_mechanism *m, const double *x, const double *p,
                                         double *sign, double *work)
{
    double *dets = work, *sing = work + m->n_blocks, resid, scale;
    int i;
    for (i = 0; i < m->n_blocks; ++i) dets[i] = 0.0;
    m->pose_check(x, p, dets, sing, &resid, &scale);
    for (i = 0; i < m->n_blocks; ++i) sign[i] = dets[i] > 0.0 ? 1.0 : (dets[i] < 0.0 ? -1.0 : 0.0);
}

/* Law of motion, fixed-step RK4 (see the module's header). Work: REDUCEDMECH_WORK. */
static inline int reducedmech_simulate_rk4(const reducedmech_mechanism *m, const double *drivers0,
                                           const double *qd0, const double *guess, const double *p, double t0,
                                           double dt, size_t nsteps, double *traj_x, double *traj_qd,
                                           double *traj_acc, size_t *done, double *work)
{
    const int nd = m->n_drivers, nc = m->n_drivers + m->n_dep, nbl = m->n_blocks;
    double *q = work, *v = q + nd, *acc = v + nd, *qs = acc + nd, *vs = qs + nd;
    double *a2 = vs + nd, *a3 = a2 + nd, *a4 = a3 + nd, *v2 = a4 + nd, *v3 = v2 + nd, *v4 = v3 + nd;
    double *x = v4 + nd, *xs = x + nc, *sign0 = xs + nc, *sign1 = sign0 + nbl, *rest = sign1 + nbl;
    size_t n, k;
    int i, status;
    *done = 0;
    for (k = 0; k < (nsteps + 1) * (size_t)nc; ++k) traj_x[k] = NAN;
    for (k = 0; k < (nsteps + 1) * (size_t)nd; ++k) traj_qd[k] = traj_acc[k] = NAN;
    for (i = 0; i < nd; ++i) {
        q[i] = drivers0[i];
        v[i] = qd0[i];
    }
    status = reducedmech_stage(m, t0, q, v, guess, p, x, acc, rest);
    if (status != m->ok) return status;
    reducedmech_det_signs(m, x, p, sign0, rest);
    for (i = 0; i < nc; ++i) traj_x[i] = x[i];
    for (i = 0; i < nd; ++i) {
        traj_qd[i] = v[i];
        traj_acc[i] = acc[i];
    }
    for (n = 0; n < nsteps; ++n) {
        const double t = t0 + (double)n * dt;
        for (i = 0; i < nd; ++i) {
            v2[i] = v[i] + 0.5 * dt * acc[i];
            qs[i] = q[i] + 0.5 * dt * v[i];
            vs[i] = v2[i];
        }
        status = reducedmech_stage(m, t + 0.5 * dt, qs, vs, x + nd, p, xs, a2, rest);
        if (status != m->ok) return status;
        for (i = 0; i < nd; ++i) {
            v3[i] = v[i] + 0.5 * dt * a2[i];
            qs[i] = q[i] + 0.5 * dt * v2[i];
            vs[i] = v3[i];
        }
        status = reducedmech_stage(m, t + 0.5 * dt, qs, vs, xs + nd, p, xs, a3, rest);
        if (status != m->ok) return status;
        for (i = 0; i < nd; ++i) {
            v4[i] = v[i] + dt * a3[i];
            qs[i] = q[i] + dt * v3[i];
            vs[i] = v4[i];
        }
        status = reducedmech_stage(m, t + dt, qs, vs, xs + nd, p, xs, a4, rest);
        if (status != m->ok) return status;
        for (i = 0; i < nd; ++i) {
            q[i] += dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += dt / 6.0 * (acc[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
        }
        status = reducedmech_stage(m, t + dt, q, v, xs + nd, p, x, acc, rest);
        if (status != m->ok) return status;
        reducedmech_det_signs(m, x, p, sign1, rest);
        for (i = 0; i < nbl; ++i)
            if (sign1[i] != sign0[i]) return m->branch;
        for (i = 0; i < nc; ++i) traj_x[(n + 1) * (size_t)nc + (size_t)i] = x[i];
        for (i = 0; i < nd; ++i) {
            traj_qd[(n + 1) * (size_t)nd + (size_t)i] = v[i];
            traj_acc[(n + 1) * (size_t)nd + (size_t)i] = acc[i];
        }
        *done = n + 1;
    }
    return m->ok;
}

#endif /* REDUCEDMECH_RUNTIME */
