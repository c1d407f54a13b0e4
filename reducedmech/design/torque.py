"""Inverse dynamics along a prescribed motion: the driving moment (force, for a slider)
every driver needs, ``tau = M qdd - Q - Q_in`` (the generated NumPy module's
``inverse_dynamics``), and the joint reactions under that motion from the classical
Newton-Euler method with ``tau`` applied as extra loads (:func:`driven_mechanism`)."""

import weakref
from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp

from .. import io
from ..model import GROUND, Moment
from ..reactions import reaction_columns
from .common import DesignError, numpy_module, solver, time_kw
from .motion import parse_motion, time_grid

__all__ = ["driven_mechanism", "TorqueResult", "torque"]

_DRIVEN = weakref.WeakKeyDictionary()


def driven_mechanism(mech):
    """The mechanism with every driver's driving moment (force) as extra loads.

    Adds, per driver ``q``, a parameter ``drive_<q>`` (default 0; a free name is picked if
    the spec or the derivation already uses it) and a load that is exactly the generalized force ``tau_q``
    conjugate to the driver coordinate: for an angle driver a moment on the driver body
    reacting on the ground; for a displacement driver the joint's driving loads
    (:meth:`reducedmech.joints.JointKind.driving_loads`: for a prismatic pair a force
    ``tau_q`` along the axis on the slider at its point, reacting on the guide at the
    guide's point). Returns ``(mechanism, {q: parameter
    name})``; the new parameters come after the spec's, before the scales ``mu_q``.
    """
    from ..mechanism import Mechanism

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
            loads += next(j for j in model.joints if j.name == d.name).driving_loads(sym)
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
    ``power`` = ``tau * omega`` [W]. ``reactions[joint]`` (N, k): the reaction of the
    joint's second body on its first under that motion, its components named by
    ``reaction_names[joint]`` (``Fx, Fy`` of a revolute pair, ``Fx, Fy, Mz`` of a prismatic
    pair, ``Fx, Fy, Fn`` of a gear pair), from the classical method with ``tau`` applied
    (NaN where it is singular).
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
    reaction_names: dict = field(default_factory=dict)

    @property
    def power(self):
        return self.tau * self.omega

    def columns(self):
        """The CSV columns: ``t``, per driver its value, rate, acceleration, tau and power,
        per joint its reaction's components and magnitude."""
        cols = {"t": self.t}
        for i in range(len(self.driver_names)):
            cols[self.coord_symbols[i]] = self.phi[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"omega_{q}"] = self.omega[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"eps_{q}"] = self.eps[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"tau_{q}"] = self.tau[:, i]
        for i, q in enumerate(self.driver_names):
            cols[f"power_{q}"] = self.power[:, i]
        cols.update(reaction_columns(self.reactions, self.reaction_names))
        return cols

    def to_csv(self, path):
        io.write_csv(path, self.columns())

    def summary(self):
        out = {"spec": self.name, "points": int(len(self.t)), "t": [float(self.t[0]), float(self.t[-1])],
               "motion": dict(self.describe), "check": dict(self.check), "drivers": {}}
        for i, q in enumerate(self.driver_names):
            tau = self.tau[:, i]
            out["drivers"][q] = {"tau_min": float(np.min(tau)), "tau_max": float(np.max(tau)),
                                 "tau_rms": float(np.sqrt(np.mean(tau ** 2))),
                                 "power_max": float(np.max(np.abs(self.power[:, i]))),
                                 "work": float(np.sum(0.5 * (self.power[1:, i] + self.power[:-1, i])
                                                      * np.diff(self.t)))}
        out["reactions_max"] = {j: float(np.nanmax(np.hypot(r[:, 0], r[:, 1]))) if np.any(np.isfinite(r)) else None
                                for j, r in self.reactions.items()}
        return out


def torque(mech, motions=None, *, t_end=None, dt=None, t0=0.0, table=None, params=None, instant=None,
           reactions=True):
    """Inverse dynamics along a prescribed motion of the drivers.

    Parameters
    ----------
    mech : Mechanism
    motions : dict or sequence of str, optional
        ``phi_q(t)`` per driver, see :func:`~reducedmech.design.motion.parse_motion`
        (default: constant rates).
    t_end, dt, t0 : float
        Time grid [s] (default step: 200 intervals; with a table and no ``dt``, the
        table's own times).
    table : path, optional
        A CSV motion table (see :func:`~reducedmech.design.motion.parse_motion`).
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
    t = time_grid(t0, t_end, dt, motion.t_range, motion.nodes)
    phi, omega, eps = motion(t)
    for arr, what in ((phi, "phi"), (omega, "its rate"), (eps, "its acceleration")):
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise DesignError(f"the prescribed motion's {what} is not finite at t = {t[k]:.9g} s",
                              source=model.source, where="--motion")
    st0 = mech.assemble(inst, params)
    pvec = np.array(st0.params)
    tr = solver(mech, pvec)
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
    mod = numpy_module(mech)
    tau, status = mod.inverse_dynamics(X, omega, eps, pvec, **time_kw(mod, t))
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
    amod = numpy_module(aug)
    acc, _, st = amod.accelerations(X, omega, P, **time_kw(amod, t))
    # The scale of the accelerations: the prescribed ones, or those the spec's loads alone
    # would give at these states (for a motion at constant speed).
    free, _, _ = mod.accelerations(X, omega, pvec, **time_kw(mod, t))
    scale = np.maximum(np.maximum(np.max(np.abs(eps), axis=0), np.nanmax(np.abs(free), axis=0)), 1e-300)
    check = {"reduced": float(np.max(np.abs(np.asarray(acc) - eps) / scale)),
             "acc_scale": [float(v) for v in scale]}
    joints = tuple(j.name for j in model.joints)
    reac = {j.name: np.full((len(t), len(j.reaction_names)), np.nan) for j in model.joints}
    if reactions:
        from ..errors import SingularPoseError

        classical = aug._classical
        worst = 0.0
        for k in range(len(t)):
            try:
                # strict=False: a prescribed motion at constant speed has zero accelerations,
                # for which no relative bound holds; the reactions are what is read here
                res = classical.solve(X[k], omega[k], tuple(P[k, :npar + s]), float(t[k]), strict=False)
            except SingularPoseError:
                continue
            for j, v in res.reactions.items():
                reac[j][k] = v
            worst = max(worst, max(abs(float(res.accelerations[q]) - eps[k, i]) / scale[i]
                                   for i, q in enumerate(motion.drivers)))
        check["classical"] = float(worst)
    return TorqueResult(model.name, motion.drivers, tuple(mech.chain.coord_names), joints, t, X, phi, omega, eps, tau,
                        reac, check, motion.describe, tuple(pvec), tuple(str(c) for c in mech.chain.coords),
                        {j.name: j.reaction_names for j in model.joints})
