"""Independent law-of-motion reference: planar multibody dynamics in absolute coordinates.

It shares nothing with reducedmech (it imports only the standard library, NumPy and
SciPy's tableau of the Dormand-Prince 8th-order method; a test checks that): it reads
the spec file itself with :mod:`tomllib` and its own expression evaluator, and covers
the subset of ``docs/spec.md`` that the bundled examples use: parameters (numbers or
arithmetic expressions of one another), bodies with points, mass and inertia,
revolute and prismatic pairs, moments, forces (world or body frame), gravity, springs,
dampers, the drivers and the instant.

Formulation. Every moving body has the coordinates ``(x, y, theta)`` of its centre of
mass and its angle, so the mass matrix is diagonal, ``diag(m, m, J_C)``. The joints give
the constraints ``Phi(q) = 0`` (a revolute pair two rows, a prismatic pair two: the
relative angle and the slider point on the guide's line); with ``C = dPhi/dq`` and the
velocity-product term ``b`` of ``C q'' = b`` (derived by hand below), the accelerations
and the Lagrange multipliers solve

    [[M, C^T], [C, 0]] [q''; lam] = [Q; b],

regular wherever ``C`` has full row rank and ``M`` is positive definite on its null
space: at the dead centres of a driver chart too, which this formulation does not see.
The index-1 system is integrated with the 12-stage 8th-order Dormand-Prince method at a
fixed step, and after every step the pose and the velocities are projected back onto
``Phi = 0`` and ``C q' = 0`` (the drift removed is recorded). The work of the applied
loads is integrated beside, so ``T(t) - T(0) - W(t)`` checks the whole (constraint forces
do no work).
"""

from __future__ import annotations

import ast
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dp

__all__ = ["SpecError", "load", "Model", "Motion", "integrate"]


class SpecError(ValueError):
    """The spec is outside the subset this reference reads."""


# --------------------------------------------------------------------------------------
# expressions: numbers, parameter names, pi, + - * / **, unary signs, a few functions
# --------------------------------------------------------------------------------------
_FUNCTIONS = {"sqrt": (1, math.sqrt), "sin": (1, math.sin), "cos": (1, math.cos), "tan": (1, math.tan),
              "atan2": (2, math.atan2), "abs": (1, abs)}
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a ** b}


class _Values:
    """The spec's parameters, resolved lazily (one may use another), and any value."""

    def __init__(self, raw, overrides=None):
        self.raw = {**raw, **(overrides or {})}
        self.cache, self.busy = {}, set()

    def param(self, name):
        if name not in self.cache:
            if name in self.busy:
                raise SpecError(f"parameters.{name}: defined through itself")
            self.busy.add(name)
            self.cache[name] = self.value(self.raw[name], f"parameters.{name}")
            self.busy.discard(name)
        return self.cache[name]

    def value(self, x, where):
        if isinstance(x, bool):
            raise SpecError(f"{where}: a boolean is not a number")
        if isinstance(x, (int, float)):
            return float(x)
        if not isinstance(x, str):
            raise SpecError(f"{where}: expected a number or an expression, got {x!r}")
        try:
            tree = ast.parse(x.strip(), mode="eval")
        except SyntaxError:
            raise SpecError(f"{where}: cannot read {x!r}") from None
        return float(self._eval(tree.body, where))

    def vec(self, x, where):
        if not isinstance(x, list) or len(x) != 2:
            raise SpecError(f"{where}: expected [x, y]")
        return np.array([self.value(x[0], where), self.value(x[1], where)])

    def _eval(self, node, where):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id in self.raw:
                return self.param(node.id)
            if node.id == "pi":
                return math.pi
            raise SpecError(f"{where}: unknown name {node.id!r}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = self._eval(node.operand, where)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return _BINARY[type(node.op)](self._eval(node.left, where), self._eval(node.right, where))
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS
                and not node.keywords and len(node.args) == _FUNCTIONS[node.func.id][0]):
            return _FUNCTIONS[node.func.id][1](*(self._eval(a, where) for a in node.args))
        raise SpecError(f"{where}: {type(node).__name__} is outside the expressions read here")


# --------------------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------------------
@dataclass
class Body:
    name: str
    points: dict  # name -> local point (body frame), numpy (2,)
    m: float
    c: np.ndarray  # centre of mass, body frame
    JC: float


