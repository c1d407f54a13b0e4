"""Reading a spec file (``docs/spec.md`` schema) into the reference's own evaluated model:
bodies, joints, loads and the driver list, every number an mpf."""

import decimal
import json
import tomllib
from pathlib import Path

import mpmath
from mpmath import mp, mpf

from .errors import SpecFormatError
from .evaluator import Evaluator

__all__ = ["Body", "Joint", "Model", "load_model"]


class Body:
    """A body: points (body frame), mass ``m`` at ``c`` (body frame), ``JC`` about ``c``."""

    def __init__(self, name, points, m, c, JC):
        self.name, self.points, self.m, self.c, self.JC = name, points, m, c, JC


class Joint:
    """A joint: ``kind`` 'revolute', 'prismatic' or 'gear', ``a.P`` first, ``b.Q`` second
    (``refs`` the two references as written).

    For a prismatic joint ``u`` is the unit axis and ``n = J u`` its normal, both in the
    guide's (second body's) frame, and ``offset`` the fixed angle [rad]. For a gear
    ``P`` and ``Q`` are the centres, ``ratio`` the signed ratio, ``carrier`` the body
    both turn on, ``alpha`` the pressure angle and ``offset`` the angle of the row [rad].
    """

    def __init__(self, kind, name, a, P, b, Q, u=None, offset=None, refs=None, ratio=None, carrier=None,
                 alpha=None):
        self.kind, self.name, self.a, self.P, self.b, self.Q = kind, name, a, P, b, Q
        self.u, self.offset = u, offset
        self.n = None if u is None else (-u[1], u[0])
        self.refs, self.ratio, self.carrier, self.alpha = refs, ratio, carrier, alpha
        self.pins = None  # a gear's two revolute joints pinning its centres to the carrier

    @property
    def rows(self):
        """The number of constraint rows (and multipliers)."""
        return 1 if self.kind == "gear" else 2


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
        kinds = [k for k in ("revolute", "prismatic", "gear") if k in j]
        if len(kinds) != 1:
            raise SpecFormatError(f"{where}: needs exactly one of revolute, prismatic, gear")
        kind = kinds[0]
        refs = j[kind]
        if not isinstance(refs, list) or len(refs) != 2:
            raise SpecFormatError(f"{where}: expected two point references")
        a, P = model.point(refs[0], where)
        b, Q = model.point(refs[1], where)
        if a == b:
            raise SpecFormatError(f"{where}: a joint needs two different bodies")
        if kind == "revolute":
            model.joints.append(Joint(kind, name, a, P, b, Q, refs=tuple(refs)))
        elif kind == "gear":
            if "ratio" not in j:
                raise SpecFormatError(f"{where}.ratio: missing")
            ratio = ev.value(j["ratio"], f"{where}.ratio")
            if ratio == 0 or ratio == -1:
                raise SpecFormatError(f"{where}.ratio: {ratio} is not a gear ratio")
            carrier = j.get("carrier", "ground")
            if carrier != "ground" and carrier not in model.bodies:
                raise SpecFormatError(f"{where}.carrier: unknown body {carrier!r}")
            alpha = ev.value(j["pressure_angle"], f"{where}.pressure_angle") * angle_scale \
                if "pressure_angle" in j else mp.pi / 9
            off = ev.value(j.get("offset", 0), f"{where}.offset") * angle_scale
            model.joints.append(Joint(kind, name, a, P, b, Q, offset=off, refs=tuple(refs), ratio=ratio,
                                      carrier=carrier, alpha=alpha))
        else:
            ux, uy = ev.vec(j.get("axis"), f"{where}.axis")
            norm = mpmath.sqrt(ux * ux + uy * uy)
            if norm == 0:
                raise SpecFormatError(f"{where}.axis: zero axis")
            off = ev.value(j.get("angle", 0), f"{where}.angle") * angle_scale
            model.joints.append(Joint(kind, name, a, P, b, Q, (ux / norm, uy / norm), off, refs=tuple(refs)))
    names = [j.name for j in model.joints]
    if len(set(names)) != len(names):
        raise SpecFormatError("joints: duplicate joint names")
    for jt in model.joints:
        if jt.kind == "gear":
            jt.pins = tuple(_gear_pin(model, jt, centre) for centre in jt.refs)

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


def _gear_pin(model, gear, centre):
    """The revolute joint that pins the gear centre ``centre`` ("body.point") to the carrier."""
    for jt in model.joints:
        if jt.kind == "revolute" and centre in jt.refs:
            other = jt.refs[1] if jt.refs[0] == centre else jt.refs[0]
            if other.split(".", 1)[0] == gear.carrier:
                return jt
    raise SpecFormatError(f"joints: the gear centre {centre} of {gear.name!r} is not pinned to its carrier")

