"""The ``[[loads]]`` list: moments, forces, gravity, springs, dampers and joint friction.

One table, :data:`_KINDS`, names each load kind's key, its fields and its reader; the
reader checks the fields and builds the load (a class of :mod:`reducedmech.model`, which
lowers itself to primitives: :mod:`reducedmech.loads`).
"""

import sympy as sp

from ..model import GROUND, Damper, Force, Gravity, JointFriction, Moment, Spring
from .coincidence import Coincidence
from .reader import type_name

__all__ = ["read_loads", "LOAD_KINDS", "LOAD_KEYS"]


def read_loads(f, raw, joints):
    r = f.r
    coincident = Coincidence(f.exact_points, joints)
    loads = []
    loads_l = raw.get("loads", [])
    if not isinstance(loads_l, list):
        raise r.error("loads", f"must be a list of [[loads]], got {type_name(loads_l)}", "write [[loads]] tables")
    for i, lt in enumerate(loads_l):
        where = f"loads[{i}]"
        if not isinstance(lt, dict):
            raise r.error(where, f"must be a table, got {type_name(lt)}", "write [[loads]] tables")
        kinds = [k for k in LOAD_KINDS if k in lt]
        if len(kinds) != 1:
            if not kinds:
                r.known_keys(lt, tuple(dict.fromkeys(k for keys in LOAD_KEYS.values() for k in keys)), where)
            raise r.error(where, f"a load needs exactly one of {', '.join(LOAD_KINDS)}",
                          "write one load per [[loads]] table")
        kind = kinds[0]
        r.known_keys(lt, LOAD_KEYS[kind], where)
        extra = {"joints": joints} if kind == "friction" else {}
        loads.append(_KINDS[kind][1](f, lt, where, kind, coincident, **extra))
    return loads


def _moment(f, lt, where, kind, coincident):
    r, bodies = f.r, list(f.bodies)
    on = f.body_ref(lt.get("on"), f"{where}.on", bodies, "name the body it acts on: on = \"BODY\"")
    reacts = f.body_ref(lt.get("reacts", GROUND), f"{where}.reacts", [GROUND, *bodies], "")
    if reacts == on:
        raise r.error(f"{where}.reacts", "a moment cannot react on the body it acts on",
                      "name another body, or leave out reacts for the ground")
    return Moment(f.load_expr(lt["moment"], f"{where}.moment"), on, reacts)


def _force(f, lt, where, kind, coincident):
    r = f.r
    if "at" not in lt:
        raise r.error(f"{where}.at", "required field is missing", "name the point it acts at: at = \"body.P\"")
    at = f.pointref(lt["at"], f"{where}.at")
    frame = lt.get("frame", "world")
    if frame not in ("world", "body"):
        raise r.error(f"{where}.frame", f"{frame!r} is not a frame", "use \"world\" or \"body\"")
    if not isinstance(lt["force"], (list, tuple)) or len(lt["force"]) != 2:
        raise r.error(f"{where}.force", "must be a pair [fx, fy]", "write force = [fx, fy] in N")
    fx, fy = (f.load_expr(lt["force"][k], f"{where}.force[{k}]") for k in (0, 1))
    if at.body == GROUND:
        raise r.error(f"{where}.at", "a force on the ground does no work", "apply it to a moving body")
    return Force(fx, fy, at, frame)


def _gravity(f, lt, where, kind, coincident):
    gx, gy = f.vector(lt["gravity"], f"{where}.gravity", "gravity")
    return Gravity(gx.expr, gy.expr)


def _ends(f, lt, where, kind, coincident):
    """The two points of a spring or damper, refused when they always coincide."""
    r = f.r
    pair = lt[kind]
    if not isinstance(pair, list) or len(pair) != 2:
        raise r.error(f"{where}.{kind}", "must be a list of two point references", "write [\"a.P\", \"b.Q\"]")
    a = f.pointref(pair[0], f"{where}.{kind}[0]")
    b = f.pointref(pair[1], f"{where}.{kind}[1]")
    why = coincident.why(a, b)
    if why:
        raise r.error(f"{where}.{kind}", f"the two ends coincide ({why}): the {kind}'s direction is undefined",
                      f"attach the {kind} between two points that are apart")
    return a, b


def _spring(f, lt, where, kind, coincident):
    a, b = _ends(f, lt, where, kind, coincident)
    if "k" not in lt:
        raise f.r.error(f"{where}.k", "required field is missing", "give the stiffness in N/m: k = ...")
    k = f.field(lt["k"], f"{where}.k", "stiffness")
    length = f.field(lt.get("length", 0), f"{where}.length", "free_length")
    return Spring(a, b, k.expr, length.expr)


def _damper(f, lt, where, kind, coincident):
    a, b = _ends(f, lt, where, kind, coincident)
    if "c" not in lt:
        raise f.r.error(f"{where}.c", "required field is missing", "give the damping in N s/m: c = ...")
    return Damper(a, b, f.field(lt["c"], f"{where}.c", "damping").expr)


def _friction(f, lt, where, kind, coincident, joints=()):
    r = f.r
    names = {j.name: j for j in joints}
    name = lt["friction"]
    if not isinstance(name, str) or name not in names:
        raise r.error(f"{where}.friction", f"{name!r} is not a joint",
                      f"name a revolute or prismatic joint: {', '.join(names) or 'none'}")
    joint = names[name]
    if joint.kind not in ("revolute", "prismatic"):
        raise r.error(f"{where}.friction", f"joint {name!r} is a {joint.kind} pair",
                      "friction is modelled in revolute and prismatic pairs")
    if "viscous" not in lt and "coulomb" not in lt:
        raise r.error(where, "needs viscous, coulomb or both", "e.g. viscous = 0.01 (N m s/rad), coulomb = 0.2 (N m)")
    viscous = f.field(lt.get("viscous", 0), f"{where}.viscous", "damping").expr
    coulomb = f.field(lt.get("coulomb", 0), f"{where}.coulomb", "friction").expr
    speed = f.field(lt.get("speed", DEFAULT_FRICTION_SPEED), f"{where}.speed", "friction_speed").expr
    state = f.state
    if joint.kind == "revolute":
        a, b = joint.first.body, joint.second.body
        rel = (state[f"dphi_{a}"] if a != GROUND else 0) - (state[f"dphi_{b}"] if b != GROUND else 0)
    else:
        rel = state[f"ds_{name}"]
    resist = -(viscous * rel + coulomb * sp.tanh(rel / speed))
    if joint.kind == "revolute":
        parts = (Moment(resist, a, b),) if a != GROUND else (Moment(-resist, b, GROUND),)
    else:
        parts = tuple(joint.driving_loads(resist))
    return JointFriction(name, viscous, coulomb, speed, parts)


#: The smoothing rate of Coulomb friction when the spec gives none [rad/s or m/s].
DEFAULT_FRICTION_SPEED = 1e-3

#: kind -> (the keys of its table, the kind's own key first; its reader), in the order
#: the messages list them.
_KINDS = {
    "moment": (("moment", "on", "reacts"), _moment),
    "force": (("force", "at", "frame"), _force),
    "gravity": (("gravity",), _gravity),
    "spring": (("spring", "k", "length"), _spring),
    "damper": (("damper", "c"), _damper),
    "friction": (("friction", "viscous", "coulomb", "speed"), _friction),
}
LOAD_KINDS = tuple(_KINDS)
LOAD_KEYS = {kind: keys for kind, (keys, _) in _KINDS.items()}
