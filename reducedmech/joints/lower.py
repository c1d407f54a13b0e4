"""The lower pairs: revolute and prismatic."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import sympy as sp

from ..expr import is_zero
from ..model import GROUND, Force
from .base import Coordinate, JointKind, Placement, add_rigid_rows, perp, rot

__all__ = ["Revolute", "Prismatic"]


@dataclass(frozen=True)
class Revolute(JointKind):
    """A revolute pair: the point ``first`` of one body pinned on the point ``second`` of
    another (or of the ground).

    As a tree edge it hangs the other body on the placed one with the body's absolute
    angle ``phi_<body>`` as the coordinate; as a chord it gives two rows, the point through
    either body (docs/method.md section 1). Its reaction is the force ``(Fx, Fy)`` of the
    second body on the first at the pin (two unknowns).
    """

    kind: ClassVar[str] = "revolute"
    tree_edge: ClassVar[bool] = True
    pins: ClassVar[bool] = True
    not_drivable: ClassVar[tuple[str, str]] = ("is a revolute joint",
                                               "name the body whose angle drives, or a prismatic joint")
    reaction_names: ClassVar[tuple[str, ...]] = ("Fx", "Fy")
    n_reactions: ClassVar[int] = 2

    def place(self, known, world, theta, point_local):
        kp, op = (self.first, self.second) if self.first.body == known else (self.second, self.first)
        other = op.body
        phi = sp.Symbol(f"phi_{other}", real=True)
        return Placement(other, phi, world(kp) - rot(phi, point_local(op)), Coordinate(other, phi, True))

    def closure(self, world, theta):
        return list(world(self.first) - world(self.second))

    def velocity_rows(self, fr, jp, A, row):
        add_rigid_rows(fr, self.first.body, fr.world(self.first), 1.0, A, row, row + 1)
        add_rigid_rows(fr, self.second.body, fr.world(self.second), -1.0, A, row, row + 1)

    def acceleration_rows(self, fr, jp, E, f, row):
        for sign, pref in ((1.0, self.first), (-1.0, self.second)):
            if pref.body == GROUND:
                continue
            pw = fr.world(pref)
            add_rigid_rows(fr, pref.body, pw, sign, E, row, row + 1)
            cen = -fr.omega_of(pref.body) ** 2 * fr.arm(pref.body, pw)
            f[row] -= sign * cen[0]
            f[row + 1] -= sign * cen[1]

    def apply_reactions(self, fr, jp, E, col, variant=0):
        pw = fr.world(self.first)
        for k, unit in enumerate((np.array([1.0, 0.0]), np.array([0.0, 1.0]))):
            fr.force_column(E, col + k, self.first.body, pw, unit)
            fr.force_column(E, col + k, self.second.body, pw, -unit)

    def reaction(self, fr, jp, values, variant=0):
        return (values[0], values[1])

    def classical_scales(self, ell, mc):
        return (1 / ell, 1 / ell), (mc * ell, mc * ell)


@dataclass(frozen=True)
class Prismatic(JointKind):
    """A prismatic pair: the slider point ``first`` on the line through the guide point
    ``second`` along ``axis`` (unit, the guide's frame); the slider turns with its guide,
    ``theta_slider = theta_guide + offset`` (docs/method.md section 9).

    Its coordinate is the displacement ``s_<name>``, ``P = Q + s u``, tree edge or chord;
    as a tree edge it prefers itself to a revolute pair (one coordinate instead of two); as
    a chord it gives three rows (two for the point on the line, one for the angle). Its
    reaction is ``(Fx, Fy, Mz)``: the normal force of the guide on the slider at the slider
    point and the couple (two unknowns). Its displacement may be a driver.
    """

    axis: tuple
    offset: sp.Expr = sp.Integer(0)

    kind: ClassVar[str] = "prismatic"
    spec_keys: ClassVar[tuple[str, ...]] = ("axis", "angle")
    tree_edge: ClassVar[bool] = True
    tree_preference: ClassVar[int] = 0
    has_coordinate: ClassVar[bool] = True
    driver_kind: ClassVar[str | None] = "displacement"
    reaction_names: ClassVar[tuple[str, ...]] = ("Fx", "Fy", "Mz")
    n_reactions: ClassVar[int] = 2

    @property
    def coordinate(self):
        return Coordinate(self.name, sp.Symbol(f"s_{self.name}", real=True), False)

    def place(self, known, world, theta, point_local):
        s = self.coordinate.symbol
        P, Q = self.first, self.second  # slider point, guide point
        if known == Q.body:
            th = theta[Q.body] + self.offset
            u = rot(theta[Q.body], self.axis)
            pw = world(Q) + s * u
            return Placement(P.body, th, pw - rot(th, point_local(P)), self.coordinate)
        th = theta[P.body] - self.offset
        u = rot(th, self.axis)
        qw = world(P) - s * u
        return Placement(Q.body, th, qw - rot(th, point_local(Q)), self.coordinate)

    def closure(self, world, theta):
        s = self.coordinate.symbol
        u = rot(theta[self.second.body], self.axis)
        res = world(self.first) - world(self.second) - s * u
        return list(res) + [theta[self.first.body] - theta[self.second.body] - self.offset]

    # -- classical ---------------------------------------------------------------------
    def classical_parameters(self):
        return tuple(self.axis)

    def _axis(self, fr, jp):
        return fr.turn(self.second.body, np.array(jp[:2], dtype=float))

    def velocity_rows(self, fr, jp, A, row):
        pw = fr.world(self.first)
        nrm = perp(self._axis(fr, jp))
        # n . (v_P(slider) - v_P(guide material point)) = 0; omega_slider - omega_guide = 0
        A[row] += fr.material_row(self.first.body, pw, nrm) - fr.material_row(self.second.body, pw, nrm)
        for sign, body in ((1.0, self.first.body), (-1.0, self.second.body)):
            i = fr.column(body)
            if i is not None:
                A[row + 1, i + 2] += sign

    def acceleration_rows(self, fr, jp, E, f, row):
        """Second time derivative of ``n . (r_P - r_Q) = 0`` and of ``theta_s - theta_g = const``."""
        r0, r1 = row, row + 1
        slider, guide = self.first.body, self.second.body
        pw, qw = fr.world(self.first), fr.world(self.second)
        u = self._axis(fr, jp)
        nrm = perp(u)
        wg = fr.omega_of(guide)
        d = pw - qw
        dd = fr.vpoint(slider, pw) - fr.vpoint(guide, qw)
        # g = n . d; g' = n' . d + n . d'; g'' = n'' . d + 2 n' . d' + n . d''
        # n' = -wg u, n'' = -ag u - wg^2 n; d'' = a_P - a_Q (material points).
        for sign, body, point in ((1.0, slider, pw), (-1.0, guide, qw)):
            i = fr.column(body)
            if i is None:
                continue
            rr = fr.arm(body, point)
            E[r0, i:i + 2] += sign * nrm
            E[r0, i + 2] += sign * (nrm @ perp(rr))
            f[r0] -= sign * (nrm @ (-fr.omega_of(body) ** 2 * rr))
        ig = fr.column(guide)
        if ig is not None:
            E[r0, ig + 2] += -(u @ d)
        f[r0] -= -wg ** 2 * (nrm @ d) + 2 * (-wg) * (u @ dd)
        for sign, body in ((1.0, slider), (-1.0, guide)):
            i = fr.column(body)
            if i is not None:
                E[r1, i + 2] += sign

    def apply_reactions(self, fr, jp, E, col, variant=0):
        pw = fr.world(self.first)
        nrm = perp(self._axis(fr, jp))
        fr.force_column(E, col, self.first.body, pw, nrm)
        fr.force_column(E, col, self.second.body, pw, -nrm)
        fr.moment_column(E, col + 1, self.first.body, 1.0)
        fr.moment_column(E, col + 1, self.second.body, -1.0)

    def reaction(self, fr, jp, values, variant=0):
        nrm = perp(self._axis(fr, jp))
        return (values[0] * nrm[0], values[0] * nrm[1], values[1])

    def classical_scales(self, ell, mc):
        return (1 / ell, 1.0), (mc * ell, mc * ell * ell)  # the angle row [1/s^2], the couple [N m]

    # -- the displacement as a driver --------------------------------------------------------
    def coordinate_state(self, fr, jp):
        u = self._axis(fr, jp)
        pw, qw = fr.world(self.first), fr.world(self.second)
        return float(u @ (pw - qw)), float(u @ (fr.vpoint(self.first.body, pw) - fr.vpoint(self.second.body, qw)))

    def driver_velocity_row(self, fr, jp):
        u = self._axis(fr, jp)
        # s = u.(P - Q): ds/dt = u.(v_P - v_Q) with the guide point Q (not the contact).
        return fr.material_row(self.first.body, fr.world(self.first), u) \
            - fr.material_row(self.second.body, fr.world(self.second), u)

    def driver_acceleration(self, fr, jp):
        """s'' for s = u . (r_P - r_Q): u'' . d + 2 u' . d' + u . d''."""
        slider, guide = self.first.body, self.second.body
        pw, qw = fr.world(self.first), fr.world(self.second)
        u = self._axis(fr, jp)
        nrm = perp(u)
        wg, ag = fr.omega_of(guide), fr.eps_of(guide)
        d = pw - qw
        dd = fr.vpoint(slider, pw) - fr.vpoint(guide, qw)
        ddd = fr.apoint(slider, pw) - fr.apoint(guide, qw)
        return float((ag * nrm - wg ** 2 * u) @ d + 2 * wg * (nrm @ dd) + u @ ddd)

    def driving_loads(self, tau):
        """A force ``tau`` along the axis on the slider at its point, reacting on the guide
        at the guide's point (no moment: both points lie on the axis line)."""
        ax, off = self.axis, self.offset
        loads = []
        if self.first.body != GROUND:
            # In the slider's frame the axis is turned back by the joint's offset angle.
            ux = sp.cos(off) * ax[0] + sp.sin(off) * ax[1]
            uy = -sp.sin(off) * ax[0] + sp.cos(off) * ax[1]
            loads.append(Force(tau * ux, tau * uy, self.first, "body"))
        if self.second.body != GROUND:
            loads.append(Force(-tau * ax[0], -tau * ax[1], self.second, "body"))
        return loads

    # -- the spec ------------------------------------------------------------------------
    @classmethod
    def read(cls, f, jt, where, name):
        r = f.r
        first, second = cls._read_pair(f, jt, where)
        if "axis" not in jt:
            raise r.error(f"{where}.axis", "required field is missing",
                          "the sliding direction in the guide's frame, e.g. [1, 0]")
        ax = f.vector(jt["axis"], f"{where}.axis", "axis")
        if is_zero(ax[0].exact) and is_zero(ax[1].exact):
            raise r.error(f"{where}.axis", "the prismatic axis has zero length",
                          "give the sliding direction in the guide's frame, e.g. [1, 0]")
        if not math.hypot(ax[0].value, ax[1].value) > 0:
            raise r.error(f"{where}.axis", "the prismatic axis is too short: its length underflows to 0 in floats",
                          "give the sliding direction with components of ordinary size, e.g. [1, 0]")
        norm = sp.sqrt(ax[0].expr ** 2 + ax[1].expr ** 2)
        axis = tuple(sp.simplify(a.expr / norm) for a in ax)
        return cls(name, first, second, axis, f.fixed_angle(jt.get("angle", 0), f"{where}.angle"))
