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
from .expr import ExpressionError, parse_expression, real_value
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


def load_spec(path, overrides=None):
    """Read and validate a spec file; returns the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values before the spec
    is validated, so that a ``--set`` value is checked as if it were in the file.
    """
    path = Path(str(path))
    source = str(path)
    text = _read_text(path, source)
    if path.suffix.lower() == ".json":
        raw = _json_loads(text, source)
    else:
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise _toml_error(exc, text, source) from None
    return parse_spec(raw, source=source, overrides=overrides)


def _line_col(text, pos):
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _read_text(path, source):
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise SpecError("cannot read the spec: it is a folder", source=source,
                        hint="give the path of a .toml or .json file") from None
    except OSError as exc:
        raise SpecError(f"cannot read the spec: {exc.strerror}", source=source,
                        hint="check the path and the file's permissions") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8", "replace")
        line, col = _line_col(before, len(before))
        raise SpecError(f"the file is not UTF-8 text (byte 0x{data[exc.start]:02X})", source=source,
                        where=f"line {line}, column {col}", hint="save the spec as UTF-8") from None
    return text.removeprefix("\ufeff")


_TOML_AT = re.compile(r"\s*\(at (?:line (\d+), column (\d+)|end of document)\)\s*$")


def _toml_error(exc, text, source):
    """A :class:`SpecError` for a TOML syntax error, its position as the location."""
    msg = str(exc)
    m = _TOML_AT.search(msg)
    where = None
    if m:
        msg = msg[: m.start()]
        if m.group(1):
            where = f"line {m.group(1)}, column {m.group(2)}"
        else:
            line, col = _line_col(text, len(text.rstrip()))
            where = f"line {line}, column {col} (end of the file)"
    hint = "fix the TOML syntax there: key = value, strings in quotes, brackets closed"
    dup = re.match(r"Cannot declare \((.*)\) twice", msg)
    if dup:
        name = ".".join(k.strip().strip("'\"") for k in dup.group(1).split(",") if k.strip())
        msg, hint = f"the table [{name}] is declared twice", "merge the two tables or rename one"
    elif msg.startswith("Cannot overwrite a value") or msg.startswith("Cannot mutate immutable namespace"):
        key = re.search(r"\((.*)\)", msg)
        name = ".".join(k.strip().strip("'\"") for k in key.group(1).split(",") if k.strip()) if key else None
        msg = f"the key {name} is defined twice" if name else "a key is defined twice"
        hint = "each key may appear once in a table (an inline table cannot be extended): remove or rename one"
    return SpecError(f"TOML syntax error: {msg}", source=source, where=where, hint=hint)


class _JSONObject(dict):
    """A JSON object that remembers its duplicate keys (plain ``json`` keeps the last)."""

    duplicates = ()


def _json_object(pairs):
    obj = _JSONObject()
    dups = []
    for k, v in pairs:
        if k in obj and k not in dups:
            dups.append(k)
        obj[k] = v
    obj.duplicates = tuple(dups)
    return obj


def _json_duplicate(node, path=""):
    """The field path and key of the first duplicate key in a parsed JSON document."""
    if isinstance(node, _JSONObject):
        if node.duplicates:
            return path, node.duplicates[0]
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in node.items())
    elif isinstance(node, list):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(node))
    else:
        return None
    for sub, v in items:
        found = _json_duplicate(v, sub)
        if found:
            return found
    return None