@dataclass
class Joint:
    kind: str  # "revolute" or "prismatic"
    name: str
    a: str
    P: np.ndarray  # first body's point, relative to its centre of mass (body frame)
    b: str
    Q: np.ndarray
    u: np.ndarray | None = None  # unit axis in the guide's (second body's) frame
    offset: float = 0.0


def _rot(th):
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s], [s, c]])


def _perp(v):
    return np.array([-v[1], v[0]])


@dataclass
class Model:
    """A spec in absolute coordinates ``q = (x_C, y_C, theta)`` per moving body."""

    name: str
    bodies: list
    ground: dict
    joints: list
    loads: list
    drivers: list
    instant: dict
    index: dict = field(default_factory=dict)

    def __post_init__(self):
        self.index = {b.name: 3 * i for i, b in enumerate(self.bodies)}
        self.n = 3 * len(self.bodies)
        self.mass = np.concatenate([[b.m, b.m, b.JC] for b in self.bodies]) if self.bodies else np.zeros(0)
        self._joint = {j.name: j for j in self.joints}
        pts = [abs(v) for p in self.ground.values() for v in p]
        pts += [abs(v) for b in self.bodies for p in b.points.values() for v in p]
        self.length = max(pts + [1e-3])

    # -- kinematics of points ------------------------------------------------------------
    def _frame(self, q, v, body):
        """(position of the centre, angle, velocity of the centre, angular velocity)."""
        if body == "ground":
            z = np.zeros(2)
            return z, 0.0, z, 0.0
        i = self.index[body]
        return q[i:i + 2], q[i + 2], (v[i:i + 2] if v is not None else None), (v[i + 2] if v is not None else 0.0)

    def _point(self, q, v, body, p):
        """World position ``r``, arm ``rho = r - centre``, velocity (``v`` given) of a point
        given relative to the centre of mass in the body frame."""
        X, th, V, w = self._frame(q, v, body)
        rho = _rot(th) @ p
        vel = None if v is None else V + w * _perp(rho)
        return X + rho, rho, vel

    def _col(self, row, body, k, coef):
        if body != "ground":
            row[self.index[body] + k] += coef

    # -- constraints -------------------------------------------------------------------
    def _line(self, q, v, jt, axis):
        """``(f, row, b)``: ``f = (R_guide axis) . (r_P - r_Q)``, its gradient ``row`` and
        (``v`` given) ``b``, minus its velocity-product terms: ``f'' = row . q'' - b``."""
        n = _rot(self._frame(q, None, jt.b)[1]) @ axis
        rP, rhoP, vP = self._point(q, v, jt.a, jt.P)
        rQ, rhoQ, vQ = self._point(q, v, jt.b, jt.Q)
        d = rP - rQ
        row = np.zeros(self.n)
        self._col(row, jt.a, 0, n[0])
        self._col(row, jt.a, 1, n[1])
        self._col(row, jt.a, 2, n @ _perp(rhoP))
        self._col(row, jt.b, 0, -n[0])
        self._col(row, jt.b, 1, -n[1])
        self._col(row, jt.b, 2, _perp(n) @ d - n @ _perp(rhoQ))
        bias = 0.0
        if v is not None:
            ws, wg = self._frame(q, v, jt.a)[3], self._frame(q, v, jt.b)[3]
            dd = vP - vQ
            rest = -wg ** 2 * (n @ d) + 2 * wg * (_perp(n) @ dd) + n @ (-ws ** 2 * rhoP + wg ** 2 * rhoQ)
            bias = -rest
        return n @ d, row, bias

    def rows(self, q, v=None):
        """Every joint row: values ``Phi``, Jacobian ``C`` and (``v`` given) ``b`` with
        ``C q'' = b`` along a motion."""
        vals, jac, bias = [], [], []
        for jt in self.joints:
            if jt.kind == "revolute":
                rP, rhoP, _ = self._point(q, None, jt.a, jt.P)
                rQ, rhoQ, _ = self._point(q, None, jt.b, jt.Q)
                wa, wb = self._frame(q, v, jt.a)[3], self._frame(q, v, jt.b)[3]
                for k in (0, 1):
                    row = np.zeros(self.n)
                    self._col(row, jt.a, k, 1.0)
                    self._col(row, jt.a, 2, _perp(rhoP)[k])
                    self._col(row, jt.b, k, -1.0)
                    self._col(row, jt.b, 2, -_perp(rhoQ)[k])
                    vals.append(rP[k] - rQ[k])
                    jac.append(row)
                    bias.append(wa ** 2 * rhoP[k] - wb ** 2 * rhoQ[k])
            else:
                row = np.zeros(self.n)
                self._col(row, jt.a, 2, 1.0)
                self._col(row, jt.b, 2, -1.0)
                tha, thb = self._frame(q, None, jt.a)[1], self._frame(q, None, jt.b)[1]
                vals.append(tha - thb - jt.offset)
                jac.append(row)
                bias.append(0.0)
                f, row, b = self._line(q, v, jt, _perp(jt.u))
                vals.append(f)
                jac.append(row)
                bias.append(b)
        return np.array(vals), np.array(jac).reshape(len(jac), self.n), np.array(bias)

    def coordinate(self, q, name, v=None):
        """A driver's coordinate (a body's angle or a prismatic pair's displacement
        ``u . (r_P - r_Q)``), its gradient and ``b`` (``coordinate'' = row . q'' - b``)."""
        if name in self.index:
            row = np.zeros(self.n)
            row[self.index[name] + 2] = 1.0
            return q[self.index[name] + 2], row, 0.0
        jt = self._joint[name]
        return self._line(q, v, jt, jt.u)

    def drivers_of(self, q, v=None):
        """The drivers' values and (``v`` given) rates."""
        vals = np.array([self.coordinate(q, d)[0] for d in self.drivers])
        if v is None:
            return vals
        return vals, np.array([self.coordinate(q, d)[1] @ v for d in self.drivers])

    def chart_det(self, q, names=None):
        """det of the Jacobian bordered by the gradients of ``names`` (default: the
        drivers), rows and columns scaled to unit size: zero where that chart fails."""
        _, C, _ = self.rows(q)
        A = np.vstack([C] + [self.coordinate(q, n)[1] for n in (names or self.drivers)])
        A = A / np.linalg.norm(A, axis=1)[:, None]
        return float(np.linalg.det(A / np.linalg.norm(A, axis=0)[None, :]))

    # -- dynamics ----------------------------------------------------------------------
    def forces(self, t, q, v):
        """Generalized applied forces and their power ``Q . v``."""
        Q = np.zeros(self.n)

        def at(body, rho, f):
            if body != "ground":
                i = self.index[body]
                Q[i:i + 2] += f
                Q[i + 2] += rho[0] * f[1] - rho[1] * f[0]

        for ld in self.loads:
            kind = ld["kind"]
            if kind == "moment":
                for body, sign in ((ld["on"], 1.0), (ld["reacts"], -1.0)):
                    if body != "ground":
                        Q[self.index[body] + 2] += sign * ld["M"]
            elif kind == "force":
                _, rho, _ = self._point(q, None, ld["body"], ld["p"])
                f = ld["f"]
                if ld["frame"] == "body" and ld["body"] != "ground":
                    f = _rot(self._frame(q, None, ld["body"])[1]) @ f
                at(ld["body"], rho, f)
            elif kind == "gravity":
                for b in self.bodies:
                    Q[self.index[b.name]:self.index[b.name] + 2] += b.m * ld["g"]
            else:  # spring or damper between two points
                rP, rhoP, vP = self._point(q, v, ld["a"], ld["P"])
                rQ, rhoQ, vQ = self._point(q, v, ld["b"], ld["Q"])
                d = rP - rQ
                length = math.hypot(*d)
                tension = ld["k"] * (length - ld["length"]) if kind == "spring" else ld["c"] * (d @ (vP - vQ)) / length
                f = -tension * d / length
                at(ld["a"], rhoP, f)
                at(ld["b"], rhoQ, -f)
        return Q, float(Q @ v)

    def accelerations(self, t, q, v):
        """``q''``, the multipliers and the power of the applied loads: the KKT system,
        rows and columns equilibrated before the LU solve."""
        _, C, b = self.rows(q, v)
        Q, power = self.forces(t, q, v)
        m = C.shape[0]
        K = np.zeros((self.n + m, self.n + m))
        K[:self.n, :self.n] = np.diag(self.mass)
        K[:self.n, self.n:] = C.T
        K[self.n:, :self.n] = C
        s = 1.0 / np.sqrt(np.maximum(np.max(np.abs(K), axis=1), 1e-300))
        y = np.linalg.solve(K * s[:, None] * s[None, :], np.concatenate([Q, b]) * s) * s
        return y[:self.n], y[self.n:], power

    def kinetic(self, v):
        return 0.5 * float(self.mass @ (v * v))

    # -- position and velocity analysis, projection ------------------------------------
    def close(self, q, fixed=None, tol=1e-14, max_iter=50):
        """Newton on the joint rows and ``coordinate(name) = value`` for ``fixed`` (without
        ``fixed``: the minimum-norm Gauss-Newton projection onto ``Phi = 0``)."""
        q = np.array(q, dtype=float)
        for _ in range(max_iter):
            vals, C, _ = self.rows(q)
            if fixed:
                extra = [self.coordinate(q, n) for n in fixed]
                vals = np.concatenate([vals, [e[0] - fixed[n] for e, n in zip(extra, fixed)]])
                C = np.vstack([C] + [e[1] for e in extra])
                dq = np.linalg.solve(C, -vals)
            else:
                dq = -C.T @ np.linalg.solve(C @ C.T, vals)
            q = q + dq
            if np.max(np.abs(dq)) <= tol * self.length and np.max(np.abs(vals)) <= 1e3 * tol * self.length:
                return q
        raise ArithmeticError(f"{self.name}: the loops do not close (residual {np.max(np.abs(vals)):.3g})")

    def project_velocity(self, q, v):
        _, C, _ = self.rows(q)
        return v - C.T @ np.linalg.solve(C @ C.T, C @ v)

    def velocities(self, q, rates):
        _, C, _ = self.rows(q)
        A = np.vstack([C] + [self.coordinate(q, d)[1] for d in self.drivers])
        return np.linalg.solve(A, np.concatenate([np.zeros(C.shape[0]), rates]))

    def assemble(self, drivers=None, guess=None, rates=None):
        """The spec's instant (or the given drivers, guesses and rates, SI and rad) as
        ``(q, v)``: angles set from the drivers and guesses, the positions fitted by linear
        least squares, then Newton on the joint rows and the drivers."""
        inst = self.instant
        drivers = {**inst["drivers"], **(drivers or {})}
        guess = {**inst["guess"], **(guess or {})}
        rates = {**inst["rates"], **(rates or {})}
        known = {**drivers, **guess}
        angle = {"ground": 0.0}
        angle.update({b.name: known[b.name] for b in self.bodies if b.name in known})
        for _ in self.joints:  # a slider turns with its guide
            for jt in self.joints:
                if jt.kind == "prismatic":
                    if jt.b in angle and jt.a not in angle:
                        angle[jt.a] = angle[jt.b] + jt.offset
                    elif jt.a in angle and jt.b not in angle:
                        angle[jt.b] = angle[jt.a] - jt.offset
        missing = [b.name for b in self.bodies if b.name not in angle]
        if missing:
            raise SpecError(f"instant: no angle for {missing}")
        q = np.zeros(self.n)
        for b in self.bodies:
            q[self.index[b.name] + 2] = angle[b.name]
        # the rows are affine in the positions once the angles are fixed
        rows = [(n, v) for n, v in known.items() if n in self._joint]
        q0 = q.copy()
        vals, C, _ = self.rows(q0)
        pos = [i for i in range(self.n) if i % 3 != 2]
        A, r = [C[:, pos]], [-vals]
        for name, value in rows:
            f, row, _ = self.coordinate(q0, name)
            A.append(row[pos][None, :])
            r.append([value - f])
        sol = np.linalg.lstsq(np.vstack(A), np.concatenate(r), rcond=None)[0]
        q[pos] += sol
        q = self.close(q, {d: drivers[d] for d in self.drivers})
        v = self.velocities(q, np.array([rates[d] for d in self.drivers]))
        return q, v


