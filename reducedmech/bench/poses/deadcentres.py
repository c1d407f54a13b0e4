"""Dead centres of the driver chart: the finder, poses at a distance from one and the
physics' regularity there."""

import math
import tomllib
from dataclasses import dataclass, field

import mpmath
import numpy as np
from mpmath import mp, mpf

from .kinematics import Floats, Kinematics, root


@dataclass
class Regularity:
    """The physics at a pose: ``sigma_C`` the smallest singular value of the constraint
    Jacobian (angles scaled by the spec's length scale, rows of angles too), relative to
    its largest; ``lambda_M`` [kg] the smallest eigenvalue of the mass matrix on the
    Jacobian's null space (same scaling) and ``lambda_ratio`` relative to the largest.
    The physics is regular where both are clearly nonzero."""

    sigma_C: float
    lambda_M: float
    lambda_ratio: float  # lambda_M over the largest eigenvalue of the (scaled) mass matrix

    @property
    def regular(self):
        return self.sigma_C > 1e-12 and self.lambda_ratio > 1e-12


def physics_regularity(kin, z):
    """:class:`Regularity` of the pose ``z`` (mpmath)."""
    with mp.workdps(kin.dps):
        L = mpf(kin.length)
        scale = [mpf(1), mpf(1), 1 / L] * len(kin.bodies)  # d theta' = L d theta
        rows = kin.joint_rows(z)
        C = mpmath.matrix(len(rows), kin.n)
        for i, (_, row) in enumerate(rows):
            is_angle = all(row[j] == 0 for j in range(kin.n) if j % 3 != 2)
            for j in range(kin.n):
                C[i, j] = row[j] * scale[j] * (L if is_angle else 1)
        U, S, V = mp.svd_r(C, full_matrices=True)
        s = sorted(abs(S[k]) for k in range(len(S)))
        sigma = s[0] / s[-1]
        rank = len(rows)
        null = mpmath.matrix(kin.n, kin.n - rank)
        for j in range(kin.n - rank):
            for i in range(kin.n):
                null[i, j] = V[rank + j, i]
        M = kin.mass_matrix(z)
        Ms = mpmath.matrix(kin.n, kin.n)
        for i in range(kin.n):
            for j in range(kin.n):
                Ms[i, j] = M[i, j] * scale[i] * scale[j]
        lam = min(mp.eigsy(null.T * Ms * null, eigvals_only=True))
        top = max(mp.eigsy(Ms, eigvals_only=True))
        return Regularity(float(sigma), float(lam), float(lam / top) if top > 0 else 0.0)


@dataclass
class DeadCentre:
    """A dead centre of the driver chart, exact (mpf): ``z`` the absolute pose, ``drivers``
    the drivers' values, ``chart``/``at`` the coordinate that stays regular there and its
    value, ``moving`` the driver moved off it in a sweep, ``side`` (+1/-1) the direction
    of that driver towards feasible poses (a fold: beyond it the loops do not close),
    ``curvature`` ``d2(moving)/d(chart)2`` and ``held`` the drivers kept at their values.
    """

    name: str
    kin: Kinematics = field(repr=False)
    z: list = field(repr=False)
    drivers: dict
    held: dict
    moving: str
    chart: str
    at: object
    side: int
    curvature: object
    approach: int = -1
    regularity: Regularity | None = None

    def label(self):
        return f"{self.moving} = {float(self.drivers[self.moving]):.12g}"


def _scan(kin, z0, held, chart, c0, span, steps):
    """Follow the pose along ``chart`` from ``c0`` over ``span`` in floats: at each step the
    chart's value, the pose, the driver chart's determinant and the scanning chart's own
    (the scan stops where the latter changes sign or the loops stop closing)."""
    drivers = kin.drivers
    z = [float(v) for v in z0]
    out = []
    for k in range(steps + 1):
        c = c0 + span * k / steps
        try:
            z = kin.close(z, {**held, chart: c}, F=Floats)
        except (ArithmeticError, np.linalg.LinAlgError):
            break
        own = kin.chart_det(z, list(held) + [chart], F=Floats)
        out.append((c, list(z), kin.chart_det(z, drivers, F=Floats), own))
        if len(out) > 1 and own * out[0][3] <= 0:
            break  # the scanning chart itself fails here: stop
    return out


