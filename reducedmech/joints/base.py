"""The joint protocol: the base class every joint kind derives from, and the planar
helpers they share (see the package's docstring)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import sympy as sp

from ..model import Joint, PointRef

__all__ = ["Coordinate", "Placement", "JointKind", "rot", "perp", "add_rigid_rows"]


def rot(theta, v):
    """The vector ``v`` turned by the angle ``theta`` (SymPy)."""
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def perp(v):
    """``k x v`` for a planar vector ``v`` (NumPy)."""
    return np.array([-v[1], v[0]])


@dataclass(frozen=True)
class Coordinate:
    """A relative coordinate: a body's angle ``phi_<body>`` or a joint's displacement
    ``s_<joint>``. ``name`` is the body's or the joint's spec name."""

    name: str
    symbol: sp.Symbol
    angle: bool


@dataclass(frozen=True)
class Placement:
    """What a tree edge gives: the body it hangs, that body's angle and frame origin in
    the world (expressions of the coordinates) and the coordinate it introduces."""

    body: str
    theta: sp.Expr
    origin: sp.Matrix
    coordinate: Coordinate


@dataclass(frozen=True)
class JointKind(Joint):
    """The protocol of a joint kind (the base of :class:`Revolute`, :class:`Prismatic`
    and :class:`GearPair`).

    Class attributes
    ----------------
    kind : str
        The spec's key of the kind (``[[joints]] revolute = [...]``).
    spec_keys : tuple[str, ...]
        The kind's other keys in a ``[[joints]]`` table (besides ``name`` and ``kind``).
    tree_edge : bool
        Whether the joint can be an edge of the spanning tree (:meth:`place`).
    tree_preference : int
        Among candidate edges the lowest is taken first (a slider hung on its guide needs
        one coordinate, ``s``, instead of an angle and a displacement).
    pins : bool
        Whether ``first`` and ``second`` always coincide.
    has_coordinate : bool
        Whether the joint has a coordinate of its own (:attr:`coordinate`, ``s_<name>``).
    driver_kind : str or None
        ``"displacement"`` when the joint's own coordinate may be a driver.
    not_drivable : tuple[str, str]
        The message and the hint when a spec names a joint that is not drivable as a driver.
    reaction_names : tuple[str, ...]
        The components of :meth:`reaction` (the force of the second body on the first).
    n_reactions : int
        The joint's reaction unknowns in the classical method: as many as its constraint
        rows in absolute coordinates.
    variants : int
        How many ways of applying the reaction the classical method may try (a gear's
        two flanks, :meth:`accepts`).
    """

    kind: ClassVar[str] = ""
    spec_keys: ClassVar[tuple[str, ...]] = ()
    tree_edge: ClassVar[bool] = False
    tree_preference: ClassVar[int] = 1
    pins: ClassVar[bool] = False
    has_coordinate: ClassVar[bool] = False
    driver_kind: ClassVar[str | None] = None
    not_drivable: ClassVar[tuple[str, str]] = ("is a joint without a coordinate",
                                               "name the body whose angle drives, or a prismatic joint")
    reaction_names: ClassVar[tuple[str, ...]] = ()
    n_reactions: ClassVar[int] = 0
    variants: ClassVar[int] = 1

    # -- the bodies and coordinates ------------------------------------------------------
    @property
    def bodies(self) -> tuple[str, ...]:
        """The bodies the joint acts on (the ground included)."""
        return (self.first.body, self.second.body)

    @property
    def coordinate(self) -> Coordinate | None:
        """The joint's own coordinate (a prismatic pair's displacement), tree edge or chord;
        ``None`` when the joint has none."""
        return None

    def place(self, known, world, theta, point_local) -> Placement:
        """As a tree edge from the placed body ``known``: the other body's pose.

        ``world(ref)`` is a placed point's world position, ``theta`` the placed bodies'
        angles, ``point_local(ref)`` a point's coordinates in its body's frame."""
        raise NotImplementedError(f"a {self.kind} joint is never a tree edge")

    def closure(self, world, theta) -> list:
        """As a chord: its rows of the loop closure ``Phi = 0`` (docs/method.md section 1),
        every body placed."""
        raise NotImplementedError

    # -- the classical method (docs/method.md section 7) -----------------------------------
    def classical_parameters(self) -> tuple:
        """The spec quantities (expressions of the parameters) the classical rows need."""
        return ()

    def velocity_rows(self, fr, jp, A, row) -> None:
        """Write the velocity constraint rows ``A[row:row + n_reactions] v = 0`` (``v`` the
        absolute velocities ``(vx, vy, omega)`` of every body's reference point)."""
        raise NotImplementedError

    def acceleration_rows(self, fr, jp, E, f, row) -> None:
        """Write the acceleration constraint rows: ``E[row:...]`` on the accelerations,
        the velocity-product terms into ``f[row:...]``."""
        raise NotImplementedError

    def apply_reactions(self, fr, jp, E, col, variant=0) -> None:
        """Write the columns ``E[:, col:col + n_reactions]`` of the reaction unknowns in the
        Newton-Euler rows (what a unit value of each exerts, moved to the left-hand side)."""
        raise NotImplementedError

    def reaction(self, fr, jp, values, variant=0) -> tuple:
        """The reported reaction (:attr:`reaction_names`) from the solved unknowns."""
        raise NotImplementedError

    def accepts(self, values) -> bool:
        """Whether the solved unknowns are physical with the variant used (else the
        classical method takes the next variant)."""
        return True

    def classical_scales(self, ell, mc) -> tuple[tuple, tuple]:
        """The unit scales of the joint's rows and columns, given a length scale ``ell`` and a
        mass scale ``mc``: ``(rows, columns)``."""
        raise NotImplementedError

    # -- a displacement driver -----------------------------------------------------------
    def coordinate_state(self, fr, jp) -> tuple[float, float]:
        """The joint's coordinate and its rate at the frame's pose and velocities."""
        raise NotImplementedError

    def driver_velocity_row(self, fr, jp):
        """The row ``c`` with ``c . v`` the joint coordinate's rate."""
        raise NotImplementedError

    def driver_acceleration(self, fr, jp) -> float:
        """The joint coordinate's acceleration from the solved accelerations."""
        raise NotImplementedError

    def driving_loads(self, tau) -> list:
        """The loads that are exactly the generalized force ``tau`` conjugate to the joint's
        coordinate (design.torque)."""
        raise NotImplementedError

    # -- the spec ------------------------------------------------------------------------
    @classmethod
    def read(cls, f, jt, where, name) -> JointKind:
        """The joint of a ``[[joints]]`` table whose key ``kind`` is present, read through
        the spec's field helpers ``f`` (:class:`reducedmech.spec.fields.Fields`)."""
        first, second = cls._read_pair(f, jt, where)
        return cls(name, first, second)

    @classmethod
    def _read_pair(cls, f, jt, where) -> tuple[PointRef, PointRef]:
        r, key = f.r, cls.kind
        pair = jt[key]
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(f"{where}.{key}", "must be a list of two point references",
                          "write [\"a.P\", \"b.Q\"]")
        first = f.pointref(pair[0], f"{where}.{key}[0]")
        second = f.pointref(pair[1], f"{where}.{key}[1]")
        if first.body == second.body:
            raise r.error(f"{where}.{key}", f"joins body {first.body!r} to itself",
                          "a joint connects points of two different bodies, or of a body and the ground")
        return first, second

    def check(self, f, joints, where) -> None:
        """Checks that need every joint of the spec (after all are read)."""


def add_rigid_rows(fr, body, pw, sign, A, r0, r1):
    """``sign * v_P`` of the material point of ``body`` at ``pw`` in rows ``r0`` (x), ``r1`` (y)."""
    i = fr.column(body)
    if i is None:
        return
    r = fr.arm(body, pw)
    A[r0, i] += sign
    A[r1, i + 1] += sign
    A[r0, i + 2] += sign * (-r[1])
    A[r1, i + 2] += sign * r[0]
