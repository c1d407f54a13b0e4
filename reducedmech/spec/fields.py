"""The numeric and reference fields of a spec, read against its parameters.

Every value is read twice (see :mod:`reducedmech.expr`): as the model's SymPy expression
with floats, checked at the parameters' values to be real, finite and within the caps,
and exactly (decimal numbers as rationals), for the tests that float rounding could
fool.
"""

import difflib
import math

import sympy as sp

from ..expr import ExpressionError, exact_value, parse_expression, real_value
from ..model import GROUND, PointRef
from .reader import Value, check_cap, describe, did_you_mean, type_name

__all__ = ["Fields"]


class Fields:
    """Reads the fields of one spec: numbers and expressions of its parameters, loads
    (which may also use the time and the state), angles, pairs, point and body
    references. ``ground`` and ``bodies`` are filled in as the spec is read."""

    def __init__(self, reader, symbols, defaults, exact_params, state, angle_unit):
        self.r = reader
        self.symbols = symbols
        self.exact_params = exact_params
        self.state = state
        self.angle_unit = angle_unit
        self.at_default_values = {symbols[k]: defaults[k] for k in defaults}
        self.ground = {}
        self.bodies = {}
        self.exact_points = {}

    def to_rad(self, expr):
        """An angle expression in the spec's unit, in rad."""
        return expr * sp.pi / 180 if self.angle_unit == "deg" else expr

    def to_rad_value(self, v):
        return math.radians(v) if self.angle_unit == "deg" else v

    def exact(self, value, where, names=None):
        try:
            return exact_value(value, self.exact_params if names is None else names)
        except ExpressionError as exc:
            raise self.r.error(where, str(exc), exc.hint) from None

    def field(self, value, where, kind=None):
        """A numeric field: real and finite at the parameters' values, within its cap."""
        r = self.r
        try:
            e = parse_expression(value, self.symbols)
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint) from None
        v, why = real_value(e, self.at_default_values)
        if why:
            raise r.error(where, f"{describe(value)} {why} at the parameters' values", "give a real, finite value")
        x = self.exact(value, where)
        if kind is not None:
            check_cap(r, where, kind, v, x)
        return Value(e, v, x)

    def load_expr(self, value, where, kind="load"):
        """A load value: may also use the time ``t`` and the state (``phi_<body>``,
        ``dphi_<body>``, ``s_<prismatic joint>``, ``ds_<prismatic joint>``). Its
        divisions are checked at the parameters' values and t = 0 (the state is not
        known yet); a load of the parameters and t alone is also checked there."""
        r, state = self.r, self.state
        hint = "a load may use parameters, t, phi_BODY, dphi_BODY, s_JOINT, ds_JOINT"
        try:
            e = parse_expression(value, {**state, **self.symbols})
        except ExpressionError as exc:
            raise r.error(where, str(exc), exc.hint or hint) from None
        names = {**{n: None for n in state}, "t": sp.Integer(0), **self.exact_params}
        x = self.exact(value, where, names)
        if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.I):
            raise r.error(where, f"{describe(value)} is undefined or not real whatever the state",
                          "give a real, finite value")
        if not (e.free_symbols - set(self.symbols.values()) - {state["t"]}):
            v, why = real_value(e, {**self.at_default_values, state["t"]: 0.0})
            if why:
                raise r.error(where, f"{describe(value)} {why} at the parameters' values and t = 0",
                              "give a real, finite value")
            check_cap(r, where, kind, v, x)
        return e

    def angle(self, value, where):
        """An angle at the instant, in rad. In radians, more than a full turn is taken for
        degrees written under angle_unit = "rad" (a silent wrong pose otherwise)."""
        v = self.field(value, where).value
        if self.angle_unit == "rad" and abs(v) > 2 * math.pi + 1e-9:
            raise self.r.error(where, f"{v:g} rad is more than a full turn: the angles look like degrees",
                               "set angle_unit = \"deg\", the default, or give the angle in radians")
        rad = self.to_rad_value(v)
        check_cap(self.r, where, "angle", rad, None)
        return rad

    def fixed_angle(self, value, where):
        """A fixed angle of the geometry (an offset), as an expression in rad."""
        off = self.field(value, where)
        if self.angle_unit == "rad" and abs(off.value) > 2 * math.pi + 1e-9:
            raise self.r.error(where, f"{off.value:g} rad is more than a full turn: the angle looks like degrees",
                               "set angle_unit = \"deg\", the default, or give it in radians")
        check_cap(self.r, where, "angle", self.to_rad_value(off.value), None)
        return self.to_rad(off.expr)

    def vector(self, value, where, kind=None):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            got = f"a list of {len(value)}" if isinstance(value, (list, tuple)) else type_name(value)
            raise self.r.error(where, f"must be a pair [x, y], got {got}", "write [x, y]")
        return (self.field(value[0], f"{where}[0]", kind), self.field(value[1], f"{where}[1]", kind))

    def pointref(self, value, where):
        r = self.r
        if not isinstance(value, str) or value.count(".") != 1:
            raise r.error(where, f"{value!r} is not a point reference", "write \"body.point\", e.g. \"ground.A\"")
        b, p = value.split(".")
        if b == GROUND:
            if p not in self.ground:
                raise r.error(where, f"the ground has no point {p!r}",
                              f"ground points: {', '.join(self.ground) or 'none'}")
        elif b not in self.bodies:
            close = difflib.get_close_matches(b, list(self.bodies), n=1)
            raise r.error(where, f"unknown body {b!r}",
                          f"did you mean {close[0]!r}?" if close else f"bodies: ground, {', '.join(self.bodies)}")
        elif p not in self.bodies[b].points:
            raise r.error(where, f"body {b!r} has no point {p!r}",
                          f"points: {', '.join(self.bodies[b].points)}")
        return PointRef(b, p)

    def body_ref(self, value, where, allowed, hint_missing):
        r = self.r
        if value is None:
            raise r.error(where, "required field is missing", hint_missing)
        r.name_ref(value, where, "a body", f"{where.rsplit('.', 1)[-1]} = \"BODY\"")
        if value not in allowed:
            raise r.error(where, f"unknown body {value!r}", did_you_mean(value, allowed))
        return value
