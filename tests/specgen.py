"""Valid mechanism specs (TOML text) for a few families, named from an adversarial pool.

Each family is built from its pose: the driving members are placed first, every loop is
then closed by a closed form written here (circle intersections, the slider's quadratic),
independent of reducedmech, and the exact coordinates at the instant are returned with
the text. The geometry is drawn in ranges where every pose is generic (no dead centre,
transmission angles well away from 0 and 180 degrees, no spring of zero length).

Every name but the mechanism's (which must be a usable module name and C prefix) is drawn
from :data:`NAME_POOL`: C, C++ and Python keywords, builtins, the names of numpy, math.h
and of the generated code's own arguments and locals, look-alikes of derived quantities,
single letters, 60-character names and names whose underscores collide once joined.

The draws go through a *chooser* (``choice``, ``uniform``, ``chance``):
:class:`RandomChooser` for a seeded stream, :class:`PlainChooser` for the plainest
spec of a family (readable names); any object with the three methods will do.

>>> spec = fourbar(RandomChooser(3))
>>> spec.text.startswith("name = ")
True
"""

import keyword
import math
import random
import sys
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "NAME_POOL",
    "EXPRESSION_UNSAFE",
    "MECHANISM_NAMES",
    "GeneratedSpec",
    "RandomChooser",
    "Namer",
    "toml_string",
    "pendulum",
    "double_pendulum",
    "fourbar",
    "slider_crank",
    "fivebar",
    "sixbar",
    "FAMILIES",
    "draw_spec",
]

C_KEYWORDS = (
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while "
    "_Bool _Complex _Imaginary _Alignas _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local"
).split()
CPP_KEYWORDS = (
    "alignas alignof and and_eq asm bitand bitor bool catch char16_t char32_t class compl concept const_cast "
    "constexpr decltype delete dynamic_cast explicit export false friend mutable namespace new noexcept not not_eq "
    "nullptr operator or or_eq private protected public reinterpret_cast requires static_assert static_cast "
    "template this thread_local throw true try typeid typename using virtual wchar_t xor xor_eq"
).split()
PY_KEYWORDS = list(keyword.kwlist) + ["match", "case", "type", "_"]
PY_BUILTINS = (
    "print len range abs min max sum float int object list dict set tuple str id input open eval exec compile "
    "globals locals vars iter next map zip filter any all sorted round pow divmod hash super isinstance getattr "
    "setattr __import__ __builtins__ __name__ __file__ __doc__ __debug__ self cls"
).split()
MATH_NAMES = (
    "np numpy math sympy cmath sin cos tan sqrt atan2 arctan2 fabs pow exp log floor NAN INFINITY HUGE_VAL "
    "M_PI EDOM ERANGE isnan isinf signbit fpclassify FP_NAN nan inf e E I S N O Q beta gamma zeta Lambda lamda "
    "errno main std printf malloc free pi"
).split()
GENERATED_LOCALS = (
    "x qd qdd p t out status batch single step acc eps omega mu i k n it prev scale resid drivers guess phi jac "
    "dets sing K H xd Jstar Mext Min eps53 Jmix coupling tau T V power dt nsteps done t0 bad shape values "
    "DEFAULTS PARAMETERS NAME BODIES STATUS_OK SINGULAR_TOL _pack _status_check SingularPoseError AssemblyError "
    "accelerations reduced residual jacobian newton_step influence solve_position forward energy simulate_rk4"
).split()
TEMPORARIES = "t1 t2 t_0 t_1 t12 x0 x1 x_0 tmp cse0".split()
DERIVED_LOOKALIKES = (
    "K_crank_rod K_rod_crank Jstar_crank Kb_rod_crank mu_a_b omega_rod eps_rod eps0_rod acc_det acc_crank "
    "Q_crank Qin_crank M_crank_crank C_rod dr_C_rod_crank_x a0_C_rod_x resid2 length_scale Jd_sing0 Jd_det0 "
    "Jd_inv0 len_s1 tension_s1 tau_crank qdd_crank"
).split()
SHAPES = (
    "a b c d A B C D a_b b_c c_d ab bc a__b _a A_ l L o O_ z Z y Y u w W "
    + "L" + "o" * 58 + "g "
    + "L" + "o" * 58 + "h "
    + "x" * 60 + " "
    + "_" + "a1" * 29 + "_"
).split()
#: Every name a spec may give a body, a point, a joint or a parameter (subject to the
#: rules of :class:`Namer`): adversarial for the generated C, C++ and Python.
NAME_POOL = tuple(dict.fromkeys(C_KEYWORDS + CPP_KEYWORDS + PY_KEYWORDS + PY_BUILTINS + MATH_NAMES
                                + GENERATED_LOCALS + TEMPORARIES + DERIVED_LOOKALIKES + SHAPES))
