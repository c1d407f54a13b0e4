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
#define REDUCEDMECH_RUNTIME 4

#include <math.h>
#include <stddef.h>

/* Scratch doubles of the augmented route (reducedmech_augmented_route) for n
 * coordinates, nr residual rows and nb bodies. */
#define REDUCEDMECH_AUGMENTED_SCRATCH(n, nr, nb) \
    (5 * ((n) + (nr)) * ((n) + (nr)) + (nr) * (n) + 2 * (nb) * (n) + 12 * ((n) + (nr)) + 2 * (nb) + 1)

/* Scratch doubles for any entry point of a module with nd drivers, ndep dependent
 * coordinates, nb bodies, nr residual rows and nbl Jacobian blocks. */
#define REDUCEDMECH_WORK(nd, ndep, nb, nr, nbl) \
    (30 * ((nd) + (ndep)) + 2 * (nb) + (nr) + 4 * (nbl) + 1 + REDUCEDMECH_AUGMENTED_SCRATCH((nd) + (ndep), nr, nb))

/* What the runtime needs of a generated module. The kernels take p = NULL in a folded
 * build; the accelerations and the augmented kernel take t (0.0 for a mechanism
 * without time). */
typedef struct reducedmech_mechanism {
    int (*residual)(const double *x, const double *p, double *phi);
    int (*newton_step)(const double *x, const double *p, double *step, double *resid, double *scale);
    int (*pose_check)(const double *x, const double *p, double *dets, double *sing, double *resid, double *scale);
    int (*accelerations_driver_chart)(const double *x, const double *qd, const double *p, double t, double *acc,
                                      double *eps);
    int (*constraint_jacobian)(const double *x, const double *p, double *jac_x);
    int (*augmented)(const double *x, const double *xd, const double *p, double t, double *mass, double *force,
                     double *gamma, double *grad);
    int (*closed_form)(const double *x, const double *p, double *solved);
    int (*forward_closed_form)(const double *x, const double *qd, const double *p, double t, double *solved,
                               double *acc, double *eps);
    const int *dep_is_angle; /* per dependent coordinate: 1 an angle [rad], 0 a displacement [m] */
    int n_drivers, n_dep, n_bodies, n_rows, n_blocks;
    int n_closed, closed_complete; /* closed-form groups (dyads); whether they are every group */
    double residual_tol, newton_stop_tol, step_tol, max_angle_step;
    int newton_max_iter;
    double accuracy_bound, unit_roundoff, augmented_error_factor, chart_switch_cond, return_cond;
    int ok, singular, no_inertia, assembly_failed, branch; /* status codes */
} reducedmech_mechanism;

static inline void reducedmech_fill_nan(double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) v[i] = NAN;
}

/* atan2(y, x) by the half-angle formula through atan (2 atan(y / (r + x)), or for x < 0
 * the supplement), within about 2 ulps and about twice as fast as glibc's atan2: the
 * closed-form position analysis takes its angles from vectors with it. NaN for x = y = 0. */
static inline double reducedmech_atan2(double y, double x)
{
    const double r = sqrt(x * x + y * y);
    if (x >= 0.0) return 2.0 * atan(y / (r + x));
    return y >= 0.0 ? 2.0 * atan((r - x) / y) : -2.0 * atan((r - x) / -y);
}

/* LU factorisation with partial pivoting of the row-major N x N matrix A, in place;
 * piv[k] the row swapped into row k. Returns 0 at an exactly zero (or NaN) pivot. */
static inline int reducedmech_lu(double *A, int N, double *piv)
{
    int i, j, k;
    for (k = 0; k < N; ++k) {
        int best = k;
        double big = fabs(A[k * N + k]);
        for (i = k + 1; i < N; ++i)
            if (fabs(A[i * N + k]) > big) {
                big = fabs(A[i * N + k]);
                best = i;
            }
        piv[k] = (double)best;
        if (!(big > 0.0)) return 0;
        if (best != k)
            for (j = 0; j < N; ++j) {
                const double tmp = A[k * N + j];
                A[k * N + j] = A[best * N + j];
                A[best * N + j] = tmp;
            }
        for (i = k + 1; i < N; ++i) {
            const double f = A[i * N + k] / A[k * N + k];
            A[i * N + k] = f;
            for (j = k + 1; j < N; ++j) A[i * N + j] -= f * A[k * N + j];
        }
    }
    return 1;
}

/* Solve A y = b in place (b becomes y) from reducedmech_lu's factors. */
static inline void reducedmech_lu_solve(const double *LU, int N, const double *piv, double *b)
{
    int i, j;
    for (i = 0; i < N; ++i) {
        const int pi = (int)piv[i];
        double s;
        if (pi != i) {
            const double tmp = b[i];
            b[i] = b[pi];
            b[pi] = tmp;
        }
        s = b[i];
        for (j = 0; j < i; ++j) s -= LU[i * N + j] * b[j];
        b[i] = s;
    }
    for (i = N - 1; i >= 0; --i) {
        double s = b[i];
        for (j = i + 1; j < N; ++j) s -= LU[i * N + j] * b[j];
        b[i] = s / LU[i * N + i];
    }
}

