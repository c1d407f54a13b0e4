/* Fuzz harness for a generated reducedmech C module (tests/test_sanitizers.py).
 *
 * Generic across mechanisms: it is compiled once per module together with the module's
 * .c, the module's header forced in with -include, and a few -D defines written by the
 * test from the header (the sizes come from the header's own NAME_N_* defines):
 *
 *   gcc -std=c99 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
 *       -include paper_fivebar.h -DMECH=paper_fivebar -DMECH_UP=PAPER_FIVEBAR \
 *       -DFUZZ_PARTIALS="X(crank) X(rocker)" -DFUZZ_N_BLOCKS=1 \
 *       [-DFUZZ_HAVE_inverse_dynamics] [-DFUZZ_HAVE_pose_check] [-DTA_<fn>="t,"] \
 *       [-DFUZZ_X0=... -DFUZZ_QD0=...] [-DFUZZ_INERTIA_PARAMS=1,2,3] \
 *       fuzz_harness.c paper_fivebar.c -lm
 *
 * FUZZ_NEWTON_RESID: newton_step also writes the squared residual (x, p, step, resid,
 * scale) instead of (x, p, step, scale).
 * FUZZ_X0 / FUZZ_QD0: an assembled state of the spec (drivers first) for the "physical"
 * inputs; FUZZ_INERTIA_PARAMS: indices of the mass and inertia parameters, zeroed for
 * the "no inertia" inputs; TA_<fn>: the time argument of a time-dependent function.
 *
 * Every generated function is called with random inputs of five kinds:
 *   physical  - near the spec's assembled state (Newton assembles, the motion integrates),
 *   moderate  - finite values of moderate size, parameters near the defaults,
 *   noinertia - moderate, with every mass and inertia parameter zero,
 *   wild      - entries replaced at random by NaN, +-inf, +-1e300, +-1e-300, +-0,
 *               denormals, DBL_MAX,
 *   huge      - every entry +-1e300 or +-1e-300.
 * Checks of every call (each failure is one line "FAIL [tag] function: ..." on stdout;
 * the tag names the check):
 *   status        the status code is one of {0, 1, 2, 3, 5}, and one the function can give;
 *   written       every output element is written: two runs with different sentinels in
 *                 the outputs give bit-identical results (no garbage, no uninitialised
 *                 output, deterministic);
 *   nan           on a nonzero status every output is NaN (nan-forward-x: forward's x);
 *   finite        on status 0 every output is finite, for finite inputs of moderate size
 *                 (kinds physical and moderate; finite-noinertia, finite-noinertia-partial:
 *                 kind noinertia);
 *   closed        when solve_position, forward, a forward_batch row or a trajectory row
 *                 reports 0, the coordinates are finite (closed-nan) and the loops close,
 *                 whatever the inputs (closed-wild, closed-nan-wild: wild and huge ones);
 *   batch         a batch call equals the single calls row by row (one parameter set, and a
 *                 parameter row per state), returns the number of
 *                 nonzero statuses and writes nothing past n;
 *   consistency   reduced and accelerations_driver_chart agree (status, and acc to rounding), for
 *                 finite moderate inputs;
 *   traj          simulate_rk4: *done in range, rows after it NaN.
 * Usage: fuzz_NAME ITERATIONS SEED [TAG...] [-v]: the checks of the given tags are
 * skipped (to keep a known bug from masking the others); -v prints the inputs of a failed
 * closure check. The process prints a summary (the statuses seen per function) and exits
 * 0 when no check failed; the sanitizers abort it (nonzero exit, report on stderr) on any
 * memory error or undefined behaviour.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define FN(name) CAT(CAT(MECH, _), name)
#define UP(name) CAT(CAT(MECH_UP, _), name)
#define STR_(a) #a
#define STR(a) STR_(a)

#define NC UP(N_COORDS)
#define ND UP(N_DRIVERS)
#define NDEP UP(N_DEPENDENT)
#define NB UP(N_BODIES)
#define NP UP(N_PARAMS)
#define NR UP(N_RESIDUAL)
#ifndef FUZZ_N_BLOCKS
#define FUZZ_N_BLOCKS 1
#endif
#define NBLK FUZZ_N_BLOCKS

/* The parameter argument (absent in a folded build) and the time argument. */
#if NP > 0
#define PA p,
#define PBA p, 0,
#define NPA NP
#else
#define PA
#define PBA
#define NPA 1
#endif
#define TA(fn) CAT(TA_, fn)
#ifndef TA_residual
#define TA_residual
#endif
#ifndef TA_jacobian
#define TA_jacobian
#endif
#ifndef TA_newton_step
#define TA_newton_step
#endif
#ifndef TA_pose_check
#define TA_pose_check
#endif
#ifndef TA_influence
#define TA_influence
#endif
#ifndef TA_second_partials
#define TA_second_partials
#endif
#ifndef TA_velocities
#define TA_velocities
#endif
#ifndef TA_reduced
#define TA_reduced
#endif
#ifndef TA_energy
#define TA_energy
#endif
#ifndef TA_inverse_dynamics
#define TA_inverse_dynamics
#endif
#ifndef TA_accelerations
#define TA_accelerations
#endif
#ifndef TA_accelerations_driver_chart
#define TA_accelerations_driver_chart
#endif
#ifndef TA_augmented
#define TA_augmented
#endif
#ifndef TA_solve_position
#define TA_solve_position
#endif
#ifndef TA_forward
#define TA_forward
#endif
#ifndef TA_accelerations_batch
#define TA_accelerations_batch
#endif
#ifndef TA_forward_batch
#define TA_forward_batch
#endif
#ifndef TA_partial
#define TA_partial
#endif

