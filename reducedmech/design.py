"""Design analysis on top of the partial reduced mechanisms.

Four tools, each a function returning a plain result object (and a CLI subcommand in
:mod:`reducedmech.cli_design`):

:func:`torque`
    Inverse dynamics along a prescribed driver motion: the driving moment (force, for a
    slider) ``tau_q`` every driver needs at every instant, ``tau = M qdd - Q - Q_in``
    (method.md section 6 read backwards; the generated NumPy module's
    ``inverse_dynamics``), and the joint reactions under that motion from the classical
    Newton-Euler route with ``tau`` applied as extra loads (:func:`driven_mechanism`).
    Both routes are checked: the forward dynamics with ``tau`` added reproduces the
    prescribed accelerations.
:func:`cycle`
    A driver swept over a full turn (or its feasible range) with the other drivers held:
    ``J*_q(phi)``, the mixed ``J*_{q,r}``, the coupling ratio, the singularity indicators
    of the loop-closure Jacobian's blocks and its condition number, the torque for a
    constant speed; the feasible range and the dead-centre (limit) poses located by
    Newton's method on the loop closure extended by ``det Phi_d = 0``; a flywheel
    estimate (:func:`flywheel`).
:func:`members`
    Each member's share of ``J*_q`` (``m_j |dr_Cj/dphi_q|^2 + J_Cj K_jq^2``) and of the
    reduced moments ``M*_ext,q`` and ``M*_in,omega,q`` over the cycle.
:func:`prune`
    Which members can be treated as massless (or as point masses) so that the driver
    accelerations over the cycle change by less than a tolerance; writes the reduced spec
    and reports the measured error and the speed of the specialised generated code.

Units are SI (m, kg, s, N, N m) and rad throughout; driver values of a prescribed motion
are rad (angles) or m (displacements), whatever the spec's ``angle_unit``. The reduced
mechanism vocabulary (``mu``, ``J*``, ``M*``) is the one of :mod:`reducedmech.reduced`;
all results here take ``mu_q = 1`` unless the parameter vector says otherwise.
"""

import json
import math
import time
import tomllib
import weakref
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import sympy as sp

from .errors import ReducedMechError, SpecError
from .model import GROUND, Damper, Force, Gravity, Instant, Moment, Spring

__all__ = [
    "DesignError",
    "Motion",
    "parse_motion",
    "driven_mechanism",
    "TorqueResult",
    "torque",
    "DeadCentre",
    "Sweep",
    "sweep",
    "Flywheel",
    "flywheel",
    "energy_fluctuation",
    "CycleResult",
    "cycle",
    "MembersResult",
    "members",
    "PruneCandidate",
    "PruneResult",
    "prune",
    "dump_toml",
    "plot_torque",
    "plot_cycle",
    "plot_members",
]


class DesignError(ReducedMechError):
    """A design analysis that cannot be done as asked (a motion that leaves the assembly,
    a sweep that cannot start, ...)."""


# ---------------------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------------------

_MODULES = weakref.WeakKeyDictionary()


def _module(mech, fold=False):
    """The generated NumPy module of ``mech`` (rendered once per Mechanism object:
    :func:`~reducedmech.codegen.inmemory.numpy_module` renders the code on every call)."""
    from .codegen.inmemory import numpy_module

    cache = _MODULES.setdefault(mech, {})
    if ("numpy", fold) not in cache:
        cache[("numpy", fold)] = numpy_module(mech, fold=fold)
    return cache[("numpy", fold)]


def _c_module(mech, fold=False):
    from .codegen.inmemory import c_module

    cache = _MODULES.setdefault(mech, {})
    if ("c", fold) not in cache:
        cache[("c", fold)] = c_module(mech, fold=fold)
    return cache[("c", fold)]


def _tkw(mod, t):
    return {"t": t} if getattr(mod, "TIME_DEPENDENT", False) else {}


def _pose_check(mod, x, p):
    """Block determinants and squared singularity indicators of the loop-closure Jacobian
    from the generated module (``pose_check`` where the module has it, else the extra
    outputs of ``newton_step``). Batched; returns ``(dets, sing)``."""
    if hasattr(mod, "pose_check"):
        out = mod.pose_check(x, p)
    else:
        out = mod.newton_step(x, p)[1:]
    return np.asarray(out[0], float), np.asarray(out[1], float)


def _driver_index(mech, driver, where="--driver"):
    names = [d.name for d in mech.model.drivers]
    if driver is None:
        return 0
    if driver not in names:
        import difflib

        close = difflib.get_close_matches(str(driver), names, n=1)
        raise SpecError(f"{driver!r} is not a driver of {mech.model.name}", source=mech.model.source, where=where,
                        hint=f"did you mean {close[0]!r}?" if close else f"drivers: {', '.join(names)}")
    return names.index(driver)


def _is_angle(mech, i):
    return mech.model.drivers[i].kind == "angle"


def _write_csv(path, cols):
    from .codegen.generate import write_atomic

    names = list(cols)
    data = np.column_stack([np.asarray(cols[n], float) for n in names]) if names else np.zeros((0, 0))
    lines = [",".join(names)] + [",".join(f"{v:.17g}" for v in row) for row in data]
    write_atomic(path, "\n".join(lines) + "\n")


def _write_json(path, payload):
    from .codegen.generate import write_atomic

    write_atomic(path, json.dumps(payload, indent=2, allow_nan=True) + "\n")


def _plt():
    from .plots import _plt as plt_

    return plt_()


def _save(fig, path):
    import io

    from .codegen.generate import write_atomic

    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())


# ---------------------------------------------------------------------------------------
# prescribed motion
# ---------------------------------------------------------------------------------------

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
    from .expr import ExpressionError, parse_expression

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
    fns = [sp.lambdify(t, ex, modules="numpy") for ex in exprs]
    bad = [s for s in e.free_symbols if s != t]
    if bad:
        raise SpecError(f"{q}={text!r} uses {bad[0]} which has no value", source=mech.model.source, where=f"--motion {q}")

    def f(tt):
        with np.errstate(all="ignore"):
            return tuple(np.broadcast_to(np.asarray(fn(tt), float), tt.shape) for fn in fns)

    return f


def _table_motion(mech, path):
    """Columns of a CSV table: ``t`` and one per driver (``crank`` or ``phi_crank``,
    ``guide`` or ``s_guide``), SI units and rad. Interpolated by a cubic spline (not-a-knot);
    its derivatives give the rates and accelerations."""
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
        _driver_index(mech, key, where=f"--motion {key}")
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


# ---------------------------------------------------------------------------------------
# position tracking (continuation) and dead centres
# ---------------------------------------------------------------------------------------

class _Tracker:
    """Position analysis along a path of driver values, staying on one assembly branch.

    Newton's method on the chain's loop closure, warm-started from the last pose and
    extrapolated with the influence coefficients; a step that does not converge, that
    jumps, or that changes the sign of ``det Phi_d`` (another assembly branch) is halved.
    """

    def __init__(self, mech, pvec):
        self.mech = mech
        self.chain = mech.chain
        npar = len(mech.model.parameters)
        self.p = tuple(pvec[:npar])
        self.s = len(mech.model.drivers)
        self.n = len(self.chain.coords)
        self.scale = self.chain.length_scale(self.p)
        self.dep_angle = np.array([str(c).startswith("phi_") for c in self.chain.dependent], bool)

    def jac(self, x):
        return self.chain.jacobian(x, self.p)

    def resid(self, x):
        return self.chain.residual(x, self.p)

    def g(self, x):
        """Signed singularity indicator ``det Phi_d / prod |columns|`` (0 at a dead centre)."""
        if self.n == self.s:
            return 1.0
        Jd = self.jac(x)[:, self.s:]
        return float(np.linalg.det(Jd) / np.prod(np.maximum(np.linalg.norm(Jd, axis=0), 1e-300)))

    def K(self, x):
        if self.n == self.s:
            return np.zeros((0, self.s))
        J = self.jac(x)
        try:
            return -np.linalg.solve(J[:, self.s:], J[:, :self.s])
        except np.linalg.LinAlgError:
            return np.zeros((self.n - self.s, self.s))

    def newton(self, q, guess, max_iter=40):
        s = self.s
        x = np.concatenate([np.asarray(q, float), np.asarray(guess, float)])
        if self.n == s:
            return x
        tol = 1e-13 * self.scale
        for _ in range(max_iter):
            r = self.resid(x)
            if not np.all(np.isfinite(r)):
                return None
            if np.max(np.abs(r)) <= tol:
                return x
            try:
                step = np.linalg.solve(self.jac(x)[:, s:], -r)
            except np.linalg.LinAlgError:
                return None
            big = np.max(np.abs(step[self.dep_angle])) if self.dep_angle.any() else 0.0
            if big > 0.5:
                step *= 0.5 / big
            x[s:] += step
            if np.max(np.abs(step)) <= 1e-15 * (1.0 + np.max(np.abs(x))):
                break
        r = self.resid(x)
        return x if np.all(np.isfinite(r)) and np.max(np.abs(r)) <= 1e-11 * self.scale else None

    def advance(self, x, q_to, h_min=1e-9):
        """Track from the pose ``x`` to the driver values ``q_to``; ``(x_new, ok)`` where
        ``x_new`` is the last pose reached (the target when ``ok``)."""
        s = self.s
        q_to = np.asarray(q_to, float)
        q0 = x[:s].copy()
        dist = float(np.max(np.abs(q_to - q0)))
        if dist == 0.0:
            return x.copy(), True
        cur, frac, h = x.copy(), 0.0, 1.0
        sign = np.sign(self.g(cur))
        while frac < 1.0:
            h = min(h, 1.0 - frac)
            q = q0 + (frac + h) * (q_to - q0) if frac + h < 1.0 else q_to
            dq = q - cur[:s]
            ext = self.K(cur) @ dq
            guess = cur[s:] + (ext if np.max(np.abs(ext), initial=0.0) < 0.3 else 0.0)
            xn = self.newton(q, guess)
            ok = xn is not None and np.sign(self.g(xn)) == sign
            if ok and self.dep_angle.any():
                ok = np.max(np.abs(xn[s:] - cur[s:])[self.dep_angle]) < 0.6
            if ok:
                cur, frac, h = xn, frac + h, min(2.0 * h, 1.0)
                if h >= 1.0 - frac:
                    h = 1.0 - frac
            else:
                h *= 0.5
                if h * dist < h_min:
                    return cur, False
        return cur, True

    def fold(self, x_start, i, max_iter=60):
        """The limit position nearest ``x_start`` with driver ``i`` free: Newton on
        ``[Phi(x) = 0, g(x) = 0]`` in the dependent coordinates and driver ``i``, the
        other drivers held. Regular at a simple fold, so it converges quadratically to
        full precision (where the dependent coordinates have a square-root behaviour in
        the driver and plain bisection on the assembly would stall). Returns
        ``(x, converged)``."""
        s, n = self.s, self.n
        free = [i] + list(range(s, n))
        z = np.asarray(x_start, float).copy()
        hs = np.array([1e-6 if (k >= s and self.dep_angle[k - s]) or (k < s and _is_angle(self.mech, k))
                       else 1e-6 * self.scale for k in free])
        converged = False
        for _ in range(max_iter):
            r = self.resid(z)
            gz = self.g(z)
            J = self.jac(z)
            A = np.empty((len(free), len(free)))
            A[:-1, :] = J[:, free]
            for k, idx in enumerate(free):
                zp, zm = z.copy(), z.copy()
                zp[idx] += hs[k]
                zm[idx] -= hs[k]
                A[-1, k] = (self.g(zp) - self.g(zm)) / (2 * hs[k])
            try:
                dz = np.linalg.solve(A, -np.concatenate([r, [gz]]))
            except np.linalg.LinAlgError:
                return z, False
            big = np.max(np.abs(dz))
            if big > 0.2:
                dz *= 0.2 / big
            z[free] += dz
            if np.max(np.abs(dz)) <= 1e-15 * (1.0 + np.max(np.abs(z[free]))):
                converged = True
                break
        r = self.resid(z)
        converged = converged or (np.max(np.abs(r)) <= 1e-13 * self.scale and abs(self.g(z)) <= 1e-10)
        return z, bool(converged and np.max(np.abs(r)) <= 1e-12 * self.scale and abs(self.g(z)) <= 1e-8)


