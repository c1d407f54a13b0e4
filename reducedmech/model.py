"""The parsed mechanism: bodies, points, joints, loads, drivers and the analysed instant.

These frozen dataclasses are what :mod:`reducedmech.spec` produces and what every later
stage reads. Geometric and inertial fields are SymPy expressions of the parameter
symbols, so a derivation keeps the parameters as runtime inputs.
"""

from dataclasses import dataclass, field, replace
from typing import ClassVar

import sympy as sp

from .loads import BodyMoment, Kinematics, Lowering, PointForce, centre_of_mass, point_of, pull, span
from .quantities import Kind

__all__ = [
    "GROUND",
    "PointRef",
    "Body",
    "Joint",
    "Moment",
    "Force",
    "Gravity",
    "Spring",
    "Damper",
    "Driver",
    "Instant",
    "Model",
]

GROUND = "ground"


@dataclass(frozen=True)
class PointRef:
    """A named point of a body (or of the ground)."""

    body: str
    point: str

    def __str__(self):
        return f"{self.body}.{self.point}"


@dataclass(frozen=True)
class Body:
    """A rigid moving body.

    ``points`` are in the body's frame. ``mass`` and ``com`` are ``None`` for a massless
    body or a rotor; ``inertia`` is the moment of inertia about the centre of mass (or,
    for a rotor, its rotational inertia), ``None`` when absent.
    """

    name: str
    points: dict
    mass: sp.Expr | None = None
    com: tuple | None = None
    inertia: sp.Expr | None = None

    @property
    def massless(self):
        return self.mass is None and self.inertia is None


@dataclass(frozen=True)
class Joint:
    """A joint between the bodies of the points ``first`` and ``second``: the common base
    of the joint kinds of :mod:`reducedmech.joints` (revolute and prismatic pairs, gear
    pairs), which add their own fields and implement the joint protocol
    (:class:`reducedmech.joints.JointKind`). ``kind`` is the kind's spec key."""

    name: str
    first: PointRef
    second: PointRef

    kind: ClassVar[str] = ""


@dataclass(frozen=True)
class Moment:
    """A moment ``value`` [N m] on the body ``on``, reacting on ``reacts`` (default the
    ground); ``value`` may depend on ``t`` and the state."""

    value: sp.Expr
    on: str
    reacts: str = GROUND

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        return Lowering((BodyMoment(kin.state(self.value), self.on, self.reacts),))


@dataclass(frozen=True)
class Force:
    """A force ``(fx, fy)`` [N] at a point, in the world frame or the body's frame;
    it may depend on ``t`` and the state."""

    fx: sp.Expr
    fy: sp.Expr
    at: PointRef
    frame: str = "world"

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        return Lowering((PointForce(point_of(model, self.at), kin.state(self.fx), kin.state(self.fy), self.frame),))


@dataclass(frozen=True)
class Gravity:
    """Gravity ``(gx, gy)`` [m/s^2]: each body's weight at its centre of mass."""

    gx: sp.Expr
    gy: sp.Expr

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        forces, V = [], sp.Integer(0)
        for name, body in model.bodies.items():
            if body.mass is None:
                continue
            c = centre_of_mass(name, body)
            forces.append(PointForce(c, body.mass * self.gx, body.mass * self.gy, conservative=True, weight=True))
            r = kin.position(c)
            V -= body.mass * (self.gx * r[0] + self.gy * r[1])
        return Lowering(tuple(forces), V)


@dataclass(frozen=True)
class Spring:
    """A linear spring between two points: stiffness ``k`` [N/m], free length ``length``
    [m]; tension ``k (l - length)``, potential ``k (l - length)^2 / 2``."""

    a: PointRef
    b: PointRef
    k: sp.Expr
    length: sp.Expr = sp.Integer(0)

    #: How a drawing shows it between ``a`` and ``b`` (:mod:`reducedmech.drawing`).
    symbol: ClassVar[str] = "zigzag"

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        s = span(kin, point_of(model, self.a), point_of(model, self.b))
        stretch = s.length - self.length
        tension = kin.named(Kind.SPRING_TENSION, s.label, self.k * stretch)
        return Lowering(pull(s, tension, conservative=True), self.k * stretch ** 2 / 2)


@dataclass(frozen=True)
class Damper:
    """A linear viscous damper between two points: ``c`` [N s/m]; tension ``c dl/dt``."""

    a: PointRef
    b: PointRef
    c: sp.Expr

    symbol: ClassVar[str] = "dashpot"

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        s = span(kin, point_of(model, self.a), point_of(model, self.b))
        va, vb = kin.velocity(s.a), kin.velocity(s.b)
        rate = (s.delta[0] * (va[0] - vb[0]) + s.delta[1] * (va[1] - vb[1])) / s.length
        return Lowering(pull(s, kin.named(Kind.DAMPER_FORCE, s.label, self.c * rate), conservative=False))


@dataclass(frozen=True)
class JointFriction:
    """Friction in the joint ``joint``: the moment (revolute pair) or the force along the
    axis (prismatic pair) ``-(viscous * v + coulomb * tanh(v / speed))`` against the
    relative rate ``v`` of its two bodies (``dphi_first - dphi_second``, or ``ds``).

    ``coulomb`` is the Coulomb friction's magnitude for a given normal load (``mu r N`` of
    a pin of radius ``r``, ``mu N`` of a slide), smoothed over rates below ``speed``: a
    load of the state alone, as the reduced mechanisms need (a friction proportional to
    the reaction would make the accelerations implicit). ``parts`` are the ordinary loads
    that apply it."""

    joint: str
    viscous: sp.Expr
    coulomb: sp.Expr
    speed: sp.Expr
    parts: tuple

    def to_loads(self, model: "Model", kin: Kinematics) -> Lowering:
        out = Lowering()
        for part in self.parts:
            out = out + part.to_loads(model, kin)
        return Lowering(tuple(replace(prim, conservative=False) for prim in out.primitives), out.potential)


@dataclass(frozen=True)
class Driver:
    """A degree of freedom: a body's angle (``kind='angle'``) or a prismatic joint's
    displacement (``kind='displacement'``)."""

    name: str
    kind: str


@dataclass(frozen=True)
class Instant:
    """The analysed instant, in SI units (angles in rad).

    ``drivers`` maps driver name -> value, ``guess`` dependent coordinate name -> value,
    ``rates`` driver name -> rate.
    """

    drivers: dict
    guess: dict
    rates: dict


@dataclass(frozen=True)
class Model:
    name: str
    source: str
    description: str
    parameters: tuple
    defaults: dict
    ground: dict
    bodies: dict
    joints: tuple
    loads: tuple
    drivers: tuple
    instant: Instant
    spec_hash: str
    angle_unit: str = "deg"
    units: dict = field(default_factory=dict)

    def point_local(self, ref):
        """The local coordinates of a point reference (world coordinates for ground)."""
        if ref.body == GROUND:
            return self.ground[ref.point]
        return self.bodies[ref.body].points[ref.point]

    def parameter_values(self, overrides=None):
        """Parameter symbol -> float, the defaults updated by ``overrides`` (name -> value)."""
        values = dict(self.defaults)
        for name, value in (overrides or {}).items():
            values[name] = float(value)
        return {p: values[p.name] for p in self.parameters}