def load(path, params=None):
    """Read a spec (TOML) into a :class:`Model`; ``params`` overrides parameters."""
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    ev = _Values(raw.get("parameters", {}), params)
    unit = raw.get("angle_unit", "deg")
    if unit not in ("deg", "rad"):
        raise SpecError("angle_unit: expected deg or rad")
    scale = math.pi / 180 if unit == "deg" else 1.0
    ground = {k: ev.vec(v, f"ground.points.{k}") for k, v in raw.get("ground", {}).get("points", {}).items()}
    bodies = []
    for name, b in raw.get("bodies", {}).items():
        where = f"bodies.{name}"
        pts = {k: ev.vec(v, f"{where}.points.{k}") for k, v in b.get("points", {}).items()}
        m, c, J = 0.0, np.zeros(2), 0.0
        if "mass" in b:
            m = ev.value(b["mass"]["m"], f"{where}.mass.m")
            at = b["mass"]["at"]
            c = pts[at].copy() if isinstance(at, str) else ev.vec(at, f"{where}.mass.at")
        if "inertia" in b:
            J = ev.value(b["inertia"]["J"], f"{where}.inertia.J")
            about = b["inertia"].get("about", "com")
            if about != "com" and "mass" in b:
                J -= m * float(np.sum((pts[about] - c) ** 2))  # parallel axes
        bodies.append(Body(name, pts, m, c, J))
    centre = {b.name: b.c for b in bodies}

    def ref(text, where):
        body, point = text.split(".", 1)
        pts = ground if body == "ground" else next(b.points for b in bodies if b.name == body)
        if point not in pts:
            raise SpecError(f"{where}: no point {text!r}")
        return body, pts[point] - centre.get(body, np.zeros(2))

    joints = []
    for i, j in enumerate(raw.get("joints", [])):
        where = f"joints[{i}]"
        kind = "revolute" if "revolute" in j else "prismatic" if "prismatic" in j else None
        if kind is None:
            raise SpecError(f"{where}: only revolute and prismatic pairs are read here")
        (a, P), (b, Q) = (ref(r, where) for r in j[kind])
        name = j.get("name", f"j{i + 1}")
        if kind == "revolute":
            joints.append(Joint(kind, name, a, P, b, Q))
        else:
            u = ev.vec(j["axis"], f"{where}.axis")
            joints.append(Joint(kind, name, a, P, b, Q, u / math.hypot(*u), ev.value(j.get("angle", 0), where) * scale))
    loads = []
    for i, ld in enumerate(raw.get("loads", [])):
        where = f"loads[{i}]"
        if "moment" in ld:
            loads.append({"kind": "moment", "M": ev.value(ld["moment"], where), "on": ld["on"],
                          "reacts": ld.get("reacts", "ground")})
        elif "force" in ld:
            body, p = ref(ld["at"], where)
            loads.append({"kind": "force", "f": ev.vec(ld["force"], where), "body": body, "p": p,
                          "frame": ld.get("frame", "world")})
        elif "gravity" in ld:
            loads.append({"kind": "gravity", "g": ev.vec(ld["gravity"], where)})
        elif "spring" in ld or "damper" in ld:
            kind = "spring" if "spring" in ld else "damper"
            (a, P), (b, Q) = (ref(r, where) for r in ld[kind])
            item = {"kind": kind, "a": a, "P": P, "b": b, "Q": Q}
            if kind == "spring":
                item.update(k=ev.value(ld["k"], where), length=ev.value(ld.get("length", 0), where))
            else:
                item.update(c=ev.value(ld["c"], where))
            loads.append(item)
        else:
            raise SpecError(f"{where}: a load outside the subset read here")
    inst = raw.get("instant", {})
    names = {b.name for b in bodies}

    def angle_or_length(name, value, where):
        return ev.value(value, where) * (scale if name in names else 1.0)

    instant = {
        "drivers": {**{k: ev.value(v, "instant.angles") * scale for k, v in inst.get("angles", {}).items()},
                    **{k: ev.value(v, "instant.displacements") for k, v in inst.get("displacements", {}).items()}},
        "guess": {k: angle_or_length(k, v, "instant.guess") for k, v in inst.get("guess", {}).items()},
        "rates": {k: ev.value(v, "instant.rates") for k, v in inst.get("rates", {}).items()},
    }
    drivers = list(raw.get("drivers", {}).get("list", []))
    return Model(raw.get("name", Path(path).stem), bodies, ground, joints, loads, drivers, instant)


