"""The benchmark's scalable chains (reducedmech.bench.chains) and the generic SymPy
KanesMethod peer (reducedmech.bench.peers.sympy_generic)."""

import dataclasses
import hashlib
import json
import math

import pytest

import reducedmech
from reducedmech.bench.chains import HAND_LOOPS, MAX_LOOPS, stacked_fourbars, stacked_pose
from reducedmech.spec import parse_spec

from conftest import SPECS, reference

TOL = 1e-9


def _stacked(n):
    return reducedmech.Mechanism(parse_spec(stacked_fourbars(n), source=f"stacked_fourbars({n})"))


def _close(a, b, tol=TOL):
    return abs(a - b) <= tol * max(1.0, abs(b))


@pytest.mark.parametrize("n", range(1, HAND_LOOPS + 1))
def test_stacked_fourbars(n):
    mech = _stacked(n)
    st = mech.assemble()
    assert len(mech.chain.chords) == n
    assert len(mech.model.bodies) == 1 + 2 * n
    assert all(not b.massless and b.mass is not None for b in mech.model.bodies.values())
    # the generator's guesses are the pose itself (closed-form circle intersection)
    guess = stacked_fourbars(n)["instant"]["guess"]
    for name, value in zip(mech.chain.coord_names, st.coords):
        if name != "crank":
            assert abs(math.degrees(value) - guess[name]) < 1e-9
    assert mech.condition(st) < 50  # every loop well away from a dead centre
    red = mech.derive().evaluate(st)
    cla = mech.classical(st)
    for q, v in red.accelerations.items():
        assert math.isfinite(v)
        assert _close(v, float(cla.accelerations[q]))


def test_stacked_three_is_chain_sevenbody():
    """n = 3 is the geometry of tests/data/specs/chain_sevenbody.toml (same pose)."""
    ours = _stacked(3)
    theirs = reducedmech.load(SPECS / "chain_sevenbody.toml")
    a = dict(zip(ours.chain.coord_names, ours.assemble().coords))
    b = dict(zip(theirs.chain.coord_names, theirs.assemble().coords))
    assert set(a) == set(b)
    for k in a:
        assert abs(a[k] - b[k]) < 1e-12


def test_stacked_full_turn_assembles():
    """Every loop closes over the whole crank revolution (no dead centre)."""
    for deg in range(0, 360, 15):
        pose = stacked_pose(HAND_LOOPS, deg)
        assert len(pose) == 1 + 2 * HAND_LOOPS


def test_stacked_hand_chains_unchanged():
    """The chains of n <= 6 loops are those of the hand-chosen geometry, byte for byte."""
    text = json.dumps([stacked_fourbars(n) for n in range(1, HAND_LOOPS + 1)], sort_keys=True)
    assert hashlib.sha256(text.encode()).hexdigest() == \
        "870d2c5810dd2f5b40f46a2c20623720e66d904dc1728e93a0ac2230441594a3"


def _transmission(u, v):
    """|sin| of the angle between two directions [deg]: 1 at 90 deg, 0 at a dead centre."""
    return abs(math.sin(math.radians(u - v)))


def test_long_chain_assembles_over_the_turn():
    """Beyond the hand-chosen loops (n = 11: both loops of the repeated pair, twice): the
    project's position solver, continued in 15 deg steps of the crank over a whole turn,
    lands on the circle-intersection pose, and every transmission angle of the repeated
    loops (coupler against rocker, and against the arm that drives it) stays within
    60 .. 120 deg (those of the hand-chosen loops within 40 .. 140 deg)."""
    n = 11
    spec = stacked_fourbars(n)
    mech = _stacked(n)
    chain = mech.chain
    pvals = [float(mech.model.defaults[p.name]) for p in mech.model.parameters]
    dep = list(chain.dependent_names)
    guess = [math.radians(spec["instant"]["guess"][b]) for b in dep]
    sin60, sin40 = math.sin(math.radians(60)), math.sin(math.radians(40))
    for deg in range(118, 118 + 360, 15):
        x = chain.assemble([math.radians(deg)], guess, pvals)
        guess = list(x[1:])
        pose = stacked_pose(n, deg % 360)
        for name, value in zip(dep, guess):
            assert abs(math.remainder(value - math.radians(pose[name]), 2 * math.pi)) < 1e-9, (deg, name)
        arm = pose["crank"]
        for k in range(1, n + 1):
            c, r = pose[f"coupler{k}"], pose[f"rocker{k}"]
            assert _transmission(c, r) >= (sin60 if k > HAND_LOOPS else sin40), (deg, k)
            assert _transmission(c, arm) >= sin60 or k <= HAND_LOOPS, (deg, k)
            if k < n:  # the direction of the arm point E_k, which drives loop k + 1
                ex, ey = spec["bodies"][f"rocker{k}"]["points"][f"E{k}"]
                arm = r + math.degrees(math.atan2(ey, ex))


def test_long_chain_against_the_reference(tmp_path):
    """n = 8 (two loops of the repeated pair): the exact accelerations of every body
    against the independent 50-digit absolute-coordinate solver."""
    path = tmp_path / "stacked_fourbars_8.json"
    path.write_text(json.dumps(stacked_fourbars(8)), encoding="utf-8")
    mech = reducedmech.load(path)
    st = mech.assemble()
    ours = mech.derive().evaluate(st)
    ref = reference(mech, st, dps=50)
    assert _close(ours.accelerations["crank"], ref["driver_acc"]["crank"], 1e-10)
    scale = max(abs(v) for v in ref["alpha"].values())
    for body, alpha in ref["alpha"].items():
        assert abs(float(ours.eps[body]) - alpha) <= 1e-10 * scale, body