@dataclass
class DeadCentre:
    """A dead centre of a driver: a limit position of the sweep, where ``det Phi_d = 0``
    and the mechanism cannot be moved on by this driver (the dependent coordinates turn
    back with a square-root behaviour).

    ``value`` is the driver's value [rad or m]; ``coords`` the full pose; ``side`` is
    ``"upper"`` or ``"lower"`` end of the feasible range; ``kind`` ``"limit"`` (located by
    the extended Newton solve, ``converged``) or ``"branch"`` (the tracking stopped on a
    change of the sign of ``det Phi_d`` without a fold: a branch point, located only to
    the tracking's resolution).
    """

    driver: str
    value: float
    coords: tuple
    side: str
    kind: str
    indicator: float
    residual: float
    converged: bool

    def as_dict(self):
        return {"driver": self.driver, "value": self.value, "coords": list(self.coords), "side": self.side,
                "kind": self.kind, "indicator": self.indicator, "residual": self.residual,
                "converged": self.converged}


@dataclass
class Sweep:
    """Poses of a sweep of one driver, the others held.

    ``values`` (N,) the swept driver's values, ``coords`` (N, n) the poses (drivers first),
    ``full_turn`` whether the driver turned a whole turn (then the grid is
    ``phi_0 + 2 pi k / N``, k = 0..N-1, and ``closure`` the largest difference of the pose
    after the turn from the start, angles modulo 2 pi), else the grid covers the feasible
    range ``(lower, upper)`` at the centres of N equal intervals. ``dead_centres`` holds the
    ends of a limited range; ``bounded[side]`` is False where the search stopped at its cap.
    """

    driver: str
    index: int
    values: np.ndarray
    coords: np.ndarray
    full_turn: bool
    lower: float
    upper: float
    dead_centres: list
    closure: float
    params: tuple
    bounded: dict = field(default_factory=lambda: {"lower": True, "upper": True})


def _locate_end(tr, x_good, i, direction, driver):
    z, ok = tr.fold(x_good, i)
    value = float(z[i])
    ahead = (value - x_good[i]) * direction
    if ok and ahead > -1e-9 * max(1.0, abs(value)):
        return DeadCentre(driver, value, tuple(float(v) for v in z), "upper" if direction > 0 else "lower", "limit",
                          abs(tr.g(z)), float(np.max(np.abs(tr.resid(z)), initial=0.0)), True)
    return DeadCentre(driver, float(x_good[i]), tuple(float(v) for v in x_good), "upper" if direction > 0 else "lower",
                      "branch", abs(tr.g(x_good)), float(np.max(np.abs(tr.resid(x_good)), initial=0.0)), False)


def sweep(mech, driver=None, points=360, *, params=None, instant=None, hold=None, search=10.0):
    """Sweep ``driver`` over a full turn or its feasible range, the other drivers held.

    Parameters
    ----------
    driver : str, optional
        The swept driver (default: the first).
    points : int
        Number of poses N.
    hold : dict, optional
        Values [rad or m] of the other drivers (default: the instant's).
    search : float
        A displacement driver (or an angle that does not turn fully) is followed until the
        loops stop closing; for a displacement the search stops after ``search`` length
        scales of the spec's geometry on each side.

    Returns
    -------
    Sweep
    """
    model = mech.model
    i = _driver_index(mech, driver)
    name = model.drivers[i].name
    if points < 4:
        raise SpecError(f"{points} points are too few for a sweep", source=model.source, where="--points",
                        hint="give at least 4 (e.g. 360)")
    inst = instant or model.instant
    if hold:
        inst = Instant({**inst.drivers, **hold}, inst.guess, inst.rates)
    st0 = mech.assemble(inst, params)
    pvec = st0.params
    tr = _Tracker(mech, pvec)
    x0 = np.array(st0.coords)
    q0 = float(x0[i])
    angle = _is_angle(mech, i)
    h = 2 * math.pi / points if angle else 2 * math.pi * tr.scale / points

    def target(x, value):
        q = x[:tr.s].copy()
        q[i] = value
        return q

    if angle:
        xs, cur, full = [x0], x0, True
        for k in range(1, points + 1):
            cur, ok = tr.advance(cur, target(cur, q0 + k * h))
            if not ok:
                full = False
                break
            xs.append(cur)
        if full:
            end = xs[-1].copy()
            diff = end - x0
            for a in range(tr.n):
                if str(mech.chain.coords[a]).startswith("phi_"):
                    diff[a] = math.remainder(diff[a], 2 * math.pi)
            diff[i] = 0.0
            closure = float(np.max(np.abs(diff)))
            values = q0 + h * np.arange(points)
            return Sweep(name, i, values, np.array(xs[:-1]), True, float(values[0]), float(values[0] + 2 * math.pi),
                         [], closure, pvec)
    cap = 2 * math.pi if angle else search * tr.scale
    ends, bounded = {}, {}
    for direction in (+1, -1):
        cur, travelled = x0, 0.0
        side = "upper" if direction > 0 else "lower"
        ends[side] = None
        while travelled < cap - 1e-12:
            stepv = min(h, cap - travelled)
            nxt, ok = tr.advance(cur, target(cur, cur[i] + direction * stepv))
            if not ok:
                ends[side] = _locate_end(tr, nxt, i, direction, name)
                break
            cur, travelled = nxt, travelled + stepv
        bounded[side] = ends[side] is not None
        if ends[side] is None:
            ends[side] = cur  # the search cap
    lo = ends["lower"].value if bounded["lower"] else float(ends["lower"][i])
    hi = ends["upper"].value if bounded["upper"] else float(ends["upper"][i])
    values = lo + (hi - lo) * (np.arange(points) + 0.5) / points
    coords = np.empty((points, tr.n))
    up = [k for k in range(points) if values[k] > q0]
    down = [k for k in range(points) if values[k] <= q0][::-1]
    for order in (up, down):
        cur = x0
        for k in order:
            cur, ok = tr.advance(cur, target(cur, values[k]))
            if not ok:
                raise DesignError(f"the sweep of {name} lost the assembly at {values[k]:.9g} inside its feasible range",
                                  source=model.source, where="--driver")
            coords[k] = cur
    dcs = [ends[s_] for s_ in ("lower", "upper") if bounded[s_]]
    return Sweep(name, i, values, coords, False, lo, hi, dcs, 0.0, pvec, bounded)


# ---------------------------------------------------------------------------------------
# inverse dynamics along a prescribed motion
# ---------------------------------------------------------------------------------------

_DRIVEN = weakref.WeakKeyDictionary()


