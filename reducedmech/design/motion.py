"""Prescribed driver motions: ``phi_q(t)`` from expressions of ``t`` (exact derivatives by
SymPy) or from a CSV table (a not-a-knot cubic spline), and the time grid along them."""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from ..errors import SpecError
from .common import driver_index

__all__ = ["Motion", "parse_motion", "time_grid"]


@dataclass
class Motion:
    """A prescribed motion of every driver: ``phi_q(t)``, ``omega_q(t)``, ``eps_q(t)``.

    ``funcs[q]`` is a callable ``t (N,) -> (phi, omega, eps)``, each (N,), SI units and rad;
    ``describe[q]`` says where it comes from (an expression, a table, the constant rate).
    """

    drivers: tuple
    funcs: dict
    describe: dict
    t_range: tuple = (-math.inf, math.inf)
    nodes: np.ndarray | None = None  # the table's times, if a table gives the motion

    def __call__(self, t):
        t = np.asarray(t, float)
        out = [np.empty((len(t), len(self.drivers))) for _ in range(3)]
        for i, q in enumerate(self.drivers):
            vals = self.funcs[q](t)
            for k in range(3):
                out[k][:, i] = np.broadcast_to(vals[k], t.shape)
        return tuple(out)


def _expression_motion(mech, q, text, params):
    """``t -> (phi, omega, eps)`` of the expression ``text`` of ``t`` and the parameters."""
    from ..expr import ExpressionError, parse_expression

    t = sp.Symbol("t", real=True)
    symbols = {p.name: p for p in mech.model.parameters}
    symbols["t"] = t
    try:
        e = parse_expression(text, symbols)
    except ExpressionError as exc:
        raise SpecError(f"{q}={text!r}: {exc}", source=mech.model.source, where=f"--motion {q}",
                        hint=exc.hint or "an expression of t, e.g. crank=40*t") from None
    values = mech.model.parameter_values(params)
    e = e.xreplace(values)
    exprs = [e, sp.diff(e, t), sp.diff(e, t, 2)]
    fns = [sp.lambdify(t, ex, dummify=True, modules="numpy") for ex in exprs]
    bad = [s for s in e.free_symbols if s != t]
    if bad:
        raise SpecError(f"{q}={text!r} uses {bad[0]} which has no value", source=mech.model.source,
                        where=f"--motion {q}")

    def f(tt):
        with np.errstate(all="ignore"):
            return tuple(np.broadcast_to(np.asarray(fn(tt), float), tt.shape) for fn in fns)

    return f


def _table_motion(mech, path):
    """Columns of a CSV table: ``t`` and one per driver (``crank`` or ``phi_crank``,
    ``guide`` or ``s_guide``), SI units and rad. Interpolated by a cubic spline (not-a-knot);
    its derivatives give the rates and accelerations. Returns ``(funcs, describe, t)``."""
    from scipy.interpolate import CubicSpline

    src = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read the motion table: {exc.strerror or exc}", source=src, where="--table") from None
    rows = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(rows) < 2:
        raise SpecError("the motion table needs a header line and at least 4 rows", source=src, where="--table")
    header = [h.strip() for h in rows[0].split(",")]
    if header[0] != "t":
        raise SpecError(f"the first column must be t, got {header[0]!r}", source=src, where="--table header",
                        hint="write a header such as t,crank")
    try:
        data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    except ValueError as exc:
        raise SpecError(f"a value is not a number ({exc})", source=src, where="--table") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise SpecError("every row must have one value per header column", source=src, where="--table")
    if len(data) < 4:
        raise SpecError("the motion table needs at least 4 rows (a cubic spline)", source=src, where="--table")
    t = data[:, 0]
    if not np.all(np.diff(t) > 0):
        raise SpecError("t must increase strictly from row to row", source=src, where="--table column t")
    names = {d.name: d for d in mech.model.drivers}
    funcs, describe = {}, {}
    for k, h in enumerate(header[1:], start=1):
        name = h[4:] if h.startswith("phi_") else h[2:] if h.startswith("s_") else h
        if name not in names:
            raise SpecError(f"column {h!r} is not a driver", source=src, where=f"--table column {h}",
                            hint=f"drivers: {', '.join(names)}")
        spline = CubicSpline(t, data[:, k])
        funcs[name] = (lambda sp_: (lambda tt: (sp_(tt), sp_(tt, 1), sp_(tt, 2))))(spline)
        describe[name] = f"table {Path(path).name}, column {h} (cubic spline)"
    return funcs, describe, t


