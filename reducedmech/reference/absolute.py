"""Independent reference solver: planar constrained dynamics in absolute coordinates.

This module is the independent route against which the test suite and the benchmark
check reducedmech. It shares no code with the derivation, and must not: it imports only
mpmath and the standard library (never another reducedmech module; a test checks that),
reads the spec file itself (``docs/spec.md`` schema), evaluates the parameter expressions
with its own whitelist evaluator, and solves one instant of the mechanism in absolute
(Cartesian) coordinates with mpmath at a configurable precision. It lives in the package
only so that the benchmark can run from an installed copy; nothing else in the package
calls it, and it calls nothing in the package.

Formulation
-----------
Every moving body ``b`` has the absolute coordinates ``z_b = (x_b, y_b, theta_b)``: the world
position of its frame origin and the angle of its frame ``x`` axis. The ground is the world
frame (fixed). A body point ``p`` (body frame) is at ``X_b + R(theta_b) p`` in the world.

Constraint rows ``Phi(z) = 0``:

* revolute ``["a.P", "b.Q"]``: ``P_w - Q_w = 0`` (2 rows);
* prismatic ``["s.P", "g.Q"]`` with unit axis ``u`` (guide frame) and offset ``angle``:
  ``theta_s - theta_g - angle = 0`` and ``n . (P_w - Q_w) = 0`` with ``n = R(theta_g) J u``
  the world normal of the axis (``J`` = rotation by +90 deg) (2 rows).

Driver rows (position and velocity analysis only): ``theta_b - value`` for a body driver,
``u_w . (P_w - Q_w) - value`` for a prismatic-joint driver.

Dynamics: with ``C = dPhi/dz`` and ``gamma = dC/dt zdot`` (the velocity-product term of
``Phi'' = C zdd + gamma``, derived by hand below, no finite differences) the KKT system

    [[M, C^T], [C, 0]] [zdd; lambda] = [Q; -gamma]

is solved directly (Gaussian elimination with partial pivoting in mpmath), so massless
bodies (zero blocks of ``M``) are fine as long as the mechanism is well posed. ``M`` is the
mass matrix in frame-origin coordinates: for a body with mass ``m`` at ``c`` (body frame,
``r = R c``) and ``J_C``::

    M_b = [[m I, m J r], [m (J r)^T, J_C + m |c|^2]]

and the centripetal acceleration of the offset, ``-omega^2 r``, moves to the force side as
``Q_b += (m omega^2 r_x, m omega^2 r_y, 0)``. ``Q`` are the generalized loads by virtual
work: a force ``f`` at world point ``P_w`` of body ``b`` gives ``(f_x, f_y, (P_w - X_b) x f)``.

Sign conventions of the result
------------------------------
Constraint forces on the coordinates are ``-C^T lambda``. The reaction of a joint
``[first, second]`` is the force the SECOND body exerts on the FIRST body, world frame:

* revolute: ``(Fx, Fy) = -(lambda_x, lambda_y)``;
* prismatic: ``(Fx, Fy, Mz)`` with ``F = -lambda_2 n`` (normal to the axis, acting at the
  slider point ``P``) and ``Mz = -lambda_1`` the couple, i.e. the moment about the
  slider point ``P`` (counter-clockwise positive).

Numbers
-------
All arithmetic is done with ``mp.dps = dps + GUARD_DIGITS``. TOML/JSON floats are read as
their decimal text (``0.1`` is exactly one tenth, not the nearest binary double); python
floats passed in are converted through ``repr`` for the same reason. Values passed to
:func:`solve` may also be expression strings (``"pi/2"``, ``"3*L"``) evaluated with the
spec's parameters.
"""

from __future__ import annotations

import ast
import decimal
import json
import tomllib
from pathlib import Path

import mpmath
from mpmath import mp, mpf

__all__ = [
    "ReferenceError_",
    "SpecFormatError",
    "ConvergenceError",
    "SingularSystemError",
    "Evaluator",
    "Model",
    "load_model",
    "solve",
]

GUARD_DIGITS = 10


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
class ReferenceError_(Exception):
    """Base class of the reference solver's errors."""


class SpecFormatError(ReferenceError_):
    """The spec file is malformed (unknown field value, missing point, bad expression)."""


class ConvergenceError(ReferenceError_):
    """Newton's method on the position constraints did not converge."""


class SingularSystemError(ReferenceError_):
    """A linear system (Newton, velocity or KKT) is numerically singular."""


# --------------------------------------------------------------------------------------
# safe expression evaluation
# --------------------------------------------------------------------------------------
_FUNCS = {
    "sqrt": (1, lambda x: mpmath.sqrt(x)),
    "sin": (1, lambda x: mpmath.sin(x)),
    "cos": (1, lambda x: mpmath.cos(x)),
    "tan": (1, lambda x: mpmath.tan(x)),
    "atan2": (2, lambda y, x: mpmath.atan2(y, x)),
}