def driven_mechanism(mech):
    """The mechanism with every driver's driving moment (force) as extra loads.

    Adds, per driver ``q``, a parameter ``drive_<q>`` (default 0; a free name is picked if
    the spec or the derivation already uses it) and a load that is exactly the generalized force ``tau_q``
    conjugate to the driver coordinate: for an angle driver a moment on the driver body
    reacting on the ground; for a prismatic driver a force ``tau_q`` along the axis on the
    slider at its point, reacting on the guide at the guide's point (the pair has no
    moment: the two points lie on the axis line). Returns ``(mechanism, {q: parameter
    name})``; the new parameters come after the spec's, before the scales ``mu_q``.
    """
    from .mechanism import Mechanism

    if mech in _DRIVEN:
        return _DRIVEN[mech]
    model = mech.model
    derived = mech.derive().derived
    # A parameter must not be called like one of the derivation's intermediates (SymPy
    # symbols with equal names are equal): avoid all of them, and the state symbols.
    taken = {p.name for p in model.parameters} | {"t"} | {str(v) for v in derived.params}
    taken |= {s_.name for s_, _ in derived.program.assignments}
    taken |= {str(c) for c in derived.coords} | {str(c) for c in derived.rates} | {str(c) for c in derived.qdd}
    taken |= {f"{k}_{b}" for b in model.bodies for k in ("phi", "dphi")}
    taken |= {f"{k}_{j.name}" for j in model.joints for k in ("s", "ds")}
    loads = list(model.loads)
    names, syms = {}, []
    for d in model.drivers:
        name = f"drive_{d.name}"
        while name in taken or any(name.startswith(f"{pre}_") for pre in ("tau", "Q", "Qin", "M", "K", "H", "mu")):
            name += "_"
        taken.add(name)
        sym = sp.Symbol(name, real=True)
        names[d.name], syms = name, syms + [sym]
        if d.kind == "angle":
            loads.append(Moment(sym, d.name, GROUND))
        else:
            j = next(jj for jj in model.joints if jj.name == d.name)
            ax, off = j.axis, j.offset
            if j.first.body != GROUND:
                # In the slider's frame the axis is turned back by the joint's offset angle.
                ux = sp.cos(off) * ax[0] + sp.sin(off) * ax[1]
                uy = -sp.sin(off) * ax[0] + sp.cos(off) * ax[1]
                loads.append(Force(sym * ux, sym * uy, j.first, "body"))
            if j.second.body != GROUND:
                loads.append(Force(-sym * ax[0], -sym * ax[1], j.second, "body"))
    aug = replace(model, name=f"{model.name}_driven", parameters=tuple(model.parameters) + tuple(syms),
                  defaults={**model.defaults, **{n: 0.0 for n in names.values()}}, loads=tuple(loads),
                  spec_hash=f"{model.spec_hash}+tau")
    out = Mechanism(aug)
    clash = {s_.name for s_, _ in out.derive().derived.program.assignments} & set(names.values())
    if clash:  # pragma: no cover - the names above are chosen to avoid it
        raise DesignError(f"internal: driving-moment parameter {sorted(clash)[0]!r} clashes with an intermediate")
    _DRIVEN[mech] = (out, names)
    return out, names


@dataclass
class TorqueResult:
    """Inverse dynamics along a prescribed motion (SI units, rad).

    ``t`` (N,); ``coords`` (N, n) the poses (drivers first, names ``coord_names``,
    symbols ``coord_symbols``: ``phi_<body>``, ``s_<joint>``, the CSV's column names of the
    driver values); ``phi``, ``omega``, ``eps``, ``tau`` (N, s) per driver: the prescribed motion and the
    driving moment [N m] (force [N] for a slider) each driver needs beyond the spec's loads;
    ``power`` = ``tau * omega`` [W]. ``reactions[joint]`` (N, 2) or (N, 3): the force of the
    joint's second body on its first (and the moment, prismatic pairs) under that motion,
    from the classical method with ``tau`` applied (NaN where it is singular).
    ``check`` holds the largest differences of the forward dynamics with ``tau`` applied
    from the prescribed accelerations, relative to their scale: ``reduced`` (generated
    NumPy module of :func:`driven_mechanism`) and ``classical``.
    """

    name: str
    driver_names: tuple
    coord_names: tuple
    joint_names: tuple
    t: np.ndarray
    coords: np.ndarray
    phi: np.ndarray
    omega: np.ndarray
    eps: np.ndarray
    tau: np.ndarray
    reactions: dict
    check: dict
    describe: dict
    params: tuple
    coord_symbols: tuple = ()

    @property
    def power(self):
        return self.tau * self.omega

    def columns(self):
        cols = {"t": self.t}
        for i, q in enumerate(self.driver_names):
            cols[self.coord_symbols[i]] = self.phi[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"omega_{q}"] = self.omega[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"eps_{q}"] = self.eps[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"tau_{q}"] = self.tau[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"power_{q}"] = self.power[:, i]
        for j, r in self.reactions.items():
            for k, ax in enumerate(("x", "y", "M")[: r.shape[1]]):
                cols[f"R_{j}_{ax}"] = r[:, k]
            cols[f"R_{j}_abs"] = np.hypot(r[:, 0], r[:, 1])
        return cols

    def to_csv(self, path):
        _write_csv(path, self.columns())

    def summary(self):
        out = {"spec": self.name, "points": int(len(self.t)), "t": [float(self.t[0]), float(self.t[-1])],
               "motion": dict(self.describe), "check": dict(self.check), "drivers": {}}
        for i, q in enumerate(self.driver_names):
            tau = self.tau[:, i]
            out["drivers"][q] = {"tau_min": float(np.min(tau)), "tau_max": float(np.max(tau)),
                                 "tau_rms": float(np.sqrt(np.mean(tau ** 2))),
                                 "power_max": float(np.max(np.abs(self.power[:, i]))),
                                 "work": float(np.trapezoid(self.power[:, i], self.t)) if len(self.t) > 1 else 0.0}
        out["reactions_max"] = {j: float(np.nanmax(np.hypot(r[:, 0], r[:, 1]))) if np.any(np.isfinite(r)) else None
                                for j, r in self.reactions.items()}
        return out


def _time_grid(t0, t_end, dt, t_range, nodes=None):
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


def torque(mech, motions=None, *, t_end=None, dt=None, t0=0.0, table=None, params=None, instant=None,
           reactions=True):
    """Inverse dynamics along a prescribed motion of the drivers.

    Parameters
    ----------
    mech : Mechanism
    motions : dict or sequence of str, optional
        ``phi_q(t)`` per driver, see :func:`parse_motion` (default: constant rates).
    t_end, dt, t0 : float
        Time grid [s] (default step: 200 intervals; with a table and no ``dt``, the
        table's own times).
    table : path, optional
        A CSV motion table (see :func:`parse_motion`).
    params : dict, optional
        Parameter overrides; ``instant`` (an :class:`~reducedmech.model.Instant`) gives the
        guesses that pick the assembly branch and the constant rates.
    reactions : bool
        Also the joint reactions (classical method; about 0.3 ms a point).

    Returns
    -------
    TorqueResult

    Raises
    ------
    DesignError
        The motion leaves the assembly (a dead centre) or reaches a singular pose.
    """
    model = mech.model
    inst = instant or model.instant
    motion = parse_motion(mech, motions, table=table, instant=inst, params=params)
    t = _time_grid(t0, t_end, dt, motion.t_range, motion.nodes)
    phi, omega, eps = motion(t)
    for arr, what in ((phi, "phi"), (omega, "its rate"), (eps, "its acceleration")):
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise DesignError(f"the prescribed motion's {what} is not finite at t = {t[k]:.9g} s",
                              source=model.source, where="--motion")
    st0 = mech.assemble(inst, params)
    pvec = np.array(st0.params)
    tr = _Tracker(mech, pvec)
    s = tr.s
    # From the spec's instant to the motion's start, then along the motion.
    cur, ok = tr.advance(np.array(st0.coords), phi[0])
    if not ok:
        raise DesignError(f"the motion's start (drivers {', '.join(f'{v:.6g}' for v in phi[0])}) cannot be reached "
                          "from the spec's instant on its assembly branch", source=model.source, where="--motion",
                          hint="start the motion near the instant, or give instant guesses on the branch you want")
    X = np.empty((len(t), tr.n))
    X[0] = cur
    for k in range(1, len(t)):
        cur, ok = tr.advance(cur, phi[k])
        if not ok:
            raise DesignError(f"the prescribed motion leaves the assembly between t = {t[k - 1]:.9g} s and "
                              f"{t[k]:.9g} s (a dead centre or a pose where the loops cannot close, near drivers "
                              f"{', '.join(f'{v:.9g}' for v in cur[:s])})", source=model.source, where="--motion",
                              hint="run `reducedmech cycle` to see the feasible range")
        X[k] = cur
    mod = _module(mech)
    tau, status = mod.inverse_dynamics(X, omega, eps, pvec, **_tkw(mod, t))
    status = np.atleast_1d(status)
    if np.any(status != 0):
        k = int(np.argmax(status != 0))
        raise DesignError(f"singular pose at t = {t[k]:.9g} s: the driving moments are not defined there",
                          source=model.source, where="--motion", hint="a dead centre of the drivers")
    tau = np.asarray(tau, float).reshape(len(t), s)
    # Check: the forward dynamics with tau applied gives back the prescribed accelerations.
    aug, names = driven_mechanism(mech)
    npar = len(model.parameters)
    P = np.concatenate([np.broadcast_to(pvec[:npar], (len(t), npar)), tau,
                        np.broadcast_to(pvec[npar:], (len(t), len(pvec) - npar))], axis=1)
    amod = _module(aug)
    acc, _, st = amod.accelerations(X, omega, P, **_tkw(amod, t))
    # The scale of the accelerations: the prescribed ones, or those the spec's loads alone
    # would give at these states (for a motion at constant speed).
    free, _, _ = mod.accelerations(X, omega, pvec, **_tkw(mod, t))
    scale = np.maximum(np.maximum(np.max(np.abs(eps), axis=0), np.nanmax(np.abs(free), axis=0)), 1e-300)
    check = {"reduced": float(np.max(np.abs(np.asarray(acc) - eps) / scale)),
             "acc_scale": [float(v) for v in scale]}
    joints = tuple(j.name for j in model.joints)
    reac = {j.name: np.full((len(t), 3 if j.kind == "prismatic" else 2), np.nan) for j in model.joints}
    if reactions:
        from .errors import SingularPoseError

        solver = aug._classical
        worst = 0.0
        for k in range(len(t)):
            try:
                res = solver.solve(X[k], omega[k], tuple(P[k, :npar + s]), float(t[k]))
            except SingularPoseError:
                continue
            for j, v in res.reactions.items():
                reac[j][k] = v
            worst = max(worst, max(abs(float(res.accelerations[q]) - eps[k, i]) / scale[i]
                                   for i, q in enumerate(motion.drivers)))
        check["classical"] = float(worst)
    return TorqueResult(model.name, motion.drivers, tuple(mech.chain.coord_names), joints, t, X, phi, omega, eps, tau,
                        reac, check, motion.describe, tuple(pvec), tuple(str(c) for c in mech.chain.coords))