# --------------------------------------------------------------------------------------
# the law of motion
# --------------------------------------------------------------------------------------
_A = _dp.A[:_dp.N_STAGES, :_dp.N_STAGES]
_B = _dp.B
_C = _dp.C[:_dp.N_STAGES]


@dataclass
class Motion:
    """A fixed-step integration: ``t`` (N,), ``q``, ``v`` (N, n), ``work`` (N,) the work of
    the applied loads since the start, ``drift`` (N,) the largest loop-closure residual
    removed by the projection after each step (before it), and ``dead_centres`` the
    times at which the driver chart's determinant changed sign."""

    model: Model
    h: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    work: np.ndarray
    drift: np.ndarray
    vdrift: np.ndarray
    dead_centres: list

    def drivers(self):
        return np.array([self.model.drivers_of(q) for q in self.q])

    def energy_error(self):
        """``T(t) - T(0) - W(t)``, relative to the largest kinetic energy."""
        T = np.array([self.model.kinetic(v) for v in self.v])
        return (T - T[0] - self.work) / max(np.max(np.abs(T)), 1e-300)

    def at(self, t):
        """``(q, v)`` at time ``t`` (one partial step from the grid point before it)."""
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))
        y = _step(self.model, self.t[k], _pack(self.q[k], self.v[k], self.work[k]), t - self.t[k])
        n = self.model.n
        return y[:n], y[n:2 * n]


