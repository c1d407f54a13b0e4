"""A driver swept over a full turn or its feasible range, the others held: the poses on
one assembly branch, and the dead centres (limit positions) at the ends of the range."""

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SpecError
from ..model import Instant
from ..tolerances import FOLD_AHEAD_TOL
from .common import DesignError, driver_index, solver

__all__ = ["DeadCentre", "Sweep", "sweep"]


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
    """The dead centre beyond the last pose ``x_good`` the continuation reached."""
    z, ok = tr.fold(x_good, i)
    value = float(z[i])
    ahead = (value - x_good[i]) * direction
    side = "upper" if direction > 0 else "lower"
    if ok and ahead > -FOLD_AHEAD_TOL * max(1.0, abs(value)):
        return DeadCentre(driver, value, tuple(float(v) for v in z), side, "limit",
                          abs(tr.indicator(z)), float(np.max(np.abs(tr.residual(z)), initial=0.0)), True)
    return DeadCentre(driver, float(x_good[i]), tuple(float(v) for v in x_good), side, "branch",
                      abs(tr.indicator(x_good)), float(np.max(np.abs(tr.residual(x_good)), initial=0.0)), False)


def sweep(mech, driver=None, points=360, *, params=None, instant=None, hold=None, search=10.0, progress=None):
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
    progress : callable, optional
        Given the number of poses placed so far (up to ``points``; a bar's update).

    Returns
    -------
    Sweep
    """
    model = mech.model
    i = driver_index(mech, driver)
    name = model.drivers[i].name
    if points < 4:
        raise SpecError(f"{points} points are too few for a sweep", source=model.source, where="--points",
                        hint="give at least 4 (e.g. 360)")
    inst = instant or model.instant
    if hold:
        inst = Instant({**inst.drivers, **hold}, inst.guess, inst.rates)
    st0 = mech.assemble(inst, params)
    pvec = st0.params
    tr = solver(mech, pvec)
    x0 = np.array(st0.coords)
    q0 = float(x0[i])
    angle = bool(tr.angles[i])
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
            if progress is not None:
                progress(min(k, points))
        if full:
            diff = xs[-1] - x0
            diff[tr.angles] = [math.remainder(v, 2 * math.pi) for v in diff[tr.angles]]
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
    placed = 0
    for order in (up, down):
        cur = x0
        for k in order:
            cur, ok = tr.advance(cur, target(cur, values[k]))
            if not ok:
                raise DesignError(f"the sweep of {name} lost the assembly at {values[k]:.9g} inside its feasible range",
                                  source=model.source, where="--driver")
            coords[k] = cur
            placed += 1
            if progress is not None:
                progress(placed)
    dcs = [ends[s_] for s_ in ("lower", "upper") if bounded[s_]]
    return Sweep(name, i, values, coords, False, lo, hi, dcs, 0.0, pvec, bounded)
