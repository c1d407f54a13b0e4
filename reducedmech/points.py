"""Paths of the named body points along a run: world position, velocity and
acceleration from all coordinates and their rates and accelerations.

With ``r(x)`` a point's world position (the loop-closure kinematics of
:class:`reducedmech.kinematics.Chain`), ``v = r_x xd`` and ``a = r_x xdd + (r_x xd)_x xd``.
Over all coordinates these hold at every pose the physics allows, dead centres of the
driver coordinates included (the generated ``points`` kernel takes the drivers' rates
and accelerations, through the influence coefficients, as a user has them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PointPaths", "point_names", "paths", "evaluator"]


def point_names(model) -> list[str]:
    """Every named body point, ``"body.point"``, in the spec's order of bodies and points."""
    return [f"{b}.{p}" for b, body in model.bodies.items() for p in body.points]


@dataclass
class PointPaths:
    """``pos``, ``vel``, ``acc``: (N, points, 2) [m, m/s, m/s^2] of the points ``names``."""

    names: tuple
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray

    def columns(self, rates=True) -> dict:
        """``<body>.<point>_x``, ``_y``, and with ``rates`` ``_vx``, ``_vy``, ``_ax``, ``_ay``,
        per point."""
        cols = {}
        for i, n in enumerate(self.names):
            for what, arr in (("", self.pos), ("v", self.vel), ("a", self.acc))[:3 if rates else 1]:
                cols[f"{n}_{what}x"] = arr[:, i, 0]
                cols[f"{n}_{what}y"] = arr[:, i, 1]
        return cols

    def of(self, name: str) -> np.ndarray:
        """The positions (N, 2) of one point."""
        return self.pos[:, self.names.index(name)]


def evaluator(mech):
    """``f(x, xd, xdd, params) -> (pos, vel, acc)`` over a batch (rows of all coordinates),
    lambdified once per mechanism (and kept in the cache: :mod:`reducedmech.compiled`)."""
    import sympy as sp

    from .compiled import lambdified

    if "_point_paths_fn" in mech.__dict__:
        return mech.__dict__["_point_paths_fn"]
    model = mech.model

    def build():
        chain = mech.chain
        x = list(chain.coords)
        xd = sp.symbols(f"_xd0:{len(x)}", real=True)
        xdd = sp.symbols(f"_xdd0:{len(x)}", real=True)
        exprs = []
        for b, body in model.bodies.items():
            for local in body.points.values():
                r = chain.world_local(b, local)
                J = r.jacobian(x)
                v = J * sp.Matrix(xd)
                a = J * sp.Matrix(xdd) + v.jacobian(x) * sp.Matrix(xd)
                exprs += [r[0], r[1], v[0], v[1], a[0], a[1]]
        return (x, xd, xdd, model.parameters), exprs or [0]

    fn = lambdified(model, "points.paths", build, modules="numpy", cse=True)
    npar = len(model.parameters)

    def evaluate(X, XD, XDD, params):
        X, XD, XDD = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, XD, XDD))
        n = X.shape[0]
        vals = fn(X.T, XD.T, XDD.T, list(params[:npar]))
        k = len(vals) // 6
        arr = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in vals], axis=-1) if k else \
            np.zeros((n, 0))
        arr = arr.reshape(n, k, 3, 2)
        return arr[:, :, 0], arr[:, :, 1], arr[:, :, 2]

    mech.__dict__["_point_paths_fn"] = evaluate
    return evaluate


def paths(mech, traj) -> PointPaths:
    """The named points' paths along a :class:`reducedmech.simulate.Trajectory`: the
    generated ``points`` kernel where the run was in the driver chart (``chart`` 0), the
    route over all coordinates (:func:`evaluator`, built only when needed) elsewhere: near
    a dead centre of the drivers the kernel's second partials ``H`` lose up to
    ``cond(Phi_d)^2`` units of rounding in the accelerations."""
    from .codegen.inmemory import numpy_module

    n, s = len(traj.t), len(traj.driver_names)
    names = tuple(point_names(mech.model))
    pos, vel, acc = (np.full((n, len(names), 2), np.nan) for _ in range(3))
    chart = np.asarray(traj.chart) if len(traj.chart) == n else np.zeros(n, dtype=int)
    regular = (chart == 0) & np.all(np.isfinite(traj.rates[:, :s]), axis=1) & np.all(np.isfinite(traj.accs[:, :s]),
                                                                                       axis=1)
    if regular.any():
        out = numpy_module(mech).points(traj.coords[regular], traj.rates[regular, :s], traj.accs[regular, :s],
                                        np.array(traj.params))
        ok = np.asarray(out[3]).reshape(-1) == 0
        rows = np.nonzero(regular)[0]
        for arr, got in zip((pos, vel, acc), out[:3]):
            arr[rows[ok]] = np.asarray(got).reshape(len(rows), len(names), 2)[ok]
        regular[rows[~ok]] = False
    rest = ~regular
    if rest.any():
        p_, v_, a_ = evaluator(mech)(traj.coords[rest], traj.rates[rest], traj.accs[rest], traj.params)
        pos[rest], vel[rest], acc[rest] = p_, v_, a_
    return PointPaths(names, pos, vel, acc)