#: Names that cannot stand in a spec's expression (Python's parser reads them as
#: keywords or constants); a parameter with such a name is never referenced.
EXPRESSION_UNSAFE = frozenset(n for n in NAME_POOL if keyword.iskeyword(n))
#: Names a parameter may not take (the expression language's own).
RESERVED_PARAMETERS = frozenset({"pi", "t", "sqrt", "sin", "cos", "tan", "atan2", "abs"})
#: Mechanism names: module names that import cleanly and make a C prefix.
MECHANISM_NAMES = ("linkage", "rig", "mech", "M", "FP", "HUGE", "Int", "double1", "np1", "x", "p", "Class",
                   "fourbar_x", "six_bar", "Pendulum2", "a1b2c3")


def _valid_module_name(name):
    return (name.isidentifier() and not keyword.iskeyword(name) and "__" not in name
            and not name.startswith("_") and not name.endswith("_")
            and name not in sys.stdlib_module_names and name not in ("numpy", "sympy", "reducedmech", "cffi"))


assert all(_valid_module_name(n) for n in MECHANISM_NAMES)


class RandomChooser:
    """Draws from a seeded :class:`random.Random` (deterministic for a seed)."""

    plain = False

    def __init__(self, seed=0):
        self._r = random.Random(seed)

    def choice(self, options):
        options = list(options)
        return options[self._r.randrange(len(options))]

    def uniform(self, lo, hi):
        return self._r.uniform(lo, hi)

    def chance(self, p=0.5):
        return self._r.random() < p


class PlainChooser(RandomChooser):
    """Asks for the plainest spec of a family: every role its own readable name, no
    frame offsets, degrees, one mass model; only the geometry is drawn. For tests about
    other things than names."""

    plain = True


@dataclass
class GeneratedSpec:
    """A generated spec: its TOML text and what the generator knows independently.

    ``coords`` maps every coordinate (a body's name: its angle [rad]; a prismatic joint's
    name: its displacement [m]) to its exact value at the instant; ``rates`` the drivers'
    rates; ``drivers`` the drivers in order.
    """

    family: str
    name: str
    text: str
    drivers: tuple
    coords: dict
    rates: dict
    parameters: tuple = ()
    angle_unit: str = "deg"

    def write(self, folder, filename=None):
        """Write the text to ``folder/filename`` (default ``NAME.toml``); returns the path."""
        path = Path(folder) / (filename or f"{self.name}.toml")
        path.write_text(self.text, encoding="utf-8")
        return path


class Namer:
    """Draws distinct names for the roles of one spec, obeying the spec's rules.

    Bodies and joints share one namespace (joint names must differ from body names and
    from each other); points are distinct within their body; parameters avoid the
    expression language's reserved names and the coordinates' names (``phi_B``,
    ``dphi_B``, ``s_J``, ``ds_J``, the scales ``mu_Q``), and a parameter that an
    expression references avoids :data:`EXPRESSION_UNSAFE`. ``fixed`` maps a role to the
    name it must have.
    """

    def __init__(self, chooser, fixed=None, plain=None):
        self.ch = chooser
        self.fixed = dict(fixed or {})
        self.plain = getattr(chooser, "plain", False) if plain is None else plain
        self.entities = set()
        self.points = {}
        self.params = set()
        self.forbidden_params = set(RESERVED_PARAMETERS)

    def _draw(self, role, default, taken, extra_ok=lambda n: True):
        if role in self.fixed:
            name = self.fixed[role]
        elif self.plain:
            name = default
            k = 2
            while name in taken or not extra_ok(name):
                name, k = f"{default}{k}", k + 1
        else:
            pool = [n for n in NAME_POOL if n not in taken and extra_ok(n)]
            name = self.ch.choice(pool)
        if name in taken:
            raise ValueError(f"name {name!r} for {role} is taken")
        return name

    def entity(self, role, default):
        """A body or joint name (its coordinate names must not be a parameter's)."""
        clash = ("phi_", "dphi_", "s_", "ds_", "mu_")
        name = self._draw(role, default, self.entities | {"ground"},
                          lambda n: not any(c + n in self.params for c in clash))
        self.entities.add(name)
        self.forbidden_params |= {f"phi_{name}", f"dphi_{name}", f"s_{name}", f"ds_{name}", f"mu_{name}"}
        return name

    def point(self, body_role, body, role, default):
        taken = self.points.setdefault(body, set())
        name = self._draw(f"{body_role}.{role}", default, taken | {"com"})
        taken.add(name)
        return name

    def parameter(self, role, default, referenced=True):
        ok = (lambda n: n not in EXPRESSION_UNSAFE) if referenced else (lambda n: True)
        name = self._draw(f"param.{role}", default, self.params | self.forbidden_params, ok)
        self.params.add(name)
        return name


