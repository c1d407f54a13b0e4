"""Compile a generated C module and call it from Python (cffi, ABI mode).

>>> from reducedmech.codegen.cload import load_c
>>> mod = load_c("generated/paper_fivebar/paper_fivebar.c")
>>> acc, eps, status = mod.accelerations(x, qd, mod.defaults)

The declarations cffi needs come from the module's interface (``NAME.json``), never
from the header's text. The shared library is built with the system C compiler (``cc``,
override with ``CC``) with ``-std=c99 -O2 -Wall -Wextra -Werror -pedantic`` into the
cache (:mod:`reducedmech.cache`, kind ``lib``), keyed by the source's hash and sealed by
its own, so repeated loads do not recompile.
"""

import hashlib
import json
import os
import subprocess
from pathlib import Path

import numpy as np

from .. import cache
from .signatures import cdef

__all__ = ["load_c", "CModule", "compile_shared", "compile_sealed", "CFLAGS"]

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC"]


def _cache_dir():
    return cache.folder("lib")


def compile_shared(c_path, extra_flags=(), cc=None):
    """Compile ``c_path`` (its header and the runtime beside it) into a shared library;
    returns its path."""
    from .files import RUNTIME_FILES

    c_path = Path(c_path)
    h_path = c_path.with_suffix(".h")
    runtime = c_path.parent / RUNTIME_FILES["c"]
    cc = cc or os.environ.get("CC", "cc")
    flags = CFLAGS + list(extra_flags)
    source = (c_path.read_bytes() + h_path.read_bytes() + (runtime.read_bytes() if runtime.is_file() else b"")
              + " ".join([cc] + flags).encode())
    digest = hashlib.sha256(source).hexdigest()[:16]
    out = _cache_dir() / f"{c_path.stem}-{digest}.so"
    return compile_sealed(out, [cc, *flags, "-shared", "-I", str(c_path.parent), str(c_path)], c_path)


