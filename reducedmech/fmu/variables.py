"""The FMU's variables of a mechanism: typed data, in value-reference order.

One array of doubles holds every variable in the C wrapper, indexed by the value
reference, so the layout here is the wrapper's too (:class:`Layout` gives the offsets).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import sympy as sp

from ..points import point_names
from ..simulate import APPROACH_TOL

__all__ = ["Variable", "Layout", "layout", "parameter_roles", "DEAD_CENTRE_TOL", "CS_MAX_STEP"]

#: The event indicator is the smallest block singularity indicator minus this: the
#: handover threshold of reducedmech's own adaptive route.
DEAD_CENTRE_TOL = APPROACH_TOL
#: The Co-Simulation RK4's longest internal step [s] (a communication step is split into
#: equal steps no longer than this).
CS_MAX_STEP = 1e-4


@dataclass(frozen=True)
class Variable:
    """One Float64 (FMI 3) / Real (FMI 2) variable. ``derivative``: the value reference
    of the state it is the derivative of. ``start`` None: no start value."""

    name: str
    vr: int
    causality: str
    variability: str
    initial: str | None
    start: float | None = None
    description: str = ""
    derivative: int | None = None


@dataclass(frozen=True)
class Layout:
    """The variables and the offsets of each group in the value-reference array."""

    variables: tuple
    n_drivers: int
    n_dependent: int
    n_points: int
    n_params: int
    has_indicator: bool
    offsets: dict

    @property
    def size(self) -> int:
        return len(self.variables)


def _symbols(obj) -> set:
    """Every free symbol in a value made of dataclasses, mappings, sequences and SymPy
    expressions."""
    if isinstance(obj, sp.Basic):
        return set(obj.free_symbols)
    out: set = set()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            out |= _symbols(getattr(obj, f.name))
    elif isinstance(obj, dict):
        for k, v in obj.items():
            out |= _symbols(k) | _symbols(v)
    elif isinstance(obj, (tuple, list, set, frozenset)):
        for v in obj:
            out |= _symbols(v)
    return out


def parameter_roles(model) -> dict:
    """Parameter name -> ``"geometry"`` (in a body's or the ground's points or in a joint:
    it moves the loop closure), ``"inertia"`` (a body's mass, centre of mass or moment
    of inertia) or ``"load"`` (in a load); geometry wins over the others. (The C module's
    parameter vector also holds the driver scales ``mu_<driver>``, not named here.)"""
    geometry = _symbols(model.ground) | _symbols(model.joints)
    inertia: set = set()
    for body in model.bodies.values():
        geometry |= _symbols(body.points)
        inertia |= _symbols((body.mass, body.com, body.inertia))
    loads = _symbols(model.loads)
    roles = {}
    for p in model.parameters:
        roles[p.name] = ("geometry" if p in geometry else "inertia" if p in inertia else
                         "load" if p in loads else "geometry")
    return roles


def layout(mech, interface) -> Layout:
    """The variables of the FMU of ``mech`` (derived), its C module's ``interface``
    (the ``NAME.json`` of the C target) giving the names and sizes."""
    model = mech.model
    st = mech.assemble()
    s = interface["sizes"]["drivers"]
    coords = interface["coordinates"]
    drivers, dependent = coords[:s], coords[s:]
    if [d.name for d in model.drivers] != list(interface["drivers"]):
        raise ValueError("the C module's drivers are not the model's, in order")
    points = point_names(model)
    roles = parameter_roles(model)
    blocks = interface["sizes"]["blocks"]
    vs: list[Variable] = []
    offsets = {}

    def add(name, *args, **kw):
        vs.append(Variable(name, len(vs), *args, **kw))

    offsets["time"] = len(vs)
    add("time", "independent", "continuous", None, description="the independent variable [s]")
    offsets["q"] = len(vs)
    for i, n in enumerate(drivers):
        add(n, "local", "continuous", "exact", st.coords[i], description="driver coordinate (state)")
    offsets["qd"] = len(vs)
    for i, n in enumerate(drivers):
        add(f"d{n}", "local", "continuous", "exact", st.rates[i], description="driver rate (state)")
    offsets["der_q"] = len(vs)
    for i, n in enumerate(drivers):
        add(f"der({n})", "local", "continuous", "calculated", derivative=offsets["q"] + i,
            description="driver rate")
    offsets["der_qd"] = len(vs)
    for i, n in enumerate(drivers):
        add(f"der(d{n})", "local", "continuous", "calculated", derivative=offsets["qd"] + i,
            description="driver acceleration")
    offsets["dep"] = len(vs)
    for n in dependent:
        add(n, "output", "continuous", "calculated", description="dependent coordinate (position analysis)")
    offsets["out"] = len(vs)
    for d, n in zip(model.drivers, drivers):
        unit = "rad" if d.kind == "angle" else "m"
        add(f"out.{n}", "output", "continuous", "calculated",
            description=f"driver coordinate, as an output (the state {n}) [{unit}]")
    for d, n in zip(model.drivers, drivers):
        unit = "rad/s" if d.kind == "angle" else "m/s"
        add(f"out.d{n}", "output", "continuous", "calculated",
            description=f"driver rate, as an output (the state d{n}) [{unit}]")
    offsets["points"] = len(vs)
    for n in points:
        add(f"{n}.x", "output", "continuous", "calculated", description="point position, world x [m]")
        add(f"{n}.y", "output", "continuous", "calculated", description="point position, world y [m]")
    offsets["energy"] = len(vs)
    add("T", "output", "continuous", "calculated", description="kinetic energy [J]")
    add("V", "output", "continuous", "calculated", description="potential energy (gravity, springs) [J]")
    add("power", "output", "continuous", "calculated",
        description="power of the spec's non-conservative loads (the inputs' not included) [W]")
    add("input_power", "output", "continuous", "calculated",
        description="power of the inputs tau: sum of tau.<driver> times the driver's rate [W]")
    offsets["indicator"] = len(vs)
    if blocks:
        add("dead_centre_margin", "local", "continuous", "calculated",
            description="smallest block singularity indicator minus dead_centre_tol (event indicator)")
    offsets["tau"] = len(vs)
    for d in model.drivers:
        unit, what = ("N m", "moment") if d.kind == "angle" else ("N", "force")
        add(f"tau.{d.name}", "input", "continuous", None, 0.0,
            description=f"input: the {what} on the driver beyond the spec's loads, positive in the sense of "
                        f"its coordinate [{unit}]")
    offsets["p"] = len(vs)
    for i, par in enumerate(interface["parameters"]):
        role = roles.get(par["name"], "driver scale")
        add(par["name"], "parameter", "tunable" if role in ("inertia", "load") else "fixed", "exact",
            float(st.params[i]), description=f"{role} parameter")
    offsets["guess"] = len(vs)
    for i, n in enumerate(dependent):
        add(f"guess.{n}", "parameter", "fixed", "exact", st.coords[s + i],
            description="initial guess of the dependent coordinate (picks the assembly branch)")
    offsets["tol"] = len(vs)
    add("dead_centre_tol", "parameter", "fixed", "exact", DEAD_CENTRE_TOL,
        description="the run stops where a block singularity indicator falls to this")
    offsets["cs_step"] = len(vs)
    add("cs_max_step", "parameter", "fixed", "exact", CS_MAX_STEP,
        description="Co-Simulation: the longest internal RK4 step [s]")
    return Layout(_unique(vs, offsets), s, len(dependent), len(points), len(interface["parameters"]), bool(blocks),
                  offsets)


def _unique(vs, offsets) -> tuple:
    """The variables with unique names: the spec's own (coordinates, parameters) keep
    theirs; a name of the FMU's (``time``, ``T``, ``power``, ``d<driver>``, ...) that a
    spec name holds gets ``_`` appended until it is free."""
    own = set(range(offsets["q"], offsets["qd"])) | set(range(offsets["dep"], offsets["points"])) | set(
        range(offsets["p"], offsets["guess"]))
    taken = {v.name for v in vs if v.vr in own}
    out = []
    for v in vs:
        if v.vr not in own:
            name = v.name
            while name in taken:
                name += "_"
            taken.add(name)
            v = dataclasses.replace(v, name=name)
        out.append(v)
    return tuple(out)
