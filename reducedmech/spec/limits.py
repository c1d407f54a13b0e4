"""The bounds a spec is read within: file size, name length, nesting depth, the caps on
values (docs/spec.md, "Limits") and the names a mechanism may not take."""

import re
import sys
from typing import NamedTuple

__all__ = ["MAX_SPEC_BYTES", "MAX_NAME_LENGTH", "MAX_DESCRIPTION_LENGTH", "MAX_DEPTH", "Cap", "CAPS",
           "SHADOWED_MODULES"]

#: The largest spec file read [bytes].
MAX_SPEC_BYTES = 1_000_000
#: The longest name (of the mechanism, a body, point, joint, parameter) [characters].
MAX_NAME_LENGTH = 64
#: The longest description [characters].
MAX_DESCRIPTION_LENGTH = 10_000
#: The deepest nesting of tables and lists in a spec.
MAX_DEPTH = 20


class Cap(NamedTuple):
    """The range of one kind of value: ``|v| <= limit`` (``0 < v <= limit`` when
    ``positive``, ``0 <= v <= limit`` when ``non_negative``)."""

    limit: float
    unit: str
    what: str
    positive: bool = False
    non_negative: bool = False


#: The caps on a spec's values at the parameters' values, in SI units (docs/spec.md).
CAPS = {
    "length": Cap(1e6, "m", "a length or coordinate"),
    "axis": Cap(1e6, "", "an axis component"),
    "mass": Cap(1e12, "kg", "mass", positive=True),
    "inertia": Cap(1e12, "kg m^2", "moment of inertia", non_negative=True),
    "angle": Cap(1e6, "rad", "an angle"),
    "rate": Cap(1e8, "rad/s or m/s", "a rate"),
    "load": Cap(1e12, "N or N m", "a load"),
    "gravity": Cap(1e6, "m/s^2", "a gravity component"),
    "stiffness": Cap(1e12, "N/m", "stiffness", non_negative=True),
    "damping": Cap(1e12, "N s/m", "damping", non_negative=True),
    "free_length": Cap(1e6, "m", "free length", non_negative=True),
    "friction": Cap(1e12, "N m or N", "a Coulomb friction", non_negative=True),
    "friction_speed": Cap(1e8, "rad/s or m/s", "a friction's smoothing rate", positive=True),
}

#: Modules a generated module named like them would shadow when imported from its folder.
SHADOWED_MODULES = frozenset(sys.stdlib_module_names) | frozenset(
    {"numpy", "scipy", "matplotlib", "sympy", "cffi", "mpmath", "jinja2", "reducedmech", "pytest"})
_SHADOWED_LOWER = frozenset(m.lower() for m in SHADOWED_MODULES)

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
RESERVED_PARAMETERS = ("pi", "t", "sqrt", "sin", "cos", "tan", "atan2", "abs")