/* newton_step's outputs: (step, scale), or (step, resid, scale). */
#ifdef FUZZ_NEWTON_RESID
#define NEWTON_OUTS(step, resid, scale) step, resid, scale
#define N_NEWTON_OUTS 3
#else
#define NEWTON_OUTS(step, resid, scale) step, scale
#define N_NEWTON_OUTS 2
#endif

typedef FN(partial_t) partial_t;
typedef FN(reduced_t) reduced_t;

enum { K_PHYSICAL, K_MODERATE, K_NOINERTIA, K_WILD, K_HUGE, N_KINDS };
static const char *KIND_NAMES[N_KINDS] = {"physical", "moderate", "noinertia", "wild", "huge"};

/* ---- random numbers (xorshift64*, fixed seed: reproducible) ------------------------ */
static uint64_t rng_state = 0x9E3779B97F4A7C15ULL;
static uint64_t rnd(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}
static double uni(double lo, double hi) { return lo + (hi - lo) * (double)(rnd() >> 11) * (1.0 / 9007199254740992.0); }
static double special(void)
{
    static const double v[] = {0.0, -0.0, 1e300, -1e300, 1e-300, -1e-300, DBL_MAX, -DBL_MAX, 4.9406564584124654e-324,
                               DBL_MIN, 1e154, -1e154};
    switch (rnd() % 4) {
    case 0: return NAN;
    case 1: return (rnd() & 1) ? INFINITY : -INFINITY;
    default: return v[rnd() % (sizeof v / sizeof v[0])];
    }
}

/* ---- failure bookkeeping ------------------------------------------------------------ */
static const char *skipped[16];
static int n_skipped = 0;
static long n_fail = 0, n_checks = 0, n_calls = 0;
static int cur_kind = 0;
static long cur_iter = 0;

static int skip(const char *tag)
{
    int i;
    for (i = 0; i < n_skipped; ++i)
        if (strcmp(skipped[i], tag) == 0) return 1;
    return 0;
}
/* Each failure is counted; the first three of each (tag, function) are printed. */
static const char *printed_tag[256], *printed_fn[256];
static int printed_n[256], n_printed = 0;
static void fail(const char *tag, const char *fn, const char *what)
{
    int i;
    ++n_fail;
    for (i = 0; i < n_printed; ++i)
        if (strcmp(printed_tag[i], tag) == 0 && strcmp(printed_fn[i], fn) == 0) break;
    if (i == n_printed && n_printed < 256) {
        printed_tag[i] = tag;
        printed_fn[i] = fn;
        printed_n[i] = 0;
        ++n_printed;
    }
    if (i < 256 && printed_n[i]++ < 3)
        printf("FAIL [%s] %s: %s (input kind %s, iteration %ld)\n", tag, fn, what, KIND_NAMES[cur_kind], cur_iter);
}
#define CHECK(tag, fn, cond, what)                    \
    do {                                              \
        if (!skip(tag)) {                             \
            ++n_checks;                               \
            if (!(cond)) fail(tag, fn, what);         \
        }                                             \
    } while (0)