def toml_string(text):
    """``text`` as a TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\r":
            out.append("\\r")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _num(v):
    return repr(float(v))


def _rot(phi, v):
    c, s = math.cos(phi), math.sin(phi)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1])


def _wrap(a):
    """An angle in (-pi, pi]."""
    a = math.fmod(a, 2 * math.pi)
    if a <= -math.pi:
        a += 2 * math.pi
    elif a > math.pi:
        a -= 2 * math.pi
    return a


def _apex(p, q, along, height, side):
    """A point over the segment p-q: a triangle with a generic angle at the apex."""
    d = _sub(q, p)
    n = (-d[1] * side, d[0] * side)
    return (p[0] + (0.5 + along) * d[0] + height * n[0], p[1] + (0.5 + along) * d[1] + height * n[1])


def _circles(p, a, q, b, branch):
    """Intersection of the circles |X - p| = a and |X - q| = b on one side of p->q."""
    d = math.dist(p, q)
    assert abs(a - b) < d < a + b, (a, b, d)
    base = math.atan2(q[1] - p[1], q[0] - p[0])
    alpha = math.acos((a * a + d * d - b * b) / (2 * a * d))
    ang = base + branch * alpha
    return (p[0] + a * math.cos(ang), p[1] + a * math.sin(ang))


@dataclass
class _Body:
    role: str
    name: str
    angle: float  # world angle of the frame [rad]
    origin: tuple  # world position of the frame's origin
    points: dict = field(default_factory=dict)  # name -> (x text, y text)
    local: dict = field(default_factory=dict)  # name -> local (x, y) floats
    mass: str | None = None
    inertia: str | None = None
    grounded: bool = False

    def world(self, pname):
        return _add(self.origin, _rot(self.angle, self.local[pname]))


class _Builder:
    """Accumulates one spec: parameters, ground, bodies, joints, loads, drivers, instant."""

    def __init__(self, ch, family, names=None, params=True, loads="random", description=None, mech_name=None,
                 angle_unit=None, offsets=True):
        self.ch = ch
        self.family = family
        self.plain = getattr(ch, "plain", False)
        self.namer = Namer(ch, names)
        self.use_params = bool(params)
        self.geometry_params = params is True  # "inertia": parameters for masses and loads only
        self.load_mode = loads
        self.offsets = offsets
        self.description = description
        self.mech_name = mech_name or ch.choice(MECHANISM_NAMES)
        assert _valid_module_name(self.mech_name), self.mech_name
        self.angle_unit = angle_unit or ("deg" if self.plain else ch.choice(["deg", "rad"]))
        self.parameters = {}  # name -> value text
        self.ground = {}  # role -> (name, (x, y))
        self.bodies = {}  # role -> _Body
        self.joints = []  # (name or None, kind, a, b, extra lines)
        self.loads = []  # TOML lines of one [[loads]] table each
        self.drivers = []  # (role, name, kind)
        self.coords = {}  # coordinate name -> exact value
        self.guess = {}  # coordinate name -> guess text
        self.driver_values = {}  # name -> value text (angles or displacements)
        self.rates = {}
        self.name_joints = self.plain or ch.chance(0.7)

    # -- numbers and parameters ---------------------------------------------------
    def value(self, role, v, default):
        """A spec value for ``v``: a plain number, or an expression of a new parameter."""
        if not self.use_params:
            return _num(v)
        style = 0 if self.plain else self.ch.choice([0, 0, 1, 2, 3])
        name = self.namer.parameter(role, default)
        if style == 0:
            self.parameters[name] = _num(v)
            return f'"{name}"'
        if style == 1:
            self.parameters[name] = _num(v / 2)
            return f'"2*{name}"'
        if style == 2:
            self.parameters[name] = _num(-v)
            return f'"-{name}"'
        # a parameter defined from another one
        base = self.namer.parameter(role + "_base", default + "0")
        self.parameters[base] = _num(v * 4)
        self.parameters[name] = f'"{base}/4"'
        return f'"{name}"'

    def spare_parameters(self):
        """Parameters that no expression uses (they may have any name, keywords included)."""
        if not self.use_params or self.plain:
            return
        for k in range(self.ch.choice([0, 1, 2])):
            name = self.namer.parameter(f"spare{k}", f"spare{k}", referenced=False)
            self.parameters[name] = _num(self.ch.uniform(-2, 2))

    def vec_text(self, role, v, default):
        return f"[{self.value(role + '_x', v[0], default + 'x')}, {self.value(role + '_y', v[1], default + 'y')}]"

    # -- geometry -----------------------------------------------------------------
    def ground_point(self, role, xy):
        name = self.namer.point("ground", "ground", role, role)
        text = (self.vec_text("ground_" + role, xy, "g" + role) if self.geometry_params
                else f"[{_num(xy[0])}, {_num(xy[1])}]")
        self.ground[role] = (name, text)
        return name

    def link(self, role, p_world, q_world, pnames, grounded=False, length_role=None):
        """A body carrying the segment p->q (two named points), its frame drawn with a
        random offset and turn so that the points are generic in its frame."""
        name = self.namer.entity(role, role)
        theta = math.atan2(q_world[1] - p_world[1], q_world[0] - p_world[0])
        length = math.dist(p_world, q_world)
        if self.offsets and not self.plain and self.ch.chance(0.5):
            delta = math.radians(self.ch.uniform(-35, 35))
            o = (self.ch.uniform(-0.03, 0.03), self.ch.uniform(-0.03, 0.03))
        else:
            delta, o = 0.0, (0.0, 0.0)
        angle = theta - delta
        body = _Body(role, name, angle, _sub(p_world, _rot(angle, o)), grounded=grounded)
        pa = self.namer.point(role, name, pnames[0], pnames[0])
        pb = self.namer.point(role, name, pnames[1], pnames[1])
        body.local[pa] = o
        body.local[pb] = _add(o, (length * math.cos(delta), length * math.sin(delta)))
        body.points[pa] = (_num(o[0]), _num(o[1]))
        lname = self.namer.parameter(length_role or f"{role}_len", f"L{role}") if self.geometry_params else None
        if lname is not None:
            self.parameters[lname] = _num(length)
            if delta == 0.0 and o == (0.0, 0.0):
                body.points[pb] = (f'"{lname}"', "0.0")
            else:
                body.points[pb] = (f'"{_num(o[0])} + {_num(math.cos(delta))}*{lname}"',
                                   f'"{_num(o[1])} + {_num(math.sin(delta))}*{lname}"')
        else:
            body.points[pb] = tuple(_num(c) for c in body.local[pb])
        self.bodies[role] = body
        return body

    def extra_point(self, body, role, local):
        pname = self.namer.point(body.role, body.name, role, role)
        body.local[pname] = local
        body.points[pname] = (_num(local[0]), _num(local[1]))
        return pname

    def ref(self, body, pname):
        return f"{body.name}.{pname}"

    def gref(self, role):
        return f"ground.{self.ground[role][0]}"

    def joint(self, role, a, b, kind="revolute", extra=()):
        name = self.namer.entity(f"joint.{role}", role) if self.name_joints else None
        self.joints.append((name, kind, a, b, tuple(extra)))
        return name if name is not None else f"j{len(self.joints)}"

    # -- masses -------------------------------------------------------------------
    def masses(self, body, needs_inertia):
        """A mass model for the body; a driver always carries inertia."""
        kinds = ["mass_J", "mass_J_about", "point"] + (["rotor"] if body.grounded else [])
        if not needs_inertia:
            kinds += ["massless", "massless"]
        kind = "mass_J" if self.plain else self.ch.choice(kinds)
        r = body.role
        pts = list(body.local)
        if kind == "massless":
            return
        m = self.ch.uniform(0.2, 2.0)
        jc = self.ch.uniform(2e-4, 5e-3)
        if kind == "rotor":
            body.inertia = f"{{ J = {self.value(r + '_J', jc, 'J' + r)}, about = \"com\" }}"
            return
        a, b = body.local[pts[0]], body.local[pts[1]]
        f, h = self.ch.uniform(0.2, 0.8), self.ch.uniform(-0.15, 0.15)
        com = (a[0] + f * (b[0] - a[0]) - h * (b[1] - a[1]), a[1] + f * (b[1] - a[1]) + h * (b[0] - a[0]))
        if kind == "point":
            pname = self.extra_point(body, "G", com) if self.ch.chance(0.5) else None
            at = f'"{pname}"' if pname else f"[{_num(com[0])}, {_num(com[1])}]"
            body.mass = f"{{ m = {self.value(r + '_m', m, 'm' + r)}, at = {at} }}"
            return
        body.mass = f"{{ m = {self.value(r + '_m', m, 'm' + r)}, at = [{_num(com[0])}, {_num(com[1])}] }}"
        if kind == "mass_J":
            body.inertia = f"{{ J = {self.value(r + '_J', jc, 'J' + r)}, about = \"com\" }}"
        else:
            about = pts[0]
            jp = jc + m * math.dist(com, body.local[about]) ** 2
            body.inertia = f"{{ J = {self.value(r + '_J', jp, 'J' + r)}, about = \"{about}\" }}"

    # -- loads --------------------------------------------------------------------
    def random_loads(self):
        """None, or one to five loads of every kind (positive stiffness and damping)."""
        if self.load_mode is None:
            return
        ch = self.ch
        bodies = list(self.bodies.values())
        kinds = ["moment", "force", "gravity", "spring", "damper", "moment_state", "force_time"]
        picked = kinds if self.load_mode == "all" else [k for k in kinds if ch.chance(0.45)]
        for kind in picked:
            b = ch.choice(bodies)
            if kind == "moment":
                lines = [f"moment = {self.value('M_' + b.role, ch.uniform(-8, 8), 'M' + b.role)}", f'on = "{b.name}"']
                others = [o for o in bodies if o is not b]
                if others and ch.chance(0.3):
                    lines.append(f'reacts = "{ch.choice(others).name}"')
            elif kind == "moment_state":
                amp, damp = _num(ch.uniform(-3, 3)), _num(ch.uniform(0, 0.05))
                lines = [f'moment = "{amp}*cos(phi_{b.name}) - {damp}*dphi_{b.name}"',
                         f'on = "{b.name}"']
            elif kind == "force" or kind == "force_time":
                pname = ch.choice(list(b.local))
                fx, fy = ch.uniform(-40, 40), ch.uniform(-40, 40)
                if kind == "force":
                    lines = [f"force = {self.vec_text('F_' + b.role, (fx, fy), 'F' + b.role)}"]
                else:
                    lines = [f'force = ["{_num(fx)}*cos(3*t)", {_num(fy)}]']
                lines += [f'at = "{self.ref(b, pname)}"', f'frame = "{ch.choice(["world", "body"])}"']
            elif kind == "gravity":
                tilt = math.radians(ch.uniform(-20, 20))
                lines = [f"gravity = [{_num(9.81 * math.sin(tilt))}, {self.value('g', -9.81 * math.cos(tilt), 'g')}]"]
            else:
                pname = ch.choice(list(b.local))
                tip = b.world(pname)
                off = math.radians(ch.uniform(0, 360))
                dist = ch.uniform(0.08, 0.2)
                anchor = self.ground_point(f"K{len(self.loads)}",
                                           (tip[0] + dist * math.cos(off), tip[1] + dist * math.sin(off)))
                pair = f'["ground.{anchor}", "{self.ref(b, pname)}"]'
                if kind == "spring":
                    lines = [f"spring = {pair}", f"k = {self.value('k', ch.uniform(100, 2000), 'k')}",
                             f"length = {_num(ch.uniform(0, 0.1))}"]
                else:
                    lines = [f"damper = {pair}", f"c = {self.value('c', ch.uniform(0.5, 20), 'c')}"]
            self.loads.append(lines)

    # -- instant ------------------------------------------------------------------
    def angle_text(self, rad):
        return _num(math.degrees(rad)) if self.angle_unit == "deg" else _num(rad)

    def drive(self, body, rate=None):
        self.drivers.append(body.name)
        a = _wrap(body.angle)
        text = self.angle_text(a)
        self.driver_values[body.name] = text
        self.coords[body.name] = math.radians(float(text)) if self.angle_unit == "deg" else float(text)
        self.rates[body.name] = rate if rate is not None else self.rate()

    def rate(self):
        return self.ch.choice([-1, 1]) * self.ch.uniform(2, 30)

    def dependent(self, body):
        a = _wrap(body.angle)
        self.coords[body.name] = a
        self.guess[body.name] = self.angle_text(a + math.radians(self.ch.uniform(-2, 2)))

    def dependent_slide(self, jname, s):
        self.coords[jname] = s
        self.guess[jname] = _num(s + self.ch.uniform(-0.004, 0.004))

    # -- text ---------------------------------------------------------------------
    def text(self):
        self.spare_parameters()
        out = [f'name = "{self.mech_name}"']
        if self.description is not None:
            out.append(f"description = {toml_string(self.description)}")
        out.append(f'angle_unit = "{self.angle_unit}"')
        if self.parameters:
            out.append("\n[parameters]")
            out += [f"{k} = {v}" for k, v in self.parameters.items()]
        if self.ground:
            pts = ", ".join(f"{n} = {xy}" for n, xy in self.ground.values())
            out += ["\n[ground]", f"points = {{ {pts} }}"]
        for body in self.bodies.values():
            out.append(f"\n[bodies.{body.name}]")
            pts = ", ".join(f"{k} = [{x}, {y}]" for k, (x, y) in body.points.items())
            out.append(f"points = {{ {pts} }}")
            if body.mass:
                out.append(f"mass = {body.mass}")
            if body.inertia:
                out.append(f"inertia = {body.inertia}")
        for name, kind, a, b, extra in self.joints:
            out.append("\n[[joints]]")
            if name is not None:
                out.append(f'name = "{name}"')
            out.append(f'{kind} = ["{a}", "{b}"]')
            out += list(extra)
        for lines in self.loads:
            out.append("\n[[loads]]")
            out += lines
        out += ["\n[drivers]", "list = [" + ", ".join(f'"{d}"' for d in self.drivers) + "]", "\n[instant]"]
        angles = {d: v for d, v in self.driver_values.items() if d in self._angle_drivers()}
        out.append("angles = { " + ", ".join(f"{k} = {v}" for k, v in angles.items()) + " }")
        if self.guess:
            out.append("guess = { " + ", ".join(f"{k} = {v}" for k, v in self.guess.items()) + " }")
        out.append("rates = { " + ", ".join(f"{k} = {_num(v)}" for k, v in self.rates.items()) + " }")
        return "\n".join(out) + "\n"

    def _angle_drivers(self):
        return {b.name for b in self.bodies.values()}

    def result(self):
        text = self.text()
        return GeneratedSpec(self.family, self.mech_name, text, tuple(self.drivers), dict(self.coords),
                             dict(self.rates), tuple(self.parameters), self.angle_unit)


def _generic_angle(ch):
    """A driver angle away from the multiples of 45 degrees [rad]."""
    return math.radians(ch.choice([0, 90, 180, 270]) + ch.uniform(7, 38) + ch.choice([0, 45]))


def _origin(ch):
    return (ch.uniform(-0.05, 0.05), ch.uniform(-0.05, 0.05))


def pendulum(ch, **opts):
    """One body on one revolute joint to the ground: no loop, one driver."""
    b = _Builder(ch, "pendulum", **opts)
    o = _origin(ch)
    b.ground_point("O", o)
    theta = _generic_angle(ch)
    tip = _add(o, _rot(theta, (ch.uniform(0.1, 0.4), 0.0)))
    arm = b.link("arm", o, tip, ("P", "tip"), grounded=True)
    b.joint("O", b.gref("O"), b.ref(arm, list(arm.local)[0]))
    b.masses(arm, needs_inertia=True)
    b.drive(arm)
    b.random_loads()
    return b.result()


def double_pendulum(ch, **opts):
    """Two bodies in series from the ground: no loop, two drivers (the Jacobian is empty)."""
    b = _Builder(ch, "double_pendulum", **opts)
    o = _origin(ch)
    b.ground_point("O", o)
    elbow = _add(o, _rot(_generic_angle(ch), (ch.uniform(0.1, 0.3), 0.0)))
    tip = _add(elbow, _rot(_generic_angle(ch), (ch.uniform(0.1, 0.3), 0.0)))
    upper = b.link("upper", o, elbow, ("O", "E"), grounded=True)
    lower = b.link("lower", elbow, tip, ("E", "tip"))
    b.joint("O", b.gref("O"), b.ref(upper, list(upper.local)[0]))
    b.joint("E", b.ref(upper, list(upper.local)[1]), b.ref(lower, list(lower.local)[0]))
    b.masses(upper, needs_inertia=True)
    b.masses(lower, needs_inertia=True)
    b.drive(upper)
    b.drive(lower)
    b.random_loads()
    return b.result()


def _fourbar_part(b, ch):
    """Crank-rocker four-bar, Grashof with the crank shortest: a + max(b, c, d) <= the sum
    of the other two, with 0.02 m to spare, so every crank angle assembles; the rocker
    dyad's transmission angle stays within [18, 140] degrees."""
    a = ch.uniform(0.03, 0.06)
    lb, lc, ld = ch.uniform(0.15, 0.22), ch.uniform(0.15, 0.22), ch.uniform(0.15, 0.22)
    A = _origin(ch)
    gamma = math.radians(ch.uniform(-25, 25))
    D = _add(A, _rot(gamma, (ld, 0.0)))
    b.ground_point("A", A)
    b.ground_point("D", D)
    B = _add(A, _rot(_generic_angle(ch), (a, 0.0)))
    C = _circles(B, lb, D, lc, ch.choice([1, -1]))
    crank = b.link("crank", A, B, ("A", "B"), grounded=True)
    coupler = b.link("coupler", B, C, ("B", "C"))
    rocker = b.link("rocker", D, C, ("D", "C"), grounded=True)
    c_pts, k_pts, r_pts = list(crank.local), list(coupler.local), list(rocker.local)
    b.joint("A", b.gref("A"), b.ref(crank, c_pts[0]))
    b.joint("B", b.ref(crank, c_pts[1]), b.ref(coupler, k_pts[0]))
    b.joint("C", b.ref(coupler, k_pts[1]), b.ref(rocker, r_pts[1]))
    b.joint("D", b.ref(rocker, r_pts[0]), b.gref("D"))
    b.extra_point(coupler, "P", _add(coupler.local[k_pts[0]], (ch.uniform(0.02, 0.1), ch.uniform(-0.08, 0.08))))
    return crank, coupler, rocker


