"""Property-based tests (hypothesis) on random planar mechanisms.

Four topologies — a four-bar, a five-bar (2 DOF), a slider-crank and a crank-rod-link-slider
(2 DOF, an angle and a displacement driver) — with random geometry, masses, inertias,
rates and loads (moments, also reacting on a moving body; forces in the world and in a
body frame; gravity; a spring; a damper). Each topology has a parametric spec in
``tests/data/props/`` (every length, mass, inertia, load and the prismatic axis and
offset are parameters); the tests either fill its parameters in (as parameters, or
inlined as number literals) and load it with ``Mechanism(parse_spec(raw))``, or use the
NumPy and C modules generated once from it.

The random geometry is built *constructively* so that it always assembles: the drivers'
values and the directions of the links are drawn, the joint positions follow along the
chain and the last ground point (or the guide's point) is placed where the loop closes.
The pose is known in closed form (no Newton solve is trusted to find it); poses close to
a dead centre are filtered out by the transmission angle.

Properties:

a. exact reduced accelerations = classical Newton-Euler accelerations (1e-9 relative);
b. generated C = generated NumPy (1e-12), on the accelerations, ``reduced``, the partial
   mechanisms, ``energy``, ``influence``, ``velocities`` and the position solve;
c. the power balance d(T + V)/dt = power of the non-conservative loads, by a central
   finite difference along the motion (and a sign error in either side is detected);
d. invariance under a rigid rotation and translation of the whole mechanism;
e. invariance under the scales mu_q of the partial mechanisms;
f. invariance under a change of length unit (m -> mm).

All tests are derandomized (``derandomize=True``, no example database), so CI runs the
same examples every time.
"""

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

import reducedmech
from conftest import rel_err
from reducedmech import SingularPoseError, State
from reducedmech.codegen.inmemory import c_module, numpy_module
from reducedmech.spec import parse_spec

PROPS = Path(__file__).parent / "data" / "props"
TOPOLOGIES = ("fourbar", "fivebar", "slider_crank", "slider_2dof")


