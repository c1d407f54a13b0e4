"""Reading and validating a mechanism spec (TOML or JSON) into a :class:`~reducedmech.model.Model`.

The format is documented in ``docs/spec.md``. Every error is a :class:`SpecError` that
names the file and the field path (or line and column for a syntax error).
"""

import difflib
import hashlib
import json
import math
import re
import tomllib
from importlib import resources
from pathlib import Path

import sympy as sp

from .errors import SpecError
from .expr import ExpressionError, parse_expression
from .model import (
    GROUND,
    Body,
    Damper,
    Driver,
    Force,
    Gravity,
    Instant,
    Joint,
    Model,
    Moment,
    PointRef,
    Spring,
)

__all__ = ["load_spec", "parse_spec", "bundled_spec", "BUNDLED"]

BUNDLED = ("paper_fivebar", "fourbar", "slider_crank", "slider_2dof")
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TOP_KEYS = ("name", "description", "angle_unit", "parameters", "ground", "bodies", "joints", "loads", "drivers", "instant")
_BODY_KEYS = ("points", "mass", "inertia")
_LOAD_KINDS = ("moment", "force", "gravity", "spring", "damper")
_LOAD_KEYS = {
    "moment": ("moment", "on", "reacts"),
    "force": ("force", "at", "frame"),
    "gravity": ("gravity",),
    "spring": ("spring", "k", "length"),
    "damper": ("damper", "c"),
}


def bundled_spec(name="paper_fivebar"):
    """Path of a bundled example spec (package data)."""
    if name not in BUNDLED:
        raise SpecError(f"no bundled example {name!r}", hint=f"choose one of {', '.join(BUNDLED)}")
    return resources.files("reducedmech.examples").joinpath(f"{name}.toml")


def load_spec(path):
    """Read and validate a spec file; returns the :class:`Model`."""
    path = Path(str(path))
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read the spec ({exc.strerror})", source=source) from None
    if path.suffix.lower() == ".json":
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise SpecError(
                f"JSON syntax error: {exc.msg}", source=source, where=f"line {exc.lineno}, column {exc.colno}"
            ) from None
    else:
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"TOML syntax error: {exc}", source=source) from None
    return parse_spec(raw, source=source)


class _Reader:
    """Field access with error messages that name the source and the field path."""

    def __init__(self, source):
        self.source = source

    def error(self, where, message, hint=None):
        return SpecError(message, source=self.source, where=where, hint=hint)

    def table(self, parent, key, where, required=True):
        value = parent.get(key)
        if value is None:
            if required:
                raise self.error(where, "required field is missing")
            return {}
        if not isinstance(value, dict):
            raise self.error(where, f"must be a table, got {type(value).__name__}")
        return value

    def known_keys(self, table, allowed, where):
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(allowed)}"
                raise self.error(f"{where}.{key}" if where else key, "unknown key", hint)

    def ident(self, name, where):
        if not isinstance(name, str) or not _IDENT.match(name):
            raise self.error(where, f"{name!r} is not a valid name (letters, digits, underscore)")
        return name