def _to_mpf(value):
    """Convert a number read from a file or passed by a caller to an mpf (exact decimal)."""
    if isinstance(value, bool):
        raise SpecFormatError(f"a boolean is not a number: {value!r}")
    if isinstance(value, mpf):
        return +value
    if isinstance(value, int):
        return mpf(value)
    if isinstance(value, float):
        return mpf(repr(value))
    if isinstance(value, decimal.Decimal):
        return mpf(str(value))
    raise SpecFormatError(f"not a number: {value!r}")


class Evaluator:
    """Evaluate spec numbers and expressions in mpmath.

    Whitelist: numeric literals, parameter names, the constant ``pi``, binary ``+ - * / **``,
    unary ``-`` and ``+``, parentheses and the calls ``sqrt sin cos tan atan2``. Parameters
    may reference other parameters (resolved lazily, cycles are an error). Parameter names
    shadow ``pi``.

    Parameters
    ----------
    parameters : dict
        name -> number or expression string (the spec's ``[parameters]``).
    overrides : dict, optional
        name -> number or expression string; replaces (or adds) parameters. Dependent
        parameters are re-evaluated from the overridden values.
    """

    def __init__(self, parameters, overrides=None):
        self._raw = dict(parameters or {})
        for name, value in (overrides or {}).items():
            self._raw[name] = value
        self._cache = {}
        self._busy = set()

    def param(self, name):
        """The value of parameter ``name`` (mpf)."""
        if name in self._cache:
            return self._cache[name]
        if name not in self._raw:
            raise SpecFormatError(f"unknown parameter {name!r}")
        if name in self._busy:
            raise SpecFormatError(f"circular parameter definition involving {name!r}")
        self._busy.add(name)
        try:
            val = self.value(self._raw[name], where=f"parameters.{name}")
        finally:
            self._busy.discard(name)
        self._cache[name] = val
        return val

    def params(self):
        """All parameters, evaluated: dict name -> mpf."""
        return {name: self.param(name) for name in self._raw}

    def value(self, x, where="?"):
        """Evaluate a number or an expression string to an mpf."""
        if isinstance(x, str):
            try:
                tree = ast.parse(x.strip(), mode="eval")
            except SyntaxError as exc:
                raise SpecFormatError(f"{where}: cannot parse expression {x!r}: {exc}") from None
            return self._eval(tree.body, x.strip(), where)
        try:
            return _to_mpf(x)
        except SpecFormatError as exc:
            raise SpecFormatError(f"{where}: {exc}") from None

    def _eval(self, node, src, where):
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise SpecFormatError(f"{where}: literal {v!r} not allowed in {src!r}")
            if isinstance(v, float):
                text = ast.get_source_segment(src, node)
                return mpf(text) if text else mpf(repr(v))
            return mpf(v)
        if isinstance(node, ast.Name):
            if node.id in self._raw:
                return self.param(node.id)
            if node.id == "pi":
                return +mp.pi
            raise SpecFormatError(f"{where}: unknown name {node.id!r} in {src!r}")
        if isinstance(node, ast.UnaryOp):
            operand = self._eval(node.operand, src, where)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return +operand
            raise SpecFormatError(f"{where}: operator not allowed in {src!r}")
        if isinstance(node, ast.BinOp):
            left = self._eval(node.left, src, where)
            right = self._eval(node.right, src, where)
            op = node.op
            if isinstance(op, ast.Add):
                return left + right
            if isinstance(op, ast.Sub):
                return left - right
            if isinstance(op, ast.Mult):
                return left * right
            if isinstance(op, ast.Div):
                if right == 0:
                    raise SpecFormatError(f"{where}: division by zero in {src!r}")
                return left / right
            if isinstance(op, ast.Pow):
                res = left ** right
                if isinstance(res, mpmath.mpc):
                    raise SpecFormatError(f"{where}: complex result in {src!r}")
                return res
            raise SpecFormatError(f"{where}: operator not allowed in {src!r}")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCS or node.keywords:
                raise SpecFormatError(f"{where}: call not allowed in {src!r}")
            nargs, fn = _FUNCS[node.func.id]
            if len(node.args) != nargs:
                raise SpecFormatError(f"{where}: {node.func.id} takes {nargs} argument(s)")
            args = [self._eval(a, src, where) for a in node.args]
            if node.func.id == "sqrt" and args[0] < 0:
                raise SpecFormatError(f"{where}: sqrt of a negative number in {src!r}")
            return fn(*args)
        raise SpecFormatError(f"{where}: {type(node).__name__} not allowed in {src!r}")

    def vec(self, x, where="?"):
        """Evaluate a 2-vector ``[x, y]``."""
        if not isinstance(x, (list, tuple)) or len(x) != 2:
            raise SpecFormatError(f"{where}: expected [x, y], got {x!r}")
        return (self.value(x[0], where + "[0]"), self.value(x[1], where + "[1]"))


