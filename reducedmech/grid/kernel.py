"""The cycle kernel of a design sweep: one C function over a chunk of designs and all
poses of their turn, built on the mechanism's generated C module.

``NAME_cycle.c`` includes ``NAME.c`` (one translation unit: the module's kernels inline
into the loop) and defines::

    size_t NAME_cycle(size_t m, size_t npts, const double *angles, const double *drivers0,
                      const double *qd, const double *guess0, const double *p, size_t p_stride,
                      double *tau, double *summary, int *status);

Design d (parameters ``p + d * p_stride``) is turned through the ``npts`` values
``angles`` of the swept driver (the others at ``drivers0``), each pose warm-started from
the previous one (the first from ``guess0``). At each pose the pose function
``NAME_cycle_pose`` (:mod:`reducedmech.grid.fused`: one straight-line function generated
from the derivation) gives the closed-form position analysis on the guess's branch and,
at that pose, the partial reduced mechanism's ``J*_q`` and driving torque at constant
speed ``-(M*_ext,q + M*_in,q)`` (rates ``qd``, the other drivers blocked), the
loop-closure Jacobian's block determinants and squared singularity indicators and the
transmission joints' line directions. Where it does not answer OK (a dyad near its dead
centre, a pose near a dead centre of the drivers, a mechanism without a complete closed
form) the module's own route answers: ``NAME_solve_position`` (Newton where the closed form does
not answer), ``NAME_partial_<driver>`` and ``NAME_pose_check``, the transmission
directions then printed from the chain's (``sympy.ccode``). The transmission quality is
``sin(min(mu, pi - mu))`` of the worst joint's angle ``mu``
(:mod:`reducedmech.design.transmission`).

Outputs: ``status`` and ``tau`` row-major over (design, pose), tau NaN where the status
is nonzero; ``summary``: one row of :data:`SUMMARY` per design, reduced over its regular
poses in pose order (no NumPy pass over the poses). Returns the number of poses with a
nonzero status. No allocation; C99 warning-free; deterministic.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from .. import cache, io
from ..codegen.cload import CFLAGS, compile_sealed

__all__ = ["CycleKernel", "kernel_source", "SUMMARY"]

#: The per-design summary row of the kernel, in order (:meth:`CycleKernel.__call__`).
SUMMARY = ("n_ok", "n_assembled", "crossed", "Jstar_min", "Jstar_max", "Jstar_sum", "tau_peak", "tau2_sum",
           "tau_sum", "quality_min", "indicator_min")

_TEMPLATE = """/* {name}_cycle: a design sweep's cycle kernel over the generated module {name}
 * (generated sources {digest}); see reducedmech.grid.kernel. */
#include "{name}.c"

{pose_function}

/* The module's own route at one pose: position analysis, partial reduced mechanism, pose
 * check; out as {name}_cycle_pose's (the transmission directions left to the caller). */
static int {name}_cycle_slow(const double *drv, const double *guess, const double *qd, const double *pd,
                             double *x, double *out)
{{
    {prefix}_partial_t part;
    double resid = 0.0, scale = 0.0;
    int i, st = {prefix}_solve_position(drv, guess, pd, x);
    if (st == {PREFIX}_OK) st = {prefix}_partial_{driver}({partial_args});
    if (st != {PREFIX}_OK) return st;
    for (i = 0; i < {nblk}; ++i) out[2 + i] = 0.0;
    {prefix}_pose_check(x, pd, out + 2, out + 2 + {nblk}, &resid, &scale);
    out[0] = part.Jstar;
    out[1] = -(part.Mext + part.Min);
    return st;
}}

size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, const double *qd,
                    const double *guess0, const double *p, size_t p_stride, double *tau, double *summary,
                    int *status);

