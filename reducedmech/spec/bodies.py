"""The ``[ground]`` and ``[bodies.NAME]`` tables: points, masses and inertias."""

import sympy as sp

from ..expr import is_zero, real_value
from ..model import GROUND, Body
from .reader import type_name

__all__ = ["read_ground", "read_bodies", "BODY_KEYS"]

BODY_KEYS = ("points", "mass", "inertia")


def read_ground(f, raw):
    """The ground's points (world coordinates) into ``f.ground``."""
    r = f.r
    ground_t = r.table(raw, "ground", "ground", required=False)
    r.known_keys(ground_t, ("points",), "ground")
    for pname, xy in r.table(ground_t, "points", "ground.points", required=False).items():
        r.ident(pname, f"ground.points.{pname}")
        vx, vy = f.vector(xy, f"ground.points.{pname}", "length")
        f.ground[pname] = (vx.expr, vy.expr)
        f.exact_points[(GROUND, pname)] = (vx.exact, vy.exact)
    return f.ground


def read_bodies(f, raw):
    """The moving bodies into ``f.bodies``; an inertia given about a point is moved to
    the centre of mass (parallel axes), refusing one below ``m d^2``."""
    r = f.r
    bodies_t = r.table(raw, "bodies", "bodies", hint="add a [bodies.NAME] table with the points of each moving body")
    if not bodies_t:
        raise r.error("bodies", "a mechanism needs at least one moving body",
                      "add a [bodies.NAME] table with its points")
    for bname, bt in bodies_t.items():
        where = f"bodies.{bname}"
        r.ident(bname, where)
        if bname == GROUND:
            raise r.error(where, "'ground' is reserved for the fixed frame", "rename the body")
        if not isinstance(bt, dict):
            raise r.error(where, f"must be a table, got {type_name(bt)}",
                          f"write [bodies.{bname}] with points = {{ ... }}")
        r.known_keys(bt, BODY_KEYS, where)
        f.bodies[bname] = _body(f, bname, bt, where)
    return f.bodies


def _body(f, bname, bt, where):
    r = f.r
    points = {}
    points_t = r.table(bt, "points", f"{where}.points", hint="add points = { P = [x, y], ... } in the body's frame")
    for pname, xy in points_t.items():
        r.ident(pname, f"{where}.points.{pname}")
        if pname == "com":
            raise r.error(f"{where}.points.com", "'com' is reserved for the centre of mass", "rename the point")
        vx, vy = f.vector(xy, f"{where}.points.{pname}", "length")
        points[pname] = (vx.expr, vy.expr)
        f.exact_points[(bname, pname)] = (vx.exact, vy.exact)
    if not points:
        raise r.error(f"{where}.points", "a body needs at least one point", "add points = { P = [x, y] }")
    mass = com = inertia = None
    m_exact = com_exact = None
    if "mass" in bt:
        mt = r.table(bt, "mass", f"{where}.mass")
        r.known_keys(mt, ("m", "at"), f"{where}.mass")
        if "m" not in mt:
            raise r.error(f"{where}.mass.m", "required field is missing",
                          "give the mass in kg, e.g. mass = { m = 1.5, at = [x, y] }, or leave out mass")
        mv = f.field(mt["m"], f"{where}.mass.m", "mass")
        mass, m_exact = mv.expr, mv.exact
        at = mt.get("at", [0, 0])
        if isinstance(at, str):
            if at not in points:
                raise r.error(f"{where}.mass.at", f"body {bname!r} has no point {at!r}",
                              f"points: {', '.join(points)}")
            com, com_exact = points[at], f.exact_points[(bname, at)]
        else:
            cx, cy = f.vector(at, f"{where}.mass.at", "length")
            com, com_exact = (cx.expr, cy.expr), (cx.exact, cy.exact)
    if "inertia" in bt:
        it = r.table(bt, "inertia", f"{where}.inertia")
        r.known_keys(it, ("J", "about"), f"{where}.inertia")
        if "J" not in it:
            raise r.error(f"{where}.inertia.J", "required field is missing",
                          "give the moment of inertia in kg m^2, e.g. inertia = { J = 0.01, about = \"com\" }")
        Jv = f.field(it["J"], f"{where}.inertia.J", "inertia")
        J = Jv.expr
        about = r.name_ref(it.get("about", "com"), f"{where}.inertia.about", "a point or com", 'about = "com"')
        if about != "com":
            if about not in points:
                raise r.error(f"{where}.inertia.about", f"body {bname!r} has no point {about!r}",
                              f"use \"com\" or one of {', '.join(points)}")
            if mass is not None:
                px, py = points[about]
                J = J - mass * ((px - com[0]) ** 2 + (py - com[1]) ** 2)
                ex, ey = f.exact_points[(bname, about)]
                jc = Jv.exact - m_exact * ((ex - com_exact[0]) ** 2 + (ey - com_exact[1]) ** 2)
                # a float written for J_P may round m*d^2 down by an ulp: allowed
                if bool(sp.re(jc) < -sp.Rational(1, 10**12) * sp.re(Jv.exact)) and not is_zero(jc):
                    jc_f, _ = real_value(J, f.at_default_values)
                    raise r.error(f"{where}.inertia.J",
                                  f"J about {about} is smaller than m*d^2 to the centre: J_C would be "
                                  f"{jc_f if jc_f is not None else float(sp.re(jc)):g}",
                                  "check the mass, the centre or J")
        inertia = J  # without a mass: a rotor
    return Body(bname, points, mass, com, inertia)
