"""The cycle kernel of a design sweep: one C function over a chunk of designs and all
poses of their turn, built on the mechanism's generated C module.

``NAME_cycle.c`` includes ``NAME.c`` (one translation unit: the module's kernels inline
into the loop) and defines::

    size_t NAME_cycle(size_t m, size_t npts, const double *angles, const double *drivers0,
                      const double *qd, const double *guess0, const double *p, size_t p_stride,
                      double *jstar, double *tau, double *dets, double *indicator, double *trans,
                      int *status);

Design d (parameters ``p + d * p_stride``) is turned through the ``npts`` values
``angles`` of the swept driver (the others at ``drivers0``): at each pose the position
analysis (``NAME_solve_position``: the closed-form dyads on the guess's branch, Newton
where they do not answer) warm-started from the previous pose (the first from
``guess0``), the partial reduced mechanism of the swept driver at the rates ``qd``
(``J*_q`` and the driving torque for the constant speed, ``-(M*_ext,q + M*_in,q)``, the
other drivers blocked), the loop-closure Jacobian's block determinants and smallest
singularity indicator, and ``sin(min(mu, pi - mu))`` of the worst joint's transmission
angle ``mu`` (:mod:`reducedmech.design.transmission`; NaN without such a joint), its
expressions written here from the chain's (``sympy.ccode``). Outputs are row-major over
(design, pose); a pose whose status is nonzero holds NaN. Returns the number of such
poses. No allocation; C99 warning-free.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from pathlib import Path

import numpy as np

from .. import cache, io

__all__ = ["CycleKernel", "kernel_source"]

_TEMPLATE = """/* {name}_cycle: a design sweep's cycle kernel over the generated module {name}
 * (generated sources {digest}); see reducedmech.grid.kernel. */
#include "{name}.c"

size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, const double *qd,
                    const double *guess0, const double *p, size_t p_stride, double *jstar, double *tau,
                    double *dets, double *indicator, double *trans, int *status);

