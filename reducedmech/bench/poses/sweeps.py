"""From a pose to reducedmech's state, the 50-digit reference asked in a regular chart,
and the sweep towards a dead centre."""

import math
from dataclasses import dataclass
from pathlib import Path

import mpmath
import numpy as np
from mpmath import mp, mpf

from ...reference import absolute
from .deadcentres import pose_at_distance, rechart_spec


def state_of(mech, kin, z, rates):
    """The :class:`reducedmech.State` of an exact pose: every coordinate of reducedmech's
    chain (a body's angle, a prismatic pair's displacement) rounded once to a double."""
    from ...mechanism import State

    with mp.workdps(kin.dps):
        coords = tuple(float(kin.coordinate(z, n)[0]) for n in mech.chain.coord_names)
    return State(coords, tuple(float(r) for r in rates), mech.parameter_vector())


class ChartReference:
    """The 50-digit reference near (and at) a dead centre, asked in a chart that stays
    regular there: the spec rewritten (into ``folder``) with the dead centre's
    scanning coordinate in place of the moving driver. Its dynamics does not depend on
    the chart; only its position and velocity analysis do, and in the driver chart they
    would be as ill-conditioned as the dead centre makes them. The state is the same:
    the chart coordinate's value is the pose's, its rate the one that gives the moving
    driver its rate. The drivers' accelerations are read back from the reference's
    absolute accelerations (and checked: its drivers' values and rates are the inputs)."""

    def __init__(self, dc, folder, dps=50):
        from ...io import write_atomic

        self.dc, self.dps = dc, dps
        self.drivers = [d for d in dc.kin.drivers if d != dc.moving] + [dc.chart]
        self.path = Path(folder) / f"{dc.kin.spec.stem}_{dc.chart}_chart.toml"
        write_atomic(self.path, rechart_spec(dc.kin.spec, self.drivers))
        with mp.workdps(dc.kin.dps):
            self.params = dict(dc.kin.model.evaluator.params())

    def chart_rates(self, z, rates):
        """Rates of the regular chart for the drivers' ``rates`` at the pose ``z``."""
        dc, kin = self.dc, self.dc.kin
        with mp.workdps(kin.dps):
            held = {h: mpf(rates[h]) for h in dc.held}
            zh = kin.velocity(z, {**held, dc.chart: 0})
            zc = kin.velocity(z, {**{h: 0 for h in dc.held}, dc.chart: 1})
            grad = kin.coordinate(z, dc.moving)[1]
            along = mpmath.fsum(g * x for g, x in zip(grad, zc))
            rest = mpmath.fsum(g * x for g, x in zip(grad, zh))
            return {**held, dc.chart: (mpf(rates[dc.moving]) - rest) / along}

    def solve(self, z, chart_values, chart_rates):
        """The reference in the regular chart: its result dict, and the drivers'
        accelerations, values and rates computed from its absolute pose, velocity and
        acceleration."""
        kin = self.dc.kin
        res = absolute.solve(self.path, kin.pose(z), chart_values, chart_rates, params=self.params, dps=self.dps,
                             max_iter=60)
        with mp.workdps(self.dps + absolute.GUARD_DIGITS):
            zz = [v for b in kin.bodies for v in res["pose"][b]]
            zd = [v for b in kin.bodies for v in res["velocity"][b]]
            zdd = [v for b in kin.bodies for v in res["acceleration"][b]]
            out = {}
            for d in kin.drivers:
                value, grad = kin.coordinate(zz, d)
                out[d] = (value, mpmath.fsum(g * x for g, x in zip(grad, zd)),
                          mpmath.fsum(g * x for g, x in zip(grad, zdd)) + kin.coordinate_bias(zz, zd, d))
        return res, out

    def __call__(self, z, u, drivers, rates):
        """The answer at the pose ``z`` (``u`` its chart coordinate's distance from the
        dead centre on the approach branch) for the drivers' exact values and rates:
        ``(driver accelerations, body angular accelerations)`` (mpf dicts)."""
        dc = self.dc
        with mp.workdps(dc.kin.dps):
            values = {**{h: drivers[h] for h in dc.held}, dc.chart: dc.at + dc.approach * u}
        res, out = self.solve(z, values, self.chart_rates(z, rates))
        with mp.workdps(self.dps):
            for d in dc.kin.drivers:
                scale = max(1, abs(mpf(drivers[d])), abs(mpf(rates[d])))
                if abs(out[d][0] - drivers[d]) > 1e-30 * scale or abs(out[d][1] - mpf(rates[d])) > 1e-25 * scale:
                    raise ArithmeticError(f"{dc.name}: the reference's state is not the one asked for ({d})")
        return {d: out[d][2] for d in dc.kin.drivers}, dict(res["alpha"])