def _json_loads(text, source):
    try:
        raw = json.loads(text, object_pairs_hook=_json_object)
    except json.JSONDecodeError as exc:
        msg, hint = exc.msg, "fix the JSON syntax there"
        before = text[: exc.pos].rstrip()
        if exc.pos < len(text) and text[exc.pos] in "]}" and before.endswith(","):
            msg, hint = f"trailing comma before {text[exc.pos]!r}", "remove the comma: JSON allows none after the last item"
        elif msg.startswith("Expecting property name enclosed in double quotes"):
            hint = "JSON keys and strings take double quotes, and there is no comma after the last item"
        raise SpecError(f"JSON syntax error: {msg}", source=source, where=f"line {exc.lineno}, column {exc.colno}",
                        hint=hint) from None
    except RecursionError:
        raise SpecError("JSON syntax error: nested too deeply", source=source, hint="check the brackets") from None
    found = _json_duplicate(raw)
    if found:
        path, key = found
        raise SpecError(f"the key {key!r} appears twice in this object (JSON would silently keep the last one)",
                        source=source, where=f"{path}.{key}" if path else key,
                        hint="merge the two entries or rename one")
    return raw


class _Reader:
    """Field access with error messages that name the source and the field path."""

    def __init__(self, source):
        self.source = source

    def error(self, where, message, hint=None):
        return SpecError(message, source=self.source, where=where, hint=hint)

    def table(self, parent, key, where, required=True, hint=None):
        value = parent.get(key)
        if value is None:
            if required:
                raise self.error(where, "required field is missing", hint or f"add {where}; see docs/spec.md")
            return {}
        if not isinstance(value, dict):
            raise self.error(where, f"must be a table, got {_type_name(value)}",
                             hint or "write it as a table: [name] or { key = value }")
        return value

    def known_keys(self, table, allowed, where):
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(allowed)}"
                raise self.error(f"{where}.{key}" if where else key, "unknown key", hint)

    def ident(self, name, where):
        if not isinstance(name, str) or not _IDENT.match(name):
            raise self.error(where, f"{name!r} is not a valid name",
                             "use letters, digits and underscores, not starting with a digit")
        return name


def _type_name(value):
    if isinstance(value, dict):
        return "a table"
    names = {list: "a list", tuple: "a list", str: "a string", bool: "a boolean", int: "a number", float: "a number"}
    return names.get(type(value), type(value).__name__)