# --------------------------------------------------------------------------------------
# the model read from the spec
# --------------------------------------------------------------------------------------
class Body:
    """A body: points (body frame), mass ``m`` at ``c`` (body frame), ``JC`` about ``c``."""

    def __init__(self, name, points, m, c, JC):
        self.name, self.points, self.m, self.c, self.JC = name, points, m, c, JC


class Joint:
    """A joint: ``kind`` 'revolute' or 'prismatic', ``a.P`` first, ``b.Q`` second.

    For a prismatic joint ``u`` is the unit axis and ``n = J u`` its normal, both in the
    guide's (second body's) frame, and ``offset`` the fixed angle [rad].
    """

    def __init__(self, kind, name, a, P, b, Q, u=None, offset=None):
        self.kind, self.name, self.a, self.P, self.b, self.Q = kind, name, a, P, b, Q
        self.u, self.offset = u, offset
        self.n = None if u is None else (-u[1], u[0])


class Model:
    """A parsed, evaluated spec.

    Attributes
    ----------
    name : str
    bodies : dict name -> Body (moving bodies, spec order)
    ground : dict point -> (x, y)
    joints : list of Joint
    loads : list of dict (evaluated; see :func:`load_model`)
    drivers : list of str or None (the spec's ``[drivers] list``)
    evaluator : Evaluator
    raw : dict (the file's content)
    """

    def point(self, ref, where):
        """Resolve ``"body.P"`` -> (body name, local point)."""
        if not isinstance(ref, str) or "." not in ref:
            raise SpecFormatError(f"{where}: expected 'body.point', got {ref!r}")
        body, pt = ref.split(".", 1)
        if body == "ground":
            pts = self.ground
        elif body in self.bodies:
            pts = self.bodies[body].points
        else:
            raise SpecFormatError(f"{where}: unknown body {body!r}")
        if pt not in pts:
            raise SpecFormatError(f"{where}: body {body!r} has no point {pt!r}")
        return body, pts[pt]


def _read_file(path):
    path = Path(path)
    if path.suffix.lower() == ".toml":
        with open(path, "rb") as fh:
            return tomllib.load(fh, parse_float=decimal.Decimal)
    if path.suffix.lower() == ".json":
        with open(path, encoding="utf-8") as fh:
            return json.load(fh, parse_float=decimal.Decimal)
    raise SpecFormatError(f"{path}: unknown spec format (expected .toml or .json)")