def _canonical_hash(raw):
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def parse_spec(raw, source="<spec>"):
    """Validate a spec given as a dict (the parsed TOML/JSON) and build the :class:`Model`."""
    r = _Reader(source)
    if not isinstance(raw, dict):
        raise r.error(None, "the spec must be a table at the top level")
    r.known_keys(raw, _TOP_KEYS, "")
    name = r.ident(raw.get("name"), "name") if "name" in raw else None
    if name is None:
        raise r.error("name", "required field is missing", "add name = \"my_mechanism\"")
    angle_unit = raw.get("angle_unit", "deg")
    if angle_unit not in ("deg", "rad"):
        raise r.error("angle_unit", f"{angle_unit!r} is not an angle unit", "use \"deg\" or \"rad\"")
    to_rad = (lambda v: v * sp.pi / 180) if angle_unit == "deg" else (lambda v: v)
    to_rad_f = (lambda v: math.radians(v)) if angle_unit == "deg" else (lambda v: v)

    symbols, defaults = _parameters(r, raw)

    def expr(value, where):
        try:
            return parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(where, str(exc)) from None

    def number(value, where):
        """A numeric value at the instant: a float (expressions evaluated at the defaults)."""
        e = expr(value, where)
        v = float(e.subs({symbols[k]: defaults[k] for k in defaults}).evalf())
        if not math.isfinite(v):
            raise r.error(where, f"{value!r} is not a finite number")
        return v

    def vector(value, where):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise r.error(where, "must be a pair [x, y]")
        return (expr(value[0], f"{where}[0]"), expr(value[1], f"{where}[1]"))

    def at_defaults(e):
        return float(sp.sympify(e).subs({symbols[k]: defaults[k] for k in defaults}).evalf())

    ground = {}
    ground_t = r.table(raw, "ground", "ground", required=False)
    r.known_keys(ground_t, ("points",), "ground")
    for pname, xy in r.table(ground_t, "points", "ground.points", required=False).items():
        r.ident(pname, f"ground.points.{pname}")
        ground[pname] = vector(xy, f"ground.points.{pname}")

    bodies = {}
    bodies_t = r.table(raw, "bodies", "bodies")
    if not bodies_t:
        raise r.error("bodies", "a mechanism needs at least one moving body")
    for bname, bt in bodies_t.items():
        where = f"bodies.{bname}"
        r.ident(bname, where)
        if bname == GROUND:
            raise r.error(where, "'ground' is reserved for the fixed frame", "rename the body")
        if not isinstance(bt, dict):
            raise r.error(where, "must be a table")
        r.known_keys(bt, _BODY_KEYS, where)
        points = {}
        for pname, xy in r.table(bt, "points", f"{where}.points").items():
            r.ident(pname, f"{where}.points.{pname}")
            if pname == "com":
                raise r.error(f"{where}.points.com", "'com' is reserved for the centre of mass")
            points[pname] = vector(xy, f"{where}.points.{pname}")
        if not points:
            raise r.error(f"{where}.points", "a body needs at least one point")
        mass = com = inertia = None
        if "mass" in bt:
            mt = r.table(bt, "mass", f"{where}.mass")
            r.known_keys(mt, ("m", "at"), f"{where}.mass")
            if "m" not in mt:
                raise r.error(f"{where}.mass.m", "required field is missing")
            mass = expr(mt["m"], f"{where}.mass.m")
            mv = at_defaults(mass)
            if not math.isfinite(mv) or mv <= 0:
                raise r.error(f"{where}.mass.m", f"mass must be positive and finite, got {mv:g}",
                              "leave out mass for a massless body")
            at = mt.get("at", [0, 0])
            if isinstance(at, str):
                if at not in points:
                    raise r.error(f"{where}.mass.at", f"body {bname!r} has no point {at!r}",
                                  f"points: {', '.join(points)}")
                com = points[at]
            else:
                com = vector(at, f"{where}.mass.at")
        if "inertia" in bt:
            it = r.table(bt, "inertia", f"{where}.inertia")
            r.known_keys(it, ("J", "about"), f"{where}.inertia")
            if "J" not in it:
                raise r.error(f"{where}.inertia.J", "required field is missing")
            J = expr(it["J"], f"{where}.inertia.J")
            Jv = at_defaults(J)
            if not math.isfinite(Jv) or Jv < 0:
                raise r.error(f"{where}.inertia.J", f"moment of inertia must be non-negative and finite, got {Jv:g}")
            about = it.get("about", "com")
            if about != "com":
                if about not in points:
                    raise r.error(f"{where}.inertia.about", f"body {bname!r} has no point {about!r}",
                                  f"use \"com\" or one of {', '.join(points)}")
                if mass is not None:
                    px, py = points[about]
                    J = J - mass * ((px - com[0]) ** 2 + (py - com[1]) ** 2)
                    if at_defaults(J) < -1e-12 * max(Jv, 1e-300):
                        raise r.error(f"{where}.inertia.J",
                                      f"J about {about} is smaller than m*d^2 to the centre: J_C would be {at_defaults(J):g}",
                                      "check the mass, the centre or J")
            elif mass is None:
                pass  # a rotor: inertia without mass
            inertia = J
        bodies[bname] = Body(bname, points, mass, com, inertia)

    def pointref(value, where):
        if not isinstance(value, str) or value.count(".") != 1:
            raise r.error(where, f"{value!r} is not a point reference", "write \"body.point\"")
        b, p = value.split(".")
        if b == GROUND:
            if p not in ground:
                raise r.error(where, f"the ground has no point {p!r}",
                              f"ground points: {', '.join(ground) or 'none'}")
        elif b not in bodies:
            close = difflib.get_close_matches(b, list(bodies), n=1)
            raise r.error(where, f"unknown body {b!r}", f"did you mean {close[0]!r}?" if close else None)
        elif p not in bodies[b].points:
            raise r.error(where, f"body {b!r} has no point {p!r}",
                          f"points: {', '.join(bodies[b].points)}")
        return PointRef(b, p)

    joints = []
    joints_l = raw.get("joints")
    if not isinstance(joints_l, list) or not joints_l:
        raise r.error("joints", "required: a list of [[joints]]")
    names = set()
    for i, jt in enumerate(joints_l):
        where = f"joints[{i}]"
        if not isinstance(jt, dict):
            raise r.error(where, "must be a table")
        kinds = [k for k in ("revolute", "prismatic") if k in jt]
        if len(kinds) != 1:
            raise r.error(where, "a joint needs exactly one of 'revolute' or 'prismatic'")
        kind = kinds[0]
        r.known_keys(jt, ("name", kind) + (("axis", "angle") if kind == "prismatic" else ()), where)
        jname = r.ident(jt.get("name", f"j{i + 1}"), f"{where}.name")
        if jname in names or jname in bodies:
            raise r.error(f"{where}.name", f"duplicate name {jname!r}", "joint names must differ from each other and from body names")
        names.add(jname)
        pair = jt[kind]
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(f"{where}.{kind}", "must be a list of two point references [\"a.P\", \"b.Q\"]")
        first = pointref(pair[0], f"{where}.{kind}[0]")
        second = pointref(pair[1], f"{where}.{kind}[1]")
        if first.body == second.body:
            raise r.error(f"{where}.{kind}", f"joins body {first.body!r} to itself")
        axis = None
        offset = sp.Integer(0)
        if kind == "prismatic":
            if "axis" not in jt:
                raise r.error(f"{where}.axis", "required field is missing", "the sliding direction in the guide's frame, e.g. [1, 0]")
            ax = vector(jt["axis"], f"{where}.axis")
            axv = [at_defaults(a) for a in ax]
            if math.hypot(*axv) == 0:
                raise r.error(f"{where}.axis", "the prismatic axis has zero length")
            norm = sp.sqrt(ax[0] ** 2 + ax[1] ** 2)
            axis = tuple(sp.simplify(a / norm) for a in ax)
            offset = to_rad(expr(jt.get("angle", 0), f"{where}.angle"))
        joints.append(Joint(jname, kind, first, second, axis, offset))

    loads = []
    loads_l = raw.get("loads", [])
    if not isinstance(loads_l, list):
        raise r.error("loads", "must be a list of [[loads]]")
    for i, lt in enumerate(loads_l):
        where = f"loads[{i}]"
        if not isinstance(lt, dict):
            raise r.error(where, "must be a table")
        kinds = [k for k in _LOAD_KINDS if k in lt]
        if len(kinds) != 1:
            raise r.error(where, f"a load needs exactly one of {', '.join(_LOAD_KINDS)}")
        kind = kinds[0]
        r.known_keys(lt, _LOAD_KEYS[kind], where)
        if kind == "moment":
            on = lt.get("on")
            if on not in bodies:
                raise r.error(f"{where}.on", f"unknown body {on!r}" if on else "required field is missing")
            reacts = lt.get("reacts", GROUND)
            if reacts != GROUND and reacts not in bodies:
                raise r.error(f"{where}.reacts", f"unknown body {reacts!r}")
            if reacts == on:
                raise r.error(f"{where}.reacts", "a moment cannot react on the body it acts on")
            loads.append(Moment(expr(lt["moment"], f"{where}.moment"), on, reacts))
        elif kind == "force":
            if "at" not in lt:
                raise r.error(f"{where}.at", "required field is missing")
            at = pointref(lt["at"], f"{where}.at")
            frame = lt.get("frame", "world")
            if frame not in ("world", "body"):
                raise r.error(f"{where}.frame", f"{frame!r} is not a frame", "use \"world\" or \"body\"")
            fx, fy = vector(lt["force"], f"{where}.force")
            if at.body == GROUND:
                raise r.error(f"{where}.at", "a force on the ground does no work", "apply it to a moving body")
            loads.append(Force(fx, fy, at, frame))
        elif kind == "gravity":
            gx, gy = vector(lt["gravity"], f"{where}.gravity")
            loads.append(Gravity(gx, gy))
        else:
            pair = lt[kind]
            if not isinstance(pair, list) or len(pair) != 2:
                raise r.error(f"{where}.{kind}", "must be a list of two point references")
            a = pointref(pair[0], f"{where}.{kind}[0]")
            b = pointref(pair[1], f"{where}.{kind}[1]")
            if kind == "spring":
                if "k" not in lt:
                    raise r.error(f"{where}.k", "required field is missing")
                loads.append(Spring(a, b, expr(lt["k"], f"{where}.k"), expr(lt.get("length", 0), f"{where}.length")))
            else:
                if "c" not in lt:
                    raise r.error(f"{where}.c", "required field is missing")
                loads.append(Damper(a, b, expr(lt["c"], f"{where}.c")))

    drivers_t = r.table(raw, "drivers", "drivers")
    r.known_keys(drivers_t, ("list",), "drivers")
    dlist = drivers_t.get("list")
    if not isinstance(dlist, list) or not dlist:
        raise r.error("drivers.list", "required: the list of driver names", "a body's name (its angle) or a prismatic joint's name")
    jointmap = {j.name: j for j in joints}
    drivers = []
    for i, d in enumerate(dlist):
        where = f"drivers.list[{i}]"
        if d in bodies:
            drivers.append(Driver(d, "angle"))
        elif d in jointmap and jointmap[d].kind == "prismatic":
            drivers.append(Driver(d, "displacement"))
        elif d in jointmap:
            raise r.error(where, f"{d!r} is a revolute joint", "name the body whose angle drives, or a prismatic joint")
        else:
            close = difflib.get_close_matches(str(d), list(bodies) + list(jointmap), n=1)
            raise r.error(where, f"unknown driver {d!r}", f"did you mean {close[0]!r}?" if close else "a body or prismatic joint name")
        if d in [x.name for x in drivers[:-1]]:
            raise r.error(where, f"driver {d!r} is listed twice")

    inst_t = r.table(raw, "instant", "instant")
    r.known_keys(inst_t, ("angles", "displacements", "guess", "rates"), "instant")
    angles_t = r.table(inst_t, "angles", "instant.angles", required=False)
    disp_t = r.table(inst_t, "displacements", "instant.displacements", required=False)
    guess_t = r.table(inst_t, "guess", "instant.guess", required=False)
    rates_t = r.table(inst_t, "rates", "instant.rates", required=False)
    dvals, rates = {}, {}
    for d in drivers:
        table, tname = (angles_t, "angles") if d.kind == "angle" else (disp_t, "displacements")
        if d.name not in table:
            raise r.error(f"instant.{tname}.{d.name}", "required: the driver's value at the instant")
        v = number(table[d.name], f"instant.{tname}.{d.name}")
        dvals[d.name] = to_rad_f(v) if d.kind == "angle" else v
        rates[d.name] = number(rates_t.get(d.name, 0), f"instant.rates.{d.name}")
    for key, tname, kind in [(k, "angles", "angle") for k in angles_t] + [(k, "displacements", "displacement") for k in disp_t]:
        if key not in dvals:
            raise r.error(f"instant.{tname}.{key}", f"{key!r} is not a driver", "give dependent coordinates under instant.guess")
    for key in rates_t:
        if key not in dvals:
            raise r.error(f"instant.rates.{key}", f"{key!r} is not a driver", "rates are given for the drivers only")
    guess = {}
    for key, value in guess_t.items():
        v = number(value, f"instant.guess.{key}")
        if key in bodies:
            guess[key] = to_rad_f(v)
        elif key in jointmap and jointmap[key].kind == "prismatic":
            guess[key] = v
        else:
            raise r.error(f"instant.guess.{key}", f"unknown coordinate {key!r}", "a body (its angle) or a prismatic joint (its displacement)")
        if key in dvals:
            raise r.error(f"instant.guess.{key}", f"{key!r} is a driver", "give its value under instant.angles or instant.displacements")

    return Model(
        name=name,
        source=source,
        description=str(raw.get("description", "")),
        parameters=tuple(symbols[k] for k in symbols),
        defaults=dict(defaults),
        ground=ground,
        bodies=bodies,
        joints=tuple(joints),
        loads=tuple(loads),
        drivers=tuple(drivers),
        instant=Instant(dvals, guess, rates),
        spec_hash=_canonical_hash(raw),
        angle_unit=angle_unit,
    )


