"""Gear pairs end to end: the geared five-bar example (external gears), internal gears
(both signs of the internal case), a planetary set with a moving carrier and a gear
fixed to the ground. Every route (the reduced derivation, the classical Newton-Euler
method, the generated NumPy and C modules, the law of motion) is checked against the
independent absolute-coordinate mpmath reference, and the tooth force against the
reference's multiplier converted here from closed-form pitch radii."""

import dataclasses
import math
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from mpmath import mp

import reducedmech
from reducedmech.codegen import generate
from reducedmech.codegen.cload import load_c
from reducedmech.reference import absolute

from conftest import random_states, reference, rel_err

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("gear")

EXAMPLE = Path(str(resources.files("reducedmech.examples").joinpath("geared_fivebar.toml")))
D = 0.2  # the example's centre distance O1 O2 [m]


def _variant(tmp_path, name, *changes):
    """The example with text replacements, written as ``name``.toml."""
    text = EXAMPLE.read_text()
    for old, new in changes:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace('name = "geared_fivebar"', f'name = "{name}"'))
    return path


def _internal(tmp_path, ratio, offset, name):
    return _variant(tmp_path, name, ("ratio = 2", f"ratio = {ratio}"), ("offset = 240", f"offset = {offset}"))


PLANETARY = """
name = "planetary"
angle_unit = "deg"
[parameters]
d = 0.15
[ground]
points = { O = [0, 0] }
[bodies.arm]
points = { O = [0, 0], P = ["d", 0] }
mass = { m = 1.5, at = ["d/2", 0.01] }
inertia = { J = 0.01 }
[bodies.sun]
points = { O = [0, 0] }
inertia = { J = 0.004, about = "O" }
[bodies.planet]
points = { O = [0, 0], Q = [0.03, 0.02] }
mass = { m = 0.8, at = [0.004, 0] }
inertia = { J = 0.002 }
[bodies.ring]
points = { O = [0, 0] }
inertia = { J = 0.05, about = "O" }
[[joints]]
name = "Oa"
revolute = ["ground.O", "arm.O"]
[[joints]]
name = "Os"
revolute = ["arm.O", "sun.O"]
[[joints]]
name = "Or"
revolute = ["ring.O", "arm.O"]
[[joints]]
name = "Op"
revolute = ["arm.P", "planet.O"]
[[joints]]
name = "sp"
gear = ["sun.O", "planet.O"]
ratio = 0.5
carrier = "arm"
pressure_angle = 25
[[joints]]
name = "pr"
gear = ["planet.O", "ring.O"]
ratio = -4
carrier = "arm"
offset = 10
[[loads]]
moment = 4.0
on = "sun"
[[loads]]
moment = -2.0
on = "ring"
[[loads]]
force = [3.0, -5.0]
at = "planet.Q"
[[loads]]
gravity = [0, -9.81]
[drivers]
list = ["arm", "sun"]
[instant]
angles = { arm = 30, sun = 50 }
guess = { planet = -10, ring = 17.5 }
rates = { arm = 4, sun = -7 }
"""

FIXED_SUN = """
name = "fixed_sun"
angle_unit = "deg"
[ground]
points = { O = [0, 0] }
[bodies.arm]
points = { O = [0, 0], P = [0.12, 0] }
mass = { m = 1.0, at = [0.06, 0] }
inertia = { J = 0.003 }
[bodies.planet]
points = { O = [0, 0], Q = [0.02, 0.01] }
mass = { m = 0.5, at = [0.005, 0.002] }
inertia = { J = 0.0008 }
[[joints]]
name = "O"
revolute = ["ground.O", "arm.O"]
[[joints]]
name = "P"
revolute = ["arm.P", "planet.O"]
[[joints]]
name = "mesh"
gear = ["ground.O", "planet.O"]
ratio = 3
carrier = "arm"
[[loads]]
moment = 2.5
on = "arm"
[[loads]]
force = [0, -4.0]
at = "planet.Q"
[drivers]
list = ["arm"]
[instant]
angles = { arm = 20 }
guess = { planet = 26.6667 }
rates = { arm = 6 }
"""