@pytest.mark.parametrize("n", [0, MAX_LOOPS + 1, 2.0, True])
def test_stacked_bad_n(n):
    with pytest.raises(ValueError):
        stacked_fourbars(n)


# ------------------------------------------------------------------ the generic Kane peer

KANE_CASES = [
    ("paper_fivebar", lambda: reducedmech.load()),
    ("fourbar", lambda: reducedmech.load("fourbar")),
    ("watt_sixbar", lambda: reducedmech.load(SPECS / "watt_sixbar.toml")),
    ("threedof_sevenbar", lambda: reducedmech.load(SPECS / "threedof_sevenbar.toml")),
    # springs and dampers as well
    ("paper_fivebar_springs", lambda: reducedmech.load(SPECS / "paper_fivebar_springs.toml")),
    ("chain_sevenbody", lambda: reducedmech.load(SPECS / "chain_sevenbody.toml")),
    ("fivebar_massive", lambda: reducedmech.load(SPECS / "fivebar_massive.toml")),
    ("fourbar_rocker_driven", lambda: reducedmech.load(SPECS / "fourbar_rocker_driven.toml")),
] + [(f"stacked_{n}", lambda n=n: _stacked(n)) for n in (1, 2, 3)]


@pytest.mark.parametrize("name,make", KANE_CASES, ids=[c[0] for c in KANE_CASES])
def test_kane_generic_matches_reduced(name, make):
    pytest.importorskip("sympy.physics.mechanics")
    from reducedmech.bench.peers import sympy_generic as sg

    mech = make()
    st = mech.assemble()
    d = sg.derive(mech, memory=False)
    assert d["seconds"] > 0 and d["ops_mass"] > 0 and d["ops_forcing"] > 0
    n = len(mech.model.bodies)
    assert d["shape"] == (n, n)
    kane = sg.accelerations(mech, st, model=sg.build(mech, translation=d["translation"]))
    ref = mech.derive().evaluate(st).accelerations
    assert set(kane) == set(ref)
    for q in ref:
        assert _close(kane[q], ref[q]), (q, kane[q], ref[q])


def test_kane_generic_other_state_and_measures():
    """Away from the spec's instant too (another pose, rates, time), and the measures."""
    pytest.importorskip("sympy.physics.mechanics")
    from reducedmech.bench.peers import sympy_generic as sg

    mech = reducedmech.load(SPECS / "watt_sixbar.toml")
    d = sg.derive(mech, solver="adjugate", memory=True)
    assert d["peak_bytes"] > 0 and d["solver"] == "adjugate"
    st = mech.assemble(mech.instant(drivers={"crank": math.radians(200)}, rates={"crank": -7.0}))
    kane = sg.accelerations(mech, st)  # built and cached on the way
    ref = mech.derive().evaluate(st).accelerations
    assert _close(kane["crank"], ref["crank"])


def test_kane_generic_time_and_state_dependent_loads():
    """Loads that use t, phi_BODY and dphi_BODY (a motor curve, a pulsating force)."""
    pytest.importorskip("sympy.physics.mechanics")
    from reducedmech.bench.peers import sympy_generic as sg

    mech = reducedmech.load(SPECS / "fourbar_motor.toml")
    st = dataclasses.replace(mech.assemble(), t=0.37)
    kane = sg.accelerations(mech, st)
    ref = mech.derive().evaluate(st).accelerations
    assert _close(kane["crank"], ref["crank"])


def test_kane_generic_refuses_prismatic():
    pytest.importorskip("sympy.physics.mechanics")
    from reducedmech.bench.peers import sympy_generic as sg

    with pytest.raises(NotImplementedError):
        sg.translate(reducedmech.load("slider_crank"))


def test_long_chain_generated_c_in_parts(tmp_path):
    """n = 8: the long kernels are written in parts; the C builds warning-free and its
    accelerations are the derivation's, and a failed check in a later part leaves NaN
    in every output with the status SINGULAR."""
    import shutil
    import subprocess

    import numpy as np

    from reducedmech.codegen import generate
    from reducedmech.codegen.cload import load_c

    mech = _stacked(8)
    generate(mech, tmp_path, target="c")
    path = tmp_path / "stacked_fourbars_8.c"
    assert "stacked_fourbars_8_accelerations_driver_chart_part2(" in path.read_text(encoding="utf-8")
    for lang in (["gcc", "-std=c99"], ["g++", "-x", "c++"]):  # C99, and C++ as the runtime is
        if shutil.which(lang[0]) is None:
            pytest.fail(f"{lang[0]} is not installed")
        res = subprocess.run([*lang, "-O0", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", str(path),
                              "-o", str(tmp_path / "out.o")], capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", res.stderr
    cmod = load_c(path)
    st = mech.assemble()
    ref = mech.derive().evaluate(st)
    acc, eps, status = cmod.accelerations(np.array(st.coords), np.array(st.rates), np.array(st.params))
    assert status == 0
    assert _close(float(acc[0]), ref.accelerations["crank"], 1e-12)
    for k, body in enumerate(mech.model.bodies):
        assert _close(float(eps[k]), ref.eps[body], 1e-12)
    x = np.array(st.coords)
    x[-1] = math.nan  # the last loop's rocker: its block's check fails
    qd, p = np.array(st.rates), np.array(st.params)
    acc, eps = np.zeros(1), np.zeros(len(mech.model.bodies))
    status = cmod.fn("accelerations_driver_chart")(*(cmod._ptr(a) for a in (x, qd, p, acc, eps)))
    assert status == 1 and np.isnan(acc).all() and np.isnan(eps).all()