def load_model(spec_path, params=None):
    """Read and evaluate a spec file (must be called inside the wanted mp precision).

    Parameters
    ----------
    spec_path : str or Path
        ``.toml`` or ``.json`` spec (``docs/spec.md``).
    params : dict, optional
        Parameter overrides, name -> number or expression string.

    Returns
    -------
    Model
    """
    raw = _read_file(spec_path)
    ev = Evaluator(raw.get("parameters", {}), params)
    model = Model()
    model.raw, model.evaluator = raw, ev
    model.name = raw.get("name", "")
    unit = raw.get("angle_unit", "deg")
    if unit not in ("deg", "rad"):
        raise SpecFormatError(f"angle_unit: expected 'deg' or 'rad', got {unit!r}")
    angle_scale = mp.pi / 180 if unit == "deg" else mpf(1)

    model.ground = {
        k: ev.vec(v, f"ground.points.{k}") for k, v in raw.get("ground", {}).get("points", {}).items()
    }
    model.bodies = {}
    for bname, b in raw.get("bodies", {}).items():
        if bname == "ground":
            raise SpecFormatError("bodies.ground: 'ground' is reserved")
        where = f"bodies.{bname}"
        pts = {k: ev.vec(v, f"{where}.points.{k}") for k, v in b.get("points", {}).items()}
        m, c, JC = mpf(0), (mpf(0), mpf(0)), mpf(0)
        mass, inertia = b.get("mass"), b.get("inertia")
        if mass is not None:
            if "m" not in mass or "at" not in mass:
                raise SpecFormatError(f"{where}.mass: needs m and at")
            m = ev.value(mass["m"], f"{where}.mass.m")
            at = mass["at"]
            if isinstance(at, str):
                if at not in pts:
                    raise SpecFormatError(f"{where}.mass.at: no point {at!r}")
                c = pts[at]
            else:
                c = ev.vec(at, f"{where}.mass.at")
        if inertia is not None:
            if "J" not in inertia:
                raise SpecFormatError(f"{where}.inertia: needs J")
            J = ev.value(inertia["J"], f"{where}.inertia.J")
            about = inertia.get("about", "com")
            if mass is None or about == "com":
                JC = J  # rotor (no mass), or inertia about the centre
            else:
                if about not in pts:
                    raise SpecFormatError(f"{where}.inertia.about: no point {about!r}")
                P = pts[about]
                JC = J - m * ((P[0] - c[0]) ** 2 + (P[1] - c[1]) ** 2)
            if JC < 0:
                raise SpecFormatError(f"{where}.inertia: negative J about the centre ({JC})")
        if m < 0:
            raise SpecFormatError(f"{where}.mass.m: negative mass")
        model.bodies[bname] = Body(bname, pts, m, c, JC)

    model.joints = []
    for i, j in enumerate(raw.get("joints", [])):
        where = f"joints[{i}]"
        name = j.get("name", f"j{i + 1}")
        if "revolute" in j:
            refs, kind = j["revolute"], "revolute"
        elif "prismatic" in j:
            refs, kind = j["prismatic"], "prismatic"
        else:
            raise SpecFormatError(f"{where}: neither revolute nor prismatic")
        if not isinstance(refs, list) or len(refs) != 2:
            raise SpecFormatError(f"{where}: expected two point references")
        a, P = model.point(refs[0], where)
        b, Q = model.point(refs[1], where)
        if a == b:
            raise SpecFormatError(f"{where}: a joint needs two different bodies")
        if kind == "revolute":
            model.joints.append(Joint(kind, name, a, P, b, Q))
        else:
            ux, uy = ev.vec(j.get("axis"), f"{where}.axis")
            norm = mpmath.sqrt(ux * ux + uy * uy)
            if norm == 0:
                raise SpecFormatError(f"{where}.axis: zero axis")
            off = ev.value(j.get("angle", 0), f"{where}.angle") * angle_scale
            model.joints.append(Joint(kind, name, a, P, b, Q, (ux / norm, uy / norm), off))
    names = [j.name for j in model.joints]
    if len(set(names)) != len(names):
        raise SpecFormatError("joints: duplicate joint names")

    model.loads = []
    for i, ld in enumerate(raw.get("loads", [])):
        where = f"loads[{i}]"
        if "moment" in ld:
            on, reacts = ld.get("on"), ld.get("reacts", "ground")
            for nm in (on, reacts):
                if nm != "ground" and nm not in model.bodies:
                    raise SpecFormatError(f"{where}: unknown body {nm!r}")
            model.loads.append({"type": "moment", "M": ev.value(ld["moment"], where + ".moment"),
                                "on": on, "reacts": reacts})
        elif "force" in ld:
            body, p = model.point(ld.get("at"), where + ".at")
            frame = ld.get("frame", "world")
            if frame not in ("world", "body"):
                raise SpecFormatError(f"{where}.frame: expected 'world' or 'body'")
            model.loads.append({"type": "force", "f": ev.vec(ld["force"], where + ".force"),
                                "body": body, "p": p, "frame": frame})
        elif "gravity" in ld:
            model.loads.append({"type": "gravity", "g": ev.vec(ld["gravity"], where + ".gravity")})
        elif "spring" in ld:
            refs = ld["spring"]
            a, P = model.point(refs[0], where)
            b, Q = model.point(refs[1], where)
            model.loads.append({"type": "spring", "a": a, "P": P, "b": b, "Q": Q,
                                "k": ev.value(ld["k"], where + ".k"),
                                "length": ev.value(ld.get("length", 0), where + ".length")})
        elif "damper" in ld:
            refs = ld["damper"]
            a, P = model.point(refs[0], where)
            b, Q = model.point(refs[1], where)
            model.loads.append({"type": "damper", "a": a, "P": P, "b": b, "Q": Q,
                                "c": ev.value(ld["c"], where + ".c")})
        else:
            raise SpecFormatError(f"{where}: unknown load type")

    model.drivers = raw.get("drivers", {}).get("list")
    return model