/* Statuses seen per function: the test requires some coverage of the branches. */
#define MAX_FNS 64
static const char *fn_names[MAX_FNS];
static long fn_status[MAX_FNS][8];
static int n_fns = 0;
static void seen(const char *fn, int status)
{
    int i;
    for (i = 0; i < n_fns; ++i)
        if (strcmp(fn_names[i], fn) == 0) break;
    if (i == n_fns && n_fns < MAX_FNS) fn_names[n_fns++] = fn;
    if (i < MAX_FNS) fn_status[i][(status >= 0 && status < 7) ? status : 7]++;
}

static int all_finite(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}
static int all_nan(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isnan(v[i])) return 0;
    return 1;
}

/* ---- the generic check of one call --------------------------------------------------- */
#define MAX_OUT 4096
typedef struct {
    double *p;
    size_t n;
} out_t;

static const double SENT_A = 7.7777e77, SENT_B = -3.3333e-33;
static double saved[MAX_OUT];

static void fill_outs(out_t *o, int no, double v)
{
    int k;
    size_t i;
    for (k = 0; k < no; ++k)
        for (i = 0; i < o[k].n; ++i) o[k].p[i] = v;
}
static size_t save_outs(out_t *o, int no)
{
    int k;
    size_t m = 0;
    for (k = 0; k < no; ++k) {
        memcpy(saved + m, o[k].p, o[k].n * sizeof(double));
        m += o[k].n;
    }
    return m;
}
static int same_outs(out_t *o, int no)
{
    int k;
    size_t m = 0;
    for (k = 0; k < no; ++k) {
        if (memcmp(saved + m, o[k].p, o[k].n * sizeof(double)) != 0) return 0;
        m += o[k].n;
    }
    return 1;
}

/* The tag of the "finite" check: apart for the inputs without inertia (and for the
 * partial mechanisms there), so that a known bug can be skipped alone. */
static const char *finite_tag(const char *fn)
{
    if (cur_kind != K_NOINERTIA) return "finite";
    return strncmp(fn, "partial_", 8) == 0 ? "finite-noinertia-partial" : "finite-noinertia";
}

/* allowed: bit mask of the statuses the function may return. moderate: finite inputs of
 * moderate size. */
static void judge(const char *fn, int s1, int s2, out_t *o, int no, unsigned allowed, int moderate)
{
    int k, finite = 1, nan = 1;
    char what[160];
    ++n_calls;
    seen(fn, s1);
    snprintf(what, sizeof what, "status %d", s1);
    CHECK("status", fn, s1 >= 0 && s1 < 32 && ((1u << s1) & allowed & 0x2Fu), what);
    CHECK("written", fn, s1 == s2 && same_outs(o, no), "outputs not all written, or not deterministic");
    for (k = 0; k < no; ++k) {
        finite &= all_finite(o[k].p, o[k].n);
        nan &= all_nan(o[k].p, o[k].n);
    }
    snprintf(what, sizeof what, "status %d but outputs are not all NaN", s1);
    if (s1 != 0) CHECK("nan", fn, nan, what);
    if (s1 == 0 && moderate) CHECK(finite_tag(fn), fn, finite, "status 0 but non-finite outputs for finite moderate inputs");
}

/* Run CALLEXPR twice (sentinels A and B in the outputs), then judge it. */
#define RUN(fn, outs, no, allowed, callexpr)                   \
    do {                                                       \
        int s1_, s2_;                                          \
        fill_outs(outs, no, SENT_A);                           \
        s1_ = (int)(callexpr);                                 \
        save_outs(outs, no);                                   \
        fill_outs(outs, no, SENT_B);                           \
        s2_ = (int)(callexpr);                                 \
        judge(fn, s1_, s2_, outs, no, allowed, moderate);      \
        last_status = s1_;                                     \
    } while (0)

#define S(k) (1u << (k))
#define ANY (S(0) | S(1) | S(2) | S(3) | S(5))

/* ---- inputs ----------------------------------------------------------------------------- */
#ifdef FUZZ_X0
static const double X0[NC] = {FUZZ_X0};
static const double QD0[ND] = {FUZZ_QD0};
#endif
#ifdef FUZZ_INERTIA_PARAMS
static const int INERTIA[] = {FUZZ_INERTIA_PARAMS};
#endif