def parse_motion(mech, motions=None, *, table=None, instant=None, params=None):
    """Build the :class:`Motion` of every driver.

    Parameters
    ----------
    motions : dict or sequence of str, optional
        ``{driver: expression}`` or ``["crank=40*t", ...]``: ``phi_q(t)`` [rad or m] as an
        expression of ``t`` [s] and the spec's parameters (parsed safely, never run).
    table : path, optional
        A CSV table with columns ``t`` and drivers (see :func:`_table_motion`).
    instant, params
        The spec's instant and parameter overrides; a driver given neither by an
        expression nor by the table keeps the instant's constant rate:
        ``phi_q(t) = phi_q0 + omega_q0 * t``.
    """
    model = mech.model
    inst = instant or model.instant
    items = {}
    if isinstance(motions, dict):
        items = dict(motions)
    else:
        for m in motions or []:
            key, sep, value = str(m).partition("=")
            key = key.strip()
            if not sep or not key or not value.strip():
                raise SpecError(f"expected DRIVER=EXPRESSION, got {m!r}", source=model.source, where="--motion",
                                hint="e.g. --motion \"crank=40*t\"")
            if key in items:
                raise SpecError(f"driver {key!r} is given twice", source=model.source, where=f"--motion {key}")
            items[key] = value.strip()
    for key in items:
        driver_index(mech, key, where=f"--motion {key}")
    funcs, describe, t_range, nodes = {}, {}, (-math.inf, math.inf), None
    if table is not None:
        tf, td, nodes = _table_motion(mech, table)
        t_range = (float(nodes[0]), float(nodes[-1]))
        both = sorted(set(tf) & set(items))
        if both:
            raise SpecError(f"driver {both[0]!r} is given by --motion and by the table", source=model.source,
                            where=f"--motion {both[0]}")
        funcs.update(tf)
        describe.update(td)
    for q, text in items.items():
        funcs[q] = _expression_motion(mech, q, text, params)
        describe[q] = f"phi(t) = {text}"
    for d in model.drivers:
        if d.name not in funcs:
            q0, w0 = float(inst.drivers[d.name]), float(inst.rates[d.name])
            funcs[d.name] = (lambda a, b: (lambda tt: (a + b * tt, np.full_like(tt, b), np.zeros_like(tt))))(q0, w0)
            describe[d.name] = f"constant rate {w0:g} from the instant"
    return Motion(tuple(d.name for d in model.drivers), funcs, describe, t_range, nodes)


def time_grid(t0, t_end, dt, t_range, nodes=None):
    """The instants: ``t0 .. t_end`` in steps of ``dt`` (default 200 steps), or, for a
    motion table without ``dt``, the table's own times in that range."""
    if nodes is not None and dt is None:
        t_end = nodes[-1] if t_end is None else t_end
        t = nodes[(nodes >= t0 - 1e-12) & (nodes <= t_end + 1e-12)]
        if len(t) < 2:
            raise SpecError(f"the motion table has fewer than 2 times in [{t0:g}, {t_end:g}] s", where="--t-end")
        return t
    if t_end is None:
        if not math.isfinite(t_range[1]):
            raise SpecError("give the end time", where="--t-end", hint="e.g. --t-end 0.2")
        t_end = t_range[1]
    if not t_end > t0:
        raise SpecError(f"the end time {t_end:g} s must be after the start {t0:g} s", where="--t-end")
    if dt is None:
        n = 200
    else:
        if not dt > 0:
            raise SpecError(f"the time step must be positive, got {dt:g}", where="--dt")
        n = max(1, int(round((t_end - t0) / dt)))
        if n > 2_000_000:
            raise SpecError(f"{n} time steps are too many", where="--dt", hint="give a larger --dt")
    t = t0 + (t_end - t0) * np.arange(n + 1) / n
    lo, hi = t_range
    if t[0] < lo - 1e-12 or t[-1] > hi + 1e-12:
        raise SpecError(f"the time range [{t[0]:g}, {t[-1]:g}] s leaves the motion table's [{lo:g}, {hi:g}] s",
                        where="--t-end", hint="the table is not extrapolated")
    return t