/* 2-norm condition number of the rows x cols block of the row-major matrix A (leading
 * dimension lda) with its columns scaled to unit length, by one-sided Jacobi (Hestenes)
 * on the columns of the scaled block (of its transpose for a wide block); HUGE_VAL
 * where singular. When vmin is given (square blocks only), it receives the unit right
 * singular vector of the smallest singular value of the scaled block. Work: 2 max(rows,
 * cols)^2 doubles. */
static inline double reducedmech_equilibrated_cond(const double *A, int rows, int cols, int lda, double *vmin,
                                                   double *work)
{
    const int wide = rows < cols, nr = wide ? cols : rows, nc = wide ? rows : cols;
    double *B = work, *V = work + nr * nc, smax = 0.0, smin = HUGE_VAL;
    int i, j, k, sweep, imin = 0;
    if (rows == 0 || cols == 0) return 1.0;
    for (j = 0; j < cols; ++j) {
        double norm = 0.0;
        for (i = 0; i < rows; ++i) norm += A[i * lda + j] * A[i * lda + j];
        norm = sqrt(norm);
        if (!(norm > 0.0) || !(norm < HUGE_VAL)) return HUGE_VAL;
        for (i = 0; i < rows; ++i) {
            if (wide)
                B[j * nc + i] = A[i * lda + j] / norm; /* B = (scaled A)^T: nr = cols rows */
            else
                B[i * nc + j] = A[i * lda + j] / norm;
        }
    }
    for (i = 0; i < nc; ++i)
        for (j = 0; j < nc; ++j) V[i * nc + j] = i == j ? 1.0 : 0.0;
    for (sweep = 0; sweep < 40; ++sweep) {
        double off = 0.0;
        for (j = 0; j < nc - 1; ++j)
            for (k = j + 1; k < nc; ++k) {
                double a = 0.0, b = 0.0, c = 0.0, zeta, t, cs, sn;
                for (i = 0; i < nr; ++i) {
                    a += B[i * nc + j] * B[i * nc + j];
                    b += B[i * nc + k] * B[i * nc + k];
                    c += B[i * nc + j] * B[i * nc + k];
                }
                if (c == 0.0 || fabs(c) <= 1e-17 * sqrt(a * b)) continue;
                if (fabs(c) / sqrt(a * b) > off) off = fabs(c) / sqrt(a * b);
                zeta = (b - a) / (2.0 * c);
                t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                cs = 1.0 / sqrt(1.0 + t * t);
                sn = cs * t;
                for (i = 0; i < nr; ++i) {
                    const double bj = B[i * nc + j], bk = B[i * nc + k];
                    B[i * nc + j] = cs * bj - sn * bk;
                    B[i * nc + k] = sn * bj + cs * bk;
                }
                for (i = 0; i < nc; ++i) {
                    const double vj = V[i * nc + j], vk = V[i * nc + k];
                    V[i * nc + j] = cs * vj - sn * vk;
                    V[i * nc + k] = sn * vj + cs * vk;
                }
            }
        if (off <= 1e-15) break;
    }
    for (j = 0; j < nc; ++j) {
        double sv = 0.0;
        for (i = 0; i < nr; ++i) sv += B[i * nc + j] * B[i * nc + j];
        sv = sqrt(sv);
        if (sv > smax) smax = sv;
        if (sv < smin) {
            smin = sv;
            imin = j;
        }
    }
    if (vmin)
        for (i = 0; i < nc; ++i) vmin[i] = V[i * nc + imin];
    if (!(smin > 0.0) || !(smax / smin < HUGE_VAL)) return HUGE_VAL;
    return smax / smin;
}

/* The largest err[i] over the largest |val[i]| (0 for no error; HUGE_VAL when every value vanishes). */
static inline double reducedmech_relative(const double *err, const double *val, int n)
{
    double e = 0.0, v = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        if (!(err[i] <= e)) e = err[i];
        if (fabs(val[i]) > v) v = fabs(val[i]);
    }
    if (e == 0.0) return 0.0;
    return v > 0.0 ? e / v : HUGE_VAL;
}

/* The right-hand side of the equilibrated augmented system at the rates xd (d: the
 * scaling) into b: (h, -gamma) d; mass (n^2) and grad (nb n) are scratch. */
static inline void reducedmech_augmented_rhs(const reducedmech_mechanism *m, const double *x, const double *xd,
                                             const double *p, double t, const double *d, double *b, double *mass,
                                             double *grad)
{
    const int n = m->n_drivers + m->n_dep, r = m->n_rows;
    int i;
    m->augmented(x, xd, p, t, mass, b, b + n, grad);
    for (i = 0; i < r; ++i) b[n + i] = -b[n + i];
    for (i = 0; i < n + r; ++i) b[i] *= d[i];
}

/* The augmented system at (x, xd) built, equilibrated, factored and solved (the layout
 * of reducedmech_augmented_route's work, with Phi_x already at its start): b holds the
 * accelerations of all coordinates, then the multipliers (equilibrated); *cond the
 * system's equilibrated condition number; *ymax the largest equilibrated unknown.
 * Returns 0 where the solve cannot meet ACCURACY_BOUND. */