static void gen(double *v, size_t n, int kind, double lo, double hi)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        if (kind == K_WILD)
            v[i] = (rnd() % 3 == 0) ? special() : uni(lo, hi);
        else if (kind == K_HUGE)
            v[i] = ((rnd() & 1) ? 1e300 : 1e-300) * ((rnd() & 1) ? 1.0 : -1.0);
        else
            v[i] = uni(lo, hi);
    }
}

static void gen_params(double *p, int kind)
{
#if NP > 0
    int i;
    for (i = 0; i < NP; ++i) p[i] = FN(defaults)[i] * uni(0.5, 2.0);
    if (kind == K_PHYSICAL)
        for (i = 0; i < NP; ++i) p[i] = FN(defaults)[i] * uni(0.98, 1.02);
    if (kind == K_WILD)
        for (i = 0; i < NP; ++i)
            if (rnd() % 4 == 0) p[i] = special();
    if (kind == K_HUGE)
        for (i = 0; i < NP; ++i) p[i] = ((rnd() & 1) ? 1e300 : 1e-300) * ((rnd() & 1) ? 1.0 : -1.0);
#ifdef FUZZ_INERTIA_PARAMS
    if (kind == K_NOINERTIA)
        for (i = 0; i < (int)(sizeof INERTIA / sizeof INERTIA[0]); ++i) p[INERTIA[i]] = 0.0;
#endif
#else
    (void)kind;
    p[0] = 0.0;
#endif
}

/* The loops close at x (finite, residual small against the length scale). */
static int closes(const double *x, const double *p)
{
    double phi[NR > 0 ? NR : 1], step[NDEP > 0 ? NDEP : 1], scale = NAN, resid = NAN, r = 0.0;
    int i;
    (void)p;
    (void)resid;
    if (NR == 0) return 1;
    FN(residual)(x, PA TA(residual) phi);
    FN(newton_step)(x, PA TA(newton_step) NEWTON_OUTS(step, &resid, &scale));
    for (i = 0; i < NR; ++i) r = fmax(r, fabs(phi[i]));
    return isfinite(scale) ? r <= 1e-8 * fmax(scale, 1e-300) : r <= 1e-8;
}

/* With a second argument "-v" the inputs of a failed closure check are printed. */
static int verbose = 0;
static const double *cur_drv, *cur_guess, *cur_p;
static void print_vec(const char *name, const double *v, int n)
{
    int i;
    printf("    %s =", name);
    for (i = 0; i < n; ++i) printf(" %.17g", v[i]);
    printf("\n");
}

/* A state reported assembled (status 0) must be finite and close the loops (tags with
 * -wild for the wild and huge inputs). */
static void check_closed(const char *fn, const double *x, const double *p)
{
    int ok = all_finite(x, NC), wild = cur_kind == K_WILD || cur_kind == K_HUGE;
    if (!ok)
        CHECK(wild ? "closed-nan-wild" : "closed-nan", fn, 0, "status 0 but the coordinates are not finite");
    else {
        ok = closes(x, p);
        CHECK(wild ? "closed-wild" : "closed", fn, ok, "status 0 but the loops do not close");
    }
    if (!ok && verbose) {
        double phi[NR > 0 ? NR : 1];
        FN(residual)(x, PA TA(residual) phi);
        print_vec("drivers", cur_drv, ND);
        print_vec("guess", cur_guess, NDEP);
        print_vec("x", x, NC);
        print_vec("residual", phi, NR);
#if NP > 0
        print_vec("p", p, NP);
#endif
    }
}

/* ---- one iteration: every function once on inputs of one kind ---------------------------- */
#define NSTEPS_MAX 6
#define NBATCH_MAX 4

