"""Stop events of a simulation: ``--stop-when "phi_crank >= 2*pi"``.

A condition compares two expressions of the trajectory's columns (``t``, every
coordinate ``phi_X`` or ``s_X``, its rate ``dphi_X``, its acceleration ``ddphi_X``, every
body's ``omega_B`` and ``eps_B``, ``T``, ``V``, ``work``) and the spec's parameters, in the
spec's expression whitelist (:mod:`reducedmech.expr`: numbers, names, ``+ - * / **``,
``pi``, ``sqrt sin cos tan atan2 abs``); nothing of it is run as code. It fires where it
becomes true: ``g = lhs - rhs`` rising through zero for ``>=`` and ``>``, falling for
``<=`` and ``<``. A condition that already holds at the start is refused.

Location: the first step point where a condition holds brackets the event with the step
point before it; the integrator is advanced from that point by a shorter step ``h`` (one
step of the generated RK4, or the adaptive method over ``h``) and ``h`` is found by the
Illinois variant of false position, safeguarded by bisection, until the bracket is at
most :data:`EVENT_TIME_TOL` wide. The run ends at the bracket's true end: the first time,
within that tolerance, at which the condition holds on the integrator's own path.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .errors import ReducedMechError
from .expr import ExpressionError, parse_expression

__all__ = ["StopCondition", "EVENT_TIME_TOL", "parse_conditions", "column_names", "check_start", "rows",
           "first_stop", "conditions_for", "advance_for"]

#: The width [s] of the final bracket of an event's time.
EVENT_TIME_TOL = 1e-12
#: Iterations of the location (bisection alone needs ``log2(dt / EVENT_TIME_TOL)``).
MAX_ITER = 200
_OPERATORS = re.compile(r"(>=|<=|==|!=|=|>|<)")
_WHERE = "--stop-when"


@dataclass(frozen=True)
class StopCondition:
    """One parsed condition: ``g(row) = lhs - rhs``, firing where ``direction * g``
    becomes non-negative (``strict``: positive)."""

    text: str
    names: tuple[str, ...]
    direction: int
    strict: bool
    g: Callable[..., float]

    def value(self, row: dict) -> float:
        return float(self.g(*[row[n] for n in self.names]))

    def holds(self, row: dict) -> bool:
        v = self.direction * self.value(row)
        return v > 0 if self.strict else v >= 0


def column_names(coord_names, body_names) -> list[str]:
    """The trajectory columns a condition may name, in the order of the CSV."""
    coords, bodies = list(coord_names), list(body_names)
    return (["t"] + coords + [f"d{c}" for c in coords] + [f"dd{c}" for c in coords]
            + [f"omega_{b}" for b in bodies] + [f"eps_{b}" for b in bodies] + ["T", "V", "work"])


def parse_conditions(texts, columns: list[str], parameters: dict[str, float], source=None):
    """Parse the ``--stop-when`` strings; a malformed one is a
    :class:`~reducedmech.errors.ReducedMechError` naming it (before any work)."""
    out = []
    clash = sorted(set(columns) & set(parameters))
    for text in texts or ():
        where = f"{_WHERE} {text!r}"
        parts = _OPERATORS.split(str(text))
        ops = parts[1::2]
        if len(ops) != 1:
            raise ReducedMechError(f"expected one comparison, found {len(ops)}", source=source, where=where,
                                   hint='e.g. --stop-when "phi_crank >= 2*pi"; give several conditions as '
                                        'several --stop-when')
        (op,) = ops
        if op in ("==", "!=", "="):
            raise ReducedMechError(f"{op!r} cannot fire at a time", source=source, where=where,
                                   hint="use >= or <= (the condition fires where it becomes true)")
        symbols = {n: sp.Symbol(n, real=True) for n in [*columns, *parameters] if n not in clash or n in columns}
        sides = []
        for side in (parts[0], parts[2]):
            try:
                sides.append(parse_expression(side.strip(), symbols))
            except ExpressionError as exc:
                known = ", ".join(columns)
                raise ReducedMechError(str(exc.args[0]) if exc.args else str(exc), source=source, where=where,
                                       hint=f"names: {known}, and the spec's parameters") from None
        g = sp.sympify(sides[0] - sides[1])
        used = sorted(str(s) for s in g.free_symbols)
        params = {sp.Symbol(n, real=True): parameters[n] for n in used if n not in columns}
        g = g.xreplace(params)
        names = tuple(n for n in used if n in columns)
        if not names:
            raise ReducedMechError("names nothing that changes along the run", source=source, where=where,
                                   hint="compare a column of the trajectory, e.g. phi_crank or t")
        fn = sp.lambdify([sp.Symbol(n, real=True) for n in names], g, modules="math")
        out.append(StopCondition(str(text), names, +1 if op.startswith(">") else -1, op in (">", "<"), fn))
    return tuple(out)


def check_start(conditions, row: dict, source=None) -> None:
    """Refuse a condition that holds at the start (it would stop the run at once)."""
    for c in conditions:
        if c.holds(row):
            raise ReducedMechError(f"holds already at the start (t = {row['t']:g} s)", source=source,
                                   where=f"{_WHERE} {c.text!r}",
                                   hint="a stop condition fires where it becomes true; give one that is false "
                                        "at the start")


def rows(traj):
    """Each step point of a trajectory as a dict of its columns."""
    cols = column_names(traj.coord_names, traj.body_names)
    blocks = [traj.coords, traj.rates, traj.accs, traj.omega, traj.eps]
    data = [traj.t] + [b[:, i] for b in blocks for i in range(b.shape[1])] + [traj.T, traj.V, traj.work]
    return [dict(zip(cols, (float(np.asarray(d)[k]) for d in data))) for k in range(len(traj.t))]


def _locate(cond, advance, k, dt, row_k):
    """``(h, piece)``: the first time after step point ``k`` (its columns ``row_k``) at
    which ``cond`` holds, within :data:`EVENT_TIME_TOL`, on the path ``advance(k, h)``
    (a short trajectory whose last row is the state at ``h``); None when that path does
    not reach it within the step ``dt``."""
    f = lambda row: cond.direction * cond.value(row)  # noqa: E731  (negative before the event)
    lo, hi = 0.0, dt
    piece = advance(k, hi)
    row_hi = rows(piece)[-1]
    if not cond.holds(row_hi):
        return None
    f_lo, f_hi = f(row_k), f(row_hi)
    side = 0
    for _ in range(MAX_ITER):
        if hi - lo <= EVENT_TIME_TOL or f_hi == 0.0:
            break
        h = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi > f_lo else 0.5 * (lo + hi)
        if not lo < h < hi or hi - lo < 1e3 * EVENT_TIME_TOL:
            h = 0.5 * (lo + hi)  # false position would stall on the last digits: bisect them
        trial = advance(k, h)
        row = rows(trial)[-1]
        if cond.holds(row):
            hi, piece, f_hi = h, trial, f(row)
            if side == 1:
                f_lo *= 0.5  # Illinois: the end that has not moved twice has its value halved
            side = 1
        else:
            lo, f_lo = h, f(row)
            if side == -1:
                f_hi *= 0.5
            side = -1
    return hi, piece


def first_stop(conditions, traj, advance):
    """The trajectory ended at the first event of ``conditions`` (``stop_event`` and
    ``stop_time`` set, status 0), or ``traj`` itself when none fires. ``advance(k, h)``
    is the integrator's short run of length ``h`` from step point ``k`` (a
    :class:`~reducedmech.simulate.Trajectory` whose last row is the state then)."""
    if not conditions or len(traj.t) < 2:
        return traj
    table = rows(traj)
    best = None
    for c in conditions:
        k = next((i for i in range(1, len(table)) if c.holds(table[i])), None)
        if k is None or (best is not None and k - 1 > best[0]):
            continue
        dt = table[k]["t"] - table[k - 1]["t"]
        found = _locate(c, advance, k - 1, dt, table[k - 1])
        h, piece = found if found is not None else (dt, _slice(traj, k))
        t = table[k - 1]["t"] + h
        if best is None or t < best[1]:
            best = (k - 1, t, piece, c)
    if best is None:
        return traj
    return _splice(traj, *best)


def _slice(traj, k):
    n = len(traj.t)
    return dataclasses.replace(traj, **{f: v[k:k + 1] for f, v in _columns(traj, n).items()})


def _columns(traj, n):
    return {f.name: getattr(traj, f.name) for f in dataclasses.fields(traj)
            if isinstance(getattr(traj, f.name), np.ndarray) and getattr(traj, f.name).shape[:1] == (n,)}


def _splice(traj, k, t, piece, cond):
    """``traj``'s step points up to ``k``, then the last row of ``piece`` (at time ``t``)."""
    n, m = len(traj.t), len(piece.t)
    fields = {}
    for name, v in _columns(traj, n).items():
        tail = getattr(piece, name)
        tail = tail[-1:] if isinstance(tail, np.ndarray) and tail.shape[:1] == (m,) else v[k:k + 1]
        fields[name] = np.concatenate([v[:k + 1], tail])
    fields["t"][-1] = t
    return dataclasses.replace(
        traj, **fields, status=0, n_steps=k + 1, switches=tuple(s for s in traj.switches if s[0] <= t),
        message=f"stopped by --stop-when {cond.text!r} at t = {t:.15g} s", stop_event=cond.text, stop_time=t)


