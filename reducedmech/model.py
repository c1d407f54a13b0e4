"""The parsed mechanism: bodies, points, joints, loads, drivers and the analysed instant.

These frozen dataclasses are what :mod:`reducedmech.spec` produces and what every later
stage reads. Geometric and inertial fields are SymPy expressions of the parameter
symbols, so a derivation keeps the parameters as runtime inputs.
"""

from dataclasses import dataclass, field

import sympy as sp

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
    """A revolute or prismatic pair between ``first`` and ``second``.

    For a prismatic pair ``first`` is the slider's point and ``second`` the guide's;
    ``axis`` is the unit direction in the guide's frame and ``offset`` the slider's fixed
    angle relative to the guide [rad].
    """

    name: str
    kind: str
    first: PointRef
    second: PointRef
    axis: tuple | None = None
    offset: sp.Expr = sp.Integer(0)


@dataclass(frozen=True)
class Moment:
    value: sp.Expr
    on: str
    reacts: str = GROUND


@dataclass(frozen=True)
class Force:
    fx: sp.Expr
    fy: sp.Expr
    at: PointRef
    frame: str = "world"


@dataclass(frozen=True)
class Gravity:
    gx: sp.Expr
    gy: sp.Expr


@dataclass(frozen=True)
class Spring:
    a: PointRef
    b: PointRef
    k: sp.Expr
    length: sp.Expr = sp.Integer(0)


@dataclass(frozen=True)
class Damper:
    a: PointRef
    b: PointRef
    c: sp.Expr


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