static inline int reducedmech_augmented_solve(const reducedmech_mechanism *m, const double *x, const double *xd,
                                              const double *p, double t, double *work, double *cond_out,
                                              double *ymax_out)
{
    const int n = m->n_drivers + m->n_dep, r = m->n_rows, nb = m->n_bodies, N = n + r;
    const double u = m->unit_roundoff;
    const double *J = work;
    double *A = work + r * n, *LU = A + N * N, *svd = LU + N * N, *mass = svd + 2 * N * N;
    double *grad = mass + N * N, *grad2 = grad + nb * n, *piv = grad2 + nb * n, *d = piv + N, *b = d + N;
    double *err = b + 4 * N;
    double cond;
    int i, j, solvable, ngood = 0;
    m->augmented(x, xd, p, t, mass, b, b + n, grad);
    for (i = 0; i < N * N; ++i) A[i] = 0.0;
    for (i = 0; i < n; ++i) {
        double big = 0.0;
        for (j = 0; j < n; ++j) {
            A[i * N + j] = mass[i * n + j];
            if (fabs(mass[i * n + j]) > big) big = fabs(mass[i * n + j]);
        }
        d[i] = big > 0.0 ? 1.0 / sqrt(big) : 0.0;
        if (d[i] > 0.0) { /* sorted into err, for the median */
            int k;
            err[ngood++] = d[i];
            for (k = ngood - 1; k > 0 && err[k - 1] > err[k]; --k) {
                const double tmp = err[k];
                err[k] = err[k - 1];
                err[k - 1] = tmp;
            }
        }
    }
    for (i = 0; i < n; ++i) /* a coordinate without inertia: the median of the others' scales */
        if (!(d[i] > 0.0))
            d[i] = ngood ? (ngood % 2 ? err[ngood / 2] : 0.5 * (err[ngood / 2 - 1] + err[ngood / 2])) : 1.0;
    for (i = 0; i < r; ++i) {
        double big = 0.0;
        for (j = 0; j < n; ++j) {
            A[(n + i) * N + j] = A[j * N + n + i] = J[i * n + j];
            if (fabs(J[i * n + j]) * d[j] > big) big = fabs(J[i * n + j]) * d[j];
        }
        d[n + i] = big > 0.0 ? 1.0 / big : 1.0;
    }
    for (i = 0; i < N; ++i)
        for (j = 0; j < N; ++j) A[i * N + j] *= d[i] * d[j];
    for (i = 0; i < r; ++i) b[n + i] = -b[n + i];
    for (i = 0; i < N; ++i) b[i] *= d[i];
    cond = reducedmech_equilibrated_cond(A, N, N, N, NULL, svd);
    solvable = m->augmented_error_factor * u * cond <= m->accuracy_bound;
    for (i = 0; i < N * N; ++i) LU[i] = A[i];
    if (solvable) solvable = reducedmech_lu(LU, N, piv);
    *cond_out = cond;
    *ymax_out = 0.0;
    if (!solvable) return 0;
    reducedmech_lu_solve(LU, N, piv, b);
    for (i = 0; i < N; ++i)
        if (!(fabs(b[i]) <= *ymax_out)) *ymax_out = fabs(b[i]);
    for (i = 0; i < n; ++i) b[i] *= d[i];
    return 1;
}

/* Twice the relative change of the drivers' and the bodies' accelerations when the
 * state of reducedmech_augmented_route moves to (x2, xd2): the same factored system,
 * its right-hand side there (the layout of reducedmech_augmented_route's work). */
static inline double reducedmech_change(const reducedmech_mechanism *m, const double *x2, const double *xd2,
                                        const double *p, double t, const double *acc, const double *eps,
                                        double *work)
{
    const int nd = m->n_drivers, n = m->n_drivers + m->n_dep, r = m->n_rows, nb = m->n_bodies, N = n + r;
    double *LU = work + r * n + N * N, *mass = LU + 3 * N * N, *grad = mass + N * N, *grad2 = grad + nb * n;
    double *piv = grad2 + nb * n, *d = piv + N, *b2 = d + 2 * N, *eps2 = b2 + 6 * N;
    double ea, ee;
    int i, j;
    reducedmech_augmented_rhs(m, x2, xd2, p, t, d, b2, mass, grad2);
    reducedmech_lu_solve(LU, N, piv, b2);
    for (i = 0; i < n; ++i) b2[i] *= d[i];
    for (j = 0; j < nb; ++j) {
        double e = 0.0;
        for (i = 0; i < n; ++i) e += grad[j * n + i] * b2[i];
        eps2[j] = fabs(e - eps[j]);
    }
    for (i = 0; i < nd; ++i) b2[i] = fabs(b2[i] - acc[i]);
    ea = reducedmech_relative(b2, acc, nd);
    ee = reducedmech_relative(eps2, eps, nb);
    return 2.0 * (ee <= ea ? ea : ee);
}