static void iteration(int kind)
{
    double p[NPA], x[NC], qd[ND], qdd[ND], drv[ND], guess[NDEP > 0 ? NDEP : 1];
    double phi[NR > 0 ? NR : 1], jac[NR * NDEP > 0 ? NR * NDEP : 1], step[NDEP > 0 ? NDEP : 1], scale[1], nresid[1];
    double K[NDEP * ND > 0 ? NDEP * ND : 1], H[NDEP * ND * ND > 0 ? NDEP * ND * ND : 1];
    double xd[NC], omega[NB], acc[ND], eps[NB], tau[ND], T[1], V[1], power[1], xs[NC];
    double dets[NBLK], sing[NBLK], resid[1], pscale[1];
    partial_t part;
    reduced_t red;
    int i, moderate = (kind == K_PHYSICAL || kind == K_MODERATE || kind == K_NOINERTIA), last_status = 0;
    int have_state = 0;
    out_t o[4];

    cur_kind = kind;
    gen_params(p, kind);
    gen(x, NC, kind, -3.5, 3.5);
    gen(qd, ND, kind, -12.0, 12.0);
    gen(qdd, ND, kind, -100.0, 100.0);
    gen(drv, ND, kind, -3.5, 3.5);
    gen(guess, NDEP, kind, -3.5, 3.5);
#ifdef FUZZ_X0
    if (kind == K_PHYSICAL) {
        for (i = 0; i < ND; ++i) drv[i] = X0[i] + uni(-0.05, 0.05) * (1.0 + fabs(X0[i]));
        for (i = 0; i < NDEP; ++i) guess[i] = X0[ND + i];
        for (i = 0; i < ND; ++i) qd[i] = QD0[i] * uni(-1.5, 1.5);
        if (FN(solve_position)(drv, guess, PA TA(solve_position) xs) == 0) {
            memcpy(x, xs, sizeof x);
            have_state = 1;
        }
    }
#endif
    (void)have_state;
    cur_drv = drv;
    cur_guess = guess;
    cur_p = p;

    o[0].p = phi; o[0].n = NR;
    RUN("residual", o, 1, S(0), FN(residual)(x, PA TA(residual) phi));
    o[0].p = jac; o[0].n = NR * NDEP;
    RUN("jacobian", o, 1, S(0), FN(jacobian)(x, PA TA(jacobian) jac));
    o[0].p = step; o[0].n = NDEP; o[1].p = scale; o[1].n = 1; o[2].p = nresid; o[2].n = 1;
    RUN("newton_step", o, N_NEWTON_OUTS, S(0) | S(1), FN(newton_step)(x, PA TA(newton_step) NEWTON_OUTS(step, nresid, scale)));
#ifdef FUZZ_HAVE_pose_check
    o[0].p = dets; o[0].n = NBLK; o[1].p = sing; o[1].n = NBLK; o[2].p = resid; o[2].n = 1; o[3].p = pscale; o[3].n = 1;
    RUN("pose_check", o, 4, S(0) | S(1), FN(pose_check)(x, PA TA(pose_check) dets, sing, resid, pscale));
#else
    (void)dets; (void)sing; (void)resid; (void)pscale;
#endif
    o[0].p = K; o[0].n = NDEP * ND;
    RUN("influence", o, 1, S(0) | S(1), FN(influence)(x, PA TA(influence) K));
    o[0].p = H; o[0].n = NDEP * ND * ND;
    RUN("second_partials", o, 1, S(0) | S(1), FN(second_partials)(x, PA TA(second_partials) H));
    o[0].p = xd; o[0].n = NC; o[1].p = omega; o[1].n = NB;
    RUN("velocities", o, 2, S(0) | S(1), FN(velocities)(x, qd, PA TA(velocities) xd, omega));

    /* Each partial reduced mechanism: a struct of doubles. */
    o[0].p = (double *)&part; o[0].n = sizeof part / sizeof(double);
#define X(d) RUN("partial_" #d, o, 1, S(0) | S(1) | S(2), FN(CAT(partial_, d))(x, qd, PA TA(partial) &part));
    FUZZ_PARTIALS
#undef X
    o[0].p = (double *)&red; o[0].n = sizeof red / sizeof(double);
    RUN("reduced", o, 1, S(0) | S(1) | S(2), FN(reduced)(x, qd, PA TA(reduced) &red));
#ifdef FUZZ_HAVE_inverse_dynamics
    o[0].p = tau; o[0].n = ND;
    RUN("inverse_dynamics", o, 1, S(0) | S(1), FN(inverse_dynamics)(x, qd, qdd, PA TA(inverse_dynamics) tau));
#else
    (void)tau; (void)qdd;
#endif
    o[0].p = T; o[0].n = 1; o[1].p = V; o[1].n = 1; o[2].p = power; o[2].n = 1;
    RUN("energy", o, 3, S(0) | S(1), FN(energy)(x, qd, PA TA(energy) T, V, power));
    o[0].p = acc; o[0].n = ND; o[1].p = eps; o[1].n = NB;
    RUN("accelerations_driver_chart", o, 2, S(0) | S(1) | S(2),
        FN(accelerations_driver_chart)(x, qd, PA TA(accelerations_driver_chart) acc, eps));
    {
        /* The driver chart's accelerations equal reduced's (same status; values to
         * rounding), for finite moderate inputs (with NaN inputs each may name another
         * failure: reduced also uses the scales mu_q). */
        int s_ = FN(reduced)(x, qd, PA TA(reduced) &red);
        char what[112];
        snprintf(what, sizeof what, "reduced gives status %d, accelerations_driver_chart %d", s_, last_status);
        if (moderate) CHECK("consistency", "reduced", s_ == last_status, what);
        if (moderate && s_ != last_status && verbose) {
            print_vec("x", x, NC);
            print_vec("qd", qd, ND);
#if NP > 0
            print_vec("p", p, NP);
#endif
            print_vec("reduced.Jstar", red.Jstar, ND);
        }
        if (s_ == 0 && last_status == 0 && moderate && all_finite(acc, ND))
            for (i = 0; i < ND; ++i)
                CHECK("consistency", "reduced", fabs(red.acc[i] - acc[i]) <= 1e-12 * fmax(fabs(acc[i]), fabs(red.acc[i])) + 1e-300,
                      "reduced.acc differs from accelerations_driver_chart");
    }
    {
        /* The module's accelerations: the driver chart where it answers (the same
         * numbers), the augmented route where it reports SINGULAR. */
        double acc_dc[ND], eps_dc[NB > 0 ? NB : 1];
        const int s_dc = FN(accelerations_driver_chart)(x, qd, PA TA(accelerations_driver_chart) acc_dc, eps_dc);
        o[0].p = acc; o[0].n = ND; o[1].p = eps; o[1].n = NB;
        RUN("accelerations", o, 2, S(0) | S(1) | S(2), FN(accelerations)(x, qd, PA TA(accelerations) acc, eps));
        if (s_dc == 0)
            for (i = 0; i < ND; ++i)
                CHECK("consistency", "accelerations",
                      last_status == 0 && (acc[i] == acc_dc[i] || (isnan(acc[i]) && isnan(acc_dc[i]))),
                      "accelerations differs from the driver chart where that answers");
    }

    o[0].p = xs; o[0].n = NC;
    RUN("solve_position", o, 1, S(0) | S(1) | S(3), FN(solve_position)(drv, guess, PA TA(solve_position) xs));
    if (last_status == 0) check_closed("solve_position", xs, p);

    /* forward: x is judged apart (tag nan-forward-x): on a failure of the dynamics
     * after a successful position analysis it keeps the assembled coordinates. */
    o[0].p = acc; o[0].n = ND; o[1].p = eps; o[1].n = NB; o[2].p = xs; o[2].n = NC;
    {
        int s1_, s2_;
        fill_outs(o, 3, SENT_A);
        s1_ = FN(forward)(drv, qd, guess, PA TA(forward) xs, acc, eps);
        save_outs(o, 3);
        fill_outs(o, 3, SENT_B);
        s2_ = FN(forward)(drv, qd, guess, PA TA(forward) xs, acc, eps);
        CHECK("written", "forward", s1_ == s2_ && same_outs(o, 3), "outputs not all written, or not deterministic");
        judge("forward", s1_, s1_, o, 2, S(0) | S(1) | S(2) | S(3), moderate);
        if (s1_ != 0) CHECK("nan-forward-x", "forward", all_nan(xs, NC), "nonzero status but x is not NaN");
        else check_closed("forward", xs, p);
        if (s1_ == 0 && moderate) CHECK(finite_tag("forward"), "forward", all_finite(xs, NC), "status 0 but x is not finite");
    }

    /* Batches: rows of this kind, compared with the single calls. */
    {
        size_t n = (size_t)(rnd() % (NBATCH_MAX + 1)), k, bad = 0, ret;
        double bx[NBATCH_MAX * NC + 1], bqd[NBATCH_MAX * ND + 1], bacc[NBATCH_MAX * ND + 1], beps[NBATCH_MAX * NB + 1];
        double bdrv[NBATCH_MAX * ND + 1], bguess[NBATCH_MAX * NDEP + 1], bxs[NBATCH_MAX * NC + 1];
        double sacc[ND], seps[NB], sx[NC];
        int bst[NBATCH_MAX + 1], s_;
        for (k = 0; k < n; ++k) {
            memcpy(bx + k * NC, x, sizeof x);
            memcpy(bqd + k * ND, qd, sizeof qd);
            memcpy(bdrv + k * ND, drv, sizeof drv);
            if (NDEP > 0) memcpy(bguess + k * NDEP, guess, sizeof guess);
            if (k > 0) {  /* vary the rows */
                gen(bqd + k * ND, ND, kind, -12.0, 12.0);
                if (kind != K_PHYSICAL) gen(bx + k * NC, NC, kind, -3.5, 3.5);
            }
        }
        for (k = 0; k < n * NC; ++k) bxs[k] = SENT_A;
        for (k = 0; k <= n; ++k) bst[k] = -77;
        ret = FN(accelerations_batch)(n, bx, bqd, PBA TA(accelerations_batch) bacc, beps, bst);
        ++n_calls;
        for (k = 0; k < n; ++k) {
            s_ = FN(accelerations)(bx + k * NC, bqd + k * ND, PA TA(accelerations) sacc, seps);
            seen("accelerations_batch", bst[k]);
            CHECK("batch", "accelerations_batch", bst[k] == s_ && memcmp(sacc, bacc + k * ND, sizeof sacc) == 0
                  && memcmp(seps, beps + k * NB, sizeof seps) == 0, "a row differs from the single call");
            bad += bst[k] != 0;
        }
        CHECK("batch", "accelerations_batch", ret == bad, "return value is not the number of nonzero statuses");
        CHECK("batch", "accelerations_batch", bst[n] == -77, "status written past n");

        for (k = 0; k <= n; ++k) bst[k] = -77;
        bad = 0;
        ret = FN(forward_batch)(n, bdrv, bqd, bguess, PBA TA(forward_batch) bxs, bacc, beps, bst);
        ++n_calls;
        for (k = 0; k < n; ++k) {
            s_ = FN(forward)(bdrv + k * ND, bqd + k * ND, bguess + k * NDEP, PA TA(forward) sx, sacc, seps);
            seen("forward_batch", bst[k]);
            CHECK("batch", "forward_batch", bst[k] == s_ && memcmp(sx, bxs + k * NC, sizeof sx) == 0
                  && memcmp(sacc, bacc + k * ND, sizeof sacc) == 0 && memcmp(seps, beps + k * NB, sizeof seps) == 0,
                  "a row differs from the single call");
            if (bst[k] == 0) check_closed("forward_batch", bxs + k * NC, p);
            bad += bst[k] != 0;
        }
        CHECK("batch", "forward_batch", ret == bad, "return value is not the number of nonzero statuses");
#if NP > 0
        {   /* A parameter row per state (p_stride = NP), each row scaled: row k equals the single call with it. */
            double bp[NBATCH_MAX * NP + 1];
            size_t j;
            for (k = 0; k < n; ++k)
                for (j = 0; j < (size_t)NP; ++j) bp[k * NP + j] = p[j] * (1.0 + 0.01 * (double)k);
            bad = 0;
            ret = FN(forward_batch)(n, bdrv, bqd, bguess, bp, (size_t)NP, TA(forward_batch) bxs, bacc, beps, bst);
            ++n_calls;
            for (k = 0; k < n; ++k) {
                s_ = FN(forward)(bdrv + k * ND, bqd + k * ND, bguess + k * NDEP, bp + k * NP, TA(forward) sx, sacc,
                                 seps);
                CHECK("batch", "forward_batch", bst[k] == s_ && memcmp(sx, bxs + k * NC, sizeof sx) == 0
                      && memcmp(sacc, bacc + k * ND, sizeof sacc) == 0, "a row of per-state parameters differs");
                bad += bst[k] != 0;
            }
            CHECK("batch", "forward_batch", ret == bad, "return value is not the number of nonzero statuses");
            bad = 0;
            ret = FN(accelerations_batch)(n, bx, bqd, bp, (size_t)NP, TA(accelerations_batch) bacc, beps, bst);
            ++n_calls;
            for (k = 0; k < n; ++k) {
                s_ = FN(accelerations)(bx + k * NC, bqd + k * ND, bp + k * NP, TA(accelerations) sacc, seps);
                CHECK("batch", "accelerations_batch", bst[k] == s_ && memcmp(sacc, bacc + k * ND, sizeof sacc) == 0
                      && memcmp(seps, beps + k * NB, sizeof seps) == 0, "a row of per-state parameters differs");
                bad += bst[k] != 0;
            }
            CHECK("batch", "accelerations_batch", ret == bad, "return value is not the number of nonzero statuses");
        }
#endif
    }

    /* The law of motion, a few RK4 steps. */
    {
        size_t nsteps = (size_t)(rnd() % (NSTEPS_MAX + 1)), done = 12345, done2 = 54321, k, r;
        double tx[(NSTEPS_MAX + 1) * NC], tqd[(NSTEPS_MAX + 1) * NC], tacc[(NSTEPS_MAX + 1) * ND];
        double tchart[NSTEPS_MAX + 1];
        double t0 = (kind == K_WILD && rnd() % 3 == 0) ? special() : uni(-1.0, 1.0);
        double dt = (kind == K_WILD && rnd() % 3 == 0) ? special() : uni(1e-4, 2e-3);
        int s1, s2;
        if (kind == K_HUGE) dt = 1e300;
        o[0].p = tx; o[0].n = (nsteps + 1) * NC;
        o[1].p = tqd; o[1].n = (nsteps + 1) * NC;
        o[2].p = tacc; o[2].n = (nsteps + 1) * ND;
        o[3].p = tchart; o[3].n = nsteps + 1;
        fill_outs(o, 4, SENT_A);
        s1 = FN(simulate_rk4)(drv, qd, guess, PA t0, dt, nsteps, tx, tqd, tacc, tchart, &done);
        save_outs(o, 4);
        fill_outs(o, 4, SENT_B);
        s2 = FN(simulate_rk4)(drv, qd, guess, PA t0, dt, nsteps, tx, tqd, tacc, tchart, &done2);
        ++n_calls;
        seen("simulate_rk4", s1);
        CHECK("status", "simulate_rk4", s1 == 0 || s1 == 1 || s1 == 2 || s1 == 3 || s1 == 5, "status not in {0,1,2,3,5}");
        CHECK("written", "simulate_rk4", s1 == s2 && done == done2 && same_outs(o, 4), "outputs not all written, or not deterministic");
        CHECK("traj", "simulate_rk4", done <= nsteps && (s1 != 0 || done == nsteps), "*done out of range");
        for (r = 0; r <= nsteps; ++r) {
            int valid = (r <= done) && !(s1 != 0 && done == 0 && all_nan(tx, NC));
            if (r > done || !valid) {
                CHECK("traj", "simulate_rk4", all_nan(tx + r * NC, NC) && all_nan(tqd + r * NC, NC) && all_nan(tacc + r * ND, ND),
                      "a row after the last completed step is not NaN");
            } else {
                check_closed("simulate_rk4", tx + r * NC, p);
                if (moderate)
                    CHECK(finite_tag("simulate_rk4"), "simulate_rk4", all_finite(tqd + r * NC, NC) && all_finite(tacc + r * ND, ND),
                          "a completed row is not finite");
            }
        }
        (void)k;
    }
}