size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, const double *qd,
                    const double *guess0, const double *p, size_t p_stride, double *tau, double *summary,
                    int *status)
{{
    size_t d, k, bad = 0;
    int i;
    for (d = 0; d < m; ++d) {{
        const double *pd = p_stride ? p + d * p_stride : p;
        double guess[{ndep1}], drv[{nd}], *sum = summary + d * {nsum};
        double n_ok = 0.0, n_asm = 0.0, jmin = HUGE_VAL, jmax = -HUGE_VAL, jsum = 0.0, tpeak = 0.0;
        double t2sum = 0.0, tsum = 0.0, qmin = HUGE_VAL, smin = HUGE_VAL;
        int pos[{nblk}], neg[{nblk}], crossed = 0;
        for (i = 0; i < {ndep}; ++i) guess[i] = guess0[i];
        for (i = 0; i < {nd}; ++i) drv[i] = drivers0[i];
        for (i = 0; i < {nblk}; ++i) pos[i] = neg[i] = 0;
        for (k = 0; k < npts; ++k) {{
            const size_t r = d * npts + k;
            double x[{nc}], out[{nout}], low, quality = HUGE_VAL;
            int st = {PREFIX}_SINGULAR, fast = 0;
            drv[{q}] = angles[k];
            if (fabs(angles[k]) < HUGE_VAL) {{
                double solved[{ndep1}];
                for (i = 0; i < {nd}; ++i) x[i] = drv[i];
                for (i = 0; i < {ndep}; ++i) x[{nd} + i] = guess[i];
                st = {name}_cycle_pose(x, qd, pd, solved, out);
                if (st == {PREFIX}_OK) {{
                    for (i = 0; i < {ndep}; ++i) x[{nd} + i] = solved[i];
                    if (!reducedmech_moderate(x, {nc})) st = {PREFIX}_SINGULAR;
                }}
                fast = st == {PREFIX}_OK;
            }}
            if (st != {PREFIX}_OK && st != {PREFIX}_ASSEMBLY_FAILED) st = {name}_cycle_slow(drv, guess, qd, pd, x, out);
            status[r] = st;
            if (st != {PREFIX}_ASSEMBLY_FAILED) n_asm += 1.0;
            if (st != {PREFIX}_OK) {{
                ++bad;
                tau[r] = NAN;
                continue;
            }}
            for (i = 0; i < {ndep}; ++i) guess[i] = x[{nd} + i];
            low = fabs(out[2 + {nblk}]);
            for (i = 0; i < {nblk}; ++i) {{
                const double si = fabs(out[2 + {nblk} + i]);
                low = si < low ? si : low;
                pos[i] |= out[2 + i] > 0.0;
                neg[i] |= out[2 + i] < 0.0;
            }}
            if (fast) {{
{transmission_fused}
            }} else {{
{transmission}
            }}
            n_ok += 1.0;
            jmin = out[0] < jmin ? out[0] : jmin;
            jmax = out[0] > jmax ? out[0] : jmax;
            jsum += out[0];
            tpeak = fabs(out[1]) > tpeak ? fabs(out[1]) : tpeak;
            t2sum += out[1] * out[1];
            tsum += out[1];
            smin = low < smin ? low : smin;
            qmin = quality < qmin ? quality : qmin;
            tau[r] = out[1];
        }}
        for (i = 0; i < {nblk}; ++i) crossed |= pos[i] & neg[i];
        sum[0] = n_ok;
        sum[1] = n_asm;
        sum[2] = crossed;
        sum[3] = n_ok > 0.0 ? jmin : NAN;
        sum[4] = n_ok > 0.0 ? jmax : NAN;
        sum[5] = jsum;
        sum[6] = n_ok > 0.0 ? tpeak : NAN;
        sum[7] = t2sum;
        sum[8] = tsum;
        sum[9] = qmin < HUGE_VAL ? qmin : NAN;
        sum[10] = n_ok > 0.0 ? sqrt(smin) : NAN;
    }}
    return bad;
}}
"""

_CDEF = ("size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, "
         "const double *qd, const double *guess0, const double *p, size_t p_stride, double *tau, double *summary, "
         "int *status);")


def transmission_code(mech, indent=16) -> str:
    """C statements that lower ``quality`` (a double, HUGE_VAL before) to the smallest
    ``sin(mu) = |u x v| / (|u| |v|)`` of the transmission joints at the pose ``x`` with the
    parameters ``pd`` (``sin(min(mu, pi - mu))``: no arc function per pose); an empty
    statement for a mechanism without such a joint."""
    import sympy as sp

    from ..design.transmission import direction_exprs, transmission_joints

    pad = " " * indent
    tjoints = transmission_joints(mech.model)
    if not tjoints:
        return pad + ";"
    subs = {c: sp.Symbol(f"x[{i}]", real=True) for i, c in enumerate(mech.chain.coords)}
    subs.update({p: sp.Symbol(f"pd[{j}]", real=True) for j, p in enumerate(mech.model.parameters)})
    exprs = [sp.sympify(e).xreplace(subs) for e in direction_exprs(mech, tjoints)]
    common, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("tr"))

    def c(e):
        return sp.ccode(e, standard="c99").replace("M_PI", "3.141592653589793")

    lines = [f"const double {s} = {c(e)};" for s, e in common]
    for k in range(len(tjoints)):
        lines += _quality_lines(k, *(c(e) for e in reduced[4 * k:4 * k + 4]))
    return "\n".join(pad + line for line in lines)


def _quality_lines(k, ux, uy, vx, vy) -> list[str]:
    """Joint ``k``'s directions from the C expressions given, and ``quality`` lowered to
    its ``sin(mu)``."""
    return [f"const double ux{k} = {ux}, uy{k} = {uy}, vx{k} = {vx}, vy{k} = {vy};",
            f"const double q{k} = fabs(ux{k} * vy{k} - uy{k} * vx{k}) / "
            f"sqrt((ux{k} * ux{k} + uy{k} * uy{k}) * (vx{k} * vx{k} + vy{k} * vy{k}));",
            f"if (q{k} < quality) quality = q{k};"]


def fused_transmission_code(n_joints: int, offset: int, indent=16) -> str:
    """:func:`transmission_code` from the pose function's direction outputs (``out[offset]``
    on, four per joint)."""
    pad = " " * indent
    if not n_joints:
        return pad + ";"
    lines = []
    for k in range(n_joints):
        lines += _quality_lines(k, *(f"out[{offset + 4 * k + i}]" for i in range(4)))
    return "\n".join(pad + line for line in lines)


def _stub(name: str) -> str:
    """A pose function for a mechanism without a complete closed form: every pose goes the
    module's way."""
    return (f"static int {name}_cycle_pose(const double *x, const double *qd, const double *p, double *solved, "
            f"double *out)\n{{\n    (void)x;\n    (void)qd;\n    (void)p;\n    (void)solved;\n    (void)out;\n"
            f"    return {name.upper()}_SINGULAR;\n}}")


