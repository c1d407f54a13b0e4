"""Loads lowered to two primitives: a force at a point of a body, a moment on a body.

Every load kind (the spec's are the classes of :mod:`reducedmech.model`: a moment, a
force, gravity, a spring, a damper) lowers itself with ``to_loads(model, kin)`` into a
:class:`Lowering`: a tuple of primitives and the potential of its conservative ones.

* :class:`PointForce` — a force ``(fx, fy)`` at a material point of a body, its
  components in the world frame or in the body's frame;
* :class:`BodyMoment` — a moment on a body with its reaction on another (or the ground).

Each primitive says whether it is conservative: the work of the conservative primitives
of a lowering is the decrease of the lowering's ``potential`` (gravity, springs), so the
energy bookkeeping (``T``, ``V``, the power of the non-conservative loads) needs nothing
but the flags and the potentials. The reduced derivation, the classical Newton-Euler
method, the member shares of design analysis and the Kane peer read only primitives,
so a new load kind is one class with a ``to_loads`` (the :class:`Load` protocol).

A lowering's expressions are in the terms of the route that asks: it passes a
:class:`Kinematics` that gives the world position and velocity of a point, the angle and
angular velocity of a body and the route's reading of a spec expression of the time and
the state (``phi_<body>``, ``dphi_<body>``, ``s_<joint>``, ``ds_<joint>``). A symbolic
route gives expressions of its coordinates; a numeric one :class:`ProbeKinematics`,
placeholders it fills per state.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import sympy as sp

from .quantities import Kind

if TYPE_CHECKING:
    from .model import Body, Model, PointRef

__all__ = [
    "Vec2",
    "BodyPoint",
    "PointForce",
    "BodyMoment",
    "Primitive",
    "Lowering",
    "Kinematics",
    "ProbeKinematics",
    "Load",
    "Span",
    "point_of",
    "centre_of_mass",
    "span",
    "pull",
    "lower",
]

Vec2 = tuple[sp.Expr, sp.Expr]


@dataclass(frozen=True)
class BodyPoint:
    """A material point of a body: ``local`` in the body's frame (world coordinates for
    the ground). Points are equal when their body and coordinates are: the ``label``
    (for the names of generated intermediates) takes no part in equality."""

    body: str
    local: Vec2
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "local", tuple(sp.sympify(c) for c in self.local))

    @property
    def key(self) -> tuple:
        """``(body, x, y)``: how the routes key a point's kinematics."""
        return (self.body, *self.local)


@dataclass(frozen=True)
class PointForce:
    """A force at ``point``: ``(fx, fy)`` in the world frame (``frame="world"``) or in the
    frame of the point's body (``frame="body"``).

    ``conservative``: its work is in the potential of the lowering that made it.
    ``weight``: it is proportional to the mass of the body it acts on (that body's
    weight), so it goes with the mass when the body is made massless (design pruning).
    A force on a ground point does no work; every route leaves it out.
    """

    point: BodyPoint
    fx: sp.Expr
    fy: sp.Expr
    frame: str = "world"
    conservative: bool = False
    weight: bool = False


@dataclass(frozen=True)
class BodyMoment:
    """A moment ``value`` (counter-clockwise positive) on the body ``on``, and ``-value``
    on ``reacts`` (a body, or the ground, where it does no work).

    ``conservative``: its work is in the potential of the lowering that made it."""

    value: sp.Expr
    on: str
    reacts: str
    conservative: bool = False


Primitive = PointForce | BodyMoment


@dataclass(frozen=True)
class Lowering:
    """What one load (or a model's loads, :func:`lower`) lowers to: the primitives, and
    the potential ``V`` whose decrease is the work of the conservative ones
    (``sum of their generalized forces = -dV/dq``)."""

    primitives: tuple[Primitive, ...] = ()
    potential: sp.Expr = sp.Integer(0)

    def __add__(self, other: Lowering) -> Lowering:
        return Lowering(self.primitives + other.primitives, self.potential + other.potential)


class Kinematics(Protocol):
    """What a load may ask of the route that lowers it. Every answer is an expression in
    the route's own terms (its coordinates and rates, or placeholders); the ground's
    points are fixed and its angle is zero."""

    def position(self, point: BodyPoint) -> Vec2:
        """World position of a material point [m]."""
        ...

    def velocity(self, point: BodyPoint) -> Vec2:
        """World velocity of a material point [m/s]."""
        ...

    def angle(self, body: str) -> sp.Expr:
        """Absolute angle of a body's frame [rad]."""
        ...

    def rate(self, body: str) -> sp.Expr:
        """Angular velocity of a body [rad/s]."""
        ...

    def state(self, expr: sp.Expr) -> sp.Expr:
        """A spec expression of the parameters, ``t`` and the spec's state symbols
        (``phi_<body>``, ``dphi_<body>``, ``s_<joint>``, ``ds_<joint>``), in the route's terms."""
        ...

    def named(self, kind: Kind, label: str, expr: sp.Expr, key: tuple | None = None) -> sp.Expr:
        """``expr``, perhaps as a named intermediate of kind ``kind`` (a symbolic route's
        generated code then reads like the derivation); ``key``: one intermediate per
        key, shared by every load that names it (the first one's ``expr`` is kept, so it
        must be a function of the key alone). Any route may return ``expr`` itself."""
        ...


