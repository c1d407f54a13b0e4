"""The gear pair: two gears meshing on a carrier (a higher pair)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import sympy as sp

from ..expr import is_zero
from ..model import GROUND
from .base import JointKind, perp

__all__ = ["GearPair", "GEAR_RATIO_CAP"]


#: The largest magnitude of a gear ratio, and of 1/ratio and 1/(1 + ratio).
GEAR_RATIO_CAP = 1e6
_DEFAULT_PRESSURE_ANGLE = sp.pi / 9  # 20 deg


@dataclass(frozen=True)
class GearPair(JointKind):
    """A gear pair: the gear of body ``a`` (centre ``first``) meshing with the gear of body
    ``b`` (centre ``second``), both turning on the ``carrier`` (default the ground).

    **Constraint.** ``(theta_a - theta_c) + ratio (theta_b - theta_c) = offset``, with
    ``ratio = r_b / r_a`` for external gears (they turn in opposite senses relative to the
    carrier) and ``ratio = -r_b / r_a`` for an internal pair (one of them a ring; they turn
    in the same sense). A gear pair is never a tree edge (it places no body): it is always
    a chord with this one row, and needs each centre pinned to the carrier by a revolute
    joint (the spec checks it).

    **Pitch circles.** With the centre distance ``d = |O_b - O_a|`` and ``e = (O_b - O_a)/d``,
    the pitch point ``P`` is where the two gears' material points have the same velocity
    relative to the carrier, ``P = O_a + rho e`` with ``rho = d / (1 + ratio)``:

    - external (``ratio > 0``): ``r_a = d / (1 + ratio)``, ``r_b = ratio d / (1 + ratio)``,
      ``r_a + r_b = d``, ``P`` between the centres;
    - internal, ``b`` the ring (``ratio < -1``): ``r_a = d / (-1 - ratio)``,
      ``r_b = -ratio r_a``, ``r_b - r_a = d``, ``P`` beyond ``O_a``;
    - internal, ``a`` the ring (``-1 < ratio < 0``): ``r_a = d / (1 + ratio)``,
      ``r_b = -ratio r_a``, ``r_a - r_b = d``, ``P`` beyond ``O_b``.

    In every case ``r_a = d / |1 + ratio|``, ``r_b = |ratio| r_a`` and
    ``P = O_a + rho e = O_b - ratio rho e``: for a turn of ``a`` by ``dtheta`` relative to
    the carrier, ``P`` on ``a`` moves by ``rho dtheta`` along ``t = k x e``, and ``P`` on
    ``b`` by ``-ratio rho dtheta_b``, the same exactly when the constraint holds
    (``ratio = 0`` and ``ratio = -1`` are refused).

    **Reaction.** One unknown: the normal tooth force ``Fn`` along the line of action,
    through ``P`` at the pressure angle ``alpha`` (default 20 deg) to the common tangent
    ``t``. The force of ``b`` on ``a`` is ``Fn u`` with
    ``u = f cos(alpha) t - sign(ratio) sin(alpha) e``: its radial part pushes the gears
    apart (external) or the pinion toward the ring's centre (internal), and ``f = +1`` or
    ``-1`` picks the flank that carries the load. Its tangential part ``Ft = f Fn cos(alpha)``
    does the constraint's work (``rho Ft`` is the moment on ``a`` about its centre); the
    radial part does no work in any motion that keeps the centres on their pins, so the
    accelerations do not depend on ``f`` or ``alpha``. The classical method solves with
    ``f = +1``; if ``Fn`` comes out negative (the teeth would pull) it mirrors the line of
    action (``f = -1``) and solves again, so the reported ``Fn`` is at least 0. Reported as
    ``(Fx, Fy, Fn)``: the world components of the tooth force of ``b`` on ``a`` at ``P``,
    and its normal magnitude.
    """

    ratio: sp.Expr = sp.Integer(1)
    carrier: str = GROUND
    pressure_angle: sp.Expr = _DEFAULT_PRESSURE_ANGLE
    offset: sp.Expr = sp.Integer(0)

    kind: ClassVar[str] = "gear"
    spec_keys: ClassVar[tuple[str, ...]] = ("ratio", "carrier", "pressure_angle", "offset")
    not_drivable: ClassVar[tuple[str, str]] = ("is a gear pair, which cannot be a driver",
                                               "name the body whose angle drives, e.g. one of the gears")
    reaction_names: ClassVar[tuple[str, ...]] = ("Fx", "Fy", "Fn")
    n_reactions: ClassVar[int] = 1
    variants: ClassVar[int] = 2

    @property
    def bodies(self):
        return tuple(dict.fromkeys((self.first.body, self.second.body, self.carrier)))

    def closure(self, world, theta):
        a, b, c = self.first.body, self.second.body, self.carrier
        return [(theta[a] - theta[c]) + self.ratio * (theta[b] - theta[c]) - self.offset]

    # -- classical ---------------------------------------------------------------------
    def classical_parameters(self):
        return (self.ratio, self.pressure_angle)

    def _angle_row(self, fr, ratio, M, row):
        for body, coef in ((self.first.body, 1.0), (self.second.body, ratio), (self.carrier, -(1.0 + ratio))):
            i = fr.column(body)
            if i is not None:
                M[row, i + 2] += coef

    def velocity_rows(self, fr, jp, A, row):
        self._angle_row(fr, jp[0], A, row)

    def acceleration_rows(self, fr, jp, E, f, row):
        self._angle_row(fr, jp[0], E, row)  # linear in the angles: no velocity-product terms

    def pitch(self, fr, jp, variant=0):
        """The pitch point ``P`` and the unit line of action ``u`` (the direction of the
        force of ``b`` on ``a`` for ``Fn > 0``) at the frame's pose; ``variant`` 1 is the
        other flank."""
        ratio, alpha = jp
        oa, ob = fr.world(self.first), fr.world(self.second)
        d = float(np.hypot(*(ob - oa)))
        e = (ob - oa) / d
        t = perp(e)
        flank = -1.0 if variant else 1.0
        P = oa + d / (1.0 + ratio) * e
        return P, flank * math.cos(alpha) * t - math.copysign(1.0, ratio) * math.sin(alpha) * e

    def apply_reactions(self, fr, jp, E, col, variant=0):
        P, u = self.pitch(fr, jp, variant)
        fr.force_column(E, col, self.first.body, P, u)
        fr.force_column(E, col, self.second.body, P, -u)

    def reaction(self, fr, jp, values, variant=0):
        _, u = self.pitch(fr, jp, variant)
        return (values[0] * u[0], values[0] * u[1], values[0])

    def accepts(self, values):
        return not values[0] < 0

    def classical_scales(self, ell, mc):
        return (1.0,), (mc * ell,)  # an angle row [1/s^2], a force [N]

    # -- the spec ------------------------------------------------------------------------
    @classmethod
    def read(cls, f, jt, where, name):
        r = f.r
        first, second = cls._read_pair(f, jt, where)
        if "ratio" not in jt:
            raise r.error(f"{where}.ratio", "required field is missing",
                          "the signed ratio r_b/r_a of the pitch radii, e.g. ratio = 2; negative for an internal gear")
        ratio = f.field(jt["ratio"], f"{where}.ratio")
        if is_zero(ratio.exact):
            raise r.error(f"{where}.ratio", "a gear ratio of 0 gives the second gear no size",
                          "give the signed ratio r_b/r_a of the pitch radii, e.g. 2 or -3")
        if is_zero(ratio.exact + 1):
            raise r.error(f"{where}.ratio", "a gear ratio of -1 is an internal pair of equal gears, which cannot mesh",
                          "give the signed ratio r_b/r_a of the pitch radii, e.g. 2 or -3")
        v = ratio.value
        if not (abs(v) <= GEAR_RATIO_CAP and abs(v) * GEAR_RATIO_CAP >= 1 and abs(1 + v) * GEAR_RATIO_CAP >= 1):
            raise r.error(f"{where}.ratio", f"a gear ratio of {v:g} is beyond the caps: |ratio|, 1/|ratio| and "
                          f"1/|1 + ratio| must be at most {GEAR_RATIO_CAP:g}",
                          "check the value; the caps are listed in docs/spec.md")
        carrier = f.body_ref(jt.get("carrier", GROUND), f"{where}.carrier", [GROUND, *f.bodies], "")
        if carrier in (first.body, second.body):
            raise r.error(f"{where}.carrier", f"the carrier {carrier!r} is one of the gears",
                          "the carrier is the body both gears turn on, the ground unless given")
        alpha = _DEFAULT_PRESSURE_ANGLE
        if "pressure_angle" in jt:
            alpha = f.fixed_angle(jt["pressure_angle"], f"{where}.pressure_angle")
            a = float(alpha.subs(f.at_default_values))
            if not 0 <= a < math.pi / 2:
                unit = "deg" if f.angle_unit == "deg" else "rad"
                shown = math.degrees(a) if unit == "deg" else a
                raise r.error(f"{where}.pressure_angle", f"a pressure angle of {shown:g} {unit} is out of range",
                              "give 0 <= pressure_angle < 90 deg; the usual one is 20 deg")
        offset = f.fixed_angle(jt.get("offset", 0), f"{where}.offset")
        return cls(name, first, second, ratio.expr, carrier, alpha, offset)

    def check(self, f, joints, where):
        """Each gear's centre is pinned to the carrier by a revolute joint, at two different
        points of the carrier."""
        r = f.r
        at = []
        for k, centre in enumerate((self.first, self.second)):
            pin = next((j for j in joints if j.pins and centre in (j.first, j.second)
                        and self.carrier in (j.first.body, j.second.body)), None)
            if pin is None:
                raise r.error(f"{where}.{self.kind}[{k}]", f"the gear centre {centre} is not pinned to the carrier "
                              f"{self.carrier!r} by a revolute joint",
                              f"the gear turns about its centre: join {centre} to a point of {self.carrier!r} "
                              "with a revolute joint")
            at.append(pin.second if pin.first == centre else pin.first)
        xy0, xy1 = (f.exact_points[(p.body, p.point)] for p in at)
        if all(is_zero(c0 - c1) for c0, c1 in zip(xy0, xy1)):
            raise r.error(f"{where}.{self.kind}", f"both gear centres turn about one point of the carrier ({at[0]}): "
                          "the gears have no centre distance",
                          "pin the two gears at two different points of the carrier")


#: The joint kinds by their spec key.