size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, const double *qd,
                    const double *guess0, const double *p, size_t p_stride, double *jstar, double *tau,
                    double *dets, double *indicator, double *trans, int *status)
{{
    size_t d, k, bad = 0;
    int i;
    for (d = 0; d < m; ++d) {{
        const double *pd = p_stride ? p + d * p_stride : p;
        double guess[{ndep1}], drv[{nd}];
        for (i = 0; i < {ndep}; ++i) guess[i] = guess0[i];
        for (i = 0; i < {nd}; ++i) drv[i] = drivers0[i];
        for (k = 0; k < npts; ++k) {{
            const size_t r = d * npts + k;
            double x[{nc}], *det = dets + r * {nblk};
            double sing[{nblk}], resid = 0.0, scale = 0.0, low, quality = HUGE_VAL;
            {prefix}_partial_t out;
            int st;
            drv[{q}] = angles[k];
            st = {prefix}_solve_position(drv, guess, pd, x);
            if (st == {PREFIX}_OK) st = {prefix}_partial_{driver}({partial_args});
            if (st == {PREFIX}_OK) {{
                for (i = 0; i < {nblk}; ++i) det[i] = 0.0;
                {prefix}_pose_check(x, pd, det, sing, &resid, &scale);
            }}
            status[r] = st;
            if (st != {PREFIX}_OK) {{
                ++bad;
                jstar[r] = tau[r] = indicator[r] = trans[r] = NAN;
                for (i = 0; i < {nblk}; ++i) det[i] = NAN;
                continue;
            }}
            for (i = 0; i < {ndep}; ++i) guess[i] = x[{nd} + i];
            low = sing[0];
            for (i = 1; i < {nblk}; ++i) low = sing[i] < low ? sing[i] : low;
            jstar[r] = out.Jstar;
            tau[r] = -(out.Mext + out.Min);
            indicator[r] = sqrt(fabs(low));
            {{
{transmission}
            }}
            trans[r] = quality < HUGE_VAL ? quality : NAN;
        }}
    }}
    return bad;
}}
"""

_CDEF = ("size_t {name}_cycle(size_t m, size_t npts, const double *angles, const double *drivers0, "
         "const double *qd, const double *guess0, const double *p, size_t p_stride, double *jstar, double *tau, "
         "double *dets, double *indicator, double *trans, int *status);")

#: The module's C flags (reducedmech.codegen.cload), the kernel included.
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC"]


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
        ux, uy, vx, vy = (c(e) for e in reduced[4 * k:4 * k + 4])
        lines += [f"const double ux{k} = {ux}, uy{k} = {uy}, vx{k} = {vx}, vy{k} = {vy};",
                  f"const double q{k} = fabs(ux{k} * vy{k} - uy{k} * vx{k}) / "
                  f"sqrt((ux{k} * ux{k} + uy{k} * uy{k}) * (vx{k} * vx{k} + vy{k} * vy{k}));",
                  f"if (q{k} < quality) quality = q{k};"]
    return "\n".join(pad + line for line in lines)


def kernel_source(interface: dict, driver: int, digest: str, transmission: str = "                ;") -> str:
    """``NAME_cycle.c`` for the module of ``interface`` (its NAME.json), the swept driver's
    index ``driver`` and the transmission statements (:func:`transmission_code`)."""
    name = interface["name"]
    sizes = interface["sizes"]
    dname = interface["drivers"][driver]
    fn = interface["functions"][f"partial_{dname}"]
    args = {"x": "x", "qd": "qd", "p": "pd", "t": "0.0", "out": "&out"}
    return _TEMPLATE.format(
        name=name, prefix=name, PREFIX=name.upper(), digest=digest, nd=sizes["drivers"], ndep=sizes["dependent"],
        ndep1=max(sizes["dependent"], 1), nc=sizes["coords"], nblk=max(sizes["blocks"], 1), q=driver,
        driver=dname, partial_args=", ".join(args[a["name"]] for a in fn["args"]), transmission=transmission)


class CycleKernel:
    """The compiled cycle kernel of a mechanism's generated C module for one driver
    (built into the cache once per source, loaded with cffi)."""

    def __init__(self, mech, driver: int, cc=None):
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
        src = kernel_source(self.interface, driver, digest, transmission_code(mech))
        self.path = _build(c_path, src, cc)
        self.ffi = cffi.FFI()
        self.ffi.cdef(_CDEF.format(name=self.name))
        self.lib = self.ffi.dlopen(str(self.path))
        self._fn = getattr(self.lib, f"{self.name}_cycle")

    def __call__(self, P, angles, drivers0, qd, guess0):
        """Every design of ``P`` (m, n_params) over the ``angles``: ``jstar``, ``tau``,
        ``indicator``, ``trans``, ``status`` (m, N) and ``dets`` (m, N, blocks)."""
        P = np.ascontiguousarray(P, dtype=float)
        m, N = P.shape[0], len(angles)
        if P.shape[1] != self.n_params:
            raise ValueError(f"P: {P.shape[1]} parameters, expected {self.n_params}")
        ins = [np.ascontiguousarray(a, dtype=float) for a in (angles, drivers0, qd, guess0)]
        jstar, tau, indicator, trans = (np.empty((m, N)) for _ in range(4))
        dets = np.empty((m, N, self.nblk))
        status = np.empty((m, N), dtype=np.intc)
        ptr = self._ptr
        self._fn(m, N, *[ptr(a) for a in ins], ptr(P), self.n_params, ptr(jstar), ptr(tau), ptr(dets),
                 ptr(indicator), ptr(trans), self.ffi.cast("int *", status.ctypes.data))
        return jstar, tau, indicator, trans, status, dets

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
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, *CFLAGS, "-shared", "-I", str(c_path.parent), str(kernel_c), "-o", str(tmp), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling {kernel_c} failed:\n{' '.join(cmd)}\n{res.stderr}")
    cache.seal_as(tmp, out)
    os.replace(tmp, out)
    return out