def kernel_source(interface: dict, driver: int, digest: str, pose: str = "", n_joints: int = 0,
                  transmission: str = "                ;") -> str:
    """``NAME_cycle.c`` for the module of ``interface`` (its NAME.json), the swept driver's
    index ``driver``, the pose function's source ``pose`` (:func:`reducedmech.grid.fused.pose_function`;
    empty: none), the number of transmission joints and their statements at a pose
    :func:`transmission_code`)."""
    name = interface["name"]
    sizes = interface["sizes"]
    dname = interface["drivers"][driver]
    fn = interface["functions"][f"partial_{dname}"]
    args = {"x": "x", "qd": "qd", "p": "pd", "t": "0.0", "out": "&part"}
    nblk = max(sizes["blocks"], 1)
    return _TEMPLATE.format(
        name=name, prefix=name, PREFIX=name.upper(), digest=digest, nd=sizes["drivers"], ndep=sizes["dependent"],
        ndep1=max(sizes["dependent"], 1), nc=sizes["coords"], nblk=nblk, q=driver, nsum=len(SUMMARY),
        nout=2 + 2 * nblk + 4 * n_joints, pose_function=pose or _stub(name),
        driver=dname, partial_args=", ".join(args[a["name"]] for a in fn["args"]), transmission=transmission,
        transmission_fused=fused_transmission_code(n_joints, 2 + 2 * nblk))