class Load(Protocol):
    """A load kind: anything with a ``to_loads``."""

    def to_loads(self, model: Model, kin: Kinematics) -> Lowering:
        """The load as primitives, in the terms of ``kin``."""
        ...


class ProbeKinematics:
    """Kinematics for a numeric route: a lowering made once, evaluated per state.

    Each point asked for gets a pair of placeholders for its world position and one for
    its velocity (:attr:`points`, in order of asking; the ground's points are their
    fixed coordinates and never move); a body's angle and rate are the spec's own state
    symbols ``phi_<body>`` and ``dphi_<body>``, and spec expressions are left as they
    are. The route lambdifies the primitives over :meth:`symbols` (and the state
    symbols, the parameters, ``t``) and passes :meth:`symbols`' values in their order.
    """

    def __init__(self, bodies: Iterable[str]) -> None:
        self.bodies = frozenset(bodies)
        self.points: dict[tuple, tuple[BodyPoint, Vec2, Vec2]] = {}

    def _entry(self, point: BodyPoint) -> tuple[BodyPoint, Vec2, Vec2]:
        if point.key not in self.points:
            n = len(self.points)
            pos = (sp.Dummy(f"x{n}", real=True), sp.Dummy(f"y{n}", real=True))
            vel = (sp.Dummy(f"vx{n}", real=True), sp.Dummy(f"vy{n}", real=True))
            self.points[point.key] = (point, pos, vel)
        return self.points[point.key]

    def position(self, point: BodyPoint) -> Vec2:
        if point.body not in self.bodies:
            return point.local
        return self._entry(point)[1]

    def velocity(self, point: BodyPoint) -> Vec2:
        if point.body not in self.bodies:
            return (sp.Integer(0), sp.Integer(0))
        return self._entry(point)[2]

    def angle(self, body: str) -> sp.Expr:
        return sp.Symbol(f"phi_{body}", real=True) if body in self.bodies else sp.Integer(0)

    def rate(self, body: str) -> sp.Expr:
        return sp.Symbol(f"dphi_{body}", real=True) if body in self.bodies else sp.Integer(0)

    def state(self, expr: sp.Expr) -> sp.Expr:
        return sp.sympify(expr)

    def named(self, kind: Kind, label: str, expr: sp.Expr, key: tuple | None = None) -> sp.Expr:
        return expr

    def symbols(self) -> list[sp.Symbol]:
        """The placeholders: ``x, y, vx, vy`` of every point, in order of asking."""
        return [s for _, pos, vel in self.points.values() for s in (*pos, *vel)]


def point_of(model: Model, ref: PointRef) -> BodyPoint:
    """The material point of a spec point reference."""
    return BodyPoint(ref.body, model.point_local(ref), f"{ref.body}_{ref.point}")


def centre_of_mass(name: str, body: Body) -> BodyPoint:
    """The centre of mass of a body with a mass."""
    if body.com is None:
        raise ValueError(f"body {name!r} has no centre of mass")
    return BodyPoint(name, body.com, f"C_{name}")


@dataclass(frozen=True)
class Span:
    """The line from ``b`` to ``a``: ``delta = r_a - r_b`` and its ``length``."""

    a: BodyPoint
    b: BodyPoint
    delta: Vec2
    length: sp.Expr
    label: str


def span(kin: Kinematics, a: BodyPoint, b: BodyPoint) -> Span:
    """The span between two points, its length named once per pair of points (a spring
    and a damper on the same two points share it)."""
    ra, rb = kin.position(a), kin.position(b)
    delta = (ra[0] - rb[0], ra[1] - rb[1])
    label = f"{a.label}_{b.label}"
    length = kin.named(Kind.SPAN_LENGTH, label, sp.sqrt(delta[0] ** 2 + delta[1] ** 2), key=(a.key, b.key))
    return Span(a, b, delta, length, label)


def pull(s: Span, tension: sp.Expr, conservative: bool) -> tuple[PointForce, PointForce]:
    """Two equal and opposite forces along a span: ``tension`` (positive when it pulls
    the ends together) on ``a`` towards ``b`` and on ``b`` towards ``a``."""
    ux, uy = s.delta[0] / s.length, s.delta[1] / s.length
    return (PointForce(s.a, -tension * ux, -tension * uy, conservative=conservative),
            PointForce(s.b, tension * ux, tension * uy, conservative=conservative))


def lower(model: Model, kin: Kinematics) -> Lowering:
    """Every load of ``model`` lowered, in the spec's order: one :class:`Lowering`."""
    out = Lowering()
    for ld in model.loads:
        out = out + ld.to_loads(model, kin)
    return out