def fourbar(ch, **opts):
    """A Grashof crank-rocker four-bar, driven by the crank."""
    b = _Builder(ch, "fourbar", **opts)
    crank, coupler, rocker = _fourbar_part(b, ch)
    b.masses(crank, needs_inertia=True)
    b.masses(coupler, needs_inertia=False)
    b.masses(rocker, needs_inertia=False)
    b.drive(crank)
    b.dependent(coupler)
    b.dependent(rocker)
    b.random_loads()
    return b.result()


def slider_crank(ch, **opts):
    """An offset slider-crank on a ground guide of any direction, driven by the crank;
    the rod is at least 1/0.6 times the crank plus the offset, so the rod stays within
    37 degrees of the guide."""
    b = _Builder(ch, "slider_crank", **opts)
    gamma = math.radians(ch.uniform(-180, 180))
    u = (math.cos(gamma), math.sin(gamma))
    nrm = (-u[1], u[0])
    G = _origin(ch)
    off = math.radians(ch.uniform(-30, 30))  # the slider's angle: the guide's (0, the ground) + off
    w = (ch.uniform(-0.02, 0.02), ch.uniform(-0.02, 0.02))  # the pin from the slider point, slider frame
    g_pin = _add(G, _rot(off, w))  # the pin moves on the line g_pin + s u
    a, lr, e = ch.uniform(0.03, 0.06), ch.uniform(0.16, 0.22), ch.uniform(-0.03, 0.03)
    t0 = ch.uniform(-0.05, 0.05)
    A = (g_pin[0] + t0 * u[0] + e * nrm[0], g_pin[1] + t0 * u[1] + e * nrm[1])
    b.ground_point("A", A)
    b.ground_point("G", G)
    B = _add(A, _rot(_generic_angle(ch), (a, 0.0)))
    d = _sub(B, g_pin)
    ud = u[0] * d[0] + u[1] * d[1]
    s = ud + math.sqrt(ud * ud - (d[0] ** 2 + d[1] ** 2) + lr * lr)
    C = (g_pin[0] + s * u[0], g_pin[1] + s * u[1])
    crank = b.link("crank", A, B, ("A", "B"), grounded=True)
    rod = b.link("rod", B, C, ("B", "C"))
    sname = b.namer.entity("slider", "slider")
    slider = _Body("slider", sname, off, (G[0] + s * u[0], G[1] + s * u[1]))
    sp_ = b.namer.point("slider", sname, "S", "S")
    pin = b.namer.point("slider", sname, "pin", "pin")
    slider.local[sp_] = (0.0, 0.0)
    slider.local[pin] = w
    slider.points[sp_] = ("0.0", "0.0")
    slider.points[pin] = (_num(w[0]), _num(w[1]))
    b.bodies["slider"] = slider
    cp, rp = list(crank.local), list(rod.local)
    b.joint("A", b.gref("A"), b.ref(crank, cp[0]))
    b.joint("B", b.ref(crank, cp[1]), b.ref(rod, rp[0]))
    b.joint("C", b.ref(rod, rp[1]), b.ref(slider, pin))
    scale = b.ch.uniform(0.5, 3.0)
    axis = f"axis = [{_num(scale * u[0])}, {_num(scale * u[1])}]"
    extra = [axis, f"angle = {b.angle_text(off)}"]
    guide = b.joint("guide", b.ref(slider, sp_), b.gref("G"), kind="prismatic", extra=extra)
    b.namer.forbidden_params |= {f"s_{guide}", f"ds_{guide}"}
    b.masses(crank, needs_inertia=True)
    b.masses(rod, needs_inertia=False)
    if ch.chance(0.7):
        slider.mass = f"{{ m = {b.value('slider_m', ch.uniform(0.2, 1.5), 'mslider')}, at = \"{pin}\" }}"
    b.drive(crank)
    b.dependent(rod)
    b.dependent_slide(guide, s)
    b.random_loads()
    return b.result()