def _pack(q, v, w):
    return np.concatenate([q, v, [w]])


def _rhs(model, t, y):
    n = model.n
    q, v = y[:n], y[n:2 * n]
    a, _, power = model.accelerations(t, q, v)
    return np.concatenate([v, a, [power]])


def _step(model, t, y, h):
    """One step of the 12-stage 8th-order Dormand-Prince method."""
    K = np.zeros((_dp.N_STAGES, y.size))
    for s in range(_dp.N_STAGES):
        K[s] = _rhs(model, t + _C[s] * h, y + h * (_A[s, :s] @ K[:s]))
    return y + h * (_B @ K)


def integrate(model, t_end, h, q0=None, v0=None, t0=0.0):
    """Integrate from ``(q0, v0)`` (default: the spec's instant) to ``t_end`` at the fixed
    step ``h`` (the last step shortened to land on ``t_end``), projecting onto the
    position and velocity constraints after every step; a sign change of the driver
    chart's determinant between two steps is located by stepping from the earlier one."""
    if q0 is None:
        q0, v0 = model.assemble()
    n = model.n
    steps = max(1, int(math.ceil((t_end - t0) / h - 1e-9)))
    ts, ys, drift, vdrift, crossings = [t0], [_pack(q0, v0, 0.0)], [0.0], [0.0], []
    det = model.chart_det(q0)
    for _ in range(steps):
        t, y = ts[-1], ys[-1]
        dt = min(h, t_end - t)
        y1 = _step(model, t, y, dt)
        q, v = y1[:n], y1[n:2 * n]
        drift.append(float(np.max(np.abs(model.rows(q)[0]))))
        q = model.close(q)
        vdrift.append(float(np.max(np.abs(model.rows(q)[1] @ v))))
        v = model.project_velocity(q, v)
        y1 = _pack(q, v, y1[-1])
        det1 = model.chart_det(q)
        if det * det1 < 0:
            crossings.append(_crossing(model, t, y, dt, det))
        det = det1
        ts.append(t + dt)
        ys.append(y1)
    Y = np.array(ys)
    return Motion(model, h, np.array(ts), Y[:, :n], Y[:, n:2 * n], Y[:, -1], np.array(drift), np.array(vdrift),
                  crossings)


def _crossing(model, t, y, dt, det0):
    """The time in ``(t, t + dt)`` at which the driver chart's determinant vanishes
    (bisection on the length of a partial step, to the step's rounding level)."""
    lo, hi = 0.0, dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if model.chart_det(_step(model, t, y, mid)[:model.n]) * det0 > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 4e-16 * max(t, dt):
            break
    return t + 0.5 * (lo + hi)