def _canonical_hash(raw):
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def parse_spec(raw, source="<spec>", overrides=None):
    """Validate a spec given as a dict (the parsed TOML/JSON) and build the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values first.
    """
    r = _Reader(source)
    if not isinstance(raw, dict):
        raise r.error("top level", f"the spec must be a table at the top level, got {_type_name(raw)}",
                      "see docs/spec.md for the format")
    r.known_keys(raw, _TOP_KEYS, "")
    name = r.ident(raw.get("name"), "name") if "name" in raw else None
    if name is None:
        raise r.error("name", "required field is missing", "add name = \"my_mechanism\"")
    angle_unit = raw.get("angle_unit", "deg")
    if angle_unit not in ("deg", "rad"):
        raise r.error("angle_unit", f"{angle_unit!r} is not an angle unit", "use \"deg\" or \"rad\"")
    to_rad = (lambda v: v * sp.pi / 180) if angle_unit == "deg" else (lambda v: v)
    to_rad_f = (lambda v: math.radians(v)) if angle_unit == "deg" else (lambda v: v)

    symbols, defaults = _parameters(r, raw, overrides)
    at_default_values = {symbols[k]: defaults[k] for k in defaults}

    def expr(value, where):
        """A numeric field: it must be a real finite number at the parameters' values."""
        try:
            e = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint) from None
        v, why = real_value(e, at_default_values)
        if why:
            raise r.error(where, f"{value!r} {why} at the parameters' values", "give a real, finite value")
        return e

    def load_expr(value, where):
        """A load value: may also use the time ``t`` and the state (``phi_<body>``,
        ``dphi_<body>``, ``s_<prismatic joint>``, ``ds_<prismatic joint>``)."""
        state = _state_symbols(raw)
        try:
            return parse_expression(value, {**state, **symbols})
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint or "a load may use parameters, t, phi_BODY, dphi_BODY, s_JOINT, ds_JOINT") from None

    def number(value, where):
        """A numeric value at the instant: a float (expressions evaluated at the defaults)."""
        return real_value(expr(value, where), at_default_values)[0]

    def angle(value, where):
        """An angle at the instant, in rad. In radians, more than a full turn is taken for
        degrees written under angle_unit = "rad" (a silent wrong pose otherwise)."""
        v = number(value, where)
        if angle_unit == "rad" and abs(v) > 2 * math.pi + 1e-9:
            raise r.error(where, f"{v:g} rad is more than a full turn: the angles look like degrees",
                          "set angle_unit = \"deg\", the default, or give the angle in radians")
        return to_rad_f(v)

    def vector(value, where):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise r.error(where, f"must be a pair [x, y], got {_type_name(value)}", "write [x, y]")
        return (expr(value[0], f"{where}[0]"), expr(value[1], f"{where}[1]"))

    def at_defaults(e):
        v, why = real_value(e, at_default_values)
        return v if why is None else math.nan

    ground = {}
    ground_t = r.table(raw, "ground", "ground", required=False)
    r.known_keys(ground_t, ("points",), "ground")
    for pname, xy in r.table(ground_t, "points", "ground.points", required=False).items():
        r.ident(pname, f"ground.points.{pname}")
        ground[pname] = vector(xy, f"ground.points.{pname}")

    bodies = {}
    bodies_t = r.table(raw, "bodies", "bodies", hint="add a [bodies.NAME] table with the points of each moving body")
    if not bodies_t:
        raise r.error("bodies", "a mechanism needs at least one moving body",
                      "add a [bodies.NAME] table with its points")
    for bname, bt in bodies_t.items():
        where = f"bodies.{bname}"
        r.ident(bname, where)
        if bname == GROUND:
            raise r.error(where, "'ground' is reserved for the fixed frame", "rename the body")
        if not isinstance(bt, dict):
            raise r.error(where, f"must be a table, got {_type_name(bt)}",
                          f"write [bodies.{bname}] with points = {{ ... }}")
        r.known_keys(bt, _BODY_KEYS, where)
        points = {}
        points_t = r.table(bt, "points", f"{where}.points", hint="add points = { P = [x, y], ... } in the body's frame")
        for pname, xy in points_t.items():
            r.ident(pname, f"{where}.points.{pname}")
            if pname == "com":
                raise r.error(f"{where}.points.com", "'com' is reserved for the centre of mass", "rename the point")
            points[pname] = vector(xy, f"{where}.points.{pname}")
        if not points:
            raise r.error(f"{where}.points", "a body needs at least one point", "add points = { P = [x, y] }")
        mass = com = inertia = None
        if "mass" in bt:
            mt = r.table(bt, "mass", f"{where}.mass")
            r.known_keys(mt, ("m", "at"), f"{where}.mass")
            if "m" not in mt:
                raise r.error(f"{where}.mass.m", "required field is missing",
                              "give the mass in kg, e.g. mass = { m = 1.5, at = [x, y] }, or leave out mass")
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
                raise r.error(f"{where}.inertia.J", "required field is missing",
                              "give the moment of inertia in kg m^2, e.g. inertia = { J = 0.01, about = \"com\" }")
            J = expr(it["J"], f"{where}.inertia.J")
            Jv = at_defaults(J)
            if not math.isfinite(Jv) or Jv < 0:
                raise r.error(f"{where}.inertia.J", f"moment of inertia must be non-negative and finite, got {Jv:g}",
                              "give J >= 0 in kg m^2, or leave out inertia")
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
            raise r.error(where, f"{value!r} is not a point reference", "write \"body.point\", e.g. \"ground.A\"")
        b, p = value.split(".")
        if b == GROUND:
            if p not in ground:
                raise r.error(where, f"the ground has no point {p!r}",
                              f"ground points: {', '.join(ground) or 'none'}")
        elif b not in bodies:
            close = difflib.get_close_matches(b, list(bodies), n=1)
            raise r.error(where, f"unknown body {b!r}",
                          f"did you mean {close[0]!r}?" if close else f"bodies: ground, {', '.join(bodies)}")
        elif p not in bodies[b].points:
            raise r.error(where, f"body {b!r} has no point {p!r}",
                          f"points: {', '.join(bodies[b].points)}")
        return PointRef(b, p)

    joints = []
    joints_l = raw.get("joints")
    if not isinstance(joints_l, list) or not joints_l:
        raise r.error("joints", "required: a list of [[joints]]",
                      "add [[joints]] tables, e.g. revolute = [\"ground.A\", \"crank.A\"]")
    names = set()
    for i, jt in enumerate(joints_l):
        where = f"joints[{i}]"
        if not isinstance(jt, dict):
            raise r.error(where, f"must be a table, got {_type_name(jt)}", "write [[joints]] tables")
        kinds = [k for k in ("revolute", "prismatic") if k in jt]
        if len(kinds) != 1:
            r.known_keys(jt, ("name", "revolute", "prismatic", "axis", "angle"), where)
            raise r.error(where, "a joint needs exactly one of 'revolute' or 'prismatic'",
                          "write revolute = [\"a.P\", \"b.Q\"] or prismatic = [\"slider.P\", \"guide.Q\"]")
        kind = kinds[0]
        r.known_keys(jt, ("name", kind) + (("axis", "angle") if kind == "prismatic" else ()), where)
        jname = r.ident(jt.get("name", f"j{i + 1}"), f"{where}.name")
        if jname in names or jname in bodies:
            other = f"the body {jname!r}" if jname in bodies else f"joints[{[j.name for j in joints].index(jname)}]"
            raise r.error(f"{where}.name", f"duplicate name {jname!r}: {other} has it too",
                          "rename the joint: joint names must differ from each other and from body names")
        names.add(jname)
        pair = jt[kind]
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(f"{where}.{kind}", "must be a list of two point references",
                          "write [\"a.P\", \"b.Q\"]")
        first = pointref(pair[0], f"{where}.{kind}[0]")
        second = pointref(pair[1], f"{where}.{kind}[1]")
        if first.body == second.body:
            raise r.error(f"{where}.{kind}", f"joins body {first.body!r} to itself",
                          "a joint connects points of two different bodies, or of a body and the ground")
        axis = None
        offset = sp.Integer(0)
        if kind == "prismatic":
            if "axis" not in jt:
                raise r.error(f"{where}.axis", "required field is missing", "the sliding direction in the guide's frame, e.g. [1, 0]")
            ax = vector(jt["axis"], f"{where}.axis")
            axv = [at_defaults(a) for a in ax]
            if math.hypot(*axv) == 0:
                raise r.error(f"{where}.axis", "the prismatic axis has zero length",
                              "give the sliding direction in the guide's frame, e.g. [1, 0]")
            norm = sp.sqrt(ax[0] ** 2 + ax[1] ** 2)
            axis = tuple(sp.simplify(a / norm) for a in ax)
            offset_e = expr(jt.get("angle", 0), f"{where}.angle")
            if angle_unit == "rad" and abs(at_defaults(offset_e)) > 2 * math.pi + 1e-9:
                raise r.error(f"{where}.angle", f"{at_defaults(offset_e):g} rad is more than a full turn: "
                              "the angle looks like degrees", "set angle_unit = \"deg\", the default, or give it in radians")
            offset = to_rad(offset_e)
        joints.append(Joint(jname, kind, first, second, axis, offset))

    loads = []
    loads_l = raw.get("loads", [])
    if not isinstance(loads_l, list):
        raise r.error("loads", "must be a list of [[loads]]")
    for i, lt in enumerate(loads_l):
        where = f"loads[{i}]"
        if not isinstance(lt, dict):
            raise r.error(where, f"must be a table, got {_type_name(lt)}", "write [[loads]] tables")
        kinds = [k for k in _LOAD_KINDS if k in lt]
        if len(kinds) != 1:
            if not kinds:
                r.known_keys(lt, tuple(dict.fromkeys(k for keys in _LOAD_KEYS.values() for k in keys)), where)
            raise r.error(where, f"a load needs exactly one of {', '.join(_LOAD_KINDS)}",
                          "write one load per [[loads]] table")
        kind = kinds[0]
        r.known_keys(lt, _LOAD_KEYS[kind], where)
        if kind == "moment":
            on = lt.get("on")
            if on not in bodies:
                if on is None:
                    raise r.error(f"{where}.on", "required field is missing", "name the body it acts on: on = \"BODY\"")
                raise r.error(f"{where}.on", f"unknown body {on!r}", _did_you_mean(on, bodies))
            reacts = lt.get("reacts", GROUND)
            if reacts != GROUND and reacts not in bodies:
                raise r.error(f"{where}.reacts", f"unknown body {reacts!r}", _did_you_mean(reacts, [GROUND, *bodies]))
            if reacts == on:
                raise r.error(f"{where}.reacts", "a moment cannot react on the body it acts on",
                              "name another body, or leave out reacts for the ground")
            loads.append(Moment(load_expr(lt["moment"], f"{where}.moment"), on, reacts))
        elif kind == "force":
            if "at" not in lt:
                raise r.error(f"{where}.at", "required field is missing", "name the point it acts at: at = \"body.P\"")
            at = pointref(lt["at"], f"{where}.at")
            frame = lt.get("frame", "world")
            if frame not in ("world", "body"):
                raise r.error(f"{where}.frame", f"{frame!r} is not a frame", "use \"world\" or \"body\"")
            if not isinstance(lt["force"], (list, tuple)) or len(lt["force"]) != 2:
                raise r.error(f"{where}.force", "must be a pair [fx, fy]", "write force = [fx, fy] in N")
            fx, fy = (load_expr(lt["force"][k], f"{where}.force[{k}]") for k in (0, 1))
            if at.body == GROUND:
                raise r.error(f"{where}.at", "a force on the ground does no work", "apply it to a moving body")
            loads.append(Force(fx, fy, at, frame))
        elif kind == "gravity":
            gx, gy = vector(lt["gravity"], f"{where}.gravity")
            loads.append(Gravity(gx, gy))
        else:
            pair = lt[kind]
            if not isinstance(pair, list) or len(pair) != 2:
                raise r.error(f"{where}.{kind}", "must be a list of two point references", "write [\"a.P\", \"b.Q\"]")
            a = pointref(pair[0], f"{where}.{kind}[0]")
            b = pointref(pair[1], f"{where}.{kind}[1]")
            if kind == "spring":
                if "k" not in lt:
                    raise r.error(f"{where}.k", "required field is missing", "give the stiffness in N/m: k = ...")
                loads.append(Spring(a, b, expr(lt["k"], f"{where}.k"), expr(lt.get("length", 0), f"{where}.length")))
            else:
                if "c" not in lt:
                    raise r.error(f"{where}.c", "required field is missing", "give the damping in N s/m: c = ...")
                loads.append(Damper(a, b, expr(lt["c"], f"{where}.c")))

    drivers_t = r.table(raw, "drivers", "drivers", hint="add [drivers] list = [...], the driving bodies or prismatic joints")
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
            raise r.error(where, f"driver {d!r} is listed twice", "list each driver once")

    inst_t = r.table(raw, "instant", "instant", hint="add [instant] with the drivers' angles (or displacements) and guesses")
    r.known_keys(inst_t, ("angles", "displacements", "guess", "rates"), "instant")
    angles_t = r.table(inst_t, "angles", "instant.angles", required=False)
    disp_t = r.table(inst_t, "displacements", "instant.displacements", required=False)
    guess_t = r.table(inst_t, "guess", "instant.guess", required=False)
    rates_t = r.table(inst_t, "rates", "instant.rates", required=False)
    dvals, rates = {}, {}
    for d in drivers:
        table, tname = (angles_t, "angles") if d.kind == "angle" else (disp_t, "displacements")
        if d.name not in table:
            raise r.error(f"instant.{tname}.{d.name}", "required: the driver's value at the instant",
                          f"add {d.name} = ... to {tname} under [instant]")
        if d.kind == "angle":
            dvals[d.name] = angle(table[d.name], f"instant.{tname}.{d.name}")
        else:
            dvals[d.name] = number(table[d.name], f"instant.{tname}.{d.name}")
        rates[d.name] = number(rates_t.get(d.name, 0), f"instant.rates.{d.name}")
    for key, tname, kind in [(k, "angles", "angle") for k in angles_t] + [(k, "displacements", "displacement") for k in disp_t]:
        if key not in dvals:
            raise r.error(f"instant.{tname}.{key}", f"{key!r} is not a driver", "give dependent coordinates under instant.guess")
    for key in rates_t:
        if key not in dvals:
            raise r.error(f"instant.rates.{key}", f"{key!r} is not a driver", "rates are given for the drivers only")
    guess = {}
    for key, value in guess_t.items():
        if key in bodies:
            guess[key] = angle(value, f"instant.guess.{key}")
        elif key in jointmap and jointmap[key].kind == "prismatic":
            guess[key] = number(value, f"instant.guess.{key}")
        else:
            coords = list(bodies) + [j for j in jointmap if jointmap[j].kind == "prismatic"]
            close = difflib.get_close_matches(str(key), coords, n=1)
            raise r.error(f"instant.guess.{key}", f"unknown coordinate {key!r}",
                          f"did you mean {close[0]!r}?" if close else
                          "a body (its angle) or a prismatic joint (its displacement)")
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