def _write(tmp_path, text, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def geared():
    mech = reducedmech.load(EXAMPLE)
    mech.derive()
    return mech


@pytest.fixture(scope="module")
def specs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gears")
    return {"external": EXAMPLE,
            "internal_b_ring": _internal(tmp, -3, -210, "internal_b"),
            "internal_a_ring": _internal(tmp, -0.5, 15, "internal_a"),
            "planetary": _write(tmp, PLANETARY, "planetary"),
            "fixed_sun": _write(tmp, FIXED_SUN, "fixed_sun")}


def _raw_reference(mech, st, dps=30):
    """The reference's full result (multipliers included) at a state."""
    model = mech.model
    drivers = {d.name: float(st.coords[i]) for i, d in enumerate(model.drivers)}
    rates = {d.name: float(st.rates[i]) for i, d in enumerate(model.drivers)}
    params = {p.name: float(st.params[i]) for i, p in enumerate(model.parameters)}
    poses = mech.body_poses(st)
    return absolute.solve(model.source, poses, drivers, rates, params=params, dps=dps)


def _gears(mech):
    return [j for j in mech.model.joints if j.kind == "gear"]


# -- all routes against the reference -----------------------------------------------------------

@pytest.mark.parametrize("case", ["external", "internal_b_ring", "internal_a_ring", "planetary", "fixed_sun"])
def test_accelerations_and_reactions_agree_with_the_reference(case, specs, rng):
    """At generic poses and rates: the exact reduced accelerations and every body's
    angular acceleration to 1e-12, the classical ones to 1e-11, every reaction (the
    tooth forces and the pins' forces) to 1e-10 of the reference."""
    mech = reducedmech.load(specs[case])
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    bodies = list(mech.model.bodies)
    for st in random_states(mech, 5, rng, spread=1.0, max_cond=1e3):
        ref = reference(mech, st)
        red = eqs.evaluate(st)
        cla = mech.classical(st)
        acc_ref = [ref["driver_acc"][q] for q in drivers]
        eps_ref = [ref["alpha"][b] for b in bodies]
        assert rel_err([red.accelerations[q] for q in drivers], acc_ref) < 1e-12
        assert rel_err([red.eps[b] for b in bodies], eps_ref) < 1e-12
        assert rel_err([red.omega[b] for b in bodies], [ref["omega"][b] for b in bodies]) < 1e-12
        assert rel_err([cla.accelerations[q] for q in drivers], acc_ref) < 1e-11
        assert rel_err([cla.eps[b] for b in bodies], eps_ref) < 1e-11
        reac = [c for j in mech.model.joints for c in cla.reactions[j.name]]
        reac_ref = [c for j in mech.model.joints for c in ref["reactions"][j.name]]
        assert rel_err(reac, reac_ref) < 1e-10


def _pitch_radius_a(mech, gear, st):
    """rho = d / (1 + ratio), d the distance of the two centres' pivots on the carrier
    (closed form from the spec's numbers)."""
    poses = mech.body_poses(st)
    pts = []
    for ref_ in (gear.first, gear.second):
        x, y, th = poses[ref_.body] if ref_.body != "ground" else (0.0, 0.0, 0.0)
        lx, ly = (float(c) for c in mech.model.point_local(ref_))
        pts.append((x + math.cos(th) * lx - math.sin(th) * ly, y + math.sin(th) * lx + math.cos(th) * ly))
    ratio = float(gear.ratio)
    return math.dist(*pts) / (1 + ratio), pts


@pytest.mark.parametrize("case", ["external", "internal_b_ring", "internal_a_ring", "planetary", "fixed_sun"])
def test_tooth_force_is_the_reference_multiplier_converted(case, specs, rng):
    """The gear row's multiplier lambda is a pure couple -lambda on gear a; the tooth force
    at the pitch point has the tangential component Ft = -lambda / rho and the normal force
    Fn = |Ft| / cos(alpha) along the line of action: the classical route's (Fx, Fy, Fn)
    against these, rho from the centre distance."""
    mech = reducedmech.load(specs[case])
    for st in random_states(mech, 3, rng, spread=1.0, max_cond=1e3):
        raw = _raw_reference(mech, st)
        cla = mech.classical(st)
        for g in _gears(mech):
            rho, (oa, ob) = _pitch_radius_a(mech, g, st)
            with mp.workdps(40):
                lam = float(raw["multipliers"][g.name][0])
            alpha = float(g.pressure_angle)
            ft = -lam / rho
            fx, fy, fn = cla.reactions[g.name]
            assert fn >= 0
            assert fn == pytest.approx(abs(ft) / math.cos(alpha), rel=1e-10)
            e = np.subtract(ob, oa) / math.dist(oa, ob)
            t = np.array([-e[1], e[0]])
            assert np.array([fx, fy]) @ t == pytest.approx(ft, rel=1e-10)
            # The radial part: external gears pushed apart, a pinion toward its ring's centre.
            radial = np.array([fx, fy]) @ e
            assert radial == pytest.approx(-math.copysign(1, float(g.ratio)) * fn * math.sin(alpha), rel=1e-10,
                                           abs=1e-12 * fn)


def test_pitch_point_from_the_ratio(specs):
    """r_a = d / |1 + ratio|: the pitch point at d/3 (ratio 2), at -d/2 (ratio -3, beyond
    O1) and at 2d (ratio -0.5, beyond O2) along O1 -> O2."""
    for case, x in (("external", D / 3), ("internal_b_ring", -D / 2), ("internal_a_ring", 2 * D)):
        mech = reducedmech.load(specs[case])
        st = mech.assemble()
        g = _gears(mech)[0]
        P, u = g.pitch(_frame(mech, st), (float(g.ratio), float(g.pressure_angle)))
        assert P == pytest.approx([x, 0.0], abs=1e-15)
        assert abs(u[1]) == pytest.approx(math.cos(math.radians(20)), rel=1e-15)  # 20 deg off the tangent


def _frame(mech, st):
    """A frame of the pose, as the classical method builds it."""
    from reducedmech.classical import Frame

    model = mech.model
    values = model.parameter_values()
    poses = mech.body_poses(st)
    idx = {b: i for i, b in enumerate(model.bodies)}
    pose = np.array([poses[b] for b in model.bodies])
    R = {b: np.array([[math.cos(p[2]), -math.sin(p[2])], [math.sin(p[2]), math.cos(p[2])]]) for b, p in poses.items()}
    num = lambda xy: np.array([float(c.subs(values)) if hasattr(c, "subs") else float(c) for c in xy])  # noqa: E731
    points = {b: {p: num(xy) for p, xy in body.points.items()} for b, body in model.bodies.items()}
    ground = {p: num(xy) for p, xy in model.ground.items()}
    return Frame(idx, pose, R, {b: pose[i, :2] for b, i in idx.items()}, ground, points)


def test_flank_follows_the_load(geared, rng):
    """Braking instead of driving crank1 turns the tangential tooth force over: the
    classical route takes the other flank, the normal force stays positive, and the
    accelerations still agree with the reference."""
    mech = geared
    g = _gears(mech)[0]
    seen = set()
    for M1 in (15.0, -40.0):
        params = {"M1": M1}
        st = mech.assemble(params=params)
        raw = _raw_reference(mech, st)
        with mp.workdps(40):
            lam = float(raw["multipliers"][g.name][0])
        seen.add(math.copysign(1, lam))
        cla = mech.classical(st)
        ref = reference(mech, st)
        assert cla.reactions[g.name][2] > 0
        assert rel_err(cla.accelerations["crank1"], ref["driver_acc"]["crank1"]) < 1e-11
        assert rel_err(cla.reactions[g.name], ref["reactions"][g.name]) < 1e-10
    assert seen == {-1.0, 1.0}, "the two loads should load the two flanks"


def test_gear_kinematics_closed_forms(specs, rng):
    """External ratio 2: omega_crank2 = -omega_crank1 / 2. Planetary set (Willis):
    (omega_sun - omega_arm) / (omega_ring - omega_arm) = -r_ring / r_sun = -2."""
    mech = reducedmech.load(specs["external"])
    eqs = mech.derive()
    for st in random_states(mech, 3, rng, spread=1.0):
        res = eqs.evaluate(st)
        assert res.omega["crank2"] == pytest.approx(-res.omega["crank1"] / 2, rel=1e-14)
        assert res.K[("crank2", "crank1")] == pytest.approx(-0.5, rel=1e-14)
    mech = reducedmech.load(specs["planetary"])
    eqs = mech.derive()
    for st in random_states(mech, 3, rng, spread=1.0):
        w = eqs.evaluate(st).omega
        assert (w["sun"] - w["arm"]) / (w["ring"] - w["arm"]) == pytest.approx(-2.0, rel=1e-13)


# -- generated code and the law of motion ------------------------------------------------------

def test_generated_numpy_and_c_agree_with_the_reference(geared, tmp_path, rng):
    mech = geared
    generate(mech, tmp_path, target="all")
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen_geared", tmp_path / "geared_fivebar.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cmod = load_c(tmp_path / "geared_fivebar.c")
    states = random_states(mech, 6, rng, spread=1.5, max_cond=1e3)
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    p = np.array(states[0].params)
    acc_np, eps_np, st_np = mod.accelerations(X, QD, p)
    acc_c, eps_c, st_c = cmod.accelerations_batch(X, QD, p)
    assert (np.asarray(st_np) == 0).all() and (np.asarray(st_c) == 0).all()
    bodies = list(mech.model.bodies)
    for i, s in enumerate(states):
        ref = reference(mech, s)
        want = [ref["driver_acc"]["crank1"]] + [ref["alpha"][b] for b in bodies]
        assert rel_err(np.r_[acc_np[i], eps_np[i]], want) < 1e-12
        assert rel_err(np.r_[acc_c[i], eps_c[i]], want) < 1e-12
    # The position solve of the generated code closes the gear row too.
    s0 = states[0]
    x_c, status = cmod.solve_position(np.array(s0.coords[:1]), np.array(s0.coords[1:]) + 0.02, p)
    assert status == 0 and np.max(np.abs(np.asarray(x_c) - s0.coords)) < 1e-12


def test_law_of_motion_against_the_classical_route(geared):
    """RK4 in the generated C for 0.1 s: the energy balance closes, and the end state
    matches an adaptive integration of the classical method's accelerations."""
    from scipy.integrate import solve_ivp

    from reducedmech.simulate import simulate

    mech = geared
    tr = simulate(mech, 0.1, method="rk4", dt=2e-4, backend="c", progress=False)
    assert tr.status == 0 and tr.t[-1] == pytest.approx(0.1)
    assert np.ptp(tr.coords[:, 0]) > 0.5  # crank1 really turns
    assert np.max(np.abs(tr.energy_error)) < 1e-7 * np.max(np.abs(tr.T))  # the work is integrated by quadrature
    base = mech.assemble()
    guess = {"x": base.coords[1:]}

    def rhs(t, y):
        inst = mech.instant(drivers={"crank1": y[0]}, rates={"crank1": y[1]},
                            guess=dict(zip(mech.chain.dependent_names, guess["x"])))
        st = dataclasses.replace(mech.assemble(inst), t=t)
        guess["x"] = st.coords[1:]
        return [y[1], mech.classical(st).accelerations["crank1"]]

    sol = solve_ivp(rhs, (0.0, 0.1), [base.coords[0], base.rates[0]], method="DOP853", rtol=1e-11, atol=1e-11)
    assert tr.coords[-1, 0] == pytest.approx(sol.y[0, -1], rel=1e-8)
    assert tr.rates[-1, 0] == pytest.approx(sol.y[1, -1], rel=1e-7)


# -- bad gear specs ---------------------------------------------------------------------------

BAD = {
    "ratio_zero": ((("ratio = 2", "ratio = 0"),), "joints[5].ratio", "a gear ratio of 0"),
    "ratio_minus_one": ((("ratio = 2", 'ratio = "1 - 2"'),), "joints[5].ratio", "a gear ratio of -1"),
    "ratio_missing": ((("ratio = 2\n", ""),), "joints[5].ratio", "required field is missing"),
    "ratio_huge": ((("ratio = 2", "ratio = 2e6"),), "joints[5].ratio", "beyond the caps"),
    "ratio_near_minus_one": ((("ratio = 2", "ratio = -0.9999999999"),), "joints[5].ratio", "beyond the caps"),
    "pressure_angle_right": ((("pressure_angle = 20", "pressure_angle = 90"),), "joints[5].pressure_angle",
                             "a pressure angle of 90 deg is out of range"),
    "pressure_angle_negative": ((("pressure_angle = 20", "pressure_angle = -1"),), "joints[5].pressure_angle",
                                "out of range"),
    "carrier_is_a_gear": ((("offset = 240", 'offset = 240\ncarrier = "crank2"'),), "joints[5].carrier",
                          "the carrier 'crank2' is one of the gears"),
    "carrier_unknown": ((("offset = 240", 'offset = 240\ncarrier = "lnk1"'),), "joints[5].carrier",
                        "unknown body 'lnk1'"),
    "centre_not_pinned": ((('gear = ["crank1.O", "crank2.O"]', 'gear = ["crank1.O", "crank2.B"]'),),
                          "joints[5].gear[1]", "the gear centre crank2.B is not pinned to the carrier 'ground'"),
    "centres_on_one_pivot": ((('revolute = ["ground.O2", "crank2.O"]', 'revolute = ["ground.O1", "crank2.O"]'),),
                             "joints[5].gear", "both gear centres turn about one point of the carrier"),
    "gear_to_itself": ((('gear = ["crank1.O", "crank2.O"]', 'gear = ["crank1.O", "crank1.A"]'),),
                       "joints[5].gear", "joins body 'crank1' to itself"),
    "gear_key_of_prismatic": ((("offset = 240", "offset = 240\naxis = [1, 0]"),), "joints[5].axis", "unknown key"),
    "gear_driver": ((('list = ["crank1"]', 'list = ["mesh"]'),), "drivers.list[0]", "'mesh' is a gear pair"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_gear_specs_give_one_line(case, tmp_path):
    changes, where, fragment = BAD[case]
    path = _variant(tmp_path, "bad_gear", *changes)
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "solve", str(path)], capture_output=True, text=True,
                         cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"reducedmech: error: {path}: {where}: "), lines[0]
    assert fragment in lines[0]
    assert res.stdout == ""
