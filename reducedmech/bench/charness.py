"""A tiny C harness that times the generated C from C itself (no Python per call).

It reads the states from a binary file, then times, per state: the exact accelerations
one call at a time, the batched entry point, the forward dynamics from the drivers alone
(position analysis included) warm (the guess 1e-3 rad off the state's own pose) and cold
(one guess for every state: the spec's pose), and the floor — only the sines and cosines
of every coordinate for the same states.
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
    double *x, *qd, *acc, *eps, *xo, *sink, t0, best[5][64], med[5], cold[NDEP > 0 ? NDEP : 1];
    int *status;
    double floor_sum = 0.0, acc_sum = 0.0;
    FILE *f = fopen(argv[1], "rb");
    if (!f || fread(&n, sizeof n, 1, f) != 1) return 1;
    x = malloc(n * NC * sizeof *x); qd = malloc(n * ND * sizeof *qd);
    acc = malloc(n * ND * sizeof *acc); eps = malloc(n * NB * sizeof *eps); xo = malloc(n * NC * sizeof *xo);
    status = malloc(n * sizeof *status); sink = malloc(n * sizeof *sink);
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
        {prefix}_accelerations_batch(n, x, qd, {pargs}acc, eps, status);
        if (r) best[1][r - 1] = (now() - t0) / n;
        /* 2: forward dynamics from the drivers alone (guess: the state's own dependent coordinates, perturbed) */
        t0 = now();
        for (k = 0; k < n; ++k) {{
            double g[NDEP > 0 ? NDEP : 1];
            size_t i;
            for (i = 0; i < NDEP; ++i) g[i] = x[k * NC + ND + i] + 1e-3;
            {prefix}_forward(x + k * NC, qd + k * ND, g, {pargs}xo + k * NC, acc + k * ND, eps + k * NB);
        }}
        if (r) best[2][r - 1] = (now() - t0) / n;
        /* 3: the floor: sin and cos of every body angle coordinate */
        t0 = now();
        for (k = 0; k < n; ++k) {{
            double s = 0.0;
            size_t i;
            for (i = 0; i < NC; ++i) s += sin(x[k * NC + i]) + cos(x[k * NC + i]);
            sink[k] = s;
        }}
        if (r) best[3][r - 1] = (now() - t0) / n;
        /* 4: forward dynamics from a cold guess: the same guess (the spec's pose) for every state */
        t0 = now();
        for (k = 0; k < n; ++k)
            {prefix}_forward(x + k * NC, qd + k * ND, cold, {pargs}xo + k * NC, acc + k * ND, eps + k * NB);
        if (r) best[4][r - 1] = (now() - t0) / n;
        for (k = 0; k < n; ++k) {{ floor_sum += sink[k]; acc_sum += acc[k * ND]; }}
    }}
    for (k = 0; k < 5; ++k) {{ qsort(best[k], reps, sizeof(double), cmp); med[k] = best[k][reps / 2]; }}
    printf("%.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %.6e %g\n", med[0], med[1], med[2], med[3], med[4],
           best[0][0], best[1][0], best[2][0], best[3][0], best[4][0], floor_sum + acc_sum);
    return 0;
}}
"""


def time_c(c_path, X, QD, p=None, reps=15, cc=None, cold=None):
    """Median and minimum seconds per state (one call, batch, forward warm, trig floor,
    forward cold), timed inside a C program compiled with -O2 against the generated
    source. ``cold`` is the dependent guess of the cold forward (default: the first
    state's dependent coordinates)."""
    c_path = Path(c_path)
    name = c_path.stem
    header = c_path.with_suffix(".h").read_text()
    folded = f"{name}_defaults" not in header
    P = name.upper()
    pargs = "" if folded else f"{name}_defaults, "
    single = f"{name}_accelerations(x + k * NC, qd + k * ND, {pargs}acc + k * ND, eps + k * NB);"
    src = _HARNESS.format(name=name, P=P, prefix=name, pargs=pargs, placeholder_single=single)
    if p is not None and not folded:
        raise ValueError("the harness uses the generated defaults")
    cc = cc or os.environ.get("CC", "cc")
    with tempfile.TemporaryDirectory() as tmp:
        h = Path(tmp) / "harness.c"
        write_atomic(h, src)
        exe = Path(tmp) / "harness"
        cmd = [cc, "-std=c99", "-O2", "-I", str(c_path.parent), str(h), str(c_path), "-o", str(exe), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            raise RuntimeError(res.stderr)
        data = Path(tmp) / "states.bin"
        X = np.ascontiguousarray(X, dtype=np.float64)
        QD = np.ascontiguousarray(QD, dtype=np.float64)
        nd = QD.shape[1]
        G = np.ascontiguousarray(X[0, nd:] if cold is None else cold, dtype=np.float64)
        write_atomic(data, np.array([X.shape[0]], dtype=np.uint64).tobytes() + X.tobytes() + QD.tobytes()
                     + G.tobytes())
        res = subprocess.run([str(exe), str(data), str(reps)], capture_output=True, text=True, check=True)
        out = res.stdout.split()
    vals = [float(v) for v in out[:10]]
    keys = ("single", "batch", "forward", "floor", "forward_cold")
    return {k: {"median": vals[i], "min": vals[5 + i], "repeats": reps} for i, k in enumerate(keys)}