def _state_symbols(raw):
    """The time and state symbols a load expression may use (same names and assumptions
    as the derivation's coordinates and rates)."""
    names = ["t"]
    bodies = raw.get("bodies") if isinstance(raw.get("bodies"), dict) else {}
    for b in bodies:
        names += [f"phi_{b}", f"dphi_{b}"]
    joints = raw.get("joints") if isinstance(raw.get("joints"), list) else []
    for i, j in enumerate(joints):
        if isinstance(j, dict) and "prismatic" in j:
            name = j.get("name", f"j{i + 1}")
            names += [f"s_{name}", f"ds_{name}"]
    return {n: sp.Symbol(n, real=True) for n in names}


def _did_you_mean(name, names):
    close = difflib.get_close_matches(str(name), list(names), n=1)
    return f"did you mean {close[0]!r}?" if close else f"one of {', '.join(names)}"


def _parameters(r, raw, overrides=None):
    """Parameter symbols and their default values, resolving expressions between them.
    ``overrides`` (name -> number) replace the values of existing parameters."""
    table = r.table(raw, "parameters", "parameters", required=False)
    if overrides:
        table = {**table, **{k: v for k, v in overrides.items() if k in table}}
    symbols = {}
    for name in table:
        r.ident(name, f"parameters.{name}")
        if name in ("pi", "t") or name in ("sqrt", "sin", "cos", "tan", "atan2", "abs"):
            raise r.error(f"parameters.{name}", f"{name!r} is a reserved name", "rename the parameter")
        if name in _state_symbols(raw):
            raise r.error(f"parameters.{name}", f"{name!r} is the name of a coordinate or rate",
                          "rename the parameter")
        symbols[name] = sp.Symbol(name, real=True)
    exprs = {}
    for name, value in table.items():
        try:
            exprs[name] = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc), exc.hint) from None
    defaults = {}
    visiting = []

    def resolve(name):
        if name in defaults:
            return defaults[name]
        if name in visiting:
            cycle = " -> ".join(visiting[visiting.index(name):] + [name])
            raise r.error(f"parameters.{name}", f"parameters defined in a cycle: {cycle}",
                          "give one of them a number")
        visiting.append(name)
        e = exprs[name]
        sub = {symbols[d.name]: resolve(d.name) for d in e.free_symbols}
        visiting.pop()
        v, why = real_value(e, sub)
        if why:
            raise r.error(f"parameters.{name}", f"{table[name]!r} {why}", "give a real, finite value")
        defaults[name] = v
        return v

    for name in table:
        resolve(name)
    return symbols, defaults