def chart_scan(spec, seed, held, chart, *, span=2 * math.pi, steps=180, params=None):
    """The driver chart along a scan of ``chart`` (as :func:`find_dead_centres`) in floats:
    ``(values, indicators)``, the scanned coordinate's values reached and the driver
    chart's determinant at each, rows and columns of the bordered Jacobian scaled to unit
    length (in ``[-1, 1]``; zero at a dead centre)."""
    kin = Kinematics(spec, params)
    z0 = [float(v) for b in kin.bodies for v in seed[b]]
    c0 = float(kin.coordinate(z0, chart, Floats)[0])
    path = _scan(kin, z0, {k: float(v) for k, v in held.items()}, chart, c0, span, steps)
    ind = []
    for _, z, _, _ in path:
        A = np.array(kin.jacobian(z, Floats) + [kin.coordinate(z, d, Floats)[1] for d in kin.drivers])
        A = A / np.linalg.norm(A, axis=1)[:, None]
        ind.append(float(np.linalg.det(A / np.linalg.norm(A, axis=0)[None, :])))
    return np.array([c for c, *_ in path]), np.array(ind)


def find_dead_centres(spec, seed, held, chart, *, span=2 * math.pi, steps=180, params=None, name=None):
    """The dead centres of the driver chart met while ``chart`` (a body angle or a prismatic
    displacement, regular over the scan) goes from its value at ``seed`` over ``span``,
    the drivers in ``held`` (name -> value, taken exactly) kept at their values. A spec
    of ``s`` drivers needs ``s - 1`` held ones. ``seed``: ``{body: (x, y, theta)}`` on the
    wanted assembly branch. Returns a list of :class:`DeadCentre`, exact to about
    ``DPS - 5`` digits, with their physics' :class:`Regularity`."""
    kin = Kinematics(spec, params)
    moving = [d for d in kin.drivers if d not in held]
    if len(moving) != 1:
        raise ValueError(f"hold all drivers but one (drivers {kin.drivers}, held {sorted(held)})")
    moving = moving[0]
    z0 = [v for b in kin.bodies for v in seed[b]]
    c0 = float(kin.coordinate([float(v) for v in z0], chart, Floats)[0])
    held_f = {k: float(v) for k, v in held.items()}
    path = _scan(kin, z0, held_f, chart, c0, span, steps)
    found = []
    for (ca, za, da, _), (cb, _zb, db, _) in zip(path, path[1:]):
        if da * db > 0:
            continue
        with mp.workdps(kin.dps):
            hold = {k: mpf(v) for k, v in held.items()}
            cache = {"z": kin.close(za, {**hold, chart: mpf(ca)})}

            def det_at(c, cache=cache, hold=hold):
                cache["z"] = kin.close(cache["z"], {**hold, chart: c})
                return kin.chart_det(cache["z"], kin.drivers)

            cstar = root(det_at, mpf(ca), mpf(cb))
            z = kin.close(cache["z"], {**hold, chart: cstar})
            qstar = kin.coordinate(z, moving)[0]
            h = abs(mpf(cb) - mpf(ca)) * mpf(10) ** -6
            dq = []
            for sgn in (1, -1):
                zz = kin.close(z, {**hold, chart: cstar + sgn * h})
                dq.append(kin.coordinate(zz, moving)[0] - qstar)
            if dq[0] * dq[1] <= 0:
                continue  # the driver passes through monotonically: not a fold, not swept here
            for body, i in kin.index.items():  # angles within half a turn of the seed's
                turns = mpmath.nint((z[i + 2] - mpf(seed[body][2])) / (2 * mp.pi))
                z[i + 2] -= 2 * mp.pi * turns
                if body == chart:
                    cstar -= 2 * mp.pi * turns
            found.append(DeadCentre(
                name=f"{name or kin.spec.stem}#{len(found) + 1}", kin=kin, z=z,
                drivers={d: kin.coordinate(z, d)[0] for d in kin.drivers}, held=dict(hold), moving=moving,
                chart=chart, at=cstar, side=1 if dq[0] > 0 else -1, curvature=(dq[0] + dq[1]) / h**2,
                approach=-1 if span > 0 else 1, regularity=physics_regularity(kin, z)))
    return found