def _pose_source(mech, driver: int) -> tuple[str, int]:
    """The pose function's source and the number of transmission joints (stored in the
    cache by the mechanism's content and the driver)."""
    import json

    from ..design.transmission import direction_exprs, transmission_joints
    from .fused import pose_function

    tjoints = transmission_joints(mech.model)

    def make():
        return pose_function(mech, driver, direction_exprs(mech, tjoints) if tjoints else [])

    k = cache.key("cycle_pose", cache.model_content(mech.model), driver)
    src = cache.memo("code", k, make, lambda text: json.dumps(text).encode(), lambda payload: json.loads(payload))
    return src, len(tjoints)


class CycleKernel:
    """The compiled cycle kernel of a mechanism's generated C module for one driver
    (built into the cache once per source, loaded with cffi); ``fused=False``: without the
    pose function, every pose by the module's own route (for comparison)."""

    def __init__(self, mech, driver: int, cc=None, fused: bool = True):
        import json

        import cffi

        from ..codegen.inmemory import _c_sources

        c_path = Path(_c_sources(mech, False))
        self.interface = json.loads(c_path.with_suffix(".json").read_text(encoding="utf-8"))
        self.name = self.interface["name"]
        self.driver = driver
        sizes = self.interface["sizes"]
        self.nc, self.nblk = sizes["coords"], max(sizes["blocks"], 1)
        self.n_params = sizes["params"]
        digest = c_path.parent.name
        pose, n_joints = _pose_source(mech, driver)
        src = kernel_source(self.interface, driver, digest, pose if fused else "", n_joints if fused else 0,
                            transmission_code(mech))
        self.path = _build(c_path, src, cc)
        self.ffi = cffi.FFI()
        self.ffi.cdef(_CDEF.format(name=self.name))
        self.lib = self.ffi.dlopen(str(self.path))
        self._fn = getattr(self.lib, f"{self.name}_cycle")

    def __call__(self, P, angles, drivers0, qd, guess0):
        """Every design of ``P`` (m, n_params) over the ``angles``: ``tau`` and ``status``
        (m, N; tau NaN where the status is nonzero) and ``summary`` (m, len(SUMMARY)):
        per design the counts of regular and of assembled poses, whether a block
        determinant took both signs over the regular poses (1.0) or not, the least,
        greatest and summed J*, the greatest |tau|, the sums of tau^2 and of tau, the
        least transmission quality (NaN without a joint) and the least singularity
        indicator ``sqrt(|sigma|)`` (NaN, like the extremes, without a regular pose)."""
        P = np.ascontiguousarray(P, dtype=float)
        m, N = P.shape[0], len(angles)
        if P.shape[1] != self.n_params:
            raise ValueError(f"P: {P.shape[1]} parameters, expected {self.n_params}")
        ins = [np.ascontiguousarray(a, dtype=float) for a in (angles, drivers0, qd, guess0)]
        tau = np.empty((m, N))
        summary = np.empty((m, len(SUMMARY)))
        status = np.empty((m, N), dtype=np.intc)
        ptr = self._ptr
        self._fn(m, N, *[ptr(a) for a in ins], ptr(P), self.n_params, ptr(tau), ptr(summary),
                 self.ffi.cast("int *", status.ctypes.data))
        return tau, status, summary

    def _ptr(self, a):
        return self.ffi.cast("double *", a.ctypes.data)


def _build(c_path: Path, src: str, cc=None) -> Path:
    """Compile ``src`` (it includes NAME.c beside ``c_path``) into a cached shared library."""
    cc = cc or os.environ.get("CC", "cc")
    digest = hashlib.sha256((src + " ".join([cc, *CFLAGS])).encode()).hexdigest()[:16]
    out = cache.folder("lib") / f"{c_path.stem}_cycle-{digest}.so"
    if cache.sealed(out):
        return out
    kernel_c = c_path.with_name(f"{c_path.stem}_cycle.c")
    if not kernel_c.is_file() or kernel_c.read_text(encoding="utf-8") != src:
        io.write_atomic(kernel_c, src)
    return compile_sealed(out, [cc, *CFLAGS, "-shared", "-I", str(c_path.parent), str(kernel_c)], kernel_c)
