"""The benchmark's scalable chains (reducedmech.bench.chains) and the generic SymPy
KanesMethod peer (reducedmech.bench.peers.sympy_generic)."""

import dataclasses
import math

import pytest

import reducedmech
from reducedmech.bench.chains import MAX_LOOPS, stacked_fourbars, stacked_pose
from reducedmech.spec import parse_spec

from conftest import SPECS

TOL = 1e-9


def _stacked(n):
    return reducedmech.Mechanism(parse_spec(stacked_fourbars(n), source=f"stacked_fourbars({n})"))


def _close(a, b, tol=TOL):
    return abs(a - b) <= tol * max(1.0, abs(b))


@pytest.mark.parametrize("n", range(1, MAX_LOOPS + 1))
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
        pose = stacked_pose(MAX_LOOPS, deg)
        assert len(pose) == 1 + 2 * MAX_LOOPS


@pytest.mark.parametrize("n", [0, 7, 2.0, True])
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