def pose_at_distance(dc, delta, branch, *, target=None, start=None):
    """The exact pose whose moving driver is the double nearest ``q* + side * delta``
    (``q*`` its dead-centre value; at ``delta = 0`` the nearest double on the feasible
    side) or exactly ``target``, on the ``branch`` (+1/-1) side of the chart coordinate,
    the held drivers at their (double) values: Newton's method on the chart
    coordinate's distance ``u`` from the dead centre (regular in ``u`` off it), from
    ``start = (z, u)`` or from the fold's quadratic estimate. Returns ``(z, drivers, u)``:
    the pose, every driver's exact value (mpf; each a double) and ``u``."""
    kin = dc.kin
    with mp.workdps(kin.dps):
        qstar = dc.drivers[dc.moving]
        if target is None:
            target = float(qstar + dc.side * mpf(delta))
            if dc.side * (mpf(target) - qstar) <= 0:
                target = math.nextafter(target, dc.side * math.inf)
        target = mpf(target)
        if dc.side * (target - qstar) <= 0:
            raise ArithmeticError(f"{dc.name}: {dc.moving} = {float(target)!r} is beyond the dead centre")
        z, u = start if start is not None else (dc.z, mpmath.sqrt(2 * abs(target - qstar) / abs(dc.curvature)))
        hold0 = {h: 0 for h in dc.held}
        tol = mpf(10) ** (-(kin.dps - 4)) * max(1, abs(target))
        if start is None:  # follow the chart out towards the estimate, until it passes the target
            done, step, goal = mpf(0), u, u
            while done < goal and step > goal * mpf(10) ** -6:
                try:
                    z = kin.close(z, {**dc.held, dc.chart: dc.at + branch * min(goal, done + step)})
                except ArithmeticError:  # the chart's loops cannot close that far in one step
                    step /= 2
                    continue
                done = min(goal, done + step)
                if dc.side * (kin.coordinate(z, dc.moving)[0] - target) <= 0:
                    break
            u = done
        for _ in range(100):
            value, grad = kin.coordinate(z, dc.moving)
            if abs(value - target) <= tol:  # met to the working precision
                break
            w = kin.velocity(z, {**hold0, dc.chart: 1})
            du = -(value - target) / (branch * mpmath.fsum(g * x for g, x in zip(grad, w)))
            for _ in range(60):  # damped where the chart's loops cannot close that far
                u_new = u + du if u + du > 0 else u / 2
                try:
                    z = kin.close(z, {**dc.held, dc.chart: dc.at + branch * u_new})
                    break
                except ArithmeticError:
                    du /= 2
            else:
                raise ArithmeticError(f"{dc.name}: the chart cannot reach {float(target)!r}")
            u = u_new
        else:
            raise ArithmeticError(f"{dc.name}: no pose at {float(target)!r}")
        drivers = {d: kin.coordinate(z, d)[0] for d in kin.drivers}
        if abs(drivers[dc.moving] - target) > mpf(10) ** (-(kin.dps - 8)) * max(1, abs(target)):
            raise ArithmeticError(f"{dc.name}: no pose at {float(target)!r} on branch {branch}")
        drivers[dc.moving] = target
        return z, drivers, u


def rechart_spec(spec, drivers, instant=None, name=None):
    """The text of ``spec`` (a TOML file) with another ``[drivers] list`` (and, when
    given, another ``[instant]`` table and ``name``): the same mechanism in another chart."""
    import tomli_w

    with open(spec, "rb") as fh:
        raw = tomllib.load(fh)
    raw["drivers"] = {"list": list(drivers)}
    if instant is not None:
        raw["instant"] = instant
    if name is not None:
        raw["name"] = name
    return tomli_w.dumps(raw)