def conditions_for(mech, stop_when, params):
    """The parsed stop conditions (before any work)."""
    if not stop_when:
        return ()
    columns = column_names([str(c) for c in mech.chain.coords], mech.model.bodies)
    values = {**mech.model.defaults, **(params or {})}
    return parse_conditions(stop_when, columns, values, source=mech.model.source)


def advance_for(mech, mod, method, backend, traj, p, rtol):
    """``advance(k, h)``: the integrator's own short run of length ``h`` from step point
    ``k`` of ``traj`` (two RK4 steps of ``h/2``, so that the work has its fourth-order
    rule; or the adaptive method over ``h``), as a trajectory whose last row is the state."""
    from .simulate import Trajectory, _c_module, _finish

    s = len(mech.model.drivers)
    if method == "rk4":
        stepper = (_c_module(mech) if backend == "c" else mod).simulate_rk4

        def advance(k, h):
            x, xd = traj.coords[k], traj.rates[k]
            t, xx, xdd, _, chart, status, done = stepper(x[:s], xd[:s], x[s:], p, traj.t[k], 0.5 * h, 2)
            piece = _finish(mech, mod, "rk4", backend, t[:int(done) + 1], xx[:int(done) + 1], xdd[:int(done) + 1, :s],
                            p, status, "", 0.0, int(done), xd_all=xdd[:int(done) + 1], chart=chart[:int(done) + 1])
            piece.work = piece.work + traj.work[k]
            return piece
        return advance
    from .simulate import solver_class
    from .switching import integrate_in_charts

    solver_cls = solver_class(method)
    grads = mech.angle_gradients(tuple(p))
    chain = mech.chain
    npar = len(mech.model.parameters)

    def advance(k, h):
        run = integrate_in_charts(mech, solver_cls, traj.t[k], traj.t[k] + h, traj.coords[k], traj.rates[k], p,
                                  rtol, work0=traj.work[k], aug=mech.augmented)
        x, xd, xdd = (np.array(v[-1:], dtype=float) for v in (run.x, run.xd, run.xdd))
        resid = np.max(np.abs(chain.residual(x[0], p[:npar]))) if chain.n_rows else 0.0
        return Trajectory(name=traj.name, method=traj.method, backend=traj.backend, t=np.array(run.t[-1:]),
                          coord_names=traj.coord_names, body_names=traj.body_names, driver_names=traj.driver_names,
                          coords=x, rates=xd, accs=xdd, omega=xd @ grads.T, eps=xdd @ grads.T,
                          T=np.array(run.T[-1:]), V=np.array(run.V[-1:]), work=np.array(run.work[-1:]),
                          residual=np.array([resid]), status=run.status)
    return advance
