"""Transmission angles and mechanical advantages over a cycle.

**Transmission angle.** At a revolute joint J that joins two moving binary links, neither
of them a driver, the transmission angle ``mu_J`` is the angle at J between the two links'
lines: for a link whose other joint is a pin, the line from J to that pin; for a slider
(its other joint a prismatic pair), the normal to the slide. It is 90 deg where the force
along one link meets the other square on (the best transmission) and 0 or 180 deg at a
dead centre of that dyad; its quality is ``min(mu, 180 deg - mu)``, whose minimum over the
cycle the designer checks (often against 40 deg). For the four-bar it is the classical
angle between coupler and rocker, ``cos mu = (b^2 + c^2 - BD^2) / (2 b c)``.

**Mechanical advantage.** For the swept driver ``q`` and every other coordinate ``j``,
``MA_j = |d(phi_q)/d(phi_j)| = 1 / |K[j, q]|``: the ratio of the load a lossless
mechanism balances at ``j`` to the effort at ``q`` (N m per N m between angles; N per N m,
1/m, for a displacement). It grows without bound at the input's toggle positions and
vanishes at the output's dead centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..model import GROUND

__all__ = ["TransmissionJoint", "transmission_joints", "transmission_angles", "transmission_fn",
           "direction_exprs", "mechanical_advantage"]


@dataclass(frozen=True)
class TransmissionJoint:
    """A joint with a transmission angle: its name and, per link, ``(body, kind, ref)``
    with ``kind`` "pin" (``ref`` the other pin's point on the body) or "slide" (``ref``
    the prismatic joint)."""

    joint: str
    links: tuple


def transmission_joints(model) -> tuple[TransmissionJoint, ...]:
    """The joints of ``model`` that have a transmission angle (see the module)."""
    drivers = {d.name for d in model.drivers}
    of_body: dict[str, list] = {b: [] for b in model.bodies}
    for j in model.joints:
        for ref in (j.first, j.second):
            if ref.body != GROUND:
                of_body[ref.body].append((j, ref))
    out = []
    for j in model.joints:
        if j.kind != "revolute" or GROUND in (j.first.body, j.second.body) or j.first.body == j.second.body:
            continue
        links = []
        for ref in (j.first, j.second):
            others = [(k, r) for k, r in of_body[ref.body] if k.name != j.name]
            if ref.body in drivers or len(others) != 1:
                break
            k, r = others[0]
            if k.kind == "revolute":
                links.append((ref.body, "pin", r.point))
            elif k.kind == "prismatic" and k.first.body == ref.body:  # a slider on its guide
                links.append((ref.body, "slide", k.name))
            else:
                break
        if len(links) == 2:
            out.append(TransmissionJoint(j.name, tuple(links)))
    return tuple(out)


def _directions_fn(mech, tjoints):
    """``f(coords, params) -> [ux, uy, vx, vy] per joint`` (vectorised): each link's
    line direction at the joint (not normalised)."""
    exprs = direction_exprs(mech, tjoints)
    return sp.lambdify((mech.chain.coords, mech.model.parameters), exprs or [0], dummify=True, modules="numpy")


def direction_exprs(mech, tjoints) -> list:
    """``[ux, uy, vx, vy]`` per joint of ``tjoints``: each link's line direction at the
    joint (not normalised), in the chain's coordinates and the model's parameters."""
    chain, model = mech.chain, mech.model
    joints = {j.name: j for j in model.joints}
    exprs = []
    for tj in tjoints:
        j = joints[tj.joint]
        here = {j.first.body: j.first.point, j.second.body: j.second.point}
        for body, kind, ref in tj.links:
            pin = chain.world_local(body, model.bodies[body].points[here[body]])
            if kind == "pin":
                d = chain.world_local(body, model.bodies[body].points[ref]) - pin
            else:
                slide = joints[ref]
                guide = slide.second.body
                theta = chain.theta[guide] if guide != GROUND else sp.Integer(0)
                axis = sp.Matrix([[sp.cos(theta), -sp.sin(theta)], [sp.sin(theta), sp.cos(theta)]]) \
                    * sp.Matrix(slide.axis)
                d = sp.Matrix([-axis[1], axis[0]])  # the normal to the slide
            exprs += [d[0], d[1]]
    return exprs


def transmission_angles(mech, coords, params) -> dict[str, np.ndarray]:
    """``{joint: mu (N,) [rad]}`` at the poses ``coords`` (N, n); ``params`` one parameter
    vector, or (n_params, N): a vector per pose."""
    return transmission_fn(mech)(coords, params)


def transmission_fn(mech):
    """``f(coords (N, n), params) -> {joint: mu (N,) [rad]}`` as :func:`transmission_angles`,
    its expressions turned into a function once (for repeated calls)."""
    tjoints = transmission_joints(mech.model)
    fn = _directions_fn(mech, tjoints) if tjoints else None
    npar = len(mech.model.parameters)

    def angles(coords, params):
        if fn is None:
            return {}
        coords = np.atleast_2d(np.asarray(coords, dtype=float))
        vals = [np.broadcast_to(np.asarray(v, dtype=float), coords.shape[:1])
                for v in fn(coords.T, list(params[:npar]))]
        out = {}
        for i, tj in enumerate(tjoints):
            ux, uy, vx, vy = vals[4 * i:4 * i + 4]
            out[tj.joint] = np.arctan2(np.abs(ux * vy - uy * vx), ux * vx + uy * vy)
        return out

    return angles


def mechanical_advantage(K, q) -> np.ndarray:
    """``|1 / K[:, j, q]|`` for every dependent coordinate ``j`` (K: (N, n_dep, s))."""
    with np.errstate(divide="ignore"):
        return np.abs(1.0 / np.asarray(K, dtype=float)[:, :, q])
