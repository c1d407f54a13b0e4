"""A tiny C harness that times the generated C from C itself (no Python per call).

It reads the states from a binary file, then times, per state: the exact accelerations
one call at a time, the batched entry point, the forward dynamics from the drivers alone
(position analysis included) from a warm guess (each state's own dependent coordinates,
1e-3 rad off) and from a cold one (the spec's pose, the same guess for every state), and
the floor — only the sines and cosines of every body angle for the same states. It writes
the accelerations of the one-state calls and of both forward routes, and the forward
routes' status codes, so that their errors are checked too.
"""

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from ..io import write_atomic

__all__ = ["time_c"]

_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"

#define NC {P}_N_COORDS
#define ND {P}_N_DRIVERS
#define NB {P}_N_BODIES
#define NDEP {P}_N_DEPENDENT

static double now(void) {{ struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }}
static int cmp(const void *a, const void *b)
{{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}}

int main(int argc, char **argv)
{{
    size_t n, k, r, reps = (size_t)atoi(argv[2]);
    double *x, *qd, *acc, *eps, *xo, *sink, *accw, *accc, *out, t0, best[5][64], med[5];
    double cold[NDEP > 0 ? NDEP : 1];
    int *stw, *stc;
    int *status;
    double floor_sum = 0.0, acc_sum = 0.0;
    FILE *f = fopen(argv[1], "rb");
    if (!f || fread(&n, sizeof n, 1, f) != 1) return 1;
    x = malloc(n * NC * sizeof *x); qd = malloc(n * ND * sizeof *qd);
    acc = malloc(n * ND * sizeof *acc); eps = malloc(n * NB * sizeof *eps); xo = malloc(n * NC * sizeof *xo);
    status = malloc(n * sizeof *status); sink = malloc(n * sizeof *sink);
    accw = malloc(n * ND * sizeof *accw); accc = malloc(n * ND * sizeof *accc);
    stw = malloc(n * sizeof *stw); stc = malloc(n * sizeof *stc);
    if (fread(x, sizeof *x, n * NC, f) != n * NC || fread(qd, sizeof *qd, n * ND, f) != n * ND) return 1;
    if (NDEP > 0 && fread(cold, sizeof *cold, NDEP, f) != NDEP) return 1;
    fclose(f);
    if (reps > 64) reps = 64;
    for (r = 0; r < reps + 1; ++r) {{
        /* 0: one state per call */
        t0 = now();
        for (k = 0; k < n; ++k) {placeholder_single}
        if (r) best[0][r - 1] = (now() - t0) / n;
        /* 1: the batched entry point */
        t0 = now();
        {prefix}_accelerations_batch(n, x, qd, {bpargs}acc, eps, status);
        if (r) best[1][r - 1] = (now() - t0) / n;
        /* 2: forward dynamics from the drivers alone, warm guess: the state's own dependent coordinates + 1e-3 */
        t0 = now();
        for (k = 0; k < n; ++k) {{
            double g[NDEP > 0 ? NDEP : 1];
            size_t i;
            for (i = 0; i < NDEP; ++i) g[i] = x[k * NC + ND + i] + 1e-3;
            stw[k] = {prefix}_forward(x + k * NC, qd + k * ND, g, {pargs}xo + k * NC, accw + k * ND, eps + k * NB);
        }}
        if (r) best[2][r - 1] = (now() - t0) / n;
        /* 4: the same from a cold guess: the spec's pose for every state */
        t0 = now();
        for (k = 0; k < n; ++k)
            stc[k] = {prefix}_forward(x + k * NC, qd + k * ND, cold, {pargs}xo + k * NC, accc + k * ND, eps + k * NB);
        if (r) best[4][r - 1] = (now() - t0) / n;
        /* 3: the floor: sin and cos of every body angle coordinate */
        t0 = now();
        for (k = 0; k < n; ++k) {{
            double s = 0.0;
            size_t i;
            for (i = 0; i < NC; ++i) s += sin(x[k * NC + i]) + cos(x[k * NC + i]);
            sink[k] = s;
        }}
        if (r) best[3][r - 1] = (now() - t0) / n;
        for (k = 0; k < n; ++k) {{ floor_sum += sink[k]; acc_sum += acc[k * ND]; }}
    }}
    /* the one-state accelerations again (the batch above overwrote acc), then the outputs */
    for (k = 0; k < n; ++k) {placeholder_single}
    f = fopen(argv[3], "wb");
    out = malloc(n * sizeof *out);
    if (!f) return 1;
    fwrite(acc, sizeof *acc, n * ND, f); fwrite(accw, sizeof *accw, n * ND, f); fwrite(accc, sizeof *accc, n * ND, f);
    for (k = 0; k < n; ++k) out[k] = stw[k];
    fwrite(out, sizeof *out, n, f);
    for (k = 0; k < n; ++k) out[k] = stc[k];
    fwrite(out, sizeof *out, n, f);
    fclose(f);
    for (k = 0; k < 5; ++k) {{ qsort(best[k], reps, sizeof(double), cmp); med[k] = best[k][reps / 2]; }}
    printf("%.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %g\n", med[0], med[1], med[2], med[3], med[4],
           best[0][0], best[1][0], best[2][0], best[3][0], best[4][0], floor_sum + acc_sum);
    return 0;
}}
"""


def time_c(c_path, X, QD, p=None, reps=15, cc=None, cold=None):
    """Median and minimum seconds per state (one call, batch, forward from a warm guess,
    trig floor, forward from a cold guess), timed inside a C program compiled with -O2
    against the generated source; also ``"acc"`` (n, drivers) of the one-state calls,
    ``"forward"``/``"forward_cold"`` accelerations and ``"status_*"`` of the forward routes.

    ``cold``: the cold guess of the dependent coordinates (default: the first state's)."""
    c_path = Path(c_path)
    name = c_path.stem
    header = c_path.with_suffix(".h").read_text()
    folded = f"{name}_defaults" not in header
    P = name.upper()
    pargs = "" if folded else f"{name}_defaults, "
    single = f"{name}_accelerations(x + k * NC, qd + k * ND, {pargs}acc + k * ND, eps + k * NB);"
    bpargs = "" if folded else f"{name}_defaults, 0, "
    src = _HARNESS.format(name=name, P=P, prefix=name, pargs=pargs, bpargs=bpargs, placeholder_single=single)
    if p is not None and not folded:
        raise ValueError("the harness uses the generated defaults")
    cc = cc or os.environ.get("CC", "cc")
    X = np.ascontiguousarray(X, dtype=np.float64)
    QD = np.ascontiguousarray(QD, dtype=np.float64)
    n, nd = X.shape[0], QD.shape[1]
    cold = X[0, nd:] if cold is None else np.asarray(cold, dtype=np.float64)
    with tempfile.TemporaryDirectory() as tmp:
        h = Path(tmp) / "harness.c"
        write_atomic(h, src)
        exe = Path(tmp) / "harness"
        cmd = [cc, "-std=c99", "-O2", "-I", str(c_path.parent), str(h), str(c_path), "-o", str(exe), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(res.stderr)
        data, outp = Path(tmp) / "states.bin", Path(tmp) / "out.bin"
        write_atomic(data, np.array([n], dtype=np.uint64).tobytes() + X.tobytes() + QD.tobytes()
                     + np.ascontiguousarray(cold, dtype=np.float64).tobytes())
        res = subprocess.run([str(exe), str(data), str(reps), str(outp)], capture_output=True, text=True, check=True)
        out = res.stdout.split()
        raw = np.fromfile(outp, dtype=np.float64)
    vals = [float(v) for v in out[:10]]
    keys = ("single", "batch", "forward", "floor", "forward_cold")
    timing = {k: {"median": vals[i], "min": vals[5 + i], "repeats": reps} for i, k in enumerate(keys)}
    m = n * nd
    timing["acc"] = raw[:m].reshape(n, nd)
    timing["acc_forward"] = raw[m:2 * m].reshape(n, nd)
    timing["acc_forward_cold"] = raw[2 * m:3 * m].reshape(n, nd)
    timing["status_forward"] = raw[3 * m:3 * m + n].astype(int)
    timing["status_forward_cold"] = raw[3 * m + n:3 * m + 2 * n].astype(int)
    return timing