def fivebar(ch, **opts):
    """A five-bar with two cranks on the ground, both driving; the two links meet at an
    apex with a generic angle (44 to 127 degrees)."""
    b = _Builder(ch, "fivebar", **opts)
    A = _origin(ch)
    gamma = math.radians(ch.uniform(-25, 25))
    E = _add(A, _rot(gamma, (ch.uniform(0.25, 0.35), 0.0)))
    b.ground_point("A", A)
    b.ground_point("E", E)
    B1 = _add(A, _rot(_generic_angle(ch), (ch.uniform(0.04, 0.1), 0.0)))
    B2 = _add(E, _rot(_generic_angle(ch), (ch.uniform(0.04, 0.1), 0.0)))
    C = _apex(B1, B2, ch.uniform(-0.2, 0.2), ch.uniform(0.5, 1.2), ch.choice([1, -1]))
    left = b.link("left", A, B1, ("A", "B"), grounded=True)
    right = b.link("right", E, B2, ("E", "B"), grounded=True)
    lnk1 = b.link("link1", B1, C, ("B", "C"))
    lnk2 = b.link("link2", B2, C, ("B", "C"))
    lp, rp, p1, p2 = (list(x.local) for x in (left, right, lnk1, lnk2))
    b.joint("A", b.gref("A"), b.ref(left, lp[0]))
    b.joint("B1", b.ref(left, lp[1]), b.ref(lnk1, p1[0]))
    b.joint("C", b.ref(lnk1, p1[1]), b.ref(lnk2, p2[1]))
    b.joint("B2", b.ref(lnk2, p2[0]), b.ref(right, rp[1]))
    b.joint("E", b.ref(right, rp[0]), b.gref("E"))
    for body, need in ((left, True), (right, True), (lnk1, False), (lnk2, False)):
        b.masses(body, needs_inertia=need)
    b.drive(left)
    b.drive(right)
    b.dependent(lnk1)
    b.dependent(lnk2)
    b.random_loads()
    return b.result()


