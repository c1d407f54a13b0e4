"""The law of motion through the dead centres of the driver chart: adaptive integration
in the active chart of coordinate partitioning (docs/method.md section 13).

The state integrated is the active chart's independent coordinates and their rates
(and the work of the non-conservative loads). Each evaluation closes the loops for the
chart's dependent coordinates (Newton, warm-started from the last pose), completes the
rates from the chart's dependent block and takes the accelerations of the augmented
system, which do not depend on the chart. After every accepted step the dependent
block's condition is checked; past :data:`CHART_SWITCH_COND` the integration restarts
from the same full state in the chart a pivoted factorisation picks. Nothing is lost at
a switch: positions and rates are those of the full state, so the map between charts is
the identity on it and the energy balance carries over.
"""

from dataclasses import dataclass, field

import numpy as np

from .partition import AugmentedSystem
from .position import PositionSolver
from .tolerances import CHART_SWITCH_COND, MAX_ANGLE_JUMP, RETURN_COND

__all__ = ["CHART_SWITCH_COND", "ChartRun", "integrate_in_charts"]


MAX_RETRIES = 20
"""Restarts from the last accepted step, with a step four times shorter each, when a trial
point of the integrator cannot be assembled in the active chart."""


@dataclass
class ChartRun:
    """The accepted steps of an integration in charts: full coordinates, rates and
    accelerations, the energy terms, the active chart at each step and the switches."""

    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    xd: list = field(default_factory=list)
    xdd: list = field(default_factory=list)
    T: list = field(default_factory=list)
    V: list = field(default_factory=list)
    work: list = field(default_factory=list)
    chart: list = field(default_factory=list)
    switches: list = field(default_factory=list)  # (t, chart label before, chart label after)
    status: int = 0
    message: str = ""
    n_steps: int = 0


class _Fail(Exception):
    def __init__(self, status, why):
        self.status, self.why = status, why


class _ChartClosure:
    """The loop closure with the chart's independent coordinates first: the one position
    solver (:class:`~reducedmech.position.PositionSolver`, its one acceptance test) then
    solves for the chart's dependent coordinates as it does for the driver chart's."""

    def __init__(self, chain, chart):
        self.chain = chain
        self.order = np.array(list(chart.independent) + list(chart.dependent), dtype=int)
        self.inverse = np.argsort(self.order)

    def residual(self, xp, p):
        return self.chain.residual(np.asarray(xp, float)[self.inverse], p)

    def jacobian(self, xp, p):
        return self.chain.jacobian(np.asarray(xp, float)[self.inverse], p)[:, self.order]


def _close_loops(aug, chart, x, params, scale, angle):
    """Newton on ``Phi = 0`` for the chart's dependent coordinates, from ``x``."""
    x = np.array(x, dtype=float)
    if not chart.dependent:
        return x
    closure = _ChartClosure(aug.chain, chart)
    solver = PositionSolver(closure, params[:aug.npar], len(chart.independent), angle[closure.order], scale)
    res = solver.newton(x[list(chart.independent)], x[list(chart.dependent)])
    if not res.converged:
        raise _Fail(3, "the loops cannot close in the active chart")
    return res.x[closure.inverse]


def _next_chart(aug, x, chart, params):
    """The chart to switch to after a step, or None: the driver chart as soon as it is
    well conditioned again (:data:`RETURN_COND`), else the pivoted choice once the active
    chart's condition passes :data:`CHART_SWITCH_COND`."""
    drivers = aug.driver_chart(x, params)
    if chart.independent != drivers.independent and drivers.cond < RETURN_COND:
        return drivers
    if aug.chart_cond(x, chart, params) > CHART_SWITCH_COND:
        return aug.choose_chart(x, params)
    return None


def _shorter_step(run, t, h0, t_end, retries):
    """The first step of a retry: the last accepted step (before any, ``h0``) shortened
    by 4 per retry."""
    h_last = run.t[-1] - run.t[-2] if len(run.t) > 1 else h0
    return min(max(h_last / 4 ** retries, 1e-15 * max(1.0, abs(t))), t_end - t)


def _rechoose(aug, x, params, chart, t, run, names):
    """The best-conditioned chart at ``x`` (recorded as a switch when it differs)."""
    new = aug.choose_chart(x, params)
    if new.independent != chart.independent:
        run.switches.append((t, chart.label(names), new.label(names)))
    return new