/* The augmented route at an assembled pose x with driver rates qd (docs/method.md
 * section 13): the dependent rates from Phi_D xd_D = -Phi_I qd; the augmented system
 *     [ M  Phi_x^T ; Phi_x  0 ] [ xdd ; lam ] = [ h ; -gamma ]
 * equilibrated (each coordinate by 1 / sqrt of its mass matrix row's largest entry, a
 * coordinate without inertia by the median of the others, each row of the loop closure
 * by its largest scaled entry) and solved by LU; the error estimate
 * AUGMENTED_ERROR_FACTOR u cond for the solve, plus (moving) twice the change of the
 * answer when the dependent rates move by their own uncertainty, u cond(Phi_D) |xd_D|,
 * along the worst direction of Phi_D, and twice its change when every position moves
 * by one unit of rounding (alternating signs). OK only within ACCURACY_BOUND; else SINGULAR (the
 * full Jacobian loses rank, or the rates do not fix the motion) or NO_INERTIA.
 * Work: REDUCEDMECH_AUGMENTED_SCRATCH(n, nr, nb). */
static inline int reducedmech_augmented_route(const reducedmech_mechanism *m, const double *x,
                                                      const double *qd, const double *p, double t, double *acc,
                                                      double *eps, double *work)
{
    const int nd = m->n_drivers, n = m->n_drivers + m->n_dep, r = m->n_rows, nb = m->n_bodies, N = n + r;
    const double u = m->unit_roundoff;
    double *J = work, *A = J + r * n, *LU = A + N * N, *svd = LU + N * N, *mass = svd + 2 * N * N;
    double *grad = mass + N * N, *grad2 = grad + nb * n, *piv = grad2 + nb * n, *d = piv + N, *b = d + N;
    double *b2 = b + N, *xd = b2 + N, *xd2 = xd + N, *err = xd2 + N, *vmin = err + N, *absg = vmin + N;
    double cond, dep_cond = 1.0, est, eb, ymax = 0.0; /* b2, absg + N: reducedmech_change's */
    int i, j, moving = 0, solvable, full_rank = 1;
    for (i = 0; i < nd; ++i) moving |= qd[i] != 0.0;
    m->constraint_jacobian(x, p, J);
    for (i = 0; i < n; ++i) xd[i] = i < nd ? qd[i] : 0.0;
    if (r) {
        dep_cond = reducedmech_equilibrated_cond(J + nd, r, m->n_dep, n, vmin, svd);
        full_rank = reducedmech_equilibrated_cond(J, r, n, n, NULL, svd) * 1e3 * u < 1.0;
    }
    if (moving && r) {
        if (!(dep_cond * u < 1.0)) {
            reducedmech_fill_nan(acc, nd);
            reducedmech_fill_nan(eps, nb);
            return m->singular; /* the drivers' rates do not determine the motion here */
        }
        for (i = 0; i < r; ++i) {
            double s = 0.0;
            for (j = 0; j < m->n_dep; ++j) LU[i * r + j] = J[i * n + nd + j];
            for (j = 0; j < nd; ++j) s -= J[i * n + j] * qd[j];
            xd[nd + i] = s;
        }
        reducedmech_lu(LU, r, piv);
        reducedmech_lu_solve(LU, r, piv, xd + nd);
    }
    /* The system, its scaling, the solve and its error bound per coordinate. */
    solvable = reducedmech_augmented_solve(m, x, xd, p, t, work, &cond, &ymax);
    if (!solvable) {
        reducedmech_fill_nan(acc, nd);
        reducedmech_fill_nan(eps, nb);
        return full_rank ? m->no_inertia : m->singular;
    }
    for (i = 0; i < n; ++i) err[i] = m->augmented_error_factor * u * cond * ymax * d[i];
    for (i = 0; i < nd; ++i) acc[i] = b[i];
    for (j = 0; j < nb; ++j) {
        double e = 0.0, ae = 0.0;
        for (i = 0; i < n; ++i) {
            e += grad[j * n + i] * b[i];
            ae += fabs(grad[j * n + i]) * err[i];
        }
        eps[j] = e;
        absg[j] = ae;
    }
    est = reducedmech_relative(err, acc, nd);
    eb = reducedmech_relative(absg, eps, nb);
    if (!(eb <= est)) est = eb;
    if (moving && r && est <= m->accuracy_bound) {
        /* The dependent rates moved by their own uncertainty along Phi_D's worst direction. */
        double wnorm = 0.0, rnorm = 0.0, size;
        for (i = 0; i < m->n_dep; ++i) {
            double cn = 0.0;
            for (j = 0; j < r; ++j) cn += J[j * n + nd + i] * J[j * n + nd + i];
            vmin[i] /= sqrt(cn);
            wnorm += vmin[i] * vmin[i];
            rnorm += xd[nd + i] * xd[nd + i];
        }
        wnorm = sqrt(wnorm);
        size = u * dep_cond * sqrt(rnorm) / (wnorm > 1e-300 ? wnorm : 1e-300);
        for (i = 0; i < n; ++i) xd2[i] = xd[i] + (i < nd ? 0.0 : size * vmin[i - nd]);
        est += reducedmech_change(m, x, xd2, p, t, acc, eps, work);
    }
    if (est <= m->accuracy_bound) {
        /* The rounding of the positions (as received, and in every sine and length
         * computed from them): every coordinate moved by one unit of rounding,
         * alternating signs (xd2 holds the moved pose). */
        for (i = 0; i < n; ++i) xd2[i] = x[i] + u * (fabs(x[i]) > 1.0 ? fabs(x[i]) : 1.0) * (i % 2 ? -1.0 : 1.0);
        est += reducedmech_change(m, xd2, xd, p, t, acc, eps, work);
    }
    if (!(est <= m->accuracy_bound)) {
        reducedmech_fill_nan(acc, nd);
        reducedmech_fill_nan(eps, nb);
        return m->singular;
    }
    return m->ok;
}