def compile_sealed(out, cmd, what):
    """The shared library ``out`` of the cache: built by the compiler command ``cmd`` (all
    but its output and ``-lm``) into a temporary that is sealed and renamed, unless ``out``
    is sealed already (another process may build the same library at the same time)."""
    out = Path(out)
    if cache.sealed(out):
        return out
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    cmd = [*cmd, "-o", str(tmp), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling {what} failed:\n{' '.join(cmd)}\n{res.stderr}")
    cache.seal_as(tmp, out)
    os.replace(tmp, out)
    return out


class CModule:
    """A compiled generated C module with NumPy-friendly wrappers.

    ``lib`` is the raw cffi library (every generated function); the methods below wrap
    the common calls for one state or a batch.
    """

    def __init__(self, c_path, extra_flags=(), cc=None):
        import cffi

        c_path = Path(c_path)
        self.interface = json.loads(c_path.with_suffix(".json").read_text(encoding="utf-8"))
        self.prefix = self.interface["name"]
        self.ffi = cffi.FFI()
        self.ffi.cdef(cdef(self.interface))
        self.path = compile_shared(c_path, extra_flags, cc)
        self.lib = self.ffi.dlopen(str(self.path))
        sizes = self.interface["sizes"]
        self.n_coords = sizes["coords"]
        self.n_drivers = sizes["drivers"]
        self.n_dep = sizes["dependent"]
        self.n_bodies = sizes["bodies"]
        self.n_params = sizes["params"]
        self.folded = self.interface["folded"]
        self.time_dependent = self.interface["time_dependent"]
        self.defaults = (np.array([getattr(self.lib, f"{self.prefix}_defaults")[i] for i in range(self.n_params)])
                         if not self.folded else None)

    def takes_time(self, name):
        """Whether the generated function ``name`` takes the time ``t``."""
        return "t" in self.interface["functions"][name]["scalars"]

    def _t(self, name, t):
        return [float(t)] if self.takes_time(name) else []

    def fn(self, name):
        return getattr(self.lib, f"{self.prefix}_{name}")

    def _ptr(self, a):
        return self.ffi.cast("double *", a.ctypes.data)

    def _args_p(self, p):
        if self.folded:
            return [], None
        arr = np.ascontiguousarray(self.defaults if p is None else p, dtype=float)
        return [self._ptr(arr)], arr

    def _batch_p(self, p, n):
        """A batch's parameter arguments ``[p, p_stride]`` (none when folded) and the array
        kept alive: ``p`` None (the defaults) or one vector for every state (stride 0),
        or ``(n, n_params)`` rows, one per state (stride n_params)."""
        if self.folded:
            return [], None
        arr = np.ascontiguousarray(self.defaults if p is None else p, dtype=float)
        if arr.ndim == 1 or (arr.ndim == 2 and arr.shape[0] == 1 and n != 1):
            if arr.size != self.n_params:
                raise ValueError(f"p: {arr.size} values, expected {self.n_params}")
            return [self._ptr(arr), 0], arr
        if arr.shape != (n, self.n_params):
            raise ValueError(f"p: shape {arr.shape}, expected ({self.n_params},) or ({n}, {self.n_params})")
        return [self._ptr(arr), self.n_params], arr

    def accelerations(self, x, qd, p=None, t=0.0):
        """One state: ``(acc, eps, status)``."""
        x = np.ascontiguousarray(x, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        pa, keep = self._args_p(p)
        acc = np.empty(self.n_drivers)
        eps = np.empty(self.n_bodies)
        st = self.fn("accelerations")(self._ptr(x), self._ptr(qd), *pa, *self._t("accelerations", t), self._ptr(acc),
                                      self._ptr(eps))
        return acc, eps, st

    def accelerations_batch(self, x, qd, p=None, t=0.0):
        """n states in one C call: ``(acc (n, s), eps (n, nb), status (n,))``; ``p`` one
        parameter vector for all states or ``(n, n_params)``, one row per state."""
        x = np.ascontiguousarray(x, dtype=float).reshape(-1, self.n_coords)
        n = x.shape[0]
        qd = np.ascontiguousarray(np.broadcast_to(qd, (n, self.n_drivers)), dtype=float)
        pa, keep = self._batch_p(p, n)
        acc = np.empty((n, self.n_drivers))
        eps = np.empty((n, self.n_bodies))
        status = np.empty(n, dtype=np.intc)
        self.fn("accelerations_batch")(n, self._ptr(x), self._ptr(qd), *pa, *self._t("accelerations_batch", t),
                                       self._ptr(acc), self._ptr(eps),
                                       self.ffi.cast("int *", status.ctypes.data))
        return acc, eps, status

    def solve_position(self, drivers, guess, p=None):
        d = np.ascontiguousarray(drivers, dtype=float)
        g = np.ascontiguousarray(guess, dtype=float)
        pa, keep = self._args_p(p)
        x = np.empty(self.n_coords)
        st = self.fn("solve_position")(self._ptr(d), self._ptr(g), *pa, self._ptr(x))
        return x, st

    def forward_batch(self, drivers, qd, guess, p=None, t=0.0):
        """n states in one C call: ``(x, acc, eps, status)``; ``qd`` and ``guess`` broadcast,
        ``p`` one parameter vector for all states or ``(n, n_params)``, one row per state."""
        d = np.ascontiguousarray(drivers, dtype=float).reshape(-1, self.n_drivers)
        n = d.shape[0]
        qd = np.ascontiguousarray(np.broadcast_to(qd, (n, self.n_drivers)), dtype=float)
        g = np.ascontiguousarray(np.broadcast_to(guess, (n, self.n_dep)), dtype=float)
        pa, keep = self._batch_p(p, n)
        x = np.empty((n, self.n_coords))
        acc = np.empty((n, self.n_drivers))
        eps = np.empty((n, self.n_bodies))
        status = np.empty(n, dtype=np.intc)
        self.fn("forward_batch")(n, self._ptr(d), self._ptr(qd), self._ptr(g), *pa, *self._t("forward_batch", t),
                                 self._ptr(x), self._ptr(acc),
                                 self._ptr(eps), self.ffi.cast("int *", status.ctypes.data))
        return x, acc, eps, status

    def simulate_rk4(self, drivers0, qd0, guess, p=None, t0=0.0, dt=1e-3, nsteps=1000):
        """Fixed-step RK4 in C: ``(t, x, xd, acc, chart, status, done)`` like the NumPy module's."""
        d = np.ascontiguousarray(drivers0, dtype=float)
        v = np.ascontiguousarray(qd0, dtype=float)
        g = np.ascontiguousarray(guess, dtype=float)
        pa, keep = self._args_p(p)
        x = np.empty((nsteps + 1, self.n_coords))
        xd = np.empty((nsteps + 1, self.n_coords))
        acc = np.empty((nsteps + 1, self.n_drivers))
        chart = np.empty(nsteps + 1)
        done = self.ffi.new("size_t *")
        st = self.fn("simulate_rk4")(self._ptr(d), self._ptr(v), self._ptr(g), *pa, float(t0), float(dt), int(nsteps),
                                     self._ptr(x), self._ptr(xd), self._ptr(acc), self._ptr(chart), done)
        return t0 + dt * np.arange(nsteps + 1), x, xd, acc, chart, st, int(done[0])

    def struct_fields(self, struct, out):
        """The fields of an output struct ``out`` (``NAME_<struct>_t *``) as arrays, by the
        interface's field list (all doubles: the struct has no padding)."""
        flat = np.frombuffer(self.ffi.buffer(out), dtype=np.float64).copy()
        res, k = {}, 0
        for f in self.interface["structs"][struct]:
            n = int(np.prod(f["shape"], dtype=int))
            res[f["name"]] = flat[k:k + n].reshape(f["shape"]) if f["shape"] else float(flat[k])
            k += n
        return res

    def reduced(self, x, qd, p=None, t=0.0):
        """One state: a dict of the ``reduced_t`` struct's fields, and the status."""
        x = np.ascontiguousarray(x, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        pa, keep = self._args_p(p)
        out = self.ffi.new(f"{self.prefix}_reduced_t *")
        st = self.fn("reduced")(self._ptr(x), self._ptr(qd), *pa, *self._t("reduced", t), out)
        return self.struct_fields("reduced", out), st


def load_c(c_path, extra_flags=(), cc=None):
    """Compile (cached) and load a generated C module: a :class:`CModule`."""
    return CModule(c_path, extra_flags, cc)