def _parameters(r, raw):
    """Parameter symbols and their default values, resolving expressions between them."""
    table = r.table(raw, "parameters", "parameters", required=False)
    symbols = {}
    for name in table:
        r.ident(name, f"parameters.{name}")
        if name in ("pi", "t") or name in ("sqrt", "sin", "cos", "tan", "atan2", "abs"):
            raise r.error(f"parameters.{name}", f"{name!r} is a reserved name")
        symbols[name] = sp.Symbol(name, real=True)
    exprs = {}
    for name, value in table.items():
        try:
            exprs[name] = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc)) from None
    defaults = {}
    visiting = []

    def resolve(name):
        if name in defaults:
            return defaults[name]
        if name in visiting:
            cycle = " -> ".join(visiting[visiting.index(name):] + [name])
            raise r.error(f"parameters.{name}", f"parameters defined in a cycle: {cycle}")
        visiting.append(name)
        e = exprs[name]
        sub = {symbols[d.name]: resolve(d.name) for d in e.free_symbols}
        visiting.pop()
        v = float(e.subs(sub).evalf())
        if not math.isfinite(v):
            raise r.error(f"parameters.{name}", f"evaluates to {v}, not a finite number")
        defaults[name] = v
        return v

    for name in table:
        resolve(name)
    return symbols, defaults