/* The closed form closes the loops to rounding while every coordinate is at most
 * REDUCEDMECH_CLOSED_FORM_MAX in magnitude (rad or m: reducedmech.tolerances
 * CLOSED_FORM_MAX); beyond, the acceptance test of the position analysis decides. */
#define REDUCEDMECH_CLOSED_FORM_MAX 1e4

static inline int reducedmech_moderate(const double *x, int n)
{
    int i, ok = 1;
    for (i = 0; i < n; ++i) ok &= fabs(x[i]) <= REDUCEDMECH_CLOSED_FORM_MAX;
    return ok;
}

/* Position analysis (docs/codegen.md): the closed form of the groups that are dyads, on
 * the guess's assembly branch (the kernel closed_form), and where that does not answer
 * (a group near its dead centre, a group without a closed form) Newton's method on the
 * loop closure, from the guess or from the closed form of the other groups. The closed
 * form's ASSEMBLY_FAILED (a dyad cannot reach) is final. Each Newton iteration takes the Newton step at x (newton_step: the step, the squared residual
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
    if (m->n_closed > 0) {
        const int cf = m->closed_form(x, p, step);
        int finite = 1;
        for (i = 0; i < nd; ++i) finite &= fabs(x[i]) < HUGE_VAL;
        if (cf == m->assembly_failed) {
            reducedmech_fill_nan(x, nc);
            return cf;
        }
        if (cf == m->ok && finite) {
            for (i = 0; i < ndep; ++i) x[nd + i] = step[i];
            if (m->closed_complete && reducedmech_moderate(x, nc)) return m->ok;
        }
    }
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

/* The exact accelerations at an assembled pose: the driver chart's closed form, and
 * where it reports SINGULAR the augmented route. Work: REDUCEDMECH_AUGMENTED_SCRATCH. */
static inline int reducedmech_accelerations(const reducedmech_mechanism *m, const double *x, const double *qd,
                                            const double *p, double t, double *acc, double *eps, double *work)
{
    const int status = m->accelerations_driver_chart(x, qd, p, t, acc, eps);
    if (status != m->singular) return status;
    return reducedmech_augmented_route(m, x, qd, p, t, acc, eps, work);
}

/* Forward dynamics from the drivers alone: position analysis, then the exact
 * accelerations; every output NaN on a nonzero status. Where every loop group has a
 * closed form, first forward_closed_form (both in one function); any status of it but
 * OK and ASSEMBLY_FAILED (a group near its dead centre, the driver chart singular)
 * leaves the answer to the two steps. Work: as solve_position. */
static inline int reducedmech_forward(const reducedmech_mechanism *m, const double *drivers, const double *qd,
                                      const double *guess, const double *p, double t, double *x, double *acc,
                                      double *eps, double *work)
{
    int status, i;
    if (m->n_closed > 0 && m->closed_complete) {
        const int nd = m->n_drivers, ndep = m->n_dep;
        int finite = 1;
        for (i = 0; i < nd; ++i) {
            x[i] = drivers[i];
            finite &= fabs(drivers[i]) < HUGE_VAL;
        }
        for (i = 0; i < ndep; ++i) x[nd + i] = guess[i];
        status = finite ? m->forward_closed_form(x, qd, p, t, work, acc, eps) : m->singular;
        if (status == m->ok) {
            for (i = 0; i < ndep; ++i) x[nd + i] = work[i];
            if (reducedmech_moderate(x, nd + ndep)) return status;
        }
        if (status == m->assembly_failed) {
            reducedmech_fill_nan(x, nd + ndep);
            return status;
        }
    }
    status = reducedmech_solve_position(m, drivers, guess, p, x, work);
    if (status != m->ok) {
        reducedmech_fill_nan(acc, m->n_drivers);
        reducedmech_fill_nan(eps, m->n_bodies);
        return status;
    }
    status = reducedmech_accelerations(m, x, qd, p, t, acc, eps, work);
    if (status != m->ok) reducedmech_fill_nan(x, m->n_drivers + m->n_dep);
    return status;
}

/* State k's parameters: p + k * p_stride (p itself for a stride 0: p may be NULL). */
static inline const double *reducedmech_row_params(const double *p, size_t p_stride, size_t k)
{
    return p_stride ? p + k * p_stride : p;
}

/* accelerations over n states (row-major), state k with the parameters p + k * p_stride;
 * returns the number of nonzero statuses. */
