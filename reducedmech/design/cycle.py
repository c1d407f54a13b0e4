"""Cycle analysis: a driver swept over a turn (or its feasible range) and every partial
reduced mechanism evaluated at the poses: ``J*_q``, the mixed ``J*_{q,r}``, the coupling
ratio, the reduced moments, the singularity indicators and the torque for a constant
speed; a flywheel estimate for a full turn."""

import math
from dataclasses import dataclass, field

import numpy as np

from .. import io
from ..points import PointPaths, point_names
from ..progress import stage
from .common import DesignError, is_angle, numpy_module, pose_check, reduced, time_kw
from .flywheel import Flywheel, flywheel
from .sweep import Sweep, sweep
from .transmission import mechanical_advantage, transmission_angles

__all__ = ["CycleResult", "cycle"]


@dataclass
class CycleResult:
    """Cycle analysis of one driver (SI units, rad; ``mu_q`` from the parameter vector).

    Arrays over the N poses of the :class:`~reducedmech.design.sweep.Sweep` ``sweep``
    (``values`` the swept driver): ``Jstar`` (N, s) every partial's ``J*_q``; ``Jmix``
    (N, s, s) the mixed ``J*_{q,r}`` (``J*_q`` on the diagonal); ``coupling`` (N, s, s);
    ``Mext``, ``Min`` (N, s); ``tau`` (N, s) the driving moments for the constant speed
    ``omega`` of the swept driver (the others held at rest, their holding moments
    included); ``dets`` and ``indicator`` (N, blocks) the loop-closure Jacobian's block
    determinants and singularity indicators ``|det| / prod |column|`` (0 at a dead
    centre); ``cond`` (N,) the condition number of the column-equilibrated ``Phi_d``
    (:meth:`Mechanism.condition`).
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
    #: ``{joint: (N,)}`` transmission angles [rad] (:mod:`~reducedmech.design.transmission`).
    transmission: dict = field(default_factory=dict)
    #: ``(N, n_dep)`` mechanical advantage ``1 / |K[j, q]|`` of every dependent coordinate.
    advantage: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: Every named body point's path over the cycle, its velocity and acceleration at the
    #: constant speed (a :class:`reducedmech.points.PointPaths`; the generated ``points``).
    points: object = None

    @property
    def values(self):
        return self.sweep.values

    @property
    def dead_centres(self):
        return self.sweep.dead_centres

    def columns(self):
        """The CSV columns: the swept driver, the other coordinates, then every quantity."""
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
        for j, mu in self.transmission.items():
            cols[f"transmission_{j}"] = mu
        for k, n in enumerate(self.coord_names[len(self.driver_names):]):
            if self.advantage.size:
                cols[f"advantage_{n}"] = self.advantage[:, k]
        if self.points is not None:
            cols.update(self.points.columns())
        return cols

    def to_csv(self, path):
        io.write_csv(path, self.columns())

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
        out["transmission"] = {}
        for j, mu in self.transmission.items():
            quality = np.minimum(mu, np.pi - mu)
            k = int(np.argmin(quality))
            out["transmission"][j] = {"min": float(quality[k]), "at": float(sw.values[k]),
                                      "range": [float(mu.min()), float(mu.max())]}
        out["advantage"] = {}
        for k, n in enumerate(self.coord_names[len(self.driver_names):]):
            if self.advantage.size:
                a = self.advantage[:, k]
                lo, hi = int(np.argmin(a)), int(np.argmax(a))
                out["advantage"][n] = {"min": float(a[lo]), "min_at": float(sw.values[lo]),
                                       "max": float(a[hi]), "max_at": float(sw.values[hi])}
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
                             f" ({conv(d.value):.12g} {u}); |det| indicator {d.indicator:.1e}, "
                             f"residual {d.residual:.1e}")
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
        for j, v in sm["transmission"].items():
            lo, hi = (math.degrees(a) for a in v["range"])
            worst = f"{math.degrees(v['min']):.4g} deg (or its supplement) at {self.driver} = {wrap(v['at']):.6g} {u}"
            lines.append(f"  transmission angle at joint {j}: {lo:.4g} to {hi:.4g} deg; farthest from 90 deg: {worst}")
        for k, v in (sm.get("max_coupling") or {}).items():
            lines.append(f"  largest coupling ratio {k}: {v:.3g}")
        if self.flywheel:
            f = self.flywheel
            lines.append(f"  flywheel for delta = {f.delta:g} at {f.omega:g} rad/s: dE_max = {f.dE:.6g} J, "
                         f"J_required = {f.J_required:.6g} kg m^2, mean J* = {f.J_mean:.6g}, "
                         f"J_fly = {f.J_fly:.6g} kg m^2")
        return "\n".join(lines)


def cycle(mech, driver=None, points=360, *, rate=None, delta=None, params=None, instant=None, hold=None,
          progress=False):
    """Cycle analysis: sweep ``driver`` (see :func:`~reducedmech.design.sweep.sweep`) and
    evaluate every partial reduced mechanism at the poses, the singularity indicators and
    the torque needed for the constant speed ``rate`` (default the instant's rate; the
    other drivers at rest).

    With ``delta`` and a full turn, also the :class:`~reducedmech.design.flywheel.Flywheel`
    estimate. ``progress``: a bar over the poses (placed, then evaluated) on a terminal
    when it takes long.
    """
    mod = numpy_module(mech)  # first: a long code generation draws its own bar before the poses'
    with stage("cycle", 2 * points, progress) as bar:
        return _cycle(mech, mod, driver, points, rate, delta, params, instant, hold, bar)


def _cycle(mech, mod, driver, points, rate, delta, params, instant, hold, bar):
    from ..mechanism import State

    model = mech.model
    sw = sweep(mech, driver, points, params=params, instant=instant, hold=hold, progress=bar.update)
    i = sw.index
    inst = instant or model.instant
    omega = float(inst.rates[sw.driver]) if rate is None else float(rate)
    p = np.array(sw.params)
    s = len(model.drivers)
    N = len(sw.values)
    qd = np.zeros((N, s))
    qd[:, i] = omega
    X = sw.coords
    out = reduced(mod, X, qd, p, **time_kw(mod, 0.0))
    status = np.atleast_1d(out["status"])
    if np.any(status != 0):
        k = int(np.argmax(status != 0))
        raise DesignError(f"singular pose in the sweep at {sw.driver} = {sw.values[k]:.9g}", source=model.source,
                          where="--driver")
    tau, _ = mod.inverse_dynamics(X, qd, np.zeros((N, s)), p, **time_kw(mod, 0.0))
    dets, sing = pose_check(mod, X, p)
    dets = np.asarray(dets, float).reshape(N, -1)
    ind = np.sqrt(np.abs(np.asarray(sing, float).reshape(N, -1)))
    cond = np.empty(N)
    for k in range(N):
        cond[k] = mech.condition(State(tuple(X[k]), tuple(qd[k]), tuple(p)))
        bar.update(N + k + 1)
    res = CycleResult(model.name, sw.driver, tuple(d.name for d in model.drivers), tuple(mech.chain.coord_names), sw,
                      omega, np.asarray(out["Jstar"]).reshape(N, s), np.asarray(out["Jmix"]).reshape(N, s, s),
                      np.asarray(out["coupling"]).reshape(N, s, s), np.asarray(out["Mext"]).reshape(N, s),
                      np.asarray(out["Min"]).reshape(N, s), np.asarray(tau).reshape(N, s), dets, ind, cond,
                      unit="rad" if is_angle(mech, i) else "m")
    res.transmission = transmission_angles(mech, X, p)
    pos, vel, acc, _ = mod.points(X, qd, np.zeros((N, s)), p) if N else (None,) * 4
    if N:
        res.points = PointPaths(tuple(point_names(model)), *(np.asarray(a).reshape(N, -1, 2) for a in (pos, vel, acc)))
    if len(mech.chain.dependent):
        K, _ = mod.influence(X, p)
        res.advantage = mechanical_advantage(np.asarray(K).reshape(N, -1, s), i)
    if delta is not None:
        if not sw.full_turn:
            raise DesignError(f"{sw.driver} does not turn fully (feasible range [{sw.lower:.6g}, {sw.upper:.6g}]): "
                              "a flywheel needs a full-turn cycle", source=model.source, where="--delta")
        res.flywheel = flywheel(sw.values, res.tau[:, i], res.Jstar[:, i], omega, delta)
    return res