def plot_torque(res, path):
    """phi, omega, eps, tau of every driver and the reactions' magnitudes against time."""
    plt = _plt()
    fig, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    for i, q in enumerate(res.driver_names):
        axes[0].plot(res.t, res.phi[:, i], label=q)
        axes[1].plot(res.t, res.omega[:, i], label=q)
        axes[2].plot(res.t, res.eps[:, i], label=q)
        axes[3].plot(res.t, res.tau[:, i], label=q)
    for j, r in res.reactions.items():
        if np.any(np.isfinite(r)):
            axes[4].plot(res.t, np.hypot(r[:, 0], r[:, 1]), label=j)
    for ax, lab in zip(axes, ("phi_q [rad, m]", "omega_q [1/s]", "eps_q [1/s^2]", "tau_q [N m, N]", "|R_j| [N]")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{res.name}: driving moments for the prescribed motion")
    _save(fig, path)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# cycle analysis and flywheel
# ---------------------------------------------------------------------------------------

def energy_fluctuation(tau, refine=16):
    """Largest fluctuation ``max E - min E`` of ``E(phi) = int (tau - mean tau) dphi`` over
    one period of a periodic ``tau`` sampled at N equal steps of a full turn.

    Integrated term by term in its Fourier series (exact for a trigonometric polynomial
    of degree < N/2, spectrally accurate for a smooth ``tau``) and evaluated on a grid
    ``refine`` times finer. Returns ``(dE, E_fine, phi_fine_fraction)`` with ``E`` [J per
    rad of tau's unit, i.e. J for tau in N m] at the fractions ``k / (refine N)`` of the
    turn from the sweep's start.
    """
    tau = np.asarray(tau, float)
    n = len(tau)
    c = np.fft.rfft(tau - tau.mean())
    k = np.arange(len(c))
    C = np.zeros_like(c)
    C[1:] = c[1:] / (1j * k[1:])  # d/dphi e^{ik phi} = ik e^{ik phi}; phi in rad over one turn of 2 pi
    if n % 2 == 0:
        C[-1] = 0.0  # the Nyquist term has no antiderivative on the grid
    m = refine * n
    E = np.fft.irfft(C, n=m) * (m / n)
    E -= E[0]
    return float(E.max() - E.min()), E, np.arange(m) / m


@dataclass
class Flywheel:
    """A flywheel for a speed-fluctuation coefficient ``delta = (w_max - w_min) / w_mean``.

    ``dE`` [J] is the largest fluctuation of the energy ``int (tau - tau_mean) dphi`` over a
    cycle at the constant speed ``omega`` [rad/s] (the driver supplying its mean torque
    ``tau_mean`` [N m]); ``J_required = dE / (delta omega^2)`` [kg m^2] the reduced moment
    of inertia that keeps the fluctuation within ``delta``; ``J_mean`` the mechanism's own
    mean ``J*_q``; ``J_fly = max(J_required - J_mean, 0)`` the flywheel to add on the
    driver.
    """

    delta: float
    omega: float
    tau_mean: float
    dE: float
    J_required: float
    J_mean: float
    J_fly: float
    phi_Emax: float
    phi_Emin: float

    def as_dict(self):
        return dict(self.__dict__)


def flywheel(phi, tau, Jstar, omega, delta):
    """The flywheel estimate (:class:`Flywheel`) from a full-turn cycle: ``phi`` (N,) at
    equal steps of one turn, the torque ``tau`` (N,) [N m] needed at the constant speed
    ``omega`` [rad/s], the mechanism's ``Jstar`` (N,) [kg m^2]."""
    if not delta > 0:
        raise SpecError(f"the speed-fluctuation coefficient must be positive, got {delta:g}", where="--delta",
                        hint="e.g. --delta 0.02")
    if omega == 0:
        raise DesignError("the flywheel needs a nonzero speed", where="--rate", hint="give the driver's speed: --rate W")
    dE, E, frac = energy_fluctuation(tau)
    w2 = float(omega) ** 2
    Jreq = dE / (delta * w2)
    Jm = float(np.mean(Jstar))
    phi0 = float(phi[0])
    return Flywheel(float(delta), float(abs(omega)), float(np.mean(tau)), dE, Jreq, Jm, max(Jreq - Jm, 0.0),
                    phi0 + 2 * math.pi * float(frac[int(np.argmax(E))]), phi0 + 2 * math.pi * float(frac[int(np.argmin(E))]))


@dataclass
class CycleResult:
    """Cycle analysis of one driver (SI units, rad; ``mu_q`` from the parameter vector).

    Arrays over the N poses of the :class:`Sweep` ``sweep`` (``values`` the swept driver):
    ``Jstar`` (N, s) every partial's ``J*_q``; ``Jmix`` (N, s, s) the mixed ``J*_{q,r}``
    (``J*_q`` on the diagonal); ``coupling`` (N, s, s); ``Mext``, ``Min`` (N, s); ``tau``
    (N, s) the driving moments for the constant speed ``omega`` of the swept driver (the
    others held at rest, their holding moments included); ``dets`` and ``indicator``
    (N, blocks) the loop-closure Jacobian's block determinants and singularity indicators
    ``|det| / prod |column|`` (0 at a dead centre); ``cond`` (N,) the condition number of
    the column-equilibrated ``Phi_d`` (:meth:`Mechanism.condition`).
    """

    name: str
    driver: str
    driver_names: tuple
    coord_names: tuple
    sweep: Sweep
    omega: float
    Jstar: np.ndarray
    Jmix: np.ndarray
    coupling: np.ndarray
    Mext: np.ndarray
    Min: np.ndarray
    tau: np.ndarray
    dets: np.ndarray
    indicator: np.ndarray
    cond: np.ndarray
    flywheel: Flywheel | None = None
    unit: str = "rad"

    @property
    def values(self):
        return self.sweep.values

    @property
    def dead_centres(self):
        return self.sweep.dead_centres

    def columns(self):
        sw = self.sweep
        cols = {self.driver: sw.values}
        for a, n in enumerate(self.coord_names):
            if a != sw.index:
                cols[n] = sw.coords[:, a]
        for q, n in enumerate(self.driver_names):
            cols[f"Jstar_{n}"] = self.Jstar[:, q]
        s = len(self.driver_names)
        for q in range(s):
            for r in range(q + 1, s):
                a, b = self.driver_names[q], self.driver_names[r]
                cols[f"Jmix_{a}_{b}"] = self.Jmix[:, q, r]
                cols[f"coupling_{a}_{b}"] = self.coupling[:, q, r]
        for q, n in enumerate(self.driver_names):
            cols[f"Mext_{n}"] = self.Mext[:, q]
            cols[f"Min_{n}"] = self.Min[:, q]
        for q, n in enumerate(self.driver_names):
            cols[f"tau_{n}"] = self.tau[:, q]
        for k in range(self.dets.shape[1]):
            cols[f"det{k}"] = self.dets[:, k]
            cols[f"indicator{k}"] = self.indicator[:, k]
        cols["cond"] = self.cond
        return cols

    def to_csv(self, path):
        _write_csv(path, self.columns())

    def summary(self):
        sw = self.sweep
        q = sw.index
        ind = np.min(self.indicator, axis=1) if self.indicator.size else np.ones(len(sw.values))
        k = int(np.argmin(ind))
        out = {
            "spec": self.name, "driver": self.driver, "unit": self.unit, "points": int(len(sw.values)),
            "omega": self.omega, "full_turn": sw.full_turn, "closure": sw.closure,
            "feasible_range": [sw.lower, sw.upper], "bounded": dict(sw.bounded),
            "dead_centres": [d.as_dict() for d in sw.dead_centres],
            "min_indicator": {"value": float(ind[k]), "at": float(sw.values[k])},
            "max_cond": float(np.max(self.cond)),
            "Jstar": {"min": float(self.Jstar[:, q].min()), "max": float(self.Jstar[:, q].max()),
                      "mean": float(self.Jstar[:, q].mean())},
            "tau": {"min": float(self.tau[:, q].min()), "max": float(self.tau[:, q].max()),
                    "mean": float(self.tau[:, q].mean())},
        }
        if len(self.driver_names) > 1:
            out["max_coupling"] = {f"{self.driver_names[a]}-{self.driver_names[b]}": float(self.coupling[:, a, b].max())
                                   for a in range(len(self.driver_names)) for b in range(a + 1, len(self.driver_names))}
        out["flywheel"] = self.flywheel.as_dict() if self.flywheel else None
        return out

    def report(self):
        """A few lines of text for the CLI."""
        sw, sm = self.sweep, self.summary()
        u = "deg" if self.unit == "rad" else "m"
        conv = math.degrees if self.unit == "rad" else (lambda v: v)
        wrap = (lambda v: math.degrees(v) % 360.0) if sw.full_turn else conv
        lines = [f"{self.name}: cycle of {self.driver} ({len(sw.values)} poses, others held; speed {self.omega:g} "
                 f"{'rad/s' if self.unit == 'rad' else 'm/s'})"]
        if sw.full_turn:
            lines.append(f"  full turn from {conv(sw.lower):.6g} {u}; closure after the turn {sw.closure:.2e}")
            lines.append("  dead centres in driver coordinates: none (det Phi_d keeps its sign over the turn)")
        else:
            lines.append(f"  feasible range [{sw.lower:.12g}, {sw.upper:.12g}] {self.unit} "
                         f"= [{conv(sw.lower):.9g}, {conv(sw.upper):.9g}] {u}")
            for d in sw.dead_centres:
                lines.append(f"  dead centre ({d.side}, {d.kind}): {self.driver} = {d.value:.15g} {self.unit}"
                             f" ({conv(d.value):.12g} {u}); |det| indicator {d.indicator:.1e}, residual {d.residual:.1e}")
            for side, ok in sw.bounded.items():
                if not ok:
                    lines.append(f"  {side} end: no dead centre within the search range (the range is cut there)")
        mi = sm["min_indicator"]
        lines.append(f"  smallest singularity indicator {mi['value']:.3g} at {self.driver} = {wrap(mi['at']):.6g} {u}; "
                     f"largest cond(Phi_d) {sm['max_cond']:.3g}")
        j, t_ = sm["Jstar"], sm["tau"]
        lines.append(f"  J*_{self.driver}: min {j['min']:.6g}, mean {j['mean']:.6g}, max {j['max']:.6g} "
                     f"[{'kg m^2' if self.unit == 'rad' else 'kg'}]")
        lines.append(f"  torque at constant speed: min {t_['min']:.6g}, mean {t_['mean']:.6g}, max {t_['max']:.6g} "
                     f"[{'N m' if self.unit == 'rad' else 'N'}]")
        for k, v in (sm.get("max_coupling") or {}).items():
            lines.append(f"  largest coupling ratio {k}: {v:.3g}")
        if self.flywheel:
            f = self.flywheel
            lines.append(f"  flywheel for delta = {f.delta:g} at {f.omega:g} rad/s: dE_max = {f.dE:.6g} J, "
                         f"J_required = {f.J_required:.6g} kg m^2, mean J* = {f.J_mean:.6g}, "
                         f"J_fly = {f.J_fly:.6g} kg m^2")
        return "\n".join(lines)


def cycle(mech, driver=None, points=360, *, rate=None, delta=None, params=None, instant=None, hold=None):
    """Cycle analysis: sweep ``driver`` (see :func:`sweep`) and evaluate every partial
    reduced mechanism at the poses, the singularity indicators and the torque needed for
    the constant speed ``rate`` (default the instant's rate; the other drivers at rest).

    With ``delta`` and a full turn, also the :class:`Flywheel` estimate.
    """
    model = mech.model
    sw = sweep(mech, driver, points, params=params, instant=instant, hold=hold)
    i = sw.index
    inst = instant or model.instant
    omega = float(inst.rates[sw.driver]) if rate is None else float(rate)
    mod = _module(mech)
    p = np.array(sw.params)
    s = len(model.drivers)
    N = len(sw.values)
    qd = np.zeros((N, s))
    qd[:, i] = omega
    X = sw.coords
    out = mod.reduced(X, qd, p, **_tkw(mod, 0.0))
    _, Jstar, Mext, Min, _, Jmix, coupling, acc, _, _, status = out
    if np.any(np.atleast_1d(status) != 0):
        k = int(np.argmax(np.atleast_1d(status) != 0))
        raise DesignError(f"singular pose in the sweep at {sw.driver} = {sw.values[k]:.9g}", source=model.source,
                          where="--driver")
    tau, _ = mod.inverse_dynamics(X, qd, np.zeros((N, s)), p, **_tkw(mod, 0.0))
    dets, sing = _pose_check(mod, X, p)
    dets = np.asarray(dets, float).reshape(N, -1)
    ind = np.sqrt(np.abs(np.asarray(sing, float).reshape(N, -1)))
    from .mechanism import State

    cond = np.array([mech.condition(State(tuple(x), tuple(v), tuple(p))) for x, v in zip(X, qd)])
    res = CycleResult(model.name, sw.driver, tuple(d.name for d in model.drivers), tuple(mech.chain.coord_names), sw,
                      omega, np.asarray(Jstar).reshape(N, s), np.asarray(Jmix).reshape(N, s, s),
                      np.asarray(coupling).reshape(N, s, s), np.asarray(Mext).reshape(N, s),
                      np.asarray(Min).reshape(N, s), np.asarray(tau).reshape(N, s), dets, ind, cond,
                      unit="rad" if _is_angle(mech, i) else "m")
    if delta is not None:
        if not sw.full_turn:
            raise DesignError(f"{sw.driver} does not turn fully (feasible range [{sw.lower:.6g}, {sw.upper:.6g}]): "
                              "a flywheel needs a full-turn cycle", source=model.source, where="--delta")
        res.flywheel = flywheel(sw.values, res.tau[:, i], res.Jstar[:, i], omega, delta)
    return res


def plot_cycle(res, path):
    """J*_q and the mixed inertias, the coupling ratios, the singularity indicators and
    cond(Phi_d), and the torque for constant speed, against the swept driver."""
    plt = _plt()
    sw = res.sweep
    x = np.degrees(sw.values) if res.unit == "rad" else sw.values
    xl = f"{res.driver} [{'deg' if res.unit == 'rad' else 'm'}]"
    s = len(res.driver_names)
    fig, axes = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    for q, n in enumerate(res.driver_names):
        axes[0].plot(x, res.Jstar[:, q], label=f"J*_{n}")
    for q in range(s):
        for r in range(q + 1, s):
            axes[0].plot(x, res.Jmix[:, q, r], "--", label=f"J*_{res.driver_names[q]},{res.driver_names[r]}")
            axes[1].plot(x, res.coupling[:, q, r], label=f"{res.driver_names[q]}-{res.driver_names[r]}")
    axes[0].set_ylabel("reduced inertia")
    axes[1].set_ylabel("coupling ratio")
    if s == 1:
        axes[1].text(0.5, 0.5, "one driver: no coupling", ha="center", va="center", transform=axes[1].transAxes)
    for k in range(res.indicator.shape[1]):
        axes[2].semilogy(x, np.maximum(res.indicator[:, k], 1e-17), label=f"indicator block {k}")
    axes[2].semilogy(x, 1.0 / res.cond, "k:", label="1 / cond(Phi_d)")
    for d in sw.dead_centres:
        xv = math.degrees(d.value) if res.unit == "rad" else d.value
        for ax in axes:
            ax.axvline(xv, color="r", lw=0.8, alpha=0.6)
    axes[2].set_ylabel("singularity")
    for q, n in enumerate(res.driver_names):
        axes[3].plot(x, res.tau[:, q], label=f"tau_{n}")
    axes[3].set_ylabel("torque at constant speed")
    axes[3].set_xlabel(xl)
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    axes[0].set_title(f"{res.name}: cycle of {res.driver} at {res.omega:g} {'rad/s' if res.unit == 'rad' else 'm/s'}")
    _save(fig, path)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# member contributions
# ---------------------------------------------------------------------------------------

class _Members:
    """Every member's terms of the generalized mass matrix, the primary inertial forces
    and the external forces, over a batch of states.

    The point kinematics come from the chain's SymPy expressions (lambdified for NumPy):
    the velocity coefficient of a point ``dr_P/dphi_q = (dr_P/dx) T[:, q]`` and its
    primary acceleration ``a0_P = (dr_P/dx) x''_0 + (d2r_P/dx2)[x', x']``, with ``T`` and
    ``x''_0`` from the generated module's influence coefficients ``K`` and second partials
    ``H``. Per member ``j`` and drivers ``q, r`` (method.md sections 4, 5):

    ``M_j[q, r] = m_j dr_Cj/dphi_q . dr_Cj/dphi_r + J_Cj K_jq K_jr``,
    ``Qin_j[q] = -(m_j a0_Cj . dr_Cj/dphi_q + J_Cj eps0_j K_jq)``, ``Qg_j[q] = m_j g . dr_Cj/dphi_q``
    and ``Qext_j[q]`` the generalized force of the loads acting on the member (a moment
    on it, its reaction on it, a force at one of its points, a spring's or damper's pull
    on its end) plus ``Qg_j``. Summed over the members they give ``M``, ``Q_in`` and ``Q``.
    """

    def __init__(self, mech):
        self.mech = mech
        model, chain = mech.model, mech.chain
        self.model, self.chain = model, chain
        self.coords = tuple(chain.coords)
        self.n, self.s = len(self.coords), len(model.drivers)
        self.bodies = tuple(model.bodies)
        self.params = tuple(model.parameters)
        self.rates = tuple(sp.Symbol(f"d{c.name}", real=True) for c in self.coords)
        self.tsym = sp.Symbol("t", real=True)
        self.theta_grad = {b: np.array([float(sp.diff(chain.theta[b], c)) for c in self.coords]) for b in self.bodies}
        self._points = {}
        # Mass properties as functions of the parameters.
        masses = [model.bodies[b].mass if model.bodies[b].mass is not None else 0 for b in self.bodies]
        inertias = [model.bodies[b].inertia if model.bodies[b].inertia is not None else 0 for b in self.bodies]
        self._mass_fn = sp.lambdify((self.params,), [sp.sympify(e) for e in masses + inertias], modules="math")
        # Load values as functions of the state (method: dynamics.derive's load_value).
        subs = {}
        for b in self.bodies:
            subs[sp.Symbol(f"phi_{b}", real=True)] = chain.theta[b]
            subs[sp.Symbol(f"dphi_{b}", real=True)] = sum(float(g) * r for g, r in zip(self.theta_grad[b], self.rates))
        for c, r in zip(self.coords, self.rates):
            subs.setdefault(c, c)
            subs[sp.Symbol(f"d{c.name}", real=True)] = r
        self._state_subs = subs
        self._load_fns = []
        for ld in model.loads:
            if isinstance(ld, Moment):
                exprs = [ld.value]
            elif isinstance(ld, Force):
                exprs = [ld.fx, ld.fy]
            elif isinstance(ld, Gravity):
                exprs = [ld.gx, ld.gy]
            elif isinstance(ld, Spring):
                exprs = [ld.k, ld.length]
            elif isinstance(ld, Damper):
                exprs = [ld.c]
            else:  # pragma: no cover - the spec knows no other load
                exprs = []
            exprs = [sp.sympify(e).xreplace(subs) for e in exprs]
            self._load_fns.append(sp.lambdify((self.coords, self.rates, self.params, self.tsym), exprs, modules="numpy"))

    def mass_properties(self, pvals):
        """``{body: (m, J_C)}`` at the parameter values [kg, kg m^2]."""
        vals = self._mass_fn(tuple(pvals[:len(self.params)]))
        nb = len(self.bodies)
        return {b: (float(vals[k]), float(vals[nb + k])) for k, b in enumerate(self.bodies)}

    def _point_fn(self, body, local):
        key = (body, tuple(local))
        if key not in self._points:
            r = self.chain.world_local(body, local)
            Jp = r.jacobian(self.coords)
            exprs = list(r) + list(Jp) + [sp.diff(Jp[i, a], c) for i in range(2) for a in range(self.n) for c in self.coords]
            self._points[key] = sp.lambdify((self.coords, self.params), exprs, modules="numpy", cse=True)
        return self._points[key]

    def point(self, body, local, X, pv):
        """Position (N, 2), Jacobian (N, 2, n) and Hessian (N, 2, n, n) of a body point."""
        N = X.shape[0]
        if body == GROUND:
            z = np.zeros
            return (np.broadcast_to(np.array([float(sp.sympify(v).subs(dict(zip(self.params, pv)))) for v in local]),
                                    (N, 2)), z((N, 2, self.n)), z((N, 2, self.n, self.n)))
        vals = self._point_fn(body, local)(tuple(X.T), tuple(pv[:len(self.params)]))
        arr = np.stack([np.broadcast_to(np.asarray(v, float), (N,)) for v in vals], axis=1)
        n = self.n
        return arr[:, :2], arr[:, 2:2 + 2 * n].reshape(N, 2, n), arr[:, 2 + 2 * n:].reshape(N, 2, n, n)

    def terms(self, X, QD, pvec, t=0.0):
        """Per member, over the states ``X`` (N, n) with driver rates ``QD`` (N, s):
        ``{body: dict(M=(N, s, s), MJ=(N, s, s), Qin=(N, s), QinJ=(N, s), Qg=(N, s), Qext=(N, s))}``
        (``MJ``, ``QinJ``: the parts of the rotational inertia ``J_C``), unscaled (``mu = 1``)."""
        mod = _module(self.mech)
        X = np.asarray(X, float)
        N, n, s = X.shape[0], self.n, self.s
        QD = np.broadcast_to(np.asarray(QD, float), (N, s))
        pv = np.asarray(pvec, float)
        K, st1 = mod.influence(X, pv) if n > s else (np.zeros((N, 0, s)), 0)
        H, st2 = mod.second_partials(X, pv) if n > s else (np.zeros((N, 0, s, s)), 0)
        K = np.asarray(K, float).reshape(N, n - s, s)
        H = np.asarray(H, float).reshape(N, n - s, s, s)
        T = np.zeros((N, n, s))
        T[:, :s, :] = np.eye(s)
        T[:, s:, :] = K
        XD = np.einsum("nas,ns->na", T, QD)
        XDD0 = np.zeros((N, n))
        XDD0[:, s:] = np.einsum("njab,na,nb->nj", H, QD, QD)
        tt = np.broadcast_to(np.asarray(t, float), (N,))
        Kb = {b: np.einsum("a,nas->ns", self.theta_grad[b], T) for b in self.bodies}
        eps0 = {b: XDD0 @ self.theta_grad[b] for b in self.bodies}
        props = self.mass_properties(pv)
        z1, z2 = np.zeros((N, s)), np.zeros((N, s, s))
        out = {b: {"M": z2.copy(), "MJ": z2.copy(), "Qin": z1.copy(), "QinJ": z1.copy(), "Qg": z1.copy(),
                   "Qext": z1.copy()} for b in self.bodies}
        cache = {}

        def kin(body, local):
            key = (body, tuple(map(str, local)))
            if key not in cache:
                r, Jp, Hp = self.point(body, local, X, pv)
                dr = np.einsum("nia,nas->nis", Jp, T)
                v = np.einsum("nia,na->ni", Jp, XD)
                a0 = np.einsum("nia,na->ni", Jp, XDD0) + np.einsum("niab,na,nb->ni", Hp, XD, XD)
                cache[key] = (r, dr, v, a0)
            return cache[key]

        gvals = []
        for k, ld in enumerate(self.model.loads):
            if isinstance(ld, Gravity):
                gx, gy = self._load_fns[k](tuple(X.T), tuple(XD.T), tuple(pv[:len(self.params)]), tt)
                gvals.append((float(gx), float(gy)))
        for b, body in self.model.bodies.items():
            m, J = props[b]
            o = out[b]
            o["MJ"] = J * np.einsum("nq,nr->nqr", Kb[b], Kb[b])
            o["QinJ"] = -J * eps0[b][:, None] * Kb[b]
            o["M"] = o["MJ"].copy()
            o["Qin"] = o["QinJ"].copy()
            if body.mass is not None:
                _, dr, _, a0 = kin(b, body.com)
                o["M"] += m * np.einsum("niq,nir->nqr", dr, dr)
                o["Qin"] -= m * np.einsum("ni,niq->nq", a0, dr)
                for gx, gy in gvals:
                    o["Qg"] += m * (gx * dr[:, 0, :] + gy * dr[:, 1, :])
            o["Qext"] += o["Qg"]
        for k, ld in enumerate(self.model.loads):
            if isinstance(ld, Gravity):
                continue
            vals = self._load_fns[k](tuple(X.T), tuple(XD.T), tuple(pv[:len(self.params)]), tt)
            vals = [np.broadcast_to(np.asarray(v, float), (N,)) for v in vals]
            if isinstance(ld, Moment):
                out[ld.on]["Qext"] += vals[0][:, None] * Kb[ld.on]
                if ld.reacts in out:
                    out[ld.reacts]["Qext"] -= vals[0][:, None] * Kb[ld.reacts]
            elif isinstance(ld, Force):
                b = ld.at.body
                if b not in out:
                    continue
                fx, fy = vals
                if ld.frame == "body":
                    th = X @ self.theta_grad[b] + float(sp.sympify(self.chain.theta[b] - sum(
                        float(g) * c for g, c in zip(self.theta_grad[b], self.coords))).subs(
                        dict(zip(self.params, pv))))
                    fx, fy = np.cos(th) * fx - np.sin(th) * fy, np.sin(th) * fx + np.cos(th) * fy
                _, dr, _, _ = kin(b, self.model.point_local(ld.at))
                out[b]["Qext"] += fx[:, None] * dr[:, 0, :] + fy[:, None] * dr[:, 1, :]
            else:  # spring or damper between two points
                ends = [kin(ref.body, self.model.point_local(ref)) for ref in (ld.a, ld.b)]
                d = ends[0][0] - ends[1][0]
                length = np.hypot(d[:, 0], d[:, 1])
                e = d / length[:, None]
                if isinstance(ld, Spring):
                    tension = vals[0] * (length - vals[1])
                else:
                    tension = vals[0] * np.einsum("ni,ni->n", e, ends[0][2] - ends[1][2])
                for sign, ref, (_, dr, _, _) in ((-1.0, ld.a, ends[0]), (1.0, ld.b, ends[1])):
                    if ref.body in out:
                        out[ref.body]["Qext"] += sign * tension[:, None] * np.einsum("ni,nis->ns", e, dr)
        return out


@dataclass
class MembersResult:
    """Member contributions over a cycle (SI units; ``mu_q`` applied).

    ``values`` (N,) the swept driver; for each member ``b`` and partial mechanism (driver)
    ``q``: ``Jstar[b][:, q]`` its share of ``J*_q``, ``Mext[b][:, q]`` of ``M*_ext,q`` (the
    loads acting on it, its weight included; ``gravity[b]`` the weight alone), ``Min[b][:, q]``
    of ``M*_in,omega,q``; ``total`` the sums (``Jstar``, ``Mext``, ``Min``), which equal
    the generated module's values (``check``: their largest relative difference).
    """

    name: str
    driver: str
    driver_names: tuple
    bodies: tuple
    values: np.ndarray
    omega: float
    Jstar: dict
    Mext: dict
    Min: dict
    gravity: dict
    total: dict
    check: float
    unit: str = "rad"

    def shares(self, q=None):
        """Per member: mean ``J*`` share and its fraction, and for the reduced moments the
        mean of their magnitude and its fraction of the sum over the members."""
        qi = self.driver_names.index(q) if q is not None else self.driver_names.index(self.driver)
        rows = []
        tot = {k: sum(np.mean(np.abs(getattr(self, k)[b][:, qi])) for b in self.bodies) for k in ("Jstar", "Mext", "Min")}
        for b in self.bodies:
            row = {"member": b}
            for k in ("Jstar", "Mext", "Min"):
                v = getattr(self, k)[b][:, qi]
                row[f"{k}_mean_abs"] = float(np.mean(np.abs(v)))
                row[f"{k}_max_abs"] = float(np.max(np.abs(v)))
                row[f"{k}_share"] = float(np.mean(np.abs(v)) / tot[k]) if tot[k] > 0 else 0.0
            rows.append(row)
        return rows

    def table(self, q=None):
        q = q or self.driver
        lines = [f"{self.name}: member contributions to partial mechanism {q} over the cycle of {self.driver} "
                 f"({len(self.values)} poses, speed {self.omega:g})",
                 f"  {'member':<12} {'J* mean':>12} {'share':>7} {'J* max':>12} {'|M*ext| mean':>13} {'share':>7} "
                 f"{'|M*in| mean':>13} {'share':>7}"]
        for r in self.shares(q):
            lines.append(f"  {r['member']:<12} {r['Jstar_mean_abs']:12.5g} {100 * r['Jstar_share']:6.2f}% "
                         f"{r['Jstar_max_abs']:12.5g} {r['Mext_mean_abs']:13.5g} {100 * r['Mext_share']:6.2f}% "
                         f"{r['Min_mean_abs']:13.5g} {100 * r['Min_share']:6.2f}%")
        qi = self.driver_names.index(q)
        lines.append(f"  {'total':<12} {np.mean(self.total['Jstar'][:, qi]):12.5g} {'':7} "
                     f"{np.max(self.total['Jstar'][:, qi]):12.5g} {np.mean(np.abs(self.total['Mext'][:, qi])):13.5g} "
                     f"{'':7} {np.mean(np.abs(self.total['Min'][:, qi])):13.5g}")
        lines.append(f"  (sum of the members = the generated module's J*, M*ext, M*in to {self.check:.1e}; shares of "
                     "the moments: of the mean magnitudes)")
        return "\n".join(lines)

    def columns(self):
        cols = {self.driver: self.values}
        for qi, q in enumerate(self.driver_names):
            for k in ("Jstar", "Mext", "Min"):
                for b in self.bodies:
                    cols[f"{k}_{q}_{b}"] = getattr(self, k)[b][:, qi]
                cols[f"{k}_{q}_total"] = self.total[k][:, qi]
        return cols

    def to_csv(self, path):
        _write_csv(path, self.columns())


def members(mech, driver=None, points=360, *, rate=None, params=None, instant=None, hold=None, cyc=None):
    """Each member's share of every partial mechanism's ``J*_q``, ``M*_ext,q`` and
    ``M*_in,omega,q`` over the cycle of ``driver`` (see :func:`cycle`; pass ``cyc`` to reuse
    one). Returns a :class:`MembersResult`."""
    model = mech.model
    cyc = cyc or cycle(mech, driver, points, rate=rate, params=params, instant=instant, hold=hold)
    sw = cyc.sweep
    s = len(model.drivers)
    N = len(sw.values)
    qd = np.zeros((N, s))
    qd[:, sw.index] = cyc.omega
    p = np.array(sw.params)
    mu = p[len(model.parameters):]
    terms = _Members(mech).terms(sw.coords, qd, p)
    bodies = tuple(model.bodies)
    J = {b: np.einsum("nqq->nq", terms[b]["M"]) * mu ** 2 for b in bodies}
    Me = {b: terms[b]["Qext"] * mu for b in bodies}
    Mi = {b: terms[b]["Qin"] * mu for b in bodies}
    G = {b: terms[b]["Qg"] * mu for b in bodies}
    total = {"Jstar": sum(J.values()), "Mext": sum(Me.values()), "Min": sum(Mi.values())}
    ref = {"Jstar": cyc.Jstar, "Mext": cyc.Mext, "Min": cyc.Min}
    check = max(float(np.max(np.abs(total[k] - ref[k])) / max(np.max(np.abs(ref[k])), 1e-300)) for k in ref)
    return MembersResult(model.name, sw.driver, tuple(d.name for d in model.drivers), bodies, sw.values, cyc.omega,
                         J, Me, Mi, G, total, check, cyc.unit)


def plot_members(res, path, q=None):
    """Stacked member shares of J*_q, and each member's M*_ext,q and M*_in,omega,q."""
    plt = _plt()
    q = q or res.driver
    qi = res.driver_names.index(q)
    x = np.degrees(res.values) if res.unit == "rad" else res.values
    fig, axes = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    axes[0].stackplot(x, *[res.Jstar[b][:, qi] for b in res.bodies], labels=list(res.bodies), alpha=0.85)
    axes[0].plot(x, res.total["Jstar"][:, qi], "k", lw=1, label="J* (total)")
    axes[0].set_ylabel(f"J*_{q} by member")
    for k, ax, lab in (("Mext", axes[1], "M*_ext"), ("Min", axes[2], "M*_in,omega")):
        for b in res.bodies:
            ax.plot(x, getattr(res, k)[b][:, qi], label=b)
        ax.plot(x, res.total[k][:, qi], "k", lw=1, label="total")
        ax.set_ylabel(f"{lab},{q} by member")
    axes[-1].set_xlabel(f"{res.driver} [{'deg' if res.unit == 'rad' else 'm'}]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"{res.name}: member contributions, partial mechanism {q}")
    _save(fig, path)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# a tiny TOML writer (for the spec's dict)
# ---------------------------------------------------------------------------------------

def _toml_key(k):
    import re

    k = str(k)
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v):
    import datetime

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (datetime.datetime, datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_aot(v):
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _is_leaf(d):
    return isinstance(d, dict) and not any(isinstance(x, dict) or _is_aot(x) for x in d.values())


def _toml_table(lines, path, table, depth):
    inline = lambda v: isinstance(v, dict) and depth >= 1 and _is_leaf(v)  # noqa: E731
    for k, v in table.items():
        if (not isinstance(v, dict) and not _is_aot(v)) or inline(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in table.items():
        if isinstance(v, dict) and not inline(v):
            sub = path + [k]
            has_own = any((not isinstance(x, dict) and not _is_aot(x)) or (isinstance(x, dict) and _is_leaf(x))
                          for x in v.values())
            if has_own or not v:
                lines.append("")
                lines.append("[" + ".".join(_toml_key(p) for p in sub) + "]")
            _toml_table(lines, sub, v, depth + 1)
    for k, v in table.items():
        if _is_aot(v):
            for item in v:
                lines.append("")
                lines.append("[[" + ".".join(_toml_key(p) for p in path + [k]) + "]]")
                for kk, vv in item.items():
                    lines.append(f"{_toml_key(kk)} = {_toml_value(vv)}")


def dump_toml(data, header=None):
    """A TOML text of a spec's dict (what :mod:`tomllib` reads back equal): tables for the
    top-level sections and the bodies, inline tables for small leaf tables (``points``,
    ``mass``, ``angles``), arrays of tables for ``joints`` and ``loads``. ``header`` lines
    are written first as comments."""
    lines = [f"# {h}" if h and not h.startswith("#") else (h or "#") for h in (header or [])]
    if lines:
        lines.append("")
    _toml_table(lines, [], data, 0)
    text = "\n".join(lines).strip("\n") + "\n"
    return text


# ---------------------------------------------------------------------------------------
# pruning with an error bound
# ---------------------------------------------------------------------------------------

@dataclass
class PruneCandidate:
    """A simplification of one member: ``action`` ``"massless"`` (drop its mass and
    inertia) or ``"point mass"`` (drop its rotational inertia ``J_C``); ``error`` the
    relative change of the driver accelerations over the cycle that it alone causes;
    ``share`` its largest mean share of a ``J*_q``."""

    body: str
    action: str
    error: float
    share: float


@dataclass
class PruneResult:
    """What :func:`prune` found.

    ``pruned`` maps body -> action; ``predicted`` is the error of that set from the member
    terms (exact linear algebra on the mass matrix, without re-deriving); ``measured`` the
    error of the re-derived pruned spec's generated code at the same states: the largest
    change of a driver acceleration relative to that driver's largest acceleration over
    the states (``states_x`` (N, n), ``states_qd`` (N, s): the sweeps of every driver, the
    others held, at the instant's rates). ``spec_text`` is the reduced spec (TOML);
    ``ops`` the operation counts of ``accelerations`` of the generated modules
    (``numpy``, and ``numpy_folded``); ``timings`` the seconds per state of the C
    ``accelerations_batch`` (``c``, ``c_folded``), for ``original`` and ``pruned``.
    """

    name: str
    source: str
    tol: float
    candidates: list
    pruned: dict
    predicted: float
    measured: float
    per_driver: dict
    states_x: np.ndarray
    states_qd: np.ndarray
    acc_original: np.ndarray
    acc_pruned: np.ndarray
    spec_text: str
    mechanism: object
    ops: dict
    timings: dict
    out: str | None = None
    consistency: float = 0.0

    def speedup(self, kind="c"):
        t = self.timings.get(kind)
        if not t or not t.get("pruned"):
            return None
        return t["original"] / t["pruned"]

    def report(self):
        lines = [f"{self.name}: pruning with tolerance {self.tol:g} (relative change of the driver accelerations over "
                 f"{len(self.states_x)} cycle states)"]
        lines.append(f"  {'member':<12} {'action':<11} {'error alone':>12} {'J* share':>9}")
        for c in self.candidates:
            mark = "  <- pruned" if self.pruned.get(c.body) == c.action else ""
            lines.append(f"  {c.body:<12} {c.action:<11} {c.error:12.3e} {100 * c.share:8.2f}%{mark}")
        if not self.candidates:
            lines.append("  (no member has a mass or an inertia to drop)")
        if self.pruned:
            lines.append("  pruned: " + ", ".join(f"{b} ({a})" for b, a in self.pruned.items()))
        else:
            lines.append("  nothing can be pruned within the tolerance")
        lines.append(f"  error: predicted {self.predicted:.6e}, measured with the pruned spec {self.measured:.6e} "
                     f"(bound {self.tol:g}: {'holds' if self.measured < self.tol else 'VIOLATED'})")
        for q, e in self.per_driver.items():
            lines.append(f"    {q}: {e:.6e}")
        o = self.ops
        lines.append(f"  operations of accelerations: {o['numpy']['original']} -> {o['numpy']['pruned']}"
                     + (f" (folded: {o['numpy_folded']['original']} -> {o['numpy_folded']['pruned']})"
                        if o.get("numpy_folded") else ""))
        for kind, label in (("c", "C accelerations_batch"), ("c_folded", "C folded")):
            t = self.timings.get(kind)
            if t:
                lines.append(f"  {label}: {1e9 * t['original']:.1f} ns -> {1e9 * t['pruned']:.1f} ns a state "
                             f"({t['states']} states): speed-up {t['original'] / t['pruned']:.3f}x")
        if self.timings.get("note"):
            lines.append(f"  timing: {self.timings['note']}")
        if self.out:
            lines.append(f"  wrote {self.out}")
        return "\n".join(lines)

    def summary(self):
        return {"spec": self.name, "source": self.source, "tol": self.tol, "pruned": dict(self.pruned),
                "predicted": self.predicted, "measured": self.measured, "per_driver": dict(self.per_driver),
                "candidates": [c.__dict__ for c in self.candidates], "ops": self.ops, "timings": self.timings,
                "states": int(len(self.states_x)), "out": self.out}


def _read_raw(source):
    path = Path(str(source))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read the spec again to prune it: {exc.strerror or exc}", source=str(source)) from None
    if path.suffix.lower() == ".json":
        return json.loads(text), text
    return tomllib.loads(text), text


def _cycle_states(mech, points, params, instant):
    """Poses of the sweeps of every driver (others held), away from dead centres, with
    the instant's rates."""
    model = mech.model
    inst = instant or model.instant
    xs = []
    for d in model.drivers:
        sw = sweep(mech, d.name, points, params=params, instant=inst)
        tr = _Tracker(mech, sw.params)
        keep = [k for k in range(len(sw.values)) if abs(tr.g(sw.coords[k])) > 1e-3]
        xs.append(sw.coords[keep])
        pvec = sw.params
    X = np.concatenate(xs)
    QD = np.broadcast_to(np.array([float(inst.rates[d.name]) for d in model.drivers]), (len(X), len(model.drivers)))
    return X, np.ascontiguousarray(QD), np.array(pvec)


def _acc_error(acc, ref):
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    with np.errstate(invalid="ignore"):
        per = np.max(np.abs(acc - ref), axis=0) / scale
    per = np.where(np.isfinite(per), per, np.inf)
    return float(np.max(per)), per


def _time_pair(mechs, X, QD, pvecs, n_states, fold, repeat=15):
    """CPU seconds per state of the C ``accelerations_batch`` of each mechanism: the runs
    alternate between the mechanisms and the best of ``repeat`` is kept (robust against
    other load on the machine)."""
    reps = -(-n_states // len(X))
    XX = np.ascontiguousarray(np.tile(X, (reps, 1))[:n_states])
    QQ = np.ascontiguousarray(np.tile(QD, (reps, 1))[:n_states])
    mods = [_c_module(m, fold=fold) for m in mechs]
    pvs = [None if fold else np.ascontiguousarray(p) for p in pvecs]
    for cm, pv in zip(mods, pvs):
        cm.accelerations_batch(XX[:10], QQ[:10], pv)  # warm up
    best = [math.inf] * len(mods)
    for _ in range(repeat):
        for k, (cm, pv) in enumerate(zip(mods, pvs)):
            t0 = time.process_time()  # CPU time of this process: less sensitive to other load than wall time
            cm.accelerations_batch(XX, QQ, pv)
            best[k] = min(best[k], time.process_time() - t0)
    return [b / n_states for b in best]


def prune(mech, tol=1e-3, *, points=180, params=None, instant=None, out=None, timing=True, timing_states=100_000,
          actions=("massless", "point mass")):
    """Propose members to treat as massless (or as point masses) within ``tol``.

    The error measure: the driver accelerations at the poses of every driver's cycle
    (:func:`sweep`, the other drivers held; poses within 1e-3 of a dead centre left out)
    with the instant's rates, original against pruned, the largest difference relative
    to each driver's largest acceleration over those states. Greedy: the candidates
    (every member with a mass or an inertia: ``"massless"``; with both: ``"point mass"``)
    in order of their own error, each kept if the set's error stays below ``tol``. The
    set's error is predicted from the member terms (:class:`_Members`), then measured by
    re-deriving the pruned spec (the original file re-read, the pruned bodies' ``mass``
    and ``inertia`` keys removed) and running its generated code at the same states.

    Parameters
    ----------
    tol : float
        Relative tolerance on the driver accelerations.
    out : path, optional
        Where to write the reduced spec (TOML; JSON if the name ends in ``.json``).
    timing : bool
        Time the generated C ``accelerations_batch`` of both mechanisms (and their folded
        builds) over ``timing_states`` states (needs a C compiler and cffi).

    Returns
    -------
    PruneResult
    """
    from .mechanism import Mechanism
    from .spec import parse_spec

    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise SpecError(f"the tolerance must be a positive number, got {tol!r}", where="--tol", hint="e.g. --tol 1e-3")
    model = mech.model
    for a in actions:
        if a not in ("massless", "point mass"):
            raise SpecError(f"unknown pruning action {a!r}", where="--actions", hint="massless, point mass")
    raw, text = _read_raw(model.source)
    X, QD, p = _cycle_states(mech, points, params, instant)
    mod = _module(mech)
    s = len(model.drivers)
    N = len(X)
    red = mod.reduced(X, QD, p, **_tkw(mod, 0.0))
    _, _, Mext, Min, _, Jmix, _, acc, _, _, status = red
    if np.any(np.atleast_1d(status) != 0):
        raise DesignError("a cycle state is singular", source=model.source)
    mu = p[len(model.parameters):]
    M = np.asarray(Jmix).reshape(N, s, s) / (mu[:, None] * mu[None, :])
    F = (np.asarray(Mext).reshape(N, s) + np.asarray(Min).reshape(N, s)) / mu
    acc = np.asarray(acc).reshape(N, s)
    terms = _Members(mech).terms(X, QD, p)

    def predict(pruned):
        Mp, Fp = M.copy(), F.copy()
        for b, a in pruned.items():
            if a == "massless":
                Mp -= terms[b]["M"]
                Fp -= terms[b]["Qg"] + terms[b]["Qin"]
            else:
                Mp -= terms[b]["MJ"]
                Fp -= terms[b]["QinJ"]
        with np.errstate(all="ignore"):
            try:
                sol = np.linalg.solve(Mp, Fp[..., None])[..., 0]
            except np.linalg.LinAlgError:
                return np.full_like(acc, np.nan)
            cond = np.linalg.cond(Mp)
        sol[~(cond < 1e12)] = np.nan
        return sol

    consistency = _acc_error(predict({}), acc)[0]
    Jtot = np.mean(np.einsum("nqq->nq", M), axis=0)
    cands = []
    for b, body in model.bodies.items():
        if body.massless:
            continue
        share = float(np.max(np.mean(np.einsum("nqq->nq", terms[b]["M"]), axis=0) / np.maximum(Jtot, 1e-300)))
        if "massless" in actions:
            cands.append(PruneCandidate(b, "massless", _acc_error(predict({b: "massless"}), acc)[0], share))
        if "point mass" in actions and body.mass is not None and body.inertia is not None:
            shareJ = float(np.max(np.mean(np.einsum("nqq->nq", terms[b]["MJ"]), axis=0) / np.maximum(Jtot, 1e-300)))
            cands.append(PruneCandidate(b, "point mass", _acc_error(predict({b: "point mass"}), acc)[0], shareJ))
    cands.sort(key=lambda c: (c.error, c.action != "massless"))
    chosen, predicted = {}, 0.0
    for c in cands:
        if chosen.get(c.body) == "massless" or chosen.get(c.body) == c.action:
            continue
        trial = {**chosen, c.body: c.action}
        e = _acc_error(predict(trial), acc)[0]
        if e < tol:
            chosen, predicted = trial, e
    # The reduced spec: the original's dict with the pruned bodies' keys removed.
    new = json.loads(json.dumps(raw))
    for b, a in chosen.items():
        new["bodies"][b].pop("inertia", None)
        if a == "massless":
            new["bodies"][b].pop("mass", None)
    new["name"] = f"{raw.get('name', model.name)}_pruned"
    what = ", ".join(f"{b} {a}" for b, a in chosen.items()) or "nothing"
    pmech = Mechanism(parse_spec(new, source=str(out) if out else f"{model.source} (pruned)"))
    pmod = _module(pmech)
    pp = np.array(pmech.parameter_vector(params))
    acc_p, _, st = pmod.accelerations(X, QD, pp, **_tkw(pmod, 0.0))
    measured, per = _acc_error(np.asarray(acc_p).reshape(N, s), acc)
    comments = []
    if Path(str(model.source)).suffix.lower() != ".json":
        for ln in text.splitlines():
            if ln.startswith("#"):
                comments.append(ln)
            elif ln.strip():
                break
    header = [f"Reduced by `reducedmech prune` from {Path(str(model.source)).name} with --tol {tol:g}: {what}.",
              f"Measured change of the driver accelerations over {N} cycle states: {measured:.3e} (relative).", ""]
    if comments:
        header += ["The original's header:"] + comments
    if out is not None and Path(str(out)).suffix.lower() == ".json":
        spec_text = json.dumps(new, indent=2) + "\n"
    else:
        spec_text = dump_toml(new, header)
    if out is not None:
        from .codegen.generate import write_atomic

        write_atomic(out, spec_text)
    ops = {"numpy": {"original": int(mod.OPERATION_COUNTS["accelerations"]),
                     "pruned": int(pmod.OPERATION_COUNTS["accelerations"])}}
    timings = {}
    if timing:
        ops["numpy_folded"] = {"original": int(_module(mech, fold=True).OPERATION_COUNTS["accelerations"]),
                               "pruned": int(_module(pmech, fold=True).OPERATION_COUNTS["accelerations"])}
        if getattr(mod, "TIME_DEPENDENT", False):
            timings["note"] = "loads depend on time: the C batch timing is skipped"
        else:
            try:
                for kind, fold in (("c", False), ("c_folded", True)):
                    t_o, t_p = _time_pair([mech, pmech], X, QD, [p, pp], timing_states, fold)
                    timings[kind] = {"original": t_o, "pruned": t_p, "states": int(timing_states)}
            except (ImportError, RuntimeError, OSError) as exc:
                timings["note"] = f"C timing unavailable ({str(exc).splitlines()[0][:120]})"
    return PruneResult(model.name, str(model.source), float(tol), cands, chosen, float(predicted), float(measured),
                       {d.name: float(per[i]) for i, d in enumerate(model.drivers)}, X, QD, acc,
                       np.asarray(acc_p).reshape(N, s), spec_text, pmech, ops, timings,
                       str(out) if out is not None else None, consistency)