def sixbar(ch, **opts):
    """A Watt six-bar: the crank-rocker four-bar, then a dyad from a third point of the
    rocker to a ground pivot (two loops, two 2x2 blocks of the Jacobian)."""
    b = _Builder(ch, "sixbar", **opts)
    crank, coupler, rocker = _fourbar_part(b, ch)
    r_pts = list(rocker.local)
    Dl, Cl = rocker.local[r_pts[0]], rocker.local[r_pts[1]]
    # a third point of the rocker, off the line D-C
    e_local = (Dl[0] + ch.uniform(0.3, 0.9) * (Cl[0] - Dl[0]) + ch.uniform(0.05, 0.1),
               Dl[1] + ch.uniform(0.3, 0.9) * (Cl[1] - Dl[1]) + ch.uniform(0.05, 0.1))
    e_name = b.extra_point(rocker, "E", e_local)
    Ew = rocker.world(e_name)
    H = _add(Ew, _rot(math.radians(ch.uniform(0, 360)), (ch.uniform(0.15, 0.25), 0.0)))
    b.ground_point("H", H)
    F = _apex(Ew, H, ch.uniform(-0.2, 0.2), ch.uniform(0.5, 1.2), ch.choice([1, -1]))
    link4 = b.link("link4", Ew, F, ("E", "F"))
    link5 = b.link("link5", H, F, ("H", "F"), grounded=True)
    p4, p5 = list(link4.local), list(link5.local)
    b.joint("E", b.ref(rocker, e_name), b.ref(link4, p4[0]))
    b.joint("F", b.ref(link4, p4[1]), b.ref(link5, p5[1]))
    b.joint("H", b.ref(link5, p5[0]), b.gref("H"))
    b.masses(crank, needs_inertia=True)
    for body in (coupler, rocker, link4, link5):
        b.masses(body, needs_inertia=False)
    b.drive(crank)
    for body in (coupler, rocker, link4, link5):
        b.dependent(body)
    b.random_loads()
    return b.result()


FAMILIES = {
    "pendulum": pendulum,
    "double_pendulum": double_pendulum,
    "fourbar": fourbar,
    "slider_crank": slider_crank,
    "fivebar": fivebar,
    "sixbar": sixbar,
}


def draw_spec(ch, family=None, **opts):
    """One spec of a family (drawn when not given), parameters and loads drawn too
    unless ``opts`` fix them."""
    family = family or ch.choice(list(FAMILIES))
    opts.setdefault("params", ch.choice([True, True, False, "inertia"]))
    opts.setdefault("loads", ch.choice([None, "random", "random", "all"]))
    return FAMILIES[family](ch, **opts)