def reference_at_dead_centre(dc, rates, folder, dps=50):
    """The reference exactly at a dead centre, where the driver chart cannot state the
    velocities: in the regular chart of :class:`ChartReference`, ``rates`` being the held
    drivers' and the chart coordinate's (``dc.chart``). Its result dict (mpf)."""
    ref = ChartReference(dc, folder, dps)
    return ref.solve(dc.z, {**dc.held, dc.chart: dc.at}, {k: mpf(v) for k, v in rates.items()})[0]


@dataclass
class SweepPoint:
    """One pose of a sweep towards a dead centre, with the reference's answer.

    ``distance`` is the nominal distance of the moving driver from the dead centre,
    ``exact_distance`` that of the double it was rounded to; ``state`` the
    :class:`reducedmech.State` (every coordinate rounded once); ``want_acc`` the drivers'
    and ``want_eps`` the bodies' accelerations (spec order) by the 50-digit reference at
    exactly those doubles (drivers, rates, parameters); ``floor`` how much that answer
    moves (normwise, relative, the larger of drivers and bodies) when the moving driver
    moves by one unit in the last place towards the dead centre (``inf`` when the loops
    do not close there): the part of the answer the double inputs cannot pin down."""

    dead_centre: str
    distance: float
    exact_distance: float
    motion: str
    state: object
    drivers: dict
    rates: dict
    want_acc: np.ndarray
    want_eps: np.ndarray
    floor: float


def normwise(got_acc, got_eps, want_acc, want_eps):
    """The larger of the drivers' and the bodies' normwise relative errors."""
    out = 0.0
    for got, want in ((got_acc, want_acc), (got_eps, want_eps)):
        got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
        scale = float(np.linalg.norm(want))
        if not np.all(np.isfinite(got)):
            return math.inf
        err = float(np.linalg.norm(got - want))
        out = max(out, err / scale if scale > 0 else (0.0 if err == 0 else math.inf))
    return out


def sweep(mech, dc, distances, rates, folder, floors=True):
    """:class:`SweepPoint` s at ``distances`` from the dead centre ``dc`` of ``mech``'s spec,
    at rest and moving with ``rates`` (driver -> rate), on the branch it was approached
    from; the reference's chart spec is written into ``folder``."""
    bodies = list(mech.model.bodies)
    order = [d.name for d in mech.model.drivers]
    ref = ChartReference(dc, folder)

    def answer(z, u, drivers, rts):
        acc, alpha = ref(z, u, drivers, rts)
        with mp.workdps(dc.kin.dps):
            return np.array([float(acc[d]) for d in order]), np.array([float(alpha[b]) for b in bodies])

    out = []
    for delta in distances:
        z, drivers, u = pose_at_distance(dc, delta, dc.approach)
        with mp.workdps(dc.kin.dps):
            dist = float(abs(drivers[dc.moving] - dc.drivers[dc.moving]))
        bumped = None
        if floors:
            q = float(drivers[dc.moving])
            try:
                bumped = pose_at_distance(dc, None, dc.approach, target=math.nextafter(q, -dc.side * math.inf),
                                          start=(z, u))
            except ArithmeticError:
                bumped = None
        for motion in ("at_rest", "moving"):
            rts = {d: (float(rates[d]) if motion == "moving" else 0.0) for d in order}
            acc, eps = answer(z, u, drivers, rts)
            floor = math.nan
            if floors:
                floor = math.inf
                if bumped is not None:
                    floor = normwise(*answer(bumped[0], bumped[2], bumped[1], rts), acc, eps)
            st = state_of(mech, dc.kin, z, [rts[d] for d in order])
            out.append(SweepPoint(dc.name, float(delta), dist, motion, st, drivers, rts, acc, eps, floor))
    return out