def profile(n):
    """Reproducible hypothesis settings: derandomized, no database, no deadline."""
    return settings(derandomize=True, database=None, deadline=None, max_examples=n, print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


# ---------------------------------------------------------------------------------------
# The parametric specs and the closed-form constructive geometry
# ---------------------------------------------------------------------------------------

#: Drivers, dependent coordinates (body angles, prismatic displacements) and the
#: bodies whose mass model may vary (the drivers' bodies always keep an inertia).
DRIVERS = {"fourbar": ("crank",), "fivebar": ("crank", "rocker"), "slider_crank": ("crank",),
           "slider_2dof": ("crank", "slide")}
SLIDES = {"slider_crank": ("guide",), "slider_2dof": ("slide",)}
FREE_BODIES = {"fourbar": ("coupler", "rocker"), "fivebar": ("rod", "beam"), "slider_crank": ("rod", "piston"),
               "slider_2dof": ("rod", "link", "slider")}
#: Ground points (rotated and translated rigidly); vectors fixed in the world (rotated).
GROUND_POINTS = {"fourbar": ("A", "D", "K"), "fivebar": ("A", "H", "K"), "slider_crank": ("A", "G", "K"),
                 "slider_2dof": ("A", "G", "K")}
WORLD_VECTORS = (("gx", "gy"), ("Fx", "Fy"), ("ux", "uy"))

#: Kind of every free (not kinematically constrained) parameter: its unit and its range.
RANGES = {"pos": (-0.5, 0.5), "mass": (0.2, 5.0), "inertia": (5e-3, 0.5), "moment": (-30.0, 30.0),
          "force": (-80.0, 80.0), "gravity": (-15.0, 15.0), "k": (0.0, 1500.0), "l0": (0.0, 0.4),
          "cd": (0.0, 20.0)}


def kind_of(name):
    """Physical kind of a parameter of the props specs, from its name."""
    if name in ("k", "l0", "cd"):
        return name
    if name in ("gx", "gy"):
        return "gravity"
    if name in ("Fx", "Fy", "Tx", "Ty"):
        return "force"
    if name in ("ux", "uy"):
        return "direction"
    if name == "off":
        return "angle"
    if name[0] == "M":
        return "moment"
    if name[0] == "J":
        return "inertia"
    if name[0] == "m":
        return "mass"
    return "pos"  # every other parameter is a length or a point coordinate [m]


def template(topo):
    """The parametric props spec of a topology, as a dict (a fresh copy)."""
    return tomllib.loads((PROPS / f"{topo}.toml").read_text(encoding="utf-8"))


_TEMPLATES = {}


def parameter_names(topo):
    if topo not in _TEMPLATES:
        _TEMPLATES[topo] = template(topo)
    return list(_TEMPLATES[topo]["parameters"])


def wrap(a):
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def _u(a):
    return np.array([math.cos(a), math.sin(a)])


@dataclass
class Design:
    """One random mechanism: the props spec's parameter values, the pose (coordinate
    name -> rad or m, in closed form) and the drivers' rates."""

    topo: str
    values: dict
    pose: dict
    rates: dict
    mass_models: dict = field(default_factory=dict)  # body -> full/point/rotor/massless/about
    loads: tuple = ()  # indices of the props spec's loads kept (all by default)

    @property
    def drivers(self):
        return DRIVERS[self.topo]

    @property
    def dependent(self):
        return tuple(k for k in self.pose if k not in self.drivers)

    def is_slide(self, coord):
        return coord in SLIDES.get(self.topo, ())


def kinematics(topo, k):
    """Closed-form constructive geometry from the draws ``k``: parameter values of the
    constrained lengths and ground points, the pose, and the transmission quality
    (|sin| of the angle between the links that meet at the closing joint; 0 = dead centre)."""
    A = np.array([k["Ax"], k["Ay"]])
    B = A + k["a"] * _u(k["th1"])
    C = B + k["b"] * _u(k["psi"])  # rod / coupler direction psi; its frame is turned by beta
    vals = {"Ax": A[0], "Ay": A[1], "a": k["a"], "bx": k["b"] * math.cos(k["beta"]), "by": k["b"] * math.sin(k["beta"])}
    pose = {"crank": wrap(k["th1"])}
    second = wrap(k["psi"] - k["beta"])
    if topo == "fourbar":
        D = C - k["c"] * _u(k["chi"])
        vals.update(Dx=D[0], Dy=D[1], c=k["c"])
        pose.update(coupler=second, rocker=wrap(k["chi"]))
        quality = abs(math.sin(k["psi"] - k["chi"]))
    elif topo == "fivebar":
        E = C + k["c"] * _u(k["chi"])  # C is the joint D here (rod -> beam)
        H = E - k["d"] * _u(k["th4"])
        vals.update(Hx=H[0], Hy=H[1], c=k["c"], d=k["d"])
        pose.update(rocker=wrap(k["th4"]), rod=second, beam=wrap(k["chi"]))
        quality = abs(math.sin(k["psi"] - k["chi"]))
    elif topo == "slider_crank":
        G = C - k["s"] * _u(k["phig"])
        vals.update(Gx=G[0], Gy=G[1], ux=k["lam"] * math.cos(k["phig"]), uy=k["lam"] * math.sin(k["phig"]),
                    off=wrap(k["off"]))
        pose.update(rod=second, guide=k["s"])
        quality = abs(math.cos(k["psi"] - k["phig"]))
    elif topo == "slider_2dof":
        D = C + k["c"] * _u(k["chi"])
        G = D - k["s"] * _u(k["phig"])
        vals.update(Gx=G[0], Gy=G[1], c=k["c"], ux=k["lam"] * math.cos(k["phig"]),
                    uy=k["lam"] * math.sin(k["phig"]), off=wrap(k["off"]))
        pose = {"crank": pose["crank"], "slide": k["s"], "rod": second, "link": wrap(k["chi"])}
        quality = abs(math.sin(k["psi"] - k["chi"]))
    else:
        raise ValueError(topo)
    return {n: float(v) for n, v in vals.items()}, pose, quality


ANGLE = st.floats(-math.pi, math.pi)


def _f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def designs(draw, topo, min_quality=0.25, massless=False, vary=False):
    """A random assembled mechanism of a topology.

    ``massless``: some free bodies may get zero mass and inertia (parameter values; the
    spec structure is unchanged). ``vary``: also draw the mass model of every free body
    and a subset of the loads (these change the spec's structure).
    """
    k = {"Ax": draw(_f(-0.5, 0.5)), "Ay": draw(_f(-0.5, 0.5)), "a": draw(_f(0.05, 0.5)), "th1": draw(ANGLE),
         "b": draw(_f(0.15, 1.0)), "beta": draw(_f(-1.0, 1.0)), "psi": draw(ANGLE)}
    if topo in ("fourbar", "fivebar", "slider_2dof"):
        k["c"] = draw(_f(0.15, 1.0))
        k["chi"] = draw(ANGLE)
    if topo == "fivebar":
        k["d"] = draw(_f(0.15, 1.0))
        k["th4"] = draw(ANGLE)
    if topo in ("slider_crank", "slider_2dof"):
        k["phig"] = draw(ANGLE)
        k["s"] = draw(_f(-0.6, 0.6))
        k["lam"] = draw(_f(0.5, 2.0))
        k["off"] = draw(ANGLE)
    vals, pose, quality = kinematics(topo, k)
    assume(quality > min_quality)
    for name in parameter_names(topo):
        if name not in vals:
            vals[name] = draw(_f(*RANGES[kind_of(name)]))
    if massless:
        for body in FREE_BODIES[topo]:
            i = _body_index(topo, body)
            if f"m{i}" in vals and draw(st.integers(0, 3)) == 0:
                vals[f"m{i}"] = 0.0
                vals[f"J{i}"] = 0.0
    rates = {d: draw(_f(-1.5, 1.5)) if d in SLIDES.get(topo, ()) else draw(_f(-15.0, 15.0)) for d in DRIVERS[topo]}
    des = Design(topo, vals, pose, rates)
    if vary:
        models = ["full", "point", "rotor", "massless", "about"]
        des.mass_models = {b: draw(st.sampled_from(models if b not in ("slider", "piston") else ["full", "point", "about"]))
                           for b in FREE_BODIES[topo]}
        des.mass_models[DRIVERS[topo][0]] = draw(st.sampled_from(["full", "about"]))
        if topo == "fivebar":
            des.mass_models["rocker"] = draw(st.sampled_from(["full", "about", "rotor"]))
        n = len(template(topo)["loads"])
        des.loads = tuple(i for i in range(n) if draw(st.booleans()) or i == 0)
    note(f"design: {des}")
    return des


def _body_index(topo, body):
    """The index in the props spec's parameter names (m1, J1, g1x, ...) of a body."""
    order = {"fourbar": ("crank", "coupler", "rocker"), "fivebar": ("crank", "rod", "beam", "rocker"),
             "slider_crank": ("crank", "rod", "piston"), "slider_2dof": ("crank", "rod", "link", "slider")}[topo]
    return order.index(body) + 1


def spec_dict(des, inline=False, name=None):
    """The props spec of ``des`` as a dict: its parameters set to the design's values
    (or, ``inline``, every parameter replaced by its number literal), the pose as the
    instant (rad), the design's mass models and loads."""
    raw = template(des.topo)
    vals = des.values
    for body, model in des.mass_models.items():
        bt = raw["bodies"][body]
        i = _body_index(des.topo, body)
        if model == "point":
            bt.pop("inertia")
        elif model == "rotor":
            bt.pop("mass")
        elif model == "massless":
            bt.pop("mass")
            bt.pop("inertia")
        elif model == "about":
            # Inertia about the body's first point (its frame origin): J_P = J_C + m |C|^2.
            pname = next(iter(bt["points"]))
            gx, gy = vals[f"g{i}x"], vals[f"g{i}y"]
            bt["inertia"] = {"J": vals[f"J{i}"] + vals[f"m{i}"] * (gx * gx + gy * gy), "about": pname}
    if des.loads:
        raw["loads"] = [ld for i, ld in enumerate(raw["loads"]) if i in des.loads]
    raw["parameters"] = dict(vals)
    if name:
        raw["name"] = name
    angles = {d: des.pose[d] for d in des.drivers if not des.is_slide(d)}
    disps = {d: des.pose[d] for d in des.drivers if des.is_slide(d)}
    raw["instant"] = {"angles": angles, "guess": {c: des.pose[c] for c in des.dependent},
                      "rates": dict(des.rates)}
    if disps:
        raw["instant"]["displacements"] = disps
    if inline:
        raw = _inline(raw, vals)
        del raw["parameters"]
    return raw


def _inline(node, vals):
    if isinstance(node, dict):
        return {k: (v if k == "parameters" else _inline(v, vals)) for k, v in node.items()}
    if isinstance(node, list):
        return [_inline(v, vals) for v in node]
    if isinstance(node, str) and node in vals:
        return vals[node]
    return node


def build(des, inline=False):
    """Load the design's spec dict; returns (mechanism, assembled state)."""
    raw = spec_dict(des, inline)
    mech = reducedmech.Mechanism(parse_spec(raw, source="<hypothesis>"))
    state = mech.assemble()
    # The pose is the closed-form one (the guesses are exact): Newton only polishes it.
    names = mech.chain.coord_names
    want = [des.pose[n] for n in names]
    for n, got, w in zip(names, state.coords, want):
        assert abs(got - w) < 1e-9, (n, got, w)
    return mech, state


def design_state(mech, des, mu=None):
    """The design's exact pose as a State of ``mech`` (its parameters already in the spec)."""
    names = mech.chain.coord_names
    return State(tuple(des.pose[n] for n in names), tuple(des.rates[d] for d in des.drivers),
                 mech.parameter_vector(mu=mu))


def _drivers(mech):
    return [d.name for d in mech.model.drivers]


def _bodies(mech):
    return list(mech.model.bodies)


# ---------------------------------------------------------------------------------------
# a. exact reduced accelerations = classical method
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(10)
@given(data=st.data())
def test_reduced_equals_classical(topo, data):
    des = data.draw(designs(topo, vary=True))
    mech, state = build(des, inline=data.draw(st.booleans(), label="inline"))
    assume(mech.condition(state) < 1e3)
    red = mech.derive().evaluate(state)
    cla = mech.classical(state)
    drivers, bodies = _drivers(mech), _bodies(mech)
    acc = [red.accelerations[q] for q in drivers]
    assert rel_err(acc, [cla.accelerations[q] for q in drivers]) < 1e-9
    assert rel_err([red.eps[b] for b in bodies], [cla.eps[b] for b in bodies]) < 1e-9
    assert rel_err([red.omega[b] for b in bodies], [cla.omega[b] for b in bodies]) < 1e-12
    # T = 1/2 qd^T M qd from J*_q and J*_{q,r} equals the classical kinetic energy.
    T = 0.5 * sum(red.Jstar[q] * state.rates[i] ** 2 for i, q in enumerate(drivers))
    T += sum(red.Jmix[(drivers[i], drivers[j])] * state.rates[i] * state.rates[j]
             for i in range(len(drivers)) for j in range(i + 1, len(drivers)))
    assert abs(T - cla.kinetic_energy) <= 1e-10 * max(cla.kinetic_energy, 1e-12)
