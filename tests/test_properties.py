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

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, note, settings
from hypothesis import strategies as st

import reducedmech
from reducedmech import State
from reducedmech.codegen.inmemory import c_module, numpy_module
from reducedmech.spec import parse_spec

PROPS = Path(__file__).parent / "data" / "props"
TOPOLOGIES = ("fourbar", "fivebar", "slider_crank", "slider_2dof")


#: Shrinking a failure can take minutes on these tests: off unless REDUCEDMECH_SHRINK=1.
PHASES = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target] + (
    [Phase.shrink] if os.environ.get("REDUCEDMECH_SHRINK") == "1" else [])


#: More examples for a deeper local run: REDUCEDMECH_PROPS_EXAMPLES=10 runs ten times as many.
EXAMPLES = float(os.environ.get("REDUCEDMECH_PROPS_EXAMPLES", "1"))


def profile(n):
    """Reproducible hypothesis settings: derandomized, no database, no deadline."""
    return settings(derandomize=True, database=None, deadline=None, max_examples=max(1, int(n * EXAMPLES)),
                    print_blob=False, phases=PHASES,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


# ---------------------------------------------------------------------------------------
# The parametric specs and the closed-form constructive geometry
# ---------------------------------------------------------------------------------------

#: Per topology: the drivers (in the spec's order), the drivers and dependent coordinates
#: that are prismatic displacements, and the bodies whose mass model may vary (the
#: drivers' own bodies always keep an inertia, so that the mass matrix is regular).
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
            # (the slider keeps its mass: a driven slider needs an inertia)
            if body not in ("slider", "piston") and draw(st.integers(0, 3)) == 0:
                vals[f"m{i}"] = 0.0
                vals[f"J{i}"] = 0.0
    rates = {d: draw(_f(-1.5, 1.5)) if d in SLIDES.get(topo, ()) else draw(_f(-15.0, 15.0)) for d in DRIVERS[topo]}
    des = Design(topo, vals, pose, rates)
    if vary:
        models = ["full", "point", "rotor", "massless", "about"]
        sliders = ["full", "point", "about"]  # a driven slider keeps its mass
        des.mass_models = {b: draw(st.sampled_from(sliders if b in ("slider", "piston") else models))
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
        assert abs(got - w) < 1e-9 * (1 + abs(w)), (n, got, w)
    return mech, state


def _drivers(mech):
    return [d.name for d in mech.model.drivers]


def _bodies(mech):
    return list(mech.model.bodies)


def close(a, b, tol, floor=0.0):
    """max |a - b| <= tol * max(max |b|, floor): relative in the max norm, with a floor
    (the natural scale of the quantity) for vectors whose entries are zero up to roundoff."""
    a = np.ravel(np.asarray(a, dtype=float))
    b = np.ravel(np.asarray(b, dtype=float))
    assert a.shape == b.shape
    err = float(np.max(np.abs(a - b), initial=0.0))
    ok = err <= tol * max(float(np.max(np.abs(b), initial=0.0)), floor, 1e-300)
    if not ok:
        note(f"close: err {err:.3g}, |b| {np.max(np.abs(b), initial=0.0):.3g}, floor {floor:.3g}\n a={a!r}\n b={b!r}")
    return ok


def scales(red):
    """Natural scales of a reduced result (mu_q = 1): accelerations (the driver
    accelerations, the bodies', and what each generalized force alone would give) and
    generalized forces (M*_ext, M*_in and J* times the accelerations)."""
    drivers = list(red.Jstar)
    M = [abs(red.Jstar[q]) for q in drivers]
    acc = max([abs(v) for v in red.eps.values()] + [abs(v) for v in red.accelerations.values()]
              + [abs(red.Mext[q]) / M[i] + abs(red.Min[q]) / M[i] for i, q in enumerate(drivers) if M[i] > 0])
    force = max([abs(red.Mext[q]) + abs(red.Min[q]) + M[i] * abs(red.accelerations[q]) for i, q in enumerate(drivers)])
    return acc, force


# ---------------------------------------------------------------------------------------
# a. exact reduced accelerations = classical method
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(10)
@given(data=st.data())
def test_reduced_equals_classical(topo, data):
    """Random geometry, mass models (massive, point mass, rotor, massless, inertia about a
    point), subsets of the loads, rates: the exact reduced accelerations equal the
    classical Newton-Euler method's (1e-9), so do the bodies' angular accelerations and
    velocities, and the kinetic energy from J*_q and J*_{q,r}."""
    des = data.draw(designs(topo, vary=True))
    mech, state = build(des, inline=data.draw(st.booleans(), label="inline"))
    assume(mech.condition(state) < 1e3)
    red = mech.derive().evaluate(state)
    cla = mech.classical(state, strict=False)  # the comparison is against absolute scales
    drivers, bodies = _drivers(mech), _bodies(mech)
    acc_scale, _ = scales(red)
    assert close([red.accelerations[q] for q in drivers], [cla.accelerations[q] for q in drivers], 1e-9, acc_scale)
    assert close([red.eps[b] for b in bodies], [cla.eps[b] for b in bodies], 1e-9, acc_scale)
    assert close([red.omega[b] for b in bodies], [cla.omega[b] for b in bodies], 1e-12)
    # T = 1/2 qd^T M qd from J*_q and J*_{q,r} equals the classical kinetic energy.
    T = 0.5 * sum(red.Jstar[q] * state.rates[i] ** 2 for i, q in enumerate(drivers))
    T += sum(red.Jmix[(drivers[i], drivers[j])] * state.rates[i] * state.rates[j]
             for i in range(len(drivers)) for j in range(i + 1, len(drivers)))
    assert abs(T - cla.kinetic_energy) <= 1e-10 * max(cla.kinetic_energy, 1e-300)


# ---------------------------------------------------------------------------------------
# b. generated C = generated NumPy (one parametric module per topology)
# ---------------------------------------------------------------------------------------

_GEN = {}


def generated(topo):
    """The props spec's mechanism and its generated NumPy and C modules (once per session)."""
    if topo not in _GEN:
        mech = reducedmech.load(PROPS / f"{topo}.toml")
        mech.derive()
        _GEN[topo] = (mech, numpy_module(mech), c_module(mech))
    return _GEN[topo]


def pvec(mod, des, mu=None):
    """The generated module's parameter vector of a design (mu_q last, default 1)."""
    mu = mu or {}
    return np.array([des.values[n] if n in des.values else float(mu.get(n[3:], 1.0)) for n in mod.PARAMETERS])


def assembled(mech, mod, des, p, data):
    """Drivers from the design, dependent coordinates by the NumPy module's solve_position
    from a perturbed closed-form guess; checked against the closed form. Returns x, qd."""
    drivers = np.array([des.pose[d] for d in mod.DRIVERS])
    exact = np.array([des.pose[c] for c in mod.DEPENDENT])
    kick = np.array([data.draw(_f(-0.05, 0.05), label="guess kick") for _ in exact])
    x, status = mod.solve_position(drivers, exact + kick, p)
    assert status == 0
    assert np.max(np.abs(x - np.r_[drivers, exact])) < 1e-9
    qd = np.array([des.rates[d] for d in mod.DRIVERS])
    assume(mech.condition(State(tuple(x), tuple(qd), tuple(p))) < 1e3)
    return x, qd


def _c_call(cmod, name, args, *sizes):
    """Call a generated C function with output arrays of the given sizes."""
    outs = [np.full(n, 1.2345e300) for n in sizes]
    keep = [np.ascontiguousarray(a, dtype=float) for a in args]
    status = cmod.fn(name)(*[cmod._ptr(a) for a in keep], *[cmod._ptr(o) for o in outs])
    return outs, status


@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(25)
@given(data=st.data())
def test_generated_c_equals_numpy(topo, data):
    """The generated C module equals the generated NumPy module (1e-12) at random
    parameters (geometry, masses — some bodies massless —, loads, scales mu_q) and
    states: accelerations, every field of ``reduced``, each ``partial_<q>``, ``energy``,
    ``influence``, ``velocities``, ``second_partials`` and the position solve."""
    mech, mod, cmod = generated(topo)
    des = data.draw(designs(topo, massless=True))
    mu = {q: data.draw(_f(0.2, 5.0), label=f"mu_{q}") for q in des.drivers}
    p = pvec(mod, des, mu)
    x, qd = assembled(mech, mod, des, p, data)
    s, nb = len(mod.DRIVERS), len(mod.BODIES)
    tol = 1e-12

    # Position solve: the C module lands on the same pose from the same guess.
    xc, status = cmod.solve_position(x[:s], x[s:] + 0.01, p)
    assert status == 0 and np.max(np.abs(xc - x)) < 1e-12 * (1 + np.max(np.abs(x)))

    acc_n, eps_n, status_n = mod.accelerations(x, qd, p)
    acc_c, eps_c, status_c = cmod.accelerations(x, qd, p)
    assert status_n == 0 and status_c == 0
    # The generated module against the symbolic evaluation (same program, other printer).
    ref = mech.derive().evaluate(State(tuple(x), tuple(qd), tuple(p)))
    acc_scale, force_scale = scales(mech.derive().evaluate(State(tuple(x), tuple(qd), tuple(pvec(mod, des)))))
    assert close(acc_c, acc_n, tol, acc_scale) and close(eps_c, eps_n, tol, acc_scale)
    assert close(acc_n, [ref.accelerations[q] for q in mod.DRIVERS], 1e-11, acc_scale)

    # reduced: every field of the struct, each against its natural scale.
    red_n = mod.reduced(x, qd, p)
    red_c, status = cmod.reduced(x, qd, p)
    assert status == 0 and red_n[-1] == 0
    mu_v = np.array([mu[q] for q in mod.DRIVERS])
    floors = {"mu": np.max(np.abs(red_n[0])), "Jstar": np.max(np.abs(red_n[1])),
              "Mext": force_scale * mu_v.max(), "Min": force_scale * mu_v.max(), "eps53": acc_scale,
              "Jmix": np.max(np.abs(red_n[1])), "coupling": 1.0, "acc": acc_scale,
              "omega": np.max(np.abs(red_n[8])), "eps": acc_scale}
    for k, fname in enumerate(("mu", "Jstar", "Mext", "Min", "eps53", "Jmix", "coupling", "acc", "omega", "eps")):
        want = np.asarray(red_n[k]).reshape(red_c[fname].shape)
        assert close(red_c[fname], want, tol, floors[fname]), fname
    assert close(red_c["acc"], acc_n, tol, acc_scale)

    # Each partial reduced mechanism (C struct against the NumPy tuple, and against reduced).
    for q, dname in enumerate(mod.DRIVERS):
        part_n = getattr(mod, f"partial_{dname}")(x, qd, p)
        out = cmod.ffi.new(f"{cmod.prefix}_partial_t *")
        keep = [np.ascontiguousarray(a, dtype=float) for a in (x, qd, p)]
        assert cmod.fn(f"partial_{dname}")(*[cmod._ptr(a) for a in keep], out) == 0
        assert close([out.mu[b] for b in range(nb)], part_n[0], tol, floors["mu"])
        for k, fname in enumerate(("Jstar", "Mext", "Min", "eps53"), start=1):
            assert close(getattr(out, fname), part_n[k], tol, floors[fname]), fname
            assert close(part_n[k], red_n[k][q], tol, floors[fname]), fname

    # energy, influence coefficients, velocities, second partials.
    (T, V, P), status = _c_call(cmod, "energy", (x, qd, p), 1, 1, 1)
    T_n, V_n, P_n, status_n = mod.energy(x, qd, p)
    assert status == 0 and status_n == 0
    e_scale = abs(T_n) + abs(V_n)
    assert close(T, T_n, tol, e_scale) and close(V, V_n, tol, e_scale)
    assert close(P, P_n, tol, force_scale * np.max(np.abs(qd)))
    (K,), status = _c_call(cmod, "influence", (x, p), len(mod.DEPENDENT) * s)
    K_n, _ = mod.influence(x, p)
    assert status == 0 and close(K, K_n, tol)
    (xd, om), status = _c_call(cmod, "velocities", (x, qd, p), len(x), nb)
    xd_n, om_n, _ = mod.velocities(x, qd, p)
    assert status == 0 and close(xd, xd_n, tol) and close(om, om_n, tol)
    (H,), status = _c_call(cmod, "second_partials", (x, p), len(mod.DEPENDENT) * s * s)
    H_n, _ = mod.second_partials(x, p)
    assert status == 0 and close(H, H_n, tol)

    # The results do not depend on the scales mu_q (generated code too).
    acc_1, eps_1, _ = mod.accelerations(x, qd, pvec(mod, des))
    assert close(acc_1, acc_n, tol, acc_scale) and close(eps_1, eps_n, tol, acc_scale)


# ---------------------------------------------------------------------------------------
# c. power balance d(T + V)/dt = power of the non-conservative loads
# ---------------------------------------------------------------------------------------

def energy_rates(mod, x, qd, p, h):
    """(dT/dt, dV/dt) along the motion by a central difference (Richardson-extrapolated,
    O(h^4)), from the state advanced and rewound by h with the accelerations: drivers
    q +- h qd + h^2/2 qdd, rates qd +- h qdd, re-assembled with solve_position."""
    s = len(mod.DRIVERS)
    acc, _, _ = mod.accelerations(x, qd, p)

    def TV(step):
        q = x[:s] + step * qd + 0.5 * step * step * acc
        x2, status = mod.solve_position(q, x[s:], p)
        assert status == 0
        T, V, _, status = mod.energy(x2, qd + step * acc, p)
        assert status == 0
        return np.array([T, V])

    def central(hh):
        return (TV(hh) - TV(-hh)) / (2 * hh)

    return (4 * central(h / 2) - central(h)) / 3


def balance_error(dT, dV, power, scale):
    return abs(dT + dV - power) / scale


@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(20)
@given(data=st.data())
def test_power_balance(topo, data):
    """d(T + V)/dt by finite difference along the motion equals the ``power`` of the
    generated module's ``energy`` (1e-6 relative); the same check fails when the power, V
    or T has its sign flipped (where that term matters)."""
    mech, mod, _ = generated(topo)
    des = data.draw(designs(topo, massless=True))
    p = pvec(mod, des)
    x, qd = assembled(mech, mod, des, p, data)
    T, V, power, status = mod.energy(x, qd, p)
    assert status == 0
    # Time scale of the motion: the fastest body rate, the slider rates per length.
    _, omega, _ = mod.velocities(x, qd, p)
    acc, eps, _ = mod.accelerations(x, qd, p)
    ell = mech.chain.length_scale(p[:len(mech.model.parameters)])
    rate = max(np.max(np.abs(omega)), math.sqrt(np.max(np.abs(eps))),
               *[abs(qd[i]) / ell + math.sqrt(abs(acc[i]) / ell) for i, d in enumerate(mod.DRIVERS)
                 if des.is_slide(d)], 1e-3)
    h = 2e-3 / rate
    dT, dV = energy_rates(mod, x, qd, p, h)
    # Floor: the roundoff of the difference quotient, ~1e-14 (|T| + |V|) / h (near rest
    # the balance is 0 = 0 and cannot be resolved relatively).
    scale = max(abs(power), abs(dT), abs(dV), 1e-8 * (abs(T) + abs(V)) / h, 1e-300)
    note(f"dT={dT!r} dV={dV!r} power={power!r} T={T!r} V={V!r}")
    assert balance_error(dT, dV, power, scale) < 1e-6
    # The check is sharp: a sign error in the power, in V or in T would be caught.
    if abs(power) > 1e-3 * scale:
        assert balance_error(dT, dV, -power, scale) > 1e-3
    if abs(dV) > 1e-3 * scale:
        assert balance_error(dT, -dV, power, scale) > 1e-3
    if abs(dT) > 1e-3 * scale:
        assert balance_error(-dT, dV, power, scale) > 1e-3


def test_power_balance_detects_sign_errors():
    """The power balance check on the props five-bar at its instant, where every term is
    large: right signs pass, a flipped power, V or T fails by orders of magnitude."""
    mech, mod, _ = generated("fivebar")
    st_ = mech.assemble()
    x, qd, p = np.array(st_.coords), np.array(st_.rates), np.array(st_.params)
    T, V, power, _ = mod.energy(x, qd, p)
    dT, dV = energy_rates(mod, x, qd, p, 1e-5)
    scale = max(abs(power), abs(dT), abs(dV))
    assert min(abs(power), abs(dT), abs(dV)) > 0.05 * scale  # every term matters here
    assert balance_error(dT, dV, power, scale) < 1e-8
    for wrong in ((dT, dV, -power), (dT, -dV, power), (-dT, dV, power)):
        assert balance_error(*wrong, scale) > 1e-2


# ---------------------------------------------------------------------------------------
# d. rigid rotation and translation; e. the scales mu_q; f. the length unit
# ---------------------------------------------------------------------------------------

def moved(des, alpha, shift):
    """The design rotated by alpha about the world origin, then translated by shift:
    ground points, world-frame vectors (gravity, world forces, the guide's axis), the
    slider's frame offset and every body angle of the pose."""
    c, s_ = math.cos(alpha), math.sin(alpha)
    vals = dict(des.values)
    for P in GROUND_POINTS[des.topo]:
        x, y = vals[f"{P}x"], vals[f"{P}y"]
        vals[f"{P}x"], vals[f"{P}y"] = c * x - s_ * y + shift[0], s_ * x + c * y + shift[1]
    for a, b in WORLD_VECTORS:
        if a in vals:
            x, y = vals[a], vals[b]
            vals[a], vals[b] = c * x - s_ * y, s_ * x + c * y
    if "off" in vals:
        vals["off"] = wrap(vals["off"] + alpha)
    pose = {n: (v if des.is_slide(n) else wrap(v + alpha)) for n, v in des.pose.items()}
    return Design(des.topo, vals, pose, dict(des.rates), dict(des.mass_models), des.loads)


UNIT_POWER = {"pos": 1, "l0": 1, "force": 1, "gravity": 1, "inertia": 2, "moment": 2,
              "mass": 0, "k": 0, "cd": 0, "direction": 0, "angle": 0}


def rescaled(des, L):
    """The design in another length unit (1 m = L units): lengths x L, inertias x L^2,
    masses unchanged, forces x L, moments x L^2, stiffness and damping unchanged (force and
    length both x L), gravity x L; slider displacements and rates x L."""
    vals = {n: v * L ** UNIT_POWER[kind_of(n)] for n, v in des.values.items()}
    pose = {n: (v * L if des.is_slide(n) else v) for n, v in des.pose.items()}
    rates = {n: (v * L if des.is_slide(n) else v) for n, v in des.rates.items()}
    return Design(des.topo, vals, pose, rates, dict(des.mass_models), des.loads)


def load_scale(des, L):
    """The natural size [N] of the forces the design's loads put into the joints, whatever
    they happen to give at its pose: a spring's k times its rest or the mechanism's length
    (at its rest length it gives zero, but its rounding is k l0 u), a damper's c times the
    rates times L, a force's magnitude, a moment over L; where they cancel, the reactions
    are rounding of these."""
    def v(name):
        return float(des.values[name]) if isinstance(name, str) else float(name)

    rate = max([abs(r) for r in des.rates.values()] + [0.0])
    sizes = [0.0]
    for i, ld in enumerate(template(des.topo)["loads"]):
        if des.loads and i not in des.loads:
            continue
        if "spring" in ld:
            sizes.append(abs(v(ld["k"])) * max(abs(v(ld.get("length", 0.0))), L))
        elif "damper" in ld:
            sizes.append(abs(v(ld["c"])) * rate * L)
        elif "force" in ld:
            sizes.append(math.hypot(*(v(c) for c in ld["force"])))
        elif "moment" in ld:
            sizes.append(abs(v(ld["moment"])) / L)
    return max(sizes)


def _solve_both(des, inline):
    mech, state = build(des, inline)
    assume(mech.condition(state) < 1e3)
    # strict=False: a drawn scene may be in equilibrium (zero accelerations, no relative bound);
    # the checks below compare against absolute scales
    return mech, state, mech.derive().evaluate(state), mech.classical(state, strict=False)


def _reactions(mech, cla, force_factor=1.0, moment_factor=1.0, R=None):
    """All joint reaction components, forces multiplied by force_factor (and rotated by
    R), prismatic moments by moment_factor."""
    out = []
    for j in mech.model.joints:
        r = np.asarray(cla.reactions[j.name], dtype=float)
        f = r[:2] if R is None else R @ r[:2]
        out += list(f * force_factor) + [v * moment_factor for v in r[2:]]
    return np.array(out)


@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(8)
@given(data=st.data())
def test_rigid_motion_invariance(topo, data):
    """Rotating and translating the whole mechanism (ground points, world-frame forces,
    gravity, the guide's axis, every body angle, the slider's frame offset) leaves the
    accelerations, J*_q, M*_ext,q, M*_in,q and eq. (53) unchanged (1e-9) and rotates the
    joint reactions."""
    des = data.draw(designs(topo, vary=True))
    alpha = data.draw(ANGLE, label="alpha")
    shift = (data.draw(_f(-3.0, 3.0), label="tx"), data.draw(_f(-3.0, 3.0), label="ty"))
    inline = data.draw(st.booleans(), label="inline")
    mech, state, red, cla = _solve_both(des, inline)
    mech2, state2, red2, cla2 = _solve_both(moved(des, alpha, shift), inline)
    drivers, bodies = _drivers(mech), _bodies(mech)
    acc_scale, force_scale = scales(red)
    tol = 1e-9
    assert close([red2.eps[b] for b in bodies], [red.eps[b] for b in bodies], tol, acc_scale)
    assert close([red2.accelerations[q] for q in drivers], [red.accelerations[q] for q in drivers], tol, acc_scale)
    assert close([cla2.eps[b] for b in bodies], [red.eps[b] for b in bodies], tol, acc_scale)
    assert close([red2.Jstar[q] for q in drivers], [red.Jstar[q] for q in drivers], tol)
    assert close([red2.Mext[q] for q in drivers], [red.Mext[q] for q in drivers], tol, force_scale)
    assert close([red2.Min[q] for q in drivers], [red.Min[q] for q in drivers], tol, force_scale)
    assert close([red2.eps53[q] for q in drivers], [red.eps53[q] for q in drivers], tol, acc_scale)
    R = np.array([[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]])
    reac = _reactions(mech, cla, R=R)
    L = max(0.1, mech.chain.length_scale(state.params))
    assert close(_reactions(mech2, cla2), reac, tol, max(force_scale / L, load_scale(des, L)))


@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(8)
@given(data=st.data())
def test_mu_invariance(topo, data):
    """Random scales mu_q (``mech.parameter_vector(mu=...)``, or through the instant):
    accelerations and eq. (53) unchanged; mu_{j,q} x mu_q, J*_q x mu_q^2, M*_q x mu_q,
    J*_{q,r} x mu_q mu_r, coupling ratios unchanged."""
    des = data.draw(designs(topo, vary=True))
    mech, state, red, _ = _solve_both(des, data.draw(st.booleans(), label="inline"))
    drivers, bodies = _drivers(mech), _bodies(mech)
    mu = {q: data.draw(_f(0.05, 20.0), label=f"mu_{q}") for q in drivers}
    st_mu = State(state.coords, state.rates, mech.parameter_vector(mu=mu))
    assert st_mu.params[-len(drivers):] == tuple(mu[q] for q in drivers)
    eqs = mech.derive()
    acc_scale, force_scale = scales(red)
    tol = 1e-12
    for res in (eqs.evaluate(st_mu), eqs.evaluate(mech.instant(), mu=mu)):
        assert close([res.accelerations[q] for q in drivers], [red.accelerations[q] for q in drivers], tol, acc_scale)
        assert close([res.eps53[q] for q in drivers], [red.eps53[q] for q in drivers], tol, acc_scale)
        assert close([res.eps[b] for b in bodies], [red.eps[b] for b in bodies], tol, acc_scale)
        for q in drivers:
            assert close(res.Jstar[q], mu[q] ** 2 * red.Jstar[q], tol)
            assert close(res.Mext[q], mu[q] * red.Mext[q], tol, mu[q] * force_scale)
            assert close(res.Min[q], mu[q] * red.Min[q], tol, mu[q] * force_scale)
            assert close([res.mu[(b, q)] for b in bodies], [mu[q] * red.mu[(b, q)] for b in bodies], tol)
        for (q, r), v in red.Jmix.items():
            floor = mu[q] * mu[r] * math.sqrt(red.Jstar[q] * red.Jstar[r])
            assert close(res.Jmix[(q, r)], mu[q] * mu[r] * v, tol, floor)
            assert close(res.coupling[(q, r)], red.coupling[(q, r)], tol, 1.0)


@pytest.mark.parametrize("topo", TOPOLOGIES)
@profile(8)
@given(data=st.data())
def test_length_unit_invariance(topo, data):
    """The same mechanism in millimetres (lengths x 1000, inertias x 1e6, masses
    unchanged, forces x 1000, moments x 1e6, stiffness and damping unchanged, gravity x
    1000): angular accelerations unchanged, slider accelerations x 1000, J*_q and
    M*_ext,q in the new units, reactions x 1000, the same singularity indicator and
    condition number."""
    des = data.draw(designs(topo, vary=True))
    inline = data.draw(st.booleans(), label="inline")
    L = 1000.0
    mech, state, red, cla = _solve_both(des, inline)
    mech2, state2, red2, cla2 = _solve_both(rescaled(des, L), inline)
    drivers, bodies = _drivers(mech), _bodies(mech)
    slide = {q: des.is_slide(q) for q in drivers}
    acc_scale, force_scale = scales(red)
    tol = 1e-9
    assert close([red2.eps[b] for b in bodies], [red.eps[b] for b in bodies], tol, acc_scale)  # angular: unchanged
    assert close([red2.accelerations[q] / (L if slide[q] else 1.0) for q in drivers],
                 [red.accelerations[q] for q in drivers], tol, acc_scale)  # sliders: x L
    assert close([cla2.accelerations[q] / (L if slide[q] else 1.0) for q in drivers],
                 [red.accelerations[q] for q in drivers], tol, acc_scale)
    for q in drivers:
        # J*_q [kg m^2 or kg], M*_ext,q [N m or N] in the new unit.
        assert close(red2.Jstar[q] / (1.0 if slide[q] else L * L), red.Jstar[q], tol)
        assert close(red2.Mext[q] / (L if slide[q] else L * L), red.Mext[q], tol, force_scale)
    reac = _reactions(mech, cla, force_factor=L, moment_factor=L * L)
    assert close(_reactions(mech2, cla2), reac, tol, L * force_scale / max(0.1, mech.chain.length_scale(state.params)))
    assert red2.singularity == pytest.approx(red.singularity, rel=1e-6)
    assert red2.cond == pytest.approx(red.cond, rel=1e-6)