int main(int argc, char **argv)
{
    long iters = argc > 1 ? atol(argv[1]) : 1000, it;
    int i, kind;
    if (argc > 2) rng_state ^= (uint64_t)strtoull(argv[2], NULL, 10) * 0x2545F4914F6CDD1DULL;
    for (i = 3; i < argc && n_skipped < 16; ++i) {
        if (strcmp(argv[i], "-v") == 0)
            verbose = 1;
        else
            skipped[n_skipped++] = argv[i];
    }
    for (it = 0; it < iters; ++it) {
        cur_iter = it;
        kind = (int)(it % N_KINDS);
#ifndef FUZZ_X0
        if (kind == K_PHYSICAL) kind = K_MODERATE;
#endif
#ifndef FUZZ_INERTIA_PARAMS
        if (kind == K_NOINERTIA) kind = K_MODERATE;
#endif
        iteration(kind);
    }
    printf("mechanism %s: %ld iterations, %ld calls, %ld checks, %ld failures\n", STR(MECH), iters, n_calls, n_checks, n_fail);
    for (i = 0; i < n_fns; ++i)
        printf("statuses %s: 0=%ld 1=%ld 2=%ld 3=%ld 5=%ld other=%ld\n", fn_names[i], fn_status[i][0], fn_status[i][1],
               fn_status[i][2], fn_status[i][3], fn_status[i][5], fn_status[i][4] + fn_status[i][6] + fn_status[i][7]);
    return n_fail ? 1 : 0;
}