def integrate_in_charts(mech, solver_cls, t0, t_end, x0, xd0, params, rtol, *, work0=0.0, max_step=np.inf,
                        progress=None, aug=None, first_step=None):
    """Integrate from the full state ``(x0, xd0)`` at ``t0`` to ``t_end`` with scipy's
    ``solver_cls`` (DOP853, Radau, RK45), switching charts as their conditioning asks.
    ``first_step`` (default: the integrator's own choice) is also the step a retry
    shortens before any step is accepted here.

    Returns a :class:`ChartRun` (its first entry is the starting state)."""
    aug = aug or AugmentedSystem(mech)
    chain = mech.chain
    names = chain.coord_names
    params = tuple(float(v) for v in params)
    scale = chain.length_scale(params[:aug.npar])
    angle = np.array(chain.coord_is_angle, dtype=bool)
    run = ChartRun()
    x, xd = np.array(x0, float), np.array(xd0, float)
    chart = aug.driver_chart(x, params)
    if chart.cond > RETURN_COND:
        chart = aug.choose_chart(x, params)

    def record(t, x, xd, xdd, dyn, w, chart):
        M, _, V, _ = dyn
        T = 0.5 * float(xd @ M @ xd)
        run.t.append(t)
        run.x.append(x.copy())
        run.xd.append(xd.copy())
        run.xdd.append(xdd.copy())
        run.T.append(T)
        run.V.append(V)
        run.work.append(w)
        run.chart.append(chart.label(names))

    dyn0 = aug.dynamics(x, xd, params, t0)
    xdd0, _, _ = aug.accelerations(x, xd, params, t0, dynamics=dyn0)
    record(t0, x, xd, xdd0, dyn0, work0, chart)
    t, w = t0, work0
    h0 = first_step if first_step is not None else (t_end - t0) * 1e-6
    retries = 0
    while t < t_end:
        state = {"x": x.copy()}
        ind = list(chart.independent)
        k = len(ind)

        def full(tt, y, chart=chart, ind=ind, k=k, state=state):
            xg = state["x"].copy()
            xg[ind] = y[:k]
            xf = _close_loops(aug, chart, xg, params, scale, angle)
            xdf = aug.rates(xf, chart, y[k:2 * k], params)
            dyn = aug.dynamics(xf, xdf, params, tt)  # once: the accelerations and the power both read it
            xddf, _, _ = aug.accelerations(xf, xdf, params, tt, dynamics=dyn)
            if not np.all(np.isfinite(xddf)):
                raise _Fail(1, "the augmented system is singular: the mechanism is at a true singularity")
            return xf, xdf, xddf, dyn

        def rhs(tt, y, full=full, ind=ind, k=k):
            _, xdf, xddf, dyn = full(tt, y)
            return np.concatenate([xdf[ind], xddf[ind], [dyn[3]]])

        y0 = np.concatenate([x[ind], xd[ind], [w]])
        yscale = np.concatenate([np.maximum(np.abs(x[ind]), 1.0), np.maximum(np.abs(xd[ind]), 1.0), [1.0]])
        try:
            solver = solver_cls(rhs, t, y0, t_end, rtol=rtol, atol=rtol * yscale, max_step=max_step,
                                first_step=first_step)
        except _Fail as exc:
            # The initial-step heuristic tries a point ahead: past the chart's reach, retry
            # from here with a step four times shorter, as for a failed step.
            if exc.status == 3 and retries < MAX_RETRIES:
                retries += 1
                first_step = _shorter_step(run, t, h0, t_end, retries)
                chart = _rechoose(aug, x, params, chart, t, run, names)
                continue
            run.status, run.message = exc.status, f"{exc.why} at t = {t:.9g} s"
            break
        switched = False
        while solver.status == "running":
            x_prev, xd_prev, t_prev = x, xd, t
            try:
                solver.step()
                if solver.status == "failed":
                    raise _Fail(4, f"the integrator failed ({solver.message})")
                x, xd, xdd, dyn = full(solver.t, solver.y)
            except _Fail as exc:
                if exc.status == 3 and retries < MAX_RETRIES:
                    retries += 1  # a trial point past the chart's reach: again, shorter, from the last step
                    first_step = _shorter_step(run, t, h0, t_end, retries)
                    x, xd = x_prev, xd_prev
                    chart, switched = _rechoose(aug, x, params, chart, t, run, names), True
                    break
                run.status, run.message = exc.status, f"{exc.why} at t = {solver.t:.9g} s"
                break
            first_step, retries = None, 0
            h = solver.t - t_prev
            jump = np.abs(x - (x_prev + xd_prev * h))
            if np.any(jump[angle] > MAX_ANGLE_JUMP):
                run.status, run.message = 5, f"the pose jumped to another assembly at t = {solver.t:.9g} s"
                break
            t, w = solver.t, float(solver.y[-1])
            state["x"] = x.copy()
            run.n_steps += 1
            record(t, x, xd, xdd, dyn, w, chart)
            if progress is not None:
                progress.update(t)
            new = _next_chart(aug, x, chart, params)
            if new is not None and t < t_end:
                if new.independent != chart.independent:
                    run.switches.append((t, chart.label(names), new.label(names)))
                    chart = new
                    switched = True
                    # Go on with the step the integrator had reached: its initial-step
                    # heuristic knows nothing of the chart's reach.
                    first_step = min(max(h, 1e-15 * max(1.0, abs(t))), t_end - t)
                    break
        if run.status or not switched:
            break
    return run