# --------------------------------------------------------------------------------------
# small vector helpers (2-tuples of mpf)
# --------------------------------------------------------------------------------------
def _rot(th_cs, p):
    c, s = th_cs
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def _perp(v):
    """J v: rotation by +90 degrees."""
    return (-v[1], v[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


class _State:
    """Positions and velocities of every body (the ground included, fixed)."""

    def __init__(self, model, index, z, zd=None):
        zero = mpf(0)
        self.X, self.th, self.cs, self.V, self.w = {}, {}, {}, {}, {}
        self.X["ground"], self.th["ground"] = (zero, zero), zero
        self.cs["ground"] = (mpf(1), zero)
        self.V["ground"], self.w["ground"] = (zero, zero), zero
        for b, i in index.items():
            self.X[b] = (z[i], z[i + 1])
            self.th[b] = z[i + 2]
            self.cs[b] = (mpmath.cos(z[i + 2]), mpmath.sin(z[i + 2]))
            if zd is not None:
                self.V[b] = (zd[i], zd[i + 1])
                self.w[b] = zd[i + 2]

    def r(self, b, p):
        """World vector from the origin of ``b`` to its local point ``p``."""
        return _rot(self.cs[b], p)

    def pos(self, b, p):
        r = self.r(b, p)
        return (self.X[b][0] + r[0], self.X[b][1] + r[1])

    def vel(self, b, p):
        r, w = self.r(b, p), self.w[b]
        return (self.V[b][0] - w * r[1], self.V[b][1] + w * r[0])


# --------------------------------------------------------------------------------------
# constraint rows: (value, {column: coefficient}, gamma)
# --------------------------------------------------------------------------------------
def _add(jac, index, body, k, coef):
    """Add ``coef`` to the column ``k`` (0 x, 1 y, 2 theta) of ``body`` (ground: nothing)."""
    if body != "ground":
        col = index[body] + k
        jac[col] = jac.get(col, 0) + coef


def _revolute_rows(st, index, jt, with_gamma):
    a, P, b, Q = jt.a, jt.P, jt.b, jt.Q
    ra, rb = st.r(a, P), st.r(b, Q)
    Pw, Qw = st.pos(a, P), st.pos(b, Q)
    Jra, Jrb = _perp(ra), _perp(rb)
    rows = []
    for k in (0, 1):
        jac = {}
        _add(jac, index, a, k, 1)
        _add(jac, index, a, 2, Jra[k])
        _add(jac, index, b, k, -1)
        _add(jac, index, b, 2, -Jrb[k])
        gamma = None
        if with_gamma:
            gamma = -st.w[a] ** 2 * ra[k] + st.w[b] ** 2 * rb[k]
        rows.append((Pw[k] - Qw[k], jac, gamma))
    return rows


def _line_row(st, index, s, P, g, Q, vloc, with_gamma):
    """Row ``v . (P_w - Q_w)`` with ``v = R(theta_g) vloc`` turning with the guide ``g``."""
    v = st.r(g, vloc)
    Jv = _perp(v)
    rs, rg = st.r(s, P), st.r(g, Q)
    Pw, Qw = st.pos(s, P), st.pos(g, Q)
    d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
    jac = {}
    _add(jac, index, s, 0, v[0])
    _add(jac, index, s, 1, v[1])
    _add(jac, index, s, 2, _dot(v, _perp(rs)))
    _add(jac, index, g, 0, -v[0])
    _add(jac, index, g, 1, -v[1])
    _add(jac, index, g, 2, _dot(Jv, d) - _dot(v, _perp(rg)))
    gamma = None
    if with_gamma:
        ws, wg = st.w[s], st.w[g]
        vP, vQ = st.vel(s, P), st.vel(g, Q)
        dd = (vP[0] - vQ[0], vP[1] - vQ[1])
        # d'' = [terms in zdd] + gd,  v' = wg J v,  v'' = alpha_g J v - wg^2 v
        gd = (-ws ** 2 * rs[0] + wg ** 2 * rg[0], -ws ** 2 * rs[1] + wg ** 2 * rg[1])
        gamma = -wg ** 2 * _dot(v, d) + 2 * wg * _dot(Jv, dd) + _dot(v, gd)
    return (_dot(v, d), jac, gamma)


def _constraint_rows(model, st, index, with_gamma=False):
    rows = []
    for jt in model.joints:
        if jt.kind == "revolute":
            rows.extend(_revolute_rows(st, index, jt, with_gamma))
        else:
            jac = {}
            _add(jac, index, jt.a, 2, 1)
            _add(jac, index, jt.b, 2, -1)
            rows.append((st.th[jt.a] - st.th[jt.b] - jt.offset, jac, mpf(0) if with_gamma else None))
            rows.append(_line_row(st, index, jt.a, jt.P, jt.b, jt.Q, jt.n, with_gamma))
    return rows


def _driver_rows(model, st, index, drivers, with_gamma=False):
    """Rows ``coordinate(driver) - value`` (value, jac, gamma) in the order of ``drivers``."""
    rows = []
    joints = {j.name: j for j in model.joints}
    for name, value in drivers.items():
        if name in model.bodies:
            rows.append((st.th[name] - value, {index[name] + 2: mpf(1)}, mpf(0)))
        else:
            jt = joints[name]
            val, jac, gamma = _line_row(st, index, jt.a, jt.P, jt.b, jt.Q, jt.u, with_gamma)
            rows.append((val - value, jac, gamma))
    return rows


# --------------------------------------------------------------------------------------
# linear algebra
# --------------------------------------------------------------------------------------
def _solve_linear(A, b, what, rel_tol):
    """Solve ``A x = b`` (lists of mpf) by Gaussian elimination with scaled partial pivoting.

    Raises SingularSystemError when a pivot is below ``rel_tol`` times the row scale.
    """
    n = len(A)
    A = [list(row) + [b[i]] for i, row in enumerate(A)]
    scale = [max(abs(x) for x in row[:n]) for row in A]
    for i, s in enumerate(scale):
        if s == 0:
            raise SingularSystemError(f"{what}: row {i} is zero")
    for j in range(n):
        best, p = mpf(0), None
        for i in range(j, n):
            v = abs(A[i][j]) / scale[i]
            if v > best:
                best, p = v, i
        if p is None or best <= rel_tol:
            raise SingularSystemError(f"{what}: numerically singular (column {j})")
        if p != j:
            A[j], A[p] = A[p], A[j]
            scale[j], scale[p] = scale[p], scale[j]
        rowj, piv = A[j], A[j][j]
        nz = [k for k in range(j + 1, n + 1) if rowj[k] != 0]
        for i in range(j + 1, n):
            rowi = A[i]
            if rowi[j] == 0:
                continue
            f = rowi[j] / piv
            for k in nz:
                rowi[k] -= f * rowj[k]
            rowi[j] = mpf(0)
    x = [mpf(0)] * n
    for i in range(n - 1, -1, -1):
        s = A[i][n]
        for k in range(i + 1, n):
            if A[i][k] != 0:
                s -= A[i][k] * x[k]
        x[i] = s / A[i][i]
    return x


def _dense(rows, ncols):
    A = []
    for _val, jac, _g in rows:
        r = [mpf(0)] * ncols
        for col, coef in jac.items():
            r[col] += coef
        A.append(r)
    return A


# --------------------------------------------------------------------------------------
# the solve
# --------------------------------------------------------------------------------------
def _driver_values(model, ev, values, what):
    out = {}
    joints = {j.name: j for j in model.joints}
    for name, v in values.items():
        if name not in model.bodies and not (name in joints and joints[name].kind == "prismatic"):
            raise SpecFormatError(f"{what}: {name!r} is neither a body nor a prismatic joint")
        out[name] = ev.value(v, f"{what}.{name}")
    return out


def solve(spec_path, pose_guess, drivers, rates, params=None, dps=50, max_iter=60):
    """Solve one instant of a mechanism in absolute coordinates.

    Parameters
    ----------
    spec_path : str or Path
        The spec (``.toml`` or ``.json``, schema of ``docs/spec.md``). Its ``[instant]``
        section is not used; the caller gives the state.
    pose_guess : dict
        body -> (x, y, theta): an approximate pose of every moving body (frame origin
        [m] and frame angle [rad]); it picks the assembly branch.
    drivers : dict
        driver -> value: a body's angle [rad] or a prismatic joint's displacement ``s`` [m]
        (``P = Q + s u``). Numbers or expression strings (``"pi/2"``). If the spec has a
        ``[drivers] list`` the keys must be exactly those drivers.
    rates : dict
        driver -> rate [rad/s or m/s], same keys as ``drivers``.
    params : dict, optional
        Parameter overrides, name -> number or expression string.
    dps : int
        Decimal digits wanted; the work is done with ``dps + GUARD_DIGITS``.
    max_iter : int
        Maximum Newton iterations for the position analysis.

    Returns
    -------
    dict
        ``theta``, ``omega``, ``alpha``: body -> angle [rad], angular velocity [rad/s],
        angular acceleration [rad/s^2] (angles stay near the guess: not wrapped);
        ``driver_acc``: driver -> acceleration (the body's alpha, or ``s''`` [m/s^2]);
        ``reactions``: joint name -> (Fx, Fy) for a revolute, (Fx, Fy, Mz) for a prismatic
        joint: what the second-listed body exerts on the first-listed body, world frame
        [N, N m]; a prismatic ``Mz`` is the moment about the slider point ``P``;
        ``kinetic_energy`` [J];
        ``pose``: body -> (x, y, theta); ``velocity``: body -> (xdot, ydot, omega);
        ``acceleration``: body -> (xddot, yddot, alpha) (frame origin);
        ``centre``: body -> world (x, y) of the centre of mass;
        ``driver_pos``, ``driver_rate``: driver -> value, rate;
        ``multipliers``: joint name -> tuple of its Lagrange multipliers;
        ``params``: name -> value. All numbers are mpf carrying ``dps + GUARD_DIGITS``
        digits (compare them inside ``mp.workdps(...)``: mpmath rounds even a unary minus
        to the current global precision).

    Raises
    ------
    ConvergenceError, SingularSystemError, SpecFormatError, ValueError
    """
    with mp.workdps(dps + GUARD_DIGITS):
        model = load_model(spec_path, params)
        ev = model.evaluator
        if set(drivers) != set(rates):
            raise ValueError(f"drivers {sorted(drivers)} and rates {sorted(rates)} differ")
        if model.drivers is not None and set(model.drivers) != set(drivers):
            raise ValueError(f"the spec's drivers are {model.drivers}, got {sorted(drivers)}")
        drv = _driver_values(model, ev, drivers, "drivers")
        rts = _driver_values(model, ev, {k: rates[k] for k in drivers}, "rates")

        index = {b: 3 * i for i, b in enumerate(model.bodies)}
        N = 3 * len(index)
        missing = set(model.bodies) - set(pose_guess)
        if missing:
            raise ValueError(f"pose_guess lacks bodies {sorted(missing)}")
        z = [mpf(0)] * N
        for b, i in index.items():
            g = pose_guess[b]
            for k in range(3):
                z[i + k] = _to_mpf(g[k])

        tol_rel = mpf(10) ** (-(dps + GUARD_DIGITS - 8))

        # ---- position: Newton on constraints + drivers ------------------------------
        def residual(zz):
            st = _State(model, index, zz)
            rows = _constraint_rows(model, st, index) + _driver_rows(model, st, index, drv)
            return rows

        rows = residual(z)
        if len(rows) != N:
            raise SingularSystemError(
                f"{len(rows)} constraint + driver rows for {N} coordinates: not a square system")
        lengths = [abs(x) for p in model.ground.values() for x in p]
        lengths += [abs(x) for b in model.bodies.values() for p in b.points.values() for x in p]
        Lscale = max(lengths + [abs(x) for x in z] + [mpf(1)])
        step_tol = mpf(10) ** (-(dps + 2)) * Lscale
        res_tol = mpf(10) ** (-(dps + 4)) * Lscale

        def rnorm(rr):
            return max(abs(r[0]) for r in rr)

        converged = False
        for _it in range(max_iter):
            r0 = rnorm(rows)
            A = _dense(rows, N)
            dz = _solve_linear(A, [-r[0] for r in rows], "position Newton step", tol_rel)
            t = mpf(1)
            for _ls in range(30):
                z_new = [z[i] + t * dz[i] for i in range(N)]
                rows_new = residual(z_new)
                if rnorm(rows_new) < r0 or r0 <= res_tol:
                    break
                t /= 2
            z, rows = z_new, rows_new
            # Near a dead centre rounding noise in the residual is amplified into the
            # steps by the Jacobian's condition number: a residual deep below the
            # tolerance is converged even when the last step is not below step_tol.
            if rnorm(rows) <= res_tol and (max(abs(x) for x in dz) * t <= step_tol
                                           or rnorm(rows) <= res_tol * mpf(10) ** -6):
                converged = True
                break
        if not converged:
            raise ConvergenceError(
                f"position Newton did not converge in {max_iter} iterations "
                f"(residual {mpmath.nstr(rnorm(rows), 5)})")

        # ---- velocity ---------------------------------------------------------------
        st = _State(model, index, z)
        crow = _constraint_rows(model, st, index)
        drow = _driver_rows(model, st, index, drv)
        A = _dense(crow + drow, N)
        rhs = [mpf(0)] * len(crow) + [rts[k] for k in drv]
        zd = _solve_linear(A, rhs, "velocity analysis", tol_rel)

        # ---- accelerations: KKT -------------------------------------------------------
        st = _State(model, index, z, zd)
        crow = _constraint_rows(model, st, index, with_gamma=True)
        mrows = len(crow)
        C = _dense(crow, N)
        K = N + mrows
        KKT = [[mpf(0)] * K for _ in range(K)]
        Q = _generalized_loads(model, st, index, N)
        for b, i in index.items():
            body = model.bodies[b]
            m, JC = body.m, body.JC
            r = st.r(b, body.c)
            Jr = _perp(r)
            KKT[i][i] += m
            KKT[i + 1][i + 1] += m
            KKT[i][i + 2] += m * Jr[0]
            KKT[i + 1][i + 2] += m * Jr[1]
            KKT[i + 2][i] += m * Jr[0]
            KKT[i + 2][i + 1] += m * Jr[1]
            KKT[i + 2][i + 2] += JC + m * _dot(r, r)
            w2 = st.w[b] ** 2
            Q[i] += m * w2 * r[0]
            Q[i + 1] += m * w2 * r[1]
        for ri in range(mrows):
            for col in range(N):
                if C[ri][col] != 0:
                    KKT[N + ri][col] = C[ri][col]
                    KKT[col][N + ri] = C[ri][col]
        rhs = Q + [-row[2] for row in crow]
        sol = _solve_linear(KKT, rhs, "KKT system (accelerations and multipliers)", tol_rel)
        zdd, lam = sol[:N], sol[N:]

        # ---- outputs ------------------------------------------------------------------
        out = {"theta": {}, "omega": {}, "alpha": {}, "pose": {}, "velocity": {},
               "acceleration": {}, "centre": {}, "driver_acc": {}, "driver_pos": {},
               "driver_rate": {}, "reactions": {}, "multipliers": {}}
        T = mpf(0)
        for b, i in index.items():
            out["theta"][b], out["omega"][b], out["alpha"][b] = z[i + 2], zd[i + 2], zdd[i + 2]
            out["pose"][b] = (z[i], z[i + 1], z[i + 2])
            out["velocity"][b] = (zd[i], zd[i + 1], zd[i + 2])
            out["acceleration"][b] = (zdd[i], zdd[i + 1], zdd[i + 2])
            body = model.bodies[b]
            out["centre"][b] = st.pos(b, body.c)
            vc = st.vel(b, body.c)
            T += (body.m * _dot(vc, vc) + body.JC * st.w[b] ** 2) / 2
        out["kinetic_energy"] = T

        drow = _driver_rows(model, st, index, drv, with_gamma=True)
        for (name, value), (val, jac, gamma) in zip(drv.items(), drow):
            out["driver_pos"][name] = val + value
            out["driver_rate"][name] = mpmath.fsum(c * zd[k] for k, c in jac.items())
            out["driver_acc"][name] = mpmath.fsum(c * zdd[k] for k, c in jac.items()) + gamma

        pos = 0
        for jt in model.joints:
            l1, l2 = lam[pos], lam[pos + 1]
            pos += 2
            out["multipliers"][jt.name] = (l1, l2)
            if jt.kind == "revolute":
                out["reactions"][jt.name] = (-l1, -l2)
            else:
                n = st.r(jt.b, jt.n)
                out["reactions"][jt.name] = (-l2 * n[0], -l2 * n[1], -l1)
        out["params"] = ev.params()
        return out


def _generalized_loads(model, st, index, N):
    """Generalized applied forces ``Q`` (length N) by virtual work."""
    Q = [mpf(0)] * N

    def force(b, p_world_rel, f):
        # force f at the world point X_b + p_world_rel of body b
        if b == "ground":
            return
        i = index[b]
        Q[i] += f[0]
        Q[i + 1] += f[1]
        Q[i + 2] += _cross(p_world_rel, f)

    def moment(b, M):
        if b != "ground":
            Q[index[b] + 2] += M

    def two_point(ld):
        a, P, b, Qp = ld["a"], ld["P"], ld["b"], ld["Q"]
        Pw, Qw = st.pos(a, P), st.pos(b, Qp)
        d = (Pw[0] - Qw[0], Pw[1] - Qw[1])
        return a, st.r(a, P), b, st.r(b, Qp), d

    for ld in model.loads:
        kind = ld["type"]
        if kind == "moment":
            moment(ld["on"], ld["M"])
            moment(ld["reacts"], -ld["M"])
        elif kind == "force":
            b = ld["body"]
            f = ld["f"]
            if ld["frame"] == "body" and b != "ground":
                f = _rot(st.cs[b], f)
            force(b, st.r(b, ld["p"]), f)
        elif kind == "gravity":
            g = ld["g"]
            for b, body in model.bodies.items():
                if body.m != 0:
                    force(b, st.r(b, body.c), (body.m * g[0], body.m * g[1]))
        elif kind in ("spring", "damper"):
            a, ra, b, rb, d = two_point(ld)
            l = mpmath.sqrt(_dot(d, d))
            if kind == "spring":
                if l == 0:
                    if ld["length"] != 0:
                        raise SingularSystemError("spring of non-zero free length has zero length")
                    fa = (-ld["k"] * d[0], -ld["k"] * d[1])  # = 0
                else:
                    tension = ld["k"] * (l - ld["length"])
                    fa = (-tension * d[0] / l, -tension * d[1] / l)
            else:
                if l == 0:
                    raise SingularSystemError("damper of zero length: direction undefined")
                vP, vQ = st.vel(a, ld["P"]), st.vel(b, ld["Q"])
                ldot = _dot(d, (vP[0] - vQ[0], vP[1] - vQ[1])) / l
                tension = ld["c"] * ldot
                fa = (-tension * d[0] / l, -tension * d[1] / l)
            force(a, ra, fa)
            force(b, rb, (-fa[0], -fa[1]))
    return Q