static inline size_t reducedmech_accelerations_batch(const reducedmech_mechanism *m, size_t n, const double *x,
                                                     const double *qd, const double *p, size_t p_stride, double t,
                                                     double *acc, double *eps, int *status, double *work)
{
    const size_t nc = (size_t)(m->n_drivers + m->n_dep), nd = (size_t)m->n_drivers, nb = (size_t)m->n_bodies;
    size_t k, bad = 0;
    for (k = 0; k < n; ++k) {
        status[k] = reducedmech_accelerations(m, x + k * nc, qd + k * nd, reducedmech_row_params(p, p_stride, k), t,
                                              acc + k * nd, eps + k * nb, work);
        bad += status[k] != m->ok;
    }
    return bad;
}

/* forward over n states (row-major), state k with the parameters p + k * p_stride;
 * returns the number of nonzero statuses. */
static inline size_t reducedmech_forward_batch(const reducedmech_mechanism *m, size_t n, const double *drivers,
                                               const double *qd, const double *guess, const double *p,
                                               size_t p_stride, double t, double *x, double *acc, double *eps,
                                               int *status, double *work)
{
    const size_t nc = (size_t)(m->n_drivers + m->n_dep), nd = (size_t)m->n_drivers, nb = (size_t)m->n_bodies;
    const size_t ndep = (size_t)m->n_dep;
    size_t k, bad = 0;
    for (k = 0; k < n; ++k) {
        status[k] = reducedmech_forward(m, drivers + k * nd, qd + k * nd, guess + k * ndep,
                                        reducedmech_row_params(p, p_stride, k), t, x + k * nc, acc + k * nd,
                                        eps + k * nb, work);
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
    return reducedmech_accelerations(m, x, v, p, t, acc, eps, guess + m->n_dep);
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

/* The rates of all coordinates from the drivers' (Phi_D xd_D = -Phi_I qd) and the
 * equilibrated condition number of Phi_D (HUGE_VAL where singular). Work: n r + 2 max(r, 1)^2 + r. */
static inline double reducedmech_rates(const reducedmech_mechanism *m, const double *x, const double *qd,
                                       const double *p, double *xd, double *work)
{
    const int nd = m->n_drivers, n = nd + m->n_dep, r = m->n_rows;
    double *J = work, *LU = J + r * n, *piv = LU + r * r, *svd = piv + r, cond;
    int i, j;
    for (i = 0; i < n; ++i) xd[i] = i < nd ? qd[i] : 0.0;
    if (!r) return 1.0;
    m->constraint_jacobian(x, p, J);
    cond = reducedmech_equilibrated_cond(J + nd, r, m->n_dep, n, NULL, svd);
    for (i = 0; i < r; ++i) {
        double s = 0.0;
        for (j = 0; j < m->n_dep; ++j) LU[i * r + j] = J[i * n + nd + j];
        for (j = 0; j < nd; ++j) s -= J[i * n + j] * qd[j];
        xd[nd + i] = s;
    }
    if (!reducedmech_lu(LU, r, piv)) return HUGE_VAL;
    reducedmech_lu_solve(LU, r, piv, xd + nd);
    return cond;
}

/* All coordinates' accelerations xdd[n] from the augmented system at (x, xd). Work:
 * REDUCEDMECH_AUGMENTED_SCRATCH. */
static inline int reducedmech_augmented_xdd(const reducedmech_mechanism *m, double t, const double *x,
                                                const double *xd, const double *p, double *xdd, double *work)
{
    const int n = m->n_drivers + m->n_dep, r = m->n_rows, nb = m->n_bodies, N = n + r;
    const double *b = work + r * n + 5 * N * N + 2 * nb * n + 2 * N;
    double cond, ymax;
    int i;
    m->constraint_jacobian(x, p, work);
    if (!reducedmech_augmented_solve(m, x, xd, p, t, work, &cond, &ymax)) return m->singular;
    for (i = 0; i < n; ++i) xdd[i] = b[i];
    return m->ok;
}

/* Back onto the constraint manifold after a step in all coordinates: the positions by
 * minimum-norm Newton steps x -= Phi_x^T (Phi_x Phi_x^T)^-1 Phi, then the rates by
 * xd -= Phi_x^T (Phi_x Phi_x^T)^-1 Phi_x xd. Work: n r + r^2 + 3 r. */
static inline int reducedmech_project(const reducedmech_mechanism *m, double *x, double *xd, const double *p,
                                      double scale, double *work)
{
    const int n = m->n_drivers + m->n_dep, r = m->n_rows;
    double *J = work, *G = J + r * n, *piv = G + r * r, *z = piv + r, *phi = z + r;
    int i, j, k, it, closed = 0;
    if (!r) return m->ok;
    for (it = 0; it <= m->newton_max_iter; ++it) {
        double big = 0.0;
        m->residual(x, p, phi);
        for (i = 0; i < r; ++i)
            if (!(fabs(phi[i]) <= big)) big = fabs(phi[i]);
        m->constraint_jacobian(x, p, J);
        if (big <= m->newton_stop_tol * scale || it == m->newton_max_iter) {
            closed = big <= m->residual_tol * scale;
            break;
        }
        for (i = 0; i < r; ++i)
            for (j = 0; j < r; ++j) {
                double g = 0.0;
                for (k = 0; k < n; ++k) g += J[i * n + k] * J[j * n + k];
                G[i * r + j] = g;
            }
        if (!reducedmech_lu(G, r, piv)) return m->assembly_failed;
        for (i = 0; i < r; ++i) z[i] = phi[i];
        reducedmech_lu_solve(G, r, piv, z);
        for (k = 0; k < n; ++k)
            for (i = 0; i < r; ++i) x[k] -= J[i * n + k] * z[i];
    }
    if (!closed) return m->assembly_failed;
    for (i = 0; i < r; ++i) {
        double w = 0.0;
        for (k = 0; k < n; ++k) w += J[i * n + k] * xd[k];
        z[i] = w;
        for (j = 0; j < r; ++j) {
            double g = 0.0;
            for (k = 0; k < n; ++k) g += J[i * n + k] * J[j * n + k];
            G[i * r + j] = g;
        }
    }
    if (!reducedmech_lu(G, r, piv)) return m->assembly_failed;
    reducedmech_lu_solve(G, r, piv, z);
    for (k = 0; k < n; ++k)
        for (i = 0; i < r; ++i) xd[k] -= J[i * n + k] * z[i];
    return m->ok;
}

/* One RK4 step of dt in all coordinates (the augmented accelerations at every stage),
 * then back onto the manifold. Work: 10 n + REDUCEDMECH_AUGMENTED_SCRATCH. */
static inline int reducedmech_step_all(const reducedmech_mechanism *m, double t, double dt, double *X, double *XD,
                                       const double *xdd0, const double *p, double scale, double *work)
{
    const int n = m->n_drivers + m->n_dep;
    double *xs = work, *vs = xs + n, *a2 = vs + n, *a3 = a2 + n, *a4 = a3 + n, *v2 = a4 + n, *v3 = v2 + n;
    double *v4 = v3 + n, *rest = v4 + 2 * n;
    int i, st;
    for (i = 0; i < n; ++i) {
        xs[i] = X[i] + 0.5 * dt * XD[i];
        vs[i] = v2[i] = XD[i] + 0.5 * dt * xdd0[i];
    }
    if ((st = reducedmech_augmented_xdd(m, t + 0.5 * dt, xs, vs, p, a2, rest)) != m->ok) return st;
    for (i = 0; i < n; ++i) {
        xs[i] = X[i] + 0.5 * dt * v2[i];
        vs[i] = v3[i] = XD[i] + 0.5 * dt * a2[i];
    }
    if ((st = reducedmech_augmented_xdd(m, t + 0.5 * dt, xs, vs, p, a3, rest)) != m->ok) return st;
    for (i = 0; i < n; ++i) {
        xs[i] = X[i] + dt * v3[i];
        vs[i] = v4[i] = XD[i] + dt * a3[i];
    }
    if ((st = reducedmech_augmented_xdd(m, t + dt, xs, vs, p, a4, rest)) != m->ok) return st;
    for (i = 0; i < n; ++i) {
        X[i] += dt / 6.0 * (XD[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        XD[i] += dt / 6.0 * (xdd0[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
    }
    return reducedmech_project(m, X, XD, p, scale, rest);
}

/* Law of motion, fixed-step RK4 (see the module's header). In the drivers' chart while
 * its dependent block is well conditioned; once its condition passes RK4_SWITCH_COND
 * (or a step there fails, or a block's determinant changes sign), in all coordinates
 * with the augmented accelerations and a projection back onto the manifold after each
 * step, until the drivers' chart is good again (condition below RETURN_COND): its
 * determinants' signs are then taken afresh (a dead centre passed flips them
 * legitimately). traj_chart: 0 the drivers' chart, 1 all coordinates. Work:
 * REDUCEDMECH_WORK. */
static inline int reducedmech_simulate_rk4(const reducedmech_mechanism *m, const double *drivers0,
                                           const double *qd0, const double *guess, const double *p, double t0,
                                           double dt, size_t nsteps, double *traj_x, double *traj_xd,
                                           double *traj_acc, double *traj_chart, size_t *done, double *work)
{
    const int nd = m->n_drivers, nc = m->n_drivers + m->n_dep, nbl = m->n_blocks;
    double *q = work, *v = q + nd, *acc = v + nd, *qs = acc + nd, *vs = qs + nd;
    double *a2 = vs + nd, *a3 = a2 + nd, *a4 = a3 + nd, *v2 = a4 + nd, *v3 = v2 + nd, *v4 = v3 + nd;
    double *x = v4 + nd, *xs = x + nc, *sign0 = xs + nc, *sign1 = sign0 + nbl;
    double *X = sign1 + nbl, *XD = X + nc, *XDD = XD + nc, *X1 = XDD + nc, *XD1 = X1 + nc, *rest = XD1 + nc;
    double scale = 1.0, resid, cond;
    size_t n, k;
    int i, status, chart = 0;
    *done = 0;
    for (k = 0; k < (nsteps + 1) * (size_t)nc; ++k) traj_x[k] = traj_xd[k] = NAN;
    for (k = 0; k < (nsteps + 1) * (size_t)nd; ++k) traj_acc[k] = NAN;
    for (k = 0; k <= nsteps; ++k) traj_chart[k] = NAN;
    for (i = 0; i < nd; ++i) {
        q[i] = drivers0[i];
        v[i] = qd0[i];
    }
    status = reducedmech_stage(m, t0, q, v, guess, p, x, acc, rest);
    if (status != m->ok) return status;
    m->pose_check(x, p, rest, rest + nbl, &resid, &scale);
    reducedmech_det_signs(m, x, p, sign0, rest);
    for (i = 0; i < nc; ++i) X[i] = x[i];
    cond = reducedmech_rates(m, x, v, p, XD, rest);
    if (cond > m->chart_switch_cond) {
        chart = 1;
        if ((status = reducedmech_augmented_xdd(m, t0, X, XD, p, XDD, rest)) != m->ok) return status;
    }
    for (i = 0; i < nc; ++i) {
        traj_x[i] = x[i];
        traj_xd[i] = XD[i];
    }
    for (i = 0; i < nd; ++i) traj_acc[i] = acc[i];
    traj_chart[0] = (double)chart;
    for (n = 0; n < nsteps; ++n) {
        const double t = t0 + (double)n * dt;
        if (chart == 0) {
            int flipped = 0;
            for (i = 0; i < nd; ++i) {
                v2[i] = v[i] + 0.5 * dt * acc[i];
                qs[i] = q[i] + 0.5 * dt * v[i];
                vs[i] = v2[i];
            }
            status = reducedmech_stage(m, t + 0.5 * dt, qs, vs, x + nd, p, xs, a2, rest);
            if (status == m->ok) {
                for (i = 0; i < nd; ++i) {
                    v3[i] = v[i] + 0.5 * dt * a2[i];
                    qs[i] = q[i] + 0.5 * dt * v2[i];
                    vs[i] = v3[i];
                }
                status = reducedmech_stage(m, t + 0.5 * dt, qs, vs, xs + nd, p, xs, a3, rest);
            }
            if (status == m->ok) {
                for (i = 0; i < nd; ++i) {
                    v4[i] = v[i] + dt * a3[i];
                    qs[i] = q[i] + dt * v3[i];
                    vs[i] = v4[i];
                }
                status = reducedmech_stage(m, t + dt, qs, vs, xs + nd, p, xs, a4, rest);
            }
            if (status == m->ok) {
                for (i = 0; i < nd; ++i) {
                    qs[i] = q[i] + dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                    vs[i] = v[i] + dt / 6.0 * (acc[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
                }
                status = reducedmech_stage(m, t + dt, qs, vs, xs + nd, p, xs, a2, rest);
            }
            if (status == m->ok) {
                reducedmech_det_signs(m, xs, p, sign1, rest);
                for (i = 0; i < nbl; ++i) flipped |= sign1[i] != sign0[i];
                cond = reducedmech_rates(m, xs, vs, p, XD1, rest);
            }
            if (status == m->ok && !flipped && cond <= m->chart_switch_cond) {
                for (i = 0; i < nd; ++i) {
                    q[i] = qs[i];
                    v[i] = vs[i];
                    acc[i] = a2[i];
                }
                for (i = 0; i < nc; ++i) {
                    x[i] = X[i] = xs[i];
                    XD[i] = XD1[i];
                }
            } else {
                /* Redo the step in all coordinates from its start. */
                chart = 1;
                if ((status = reducedmech_augmented_xdd(m, t, X, XD, p, XDD, rest)) != m->ok) return status;
            }
        }
        if (chart == 1) {
            for (i = 0; i < nc; ++i) {
                X1[i] = X[i];
                XD1[i] = XD[i];
            }
            status = reducedmech_step_all(m, t, dt, X1, XD1, XDD, p, scale, rest);
            if (status == m->ok) status = reducedmech_augmented_xdd(m, t + dt, X1, XD1, p, XDD, rest);
            if (status != m->ok) return status;
            for (i = 0; i < nc; ++i) {
                X[i] = x[i] = X1[i];
                XD[i] = XD1[i];
            }
            for (i = 0; i < nd; ++i) {
                q[i] = X[i];
                v[i] = XD[i];
                acc[i] = XDD[i];
            }
            if (reducedmech_rates(m, X, v, p, XD1, rest) < m->return_cond) {
                chart = 0; /* back in the drivers' chart: its branch as it is now */
                reducedmech_det_signs(m, x, p, sign0, rest);
            }
        }
        for (i = 0; i < nc; ++i) {
            traj_x[(n + 1) * (size_t)nc + (size_t)i] = x[i];
            traj_xd[(n + 1) * (size_t)nc + (size_t)i] = XD[i];
        }
        for (i = 0; i < nd; ++i) traj_acc[(n + 1) * (size_t)nd + (size_t)i] = acc[i];
        traj_chart[n + 1] = (double)chart;
        *done = n + 1;
    }
    return m->ok;
}

#endif /* REDUCEDMECH_RUNTIME */
