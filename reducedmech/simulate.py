"""The law of motion (the paper's title; docs/method.md section 8): integrate the drivers'
accelerations in time.

Two routes: a fixed-step RK4 that runs inside the generated code (NumPy, or C with no
Python call per step), and adaptive ``scipy.integrate`` solvers (DOP853; Radau for
stiff scenes) on the generated right-hand side as the reference. Every step does the
position analysis (Newton warm-started from the last pose, staying on its assembly
branch) and the velocity analysis; minimal coordinates mean no constraint drift. A
singular pose, a failed assembly or a change of assembly branch stops the run with a
message naming the time and the pose; what was computed up to then is kept.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import ReducedMechError
from .progress import Progress

__all__ = ["Trajectory", "simulate", "check_settings", "SimulationStopped", "METHODS", "DEFAULT_DT", "DEFAULT_RTOL",
           "MIN_RTOL", "MAX_STEPS"]

METHODS = ("rk4", "dop853", "radau", "rk45")
#: The fixed step of ``rk4`` and the tolerance of the adaptive methods when none is given.
DEFAULT_DT = 1e-3
DEFAULT_RTOL = 1e-9
#: The smallest relative tolerance: below about a hundred rounding errors the adaptive
#: step control chases noise.
MIN_RTOL = 100 * np.finfo(float).eps
#: The most steps of ``rk4``: every step's state is kept (a few hundred bytes each).
MAX_STEPS = 2_000_000
#: The adaptive route hands over from the generated code to integration in the charts of
#: coordinate partitioning (:mod:`reducedmech.switching`) when a block's singularity
#: indicator falls below this (the generated forward answers there too, through its
#: augmented route, but the driver chart's position analysis slows down close in).
APPROACH_TOL = 0.018
_STATUS_TEXT = {1: "a singular pose (dead centre)", 2: "drivers without inertia",
                3: "a pose where the loops cannot close (past a dead centre)",
                5: "a change of assembly branch (it passed a dead centre)"}


class SimulationStopped(ReducedMechError):
    """The integration stopped early; ``trajectory`` holds what was computed."""

    def __init__(self, message, trajectory=None, **kw):
        self.trajectory = trajectory
        super().__init__(message, **kw)


@dataclass
class Trajectory:
    """Time histories of a simulation (SI units, rad; angles continuous, not wrapped).

    ``coords``, ``rates``, ``accs``: every coordinate (drivers first; names in
    ``coord_names``), its rate and acceleration; ``omega``, ``eps``: every body's angular
    velocity and acceleration; ``T``, ``V``: kinetic and potential energy; ``work``: the
    work of the non-conservative loads since the start; ``residual``: the loop-closure
    residual's largest entry at each step. ``chart`` indexes ``chart_labels``, the
    independent coordinates integrated at each step (``"drivers"``: the driver chart, in
    the generated code); ``switches`` lists ``(t, from, to)`` for each change of chart.
    """

    name: str
    method: str
    backend: str
    t: np.ndarray
    coord_names: tuple
    body_names: tuple
    driver_names: tuple
    coords: np.ndarray
    rates: np.ndarray
    accs: np.ndarray
    omega: np.ndarray
    eps: np.ndarray
    T: np.ndarray
    V: np.ndarray
    work: np.ndarray
    residual: np.ndarray
    chart: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    chart_labels: tuple = ()
    switches: tuple = ()
    status: int = 0
    message: str = ""
    cpu_seconds: float = 0.0
    n_steps: int = 0
    params: tuple = field(default_factory=tuple)
    stop_event: str = ""
    stop_time: float = math.nan
    reactions: object = None  # a reducedmech.reactions.RunReactions, with simulate(reactions=True)
    points: object = None  # a reducedmech.points.PointPaths: every named body point's path

    @property
    def energy(self):
        return self.T + self.V

    @property
    def energy_error(self):
        """Energy balance error ``E(t) - E(0) - work(t)``, relative to the energy scale."""
        E = self.energy
        scale = max(np.max(np.abs(E)), np.max(np.abs(self.T)), 1e-300)
        return (E - E[0] - self.work) / scale

    def accuracy_warning(self):
        """None when the energy balance holds within :data:`~reducedmech.tolerances.ENERGY_BALANCE_TOL`
        over the run; else what is wrong and what to do, in one sentence."""
        from .tolerances import ENERGY_BALANCE_TOL

        if len(self.t) < 2:
            return None
        err = float(np.max(np.abs(self.energy_error)))
        if not err > ENERGY_BALANCE_TOL:
            return None
        head = (f"the energy balance is off by {err:.2g} of the run's energy (the bound is "
                f"{ENERGY_BALANCE_TOL:g}): the integration does not resolve this motion")
        if self.method != "rk4":
            return head + "; tighten --rtol"
        dt = float(self.t[1] - self.t[0])
        turn = float(np.max(np.abs(self.omega))) * dt if self.omega.size else 0.0
        suggested = dt * min(0.5, (0.1 * ENERGY_BALANCE_TOL / err) ** 0.25)  # RK4: error ~ dt^4
        return (head + f" (the fastest body turns up to {turn:.2g} rad in one step of {dt:g} s); give a "
                f"smaller --dt (about {suggested:.1g} s) or use --method dop853")

    @property
    def drivers(self):
        s = len(self.driver_names)
        return self.coords[:, :s]

    def columns(self, point_rates=True):
        cols = {"t": self.t}
        for i, n in enumerate(self.coord_names):
            cols[n] = self.coords[:, i]
        for i, n in enumerate(self.coord_names):
            cols[f"d{n}"] = self.rates[:, i]
        for i, n in enumerate(self.coord_names):
            cols[f"dd{n}"] = self.accs[:, i]
        for i, b in enumerate(self.body_names):
            cols[f"omega_{b}"] = self.omega[:, i]
        for i, b in enumerate(self.body_names):
            cols[f"eps_{b}"] = self.eps[:, i]
        cols.update(T=self.T, V=self.V, work=self.work, energy_error=self.energy_error, residual=self.residual)
        if len(self.chart) == len(self.t):
            cols["chart"] = self.chart
        if self.reactions is not None:
            cols.update(self.reactions.columns())
        if self.points is not None:
            cols.update(self.points.columns(rates=point_rates))
        return cols

    def to_npz(self, path):
        """Every column of :meth:`columns`, with ``status`` and ``message`` (written atomically)."""
        from .io import write_npz

        write_npz(path, **self.columns(), status=self.status, message=self.message, stop_event=self.stop_event,
                  stop_time=self.stop_time,
                  chart_labels=np.array(self.chart_labels or ("drivers",)),
                  switch_times=np.array([s[0] for s in self.switches], dtype=float))

    def to_csv(self, path):
        """The columns of :meth:`columns` as CSV, 17 significant digits (written atomically);
        of the points only their positions (their velocities and accelerations are in the
        NPZ)."""
        from .io import write_csv

        write_csv(path, self.columns(point_rates=False))


def _finish(mech, mod, method, backend, t, x, qd, p, status, message, cpu, n_steps, work=None, xd_all=None,
            chart=None):
    """Post-process the step points in one batched call each: rates, accelerations, energy.
    ``xd_all`` (all coordinates' rates) and ``chart`` (1 where the run was in all
    coordinates) come with the generated RK4: its steps off the driver chart are
    post-processed from the augmented equations instead (:func:`_off_chart`)."""
    s = len(mech.model.drivers)
    ok = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(qd), axis=1)
    t, x, qd = t[ok], x[ok], qd[ok]
    if xd_all is not None:
        xd_all, chart = xd_all[ok], np.asarray(chart)[ok]
    td = {"t": t} if mod.TIME_DEPENDENT else {}
    rates, omega, _ = mod.velocities(x, qd, p) if len(t) else (np.zeros((0, x.shape[1])),) * 2 + (0,)
    acc, eps, _ = (mod.accelerations(x, qd, p, **td) if len(t) else
                   (np.zeros((0, s)), np.zeros((0, len(mech.model.bodies))), 0))
    T, V, power, _ = mod.energy(x, qd, p, **td) if len(t) else (np.zeros(0),) * 3 + (0,)
    resid, _ = mod.residual(x, p) if len(t) else (np.zeros((0, 1)), 0)
    # Accelerations of the dependent coordinates: d/dt of their rates, from the driver
    # accelerations through K and H (velocities() gives the rates; reuse the reduced route).
    accs = np.full_like(x, np.nan)
    accs[:, :s] = acc
    if len(t):
        K, _ = mod.influence(x, p)
        H, _ = mod.second_partials(x, p)
        accs[:, s:] = np.einsum("nja,na->nj", K, acc) + np.einsum("njab,na,nb->nj", H, qd, qd)
    off = np.zeros(len(t), dtype=bool)
    if xd_all is not None and len(t):
        off = (chart == 1) | ~np.isfinite(np.asarray(T, dtype=float)) | ~np.all(np.isfinite(rates), axis=-1)
        if off.any():
            rates, omega, accs, eps = (np.array(a, dtype=float) for a in (rates, omega, accs, eps))
            T, V, power = (np.array(a, dtype=float).reshape(len(t)) for a in (T, V, power))
            for k in np.nonzero(off)[0]:
                rates[k], omega[k], accs[k], eps[k], T[k], V[k], power[k] = _off_chart(mech, x[k], xd_all[k], p, t[k])
    if work is None:
        work = _work_of_power(t, np.asarray(power, dtype=float)) if len(t) else power
    else:
        work = work[ok]
    return Trajectory(
        name=mech.model.name, method=method, backend=backend, t=t, coord_names=tuple(str(c) for c in mech.chain.coords),
        body_names=tuple(mech.model.bodies), driver_names=tuple(d.name for d in mech.model.drivers),
        coords=x, rates=rates, accs=accs, omega=omega, eps=eps, T=np.asarray(T), V=np.asarray(V),
        work=np.asarray(work), residual=np.max(np.abs(resid), axis=-1, initial=0.0) if len(t) else np.zeros(0),
        status=int(status), message=message, cpu_seconds=cpu, n_steps=n_steps, params=tuple(p),
        **({} if xd_all is None else _rk4_charts(t, off)),
    )


def _work_of_power(t, power):
    """The work of the non-conservative loads from the power at the step points (RK4
    route): the trapezoid rule with the Euler-Maclaurin end correction
    ``- h^2/12 (P'(t_n) - P'(t_0))``, the power's rate by central differences (one-sided
    at the ends, second order), so fourth order on a uniform grid like RK4 itself; the
    plain trapezoid rule where fewer than three points or a non-uniform grid. Exact zero
    for conservative scenes."""
    h = np.diff(t)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * h)])
    if len(t) < 3 or not np.allclose(h, h[0], rtol=1e-9, atol=0.0):
        return work
    dt = h[0]
    rate = np.empty_like(power)
    rate[1:-1] = (power[2:] - power[:-2]) / (2 * dt)
    rate[0] = (-3 * power[0] + 4 * power[1] - power[2]) / (2 * dt)
    rate[-1] = (3 * power[-1] - 4 * power[-2] + power[-3]) / (2 * dt)
    return work - dt * dt / 12 * (rate - rate[0])


def _off_chart(mech, x, xd, p, t):
    """One step point of the generated RK4 taken in all coordinates: rates, angular
    velocities, accelerations, angular accelerations, kinetic and potential energy and
    the power of the non-conservative loads, from the augmented equations."""
    aug = mech.augmented
    grads = mech.angle_gradients(tuple(p))
    dyn = aug.dynamics(x, xd, p, t)
    M, _, V, power = dyn
    xdd = aug.accelerations(x, xd, p, t, dynamics=dyn)[0]
    return xd, grads @ xd, xdd, grads @ xdd, 0.5 * float(xd @ M @ xd), V, power


def _rk4_charts(t, off):
    """The chart record of a generated RK4 run: 0 the drivers, 1 all coordinates."""
    chart = off.astype(int)
    switches = tuple((float(t[k]), "drivers" if chart[k - 1] == 0 else "all coordinates",
                      "all coordinates" if chart[k] == 1 else "drivers")
                     for k in range(1, len(chart)) if chart[k] != chart[k - 1])
    return {"chart": chart, "chart_labels": ("drivers", "all coordinates"), "switches": switches}


def _stop_message(mech, t, x, status):
    names = mech.chain.coord_names
    pose = ", ".join(
        f"{n} = {math.degrees(v) if n in mech.model.bodies else v:.6g}{' deg' if n in mech.model.bodies else ' m'}"
        for n, v in zip(names, x))
    what = _STATUS_TEXT.get(int(status), f"status {status}")
    return f"the motion reached {what} at t = {t:.9g} s (last pose: {pose}): stopped, the steps before it are kept"


def _number(value, flag, hint):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ReducedMechError(f"{value!r} is not a number", where=flag, hint=hint) from None
    if not math.isfinite(v):
        raise ReducedMechError(f"{value!r} is not a finite number", where=flag, hint=hint)
    return v


def check_settings(t_end, *, dt=None, rtol=None, method="rk4", t0=0.0):
    """Refuse settings :func:`simulate` cannot run, before any work: a
    :class:`~reducedmech.errors.ReducedMechError` whose ``where`` names the option
    (``--t-end``, ``--dt``, ``--rtol``, ``--method``).

    ``t0`` and ``t_end`` finite with ``t_end > t0``; ``0 < dt <= t_end - t0`` and at most
    :data:`MAX_STEPS` steps (``dt`` only with ``rk4``); ``MIN_RTOL <= rtol < 1`` (``rtol``
    only with an adaptive method). ``None`` means the default.
    """
    method = str(method).lower()
    if method not in METHODS:
        raise ReducedMechError(f"unknown method {method!r}", where="--method", hint=f"use one of {', '.join(METHODS)}")
    t0 = _number(t0, "--t0", "the start time in seconds, e.g. 0")
    t_end = _number(t_end, "--t-end", "the end time in seconds, e.g. --t-end 0.5")
    if not t_end > t0:
        raise ReducedMechError(f"the end time {t_end:g} s is not after the start {t0:g} s", where="--t-end",
                               hint="give a later end time, e.g. --t-end 0.5")
    span = t_end - t0
    if not math.isfinite(span):
        raise ReducedMechError(f"the span {t0:g} s to {t_end:g} s is too long to be a number", where="--t-end",
                               hint="give a shorter run")
    if dt is not None:
        if method != "rk4":
            raise ReducedMechError(f"--dt goes with --method rk4, not {method}", where="--dt",
                                   hint="give --rtol for an adaptive method")
        dt = _number(dt, "--dt", "the step in seconds, e.g. --dt 1e-3")
        if not dt > 0:
            raise ReducedMechError(f"the step {dt:g} s is not positive", where="--dt", hint="e.g. --dt 1e-3")
        if dt > span:
            raise ReducedMechError(f"the step {dt:g} s is longer than the run ({span:g} s)", where="--dt",
                                   hint=f"give at most --dt {span:g}, or a later --t-end")
    if method == "rk4":
        step = DEFAULT_DT if dt is None else dt
        steps = span / step
        if steps > MAX_STEPS:
            flag = "--t-end" if dt is None else "--dt"
            raise ReducedMechError(f"{span:g} s at a step of {step:g} s are {steps:.3g} steps, more than "
                                   f"{MAX_STEPS:g}", where=flag,
                                   hint="give a larger --dt or a shorter --t-end, or an adaptive method (--rtol)")
    if rtol is not None:
        if method == "rk4":
            raise ReducedMechError("--rtol goes with an adaptive method", where="--rtol",
                                   hint="use --method dop853 or radau, or --dt for rk4")
        rtol = _number(rtol, "--rtol", "a relative tolerance, e.g. --rtol 1e-9")
        if not MIN_RTOL <= rtol < 1:
            raise ReducedMechError(f"the tolerance {rtol:g} is outside [{MIN_RTOL:.2g}, 1)", where="--rtol",
                                   hint="below about 100 rounding errors the step control chases noise; "
                                        "e.g. --rtol 1e-9")
    return t_end, dt, rtol


def simulate(mech, t_end, *, dt=None, rtol=None, method="rk4", backend="c", instant=None, params=None,
             t0=0.0, progress=True, max_step=np.inf, stop_when=(), reactions=False):
    """Integrate the law of motion from an instant (default: the spec's) to ``t_end``.

    Parameters
    ----------
    method : {"rk4", "dop853", "radau", "rk45"}
        ``rk4``: fixed step ``dt`` [s], inside the generated code (``backend`` "c" or
        "numpy"). The others: scipy's adaptive solvers at tolerance ``rtol`` on the
        generated right-hand side (``backend`` the module that evaluates it).
    backend : {"c", "numpy"}
    dt, rtol : float, optional
        The step of ``rk4`` (default :data:`DEFAULT_DT`) or the tolerance of an adaptive
        method (default :data:`DEFAULT_RTOL`); checked by :func:`check_settings`, which
        raises before any work for a value that cannot run.
    stop_when : sequence of str
        Stop conditions (:mod:`reducedmech.events`): the run ends at the first time one
        becomes true, located to :data:`~reducedmech.events.EVENT_TIME_TOL`
        (``stop_event``, ``stop_time``); one that holds at the start is refused.
    reactions : bool
        Also every joint's reaction and the shaking force and moment at every step point
        (:func:`reducedmech.reactions.along`, about half a millisecond a point).

    Returns
    -------
    Trajectory
        With ``status`` 0, or nonzero and ``message`` set when the run stopped early
        (:func:`simulate` does not raise for that; the CLI turns it into exit code 2).
    """
    from .codegen.inmemory import numpy_module

    method = str(method).lower()
    t_end, dt, rtol = check_settings(t_end, dt=dt, rtol=rtol, method=method, t0=t0)
    t0 = float(t0)
    if backend not in ("c", "numpy"):
        raise ReducedMechError(f"unknown backend {backend!r}", where="--backend", hint="use c or numpy")
    from . import events

    conditions = events.conditions_for(mech, stop_when, params)
    st = mech.assemble(instant, params)
    mod = numpy_module(mech)
    p = np.array(st.params)
    s = len(mech.model.drivers)
    x0 = np.array(st.coords)
    q0, v0 = x0[:s], np.array(st.rates)
    if method != "rk4" and rtol is None:
        rtol = DEFAULT_RTOL
    if conditions:
        start = _finish(mech, mod, method, backend, np.array([t0]), x0[None], v0[None], p, 0, "", 0.0, 0)
        events.check_start(conditions, events.rows(start)[0], source=mech.model.source)
    traj = _run(mech, mod, method, backend, t0, t_end, dt, rtol, q0, v0, x0, p, progress, max_step)
    if conditions:
        traj = events.first_stop(conditions, traj, events.advance_for(mech, mod, method, backend, traj, p, rtol))
    if reactions:
        from .reactions import along

        bar = Progress(0.0, 1.0, progress, label="reactions")
        traj.reactions = along(mech, traj, progress=bar.update)
        bar.close()
    from .points import paths

    traj.points = paths(mech, traj)
    return traj


def _run(mech, mod, method, backend, t0, t_end, dt, rtol, q0, v0, x0, p, progress, max_step):
    s = len(mech.model.drivers)
    if method == "rk4":
        dt = DEFAULT_DT if dt is None else dt
        nsteps = max(1, int(round((t_end - t0) / dt)))
        dt = (t_end - t0) / nsteps
        cmod = _c_module(mech) if backend == "c" else None
        c0 = time.process_time()
        if backend == "c":
            t, x, xd, acc, chart, status, done = cmod.simulate_rk4(q0, v0, x0[s:], p, t0, dt, nsteps)
        else:
            t, x, xd, acc, chart, status, done = _numpy_rk4(mod, q0, v0, x0[s:], p, t0, t_end, dt, nsteps, progress)
            status, done = int(status), int(done)
        cpu = time.process_time() - c0
        message = "" if status == 0 else _stop_message(mech, t[done], x[done], status)
        if status != 0:
            message = message.replace(f"t = {t[done]:.9g} s", f"t = {t[done]:.9g} s (within the next step of {dt:g} s)")
        return _finish(mech, mod, "rk4", backend, t, x, xd[:, :s], p, status, message, cpu, done, xd_all=xd,
                       chart=chart)
    return _adaptive(mech, mod, method, backend, t0, t_end, q0, v0, x0, p, rtol, progress, max_step)


def _numpy_rk4(mod, q0, v0, guess, p, t0, t_end, dt, nsteps, progress):
    """The generated NumPy module's ``simulate_rk4``; with a bar (on a terminal) its
    runtime is given the bar's update as the callback after every step: the same steps."""
    bar = Progress(t0, t_end, progress)
    if not bar.enabled:
        return mod.simulate_rk4(q0, v0, guess, p, t0, dt, nsteps)
    try:
        return mod._runtime.simulate_rk4(mod._MECHANISM, q0, v0, guess, p, t0, dt, nsteps, progress=bar.update)
    finally:
        bar.close()


def solver_class(method):
    """SciPy's solver class of an adaptive ``method`` (needs the ``[sim]`` extra)."""
    from .extras import require

    integrate = require("scipy.integrate", "sim", f"simulate --method {method}")
    return {"dop853": integrate.DOP853, "radau": integrate.Radau, "rk45": integrate.RK45}[method]


def _c_module(mech):
    from .codegen.inmemory import c_module
    from .extras import require

    require("cffi", "c", "simulate --backend c")
    return c_module(mech)


def _adaptive(mech, mod, method, backend, t0, t_end, q0, v0, x0, p, rtol, progress, max_step):
    solver_cls = solver_class(method)  # refused here, before any work, without scipy
    s = len(mech.model.drivers)
    n = len(x0)
    state = {"x": x0.copy()}
    fail = {}
    if backend == "c":
        cmod = _c_module(mech)
        fwd = cmod.fn("forward")
        buf_x = np.empty(n)
        buf_acc = np.empty(s)
        buf_eps = np.empty(len(mech.model.bodies))
        pc = np.ascontiguousarray(p)
        ptr = cmod._ptr

        def forward(t, q, v, guess):
            q = np.ascontiguousarray(q)
            v = np.ascontiguousarray(v)
            g = np.ascontiguousarray(guess)
            args = [ptr(q), ptr(v), ptr(g), ptr(pc)] + ([float(t)] if mod.TIME_DEPENDENT else [])
            st = fwd(*args, ptr(buf_x), ptr(buf_acc), ptr(buf_eps))
            return buf_x.copy(), buf_acc.copy(), st
    else:
        td = mod.TIME_DEPENDENT

        def forward(t, q, v, guess):
            x, acc, eps, st = mod.forward(q[None], v[None], guess[None], p, *( [t] if td else []))
            return x[0], acc[0], int(st[0])

    def power(t, x, v):
        out = mod.energy(x, v, p, **({"t": t} if mod.TIME_DEPENDENT else {}))
        return float(out[2])

    class _Stop(Exception):
        pass

    def rhs(t, y):
        q, v = y[:s], y[s:2 * s]
        x, acc, st = forward(t, q, v, state["x"][s:])
        if st != 0:
            fail.setdefault("first", (t, st))
            raise _Stop()
        return np.concatenate([v, acc, [power(t, x, v)]])

    y0 = np.concatenate([q0, v0, [0.0]])
    scale = np.concatenate([np.maximum(np.abs(q0), 1.0), np.maximum(np.abs(v0), 1.0), [1.0]])
    c0 = time.process_time()
    solver = solver_cls(rhs, t0, y0, t_end, rtol=rtol, atol=rtol * scale, max_step=max_step)
    ts, xs, vs, ws = [t0], [x0.copy()], [v0.copy()], [0.0]
    signs0 = np.sign(mod.pose_check(x0, p)[0])
    bar = Progress(t0, t_end, progress)
    status, message = 0, ""
    handover = False
    while solver.status == "running":
        try:
            solver.step()
        except _Stop:
            t_bad, st = fail["first"]
            if st in (1, 3):  # a trial point near or past a dead centre of the drivers
                handover = True
                break
            status, message = st, _stop_message(mech, t_bad, xs[-1], st)
            break
        if solver.status == "failed":
            status, message = 4, f"the integrator failed at t = {solver.t:.9g} s ({solver.message})"
            break
        y = solver.y
        x, acc, st = forward(solver.t, y[:s], y[s:2 * s], xs[-1][s:])
        if st == 0:
            dets, sing = mod.pose_check(x, p)[:2]
            if np.any(np.sign(dets) != signs0):
                st = 5
            elif np.size(sing) and np.sqrt(np.min(sing)) < APPROACH_TOL:
                st = 1  # closing in on a dead centre: the steps would shrink without end
        if st in (1, 3, 5):
            handover = True  # the driver chart is failing here: go on in the charts of partitioning
            break
        if st != 0:
            status, message = st, _stop_message(mech, solver.t, xs[-1], st)
            break
        state["x"] = x
        ts.append(solver.t)
        xs.append(x)
        vs.append(y[s:2 * s].copy())
        ws.append(y[2 * s])
        bar.update(solver.t)
    run = None
    if handover:
        from .switching import integrate_in_charts

        aug = mech.augmented
        x_last = xs[-1]
        xd_last = aug.rates(x_last, aug.driver_chart(x_last, p), vs[-1], p)
        # The last step, at most what is left of the run (a hand-over just before t_end).
        h_last = min(ts[-1] - ts[-2], t_end - ts[-1]) if len(ts) > 1 and ts[-1] < t_end else None
        run = integrate_in_charts(mech, solver_cls, ts[-1], t_end, x_last, xd_last, p, rtol, work0=ws[-1],
                                  max_step=max_step, progress=bar, aug=aug, first_step=h_last)
        status, message = run.status, run.message
    bar.close()
    cpu = time.process_time() - c0
    traj = _finish(mech, mod, method, backend, np.array(ts), np.array(xs), np.array(vs), p, 0, "", cpu,
                   len(ts) - 1, work=np.array(ws))
    if run is not None:
        traj = _join_chart_run(mech, traj, run)
    traj.status, traj.message = int(status), message
    return traj


def _join_chart_run(mech, traj, run):
    """The trajectory of the generated code (driver chart) followed by the steps taken in
    the charts of coordinate partitioning (their first entry repeats the last step)."""
    chain = mech.chain
    p = traj.params
    npar = len(mech.model.parameters)
    grads = mech.angle_gradients(p)
    x, xd, xdd = (np.array(v[1:]).reshape(-1, len(chain.coords)) for v in (run.x, run.xd, run.xdd))
    driver_label = mech.augmented.driver_chart(np.array(run.x[0]), p).label(chain.coord_names)
    labels = ["drivers"] + sorted(set(run.chart[1:]) - {driver_label})
    index = {lab: i for i, lab in enumerate(labels)}
    index[driver_label] = 0
    resid = np.array([np.max(np.abs(chain.residual(xi, p[:npar]))) if chain.n_rows else 0.0 for xi in x])
    cat = np.concatenate
    return Trajectory(
        name=traj.name, method=traj.method, backend=traj.backend, t=cat([traj.t, run.t[1:]]),
        coord_names=traj.coord_names, body_names=traj.body_names, driver_names=traj.driver_names,
        coords=cat([traj.coords, x]), rates=cat([traj.rates, xd]), accs=cat([traj.accs, xdd]),
        omega=cat([traj.omega, xd @ grads.T]), eps=cat([traj.eps, xdd @ grads.T]),
        T=cat([traj.T, run.T[1:]]), V=cat([traj.V, run.V[1:]]), work=cat([traj.work, run.work[1:]]),
        residual=cat([traj.residual, resid]),
        chart=cat([np.zeros(len(traj.t), dtype=int), [index[c] for c in run.chart[1:]]]).astype(int),
        chart_labels=tuple(labels), switches=tuple(run.switches), cpu_seconds=traj.cpu_seconds,
        n_steps=traj.n_steps + run.n_steps, params=traj.params,
    )
