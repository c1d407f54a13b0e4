"""The joint protocol (reducedmech.joints): the registry, the spec's dispatch to the
kinds, the spanning tree and the loop closure, the classical rows of every kind against
the independent mpmath reference, coincidence, drivability and the reaction columns of
the inverse dynamics."""

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech.joints import JOINT_KINDS, GearPair, JointKind, Prismatic, Revolute
from reducedmech.model import Joint

from conftest import BUNDLED, TEST_SPECS, random_states, reference, spec_path

GEARED = Path(str(resources.files("reducedmech.examples").joinpath("geared_fivebar.toml")))
ALL = [spec_path(n) for n in BUNDLED + TEST_SPECS] + [GEARED]


def test_registry():
    assert JOINT_KINDS == {"revolute": Revolute, "prismatic": Prismatic, "gear": GearPair}
    for key, cls in JOINT_KINDS.items():
        assert cls.kind == key and issubclass(cls, JointKind) and issubclass(cls, Joint)
        assert key not in cls.spec_keys and "name" not in cls.spec_keys
        assert cls.n_reactions >= 1 and len(cls.reaction_names) >= cls.n_reactions
    assert [cls.tree_edge for cls in JOINT_KINDS.values()] == [True, True, False]
    assert [cls.pins for cls in JOINT_KINDS.values()] == [True, False, False]
    assert [cls.driver_kind for cls in JOINT_KINDS.values()] == [None, "displacement", None]
    assert [cls.has_coordinate for cls in JOINT_KINDS.values()] == [False, True, False]


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_spec_tables_become_their_kinds(path):
    """Each [[joints]] table is read by the class of its key, in the spec's order."""
    raw = tomllib.loads(path.read_text())
    model = reducedmech.load(path).model
    assert len(model.joints) == len(raw["joints"])
    for table, joint in zip(raw["joints"], model.joints):
        (key,) = [k for k in JOINT_KINDS if k in table]
        assert type(joint) is JOINT_KINDS[key] and joint.kind == key
        assert str(joint.first) == table[key][0] and str(joint.second) == table[key][1]


MOBILITY = {"paper_fivebar": 2, "fourbar": 1, "slider_crank": 1, "slider_2dof": 2, "watt_sixbar": 1,
            "threedof_sevenbar": 3, "chain_sevenbody": 1, "slider_crank_offset": 1, "fivebar_massive": 2,
            "geared_fivebar": 1}


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_tree_and_chords(path):
    """Tree edges are kinds that can be one, a gear pair is always a chord; the mobility
    of the coordinates less the loop-closure rows matches the planar count
    3 (bodies) - 2 (revolute, prismatic) - 1 (gear) (Gruebler) and the mechanism's own."""
    mech = reducedmech.load(path)
    chain, model = mech.chain, mech.model
    assert all(j.tree_edge for j in chain.tree)
    assert set(chain.tree) | set(chain.chords) == set(model.joints)
    assert all(j in chain.chords for j in model.joints if not j.tree_edge)
    gruebler = 3 * len(model.bodies) - sum(j.n_reactions for j in model.joints)
    assert len(chain.coords) - chain.n_rows == gruebler == MOBILITY[path.stem]
    # A prismatic pair's displacement is a coordinate; the other coordinates are angles.
    disp = {j.name for j in model.joints if j.coordinate is not None}
    assert disp == {j.name for j in model.joints if j.has_coordinate}
    assert [not a for a in chain.coord_is_angle] == [n in disp for n in chain.coord_names]


def _centre_accelerations(mech, ref):
    """(ax, ay, alpha) of every body's reference point (centre of mass, or the frame origin
    when massless) from the reference's frame-origin accelerations."""
    model = mech.model
    values = model.parameter_values()
    out = []
    for b, body in model.bodies.items():
        ax, ay, alpha = ref["acceleration"][b]
        th, w = ref["pose"][b][2], ref["velocity"][b][2]
        c = (0.0, 0.0) if body.com is None else tuple(float(v.subs(values)) if hasattr(v, "subs") else float(v)
                                                       for v in body.com)
        r = (math.cos(th) * c[0] - math.sin(th) * c[1], math.sin(th) * c[0] + math.cos(th) * c[1])
        out += [ax - alpha * r[1] - w * w * r[0], ay + alpha * r[0] - w * w * r[1], alpha]
    return np.array(out)


@pytest.mark.parametrize("path", [spec_path("slider_2dof"), spec_path("slider_crank_offset"), spec_path("fourbar"),
                                  GEARED], ids=lambda p: p.stem)
def test_classical_acceleration_rows_hold_on_the_reference_motion(path, rng):
    """Every joint's acceleration-constraint rows of the classical system, applied to
    the reference's accelerations (with its own velocities), are satisfied: the
    Jacobians and velocity-product terms of each kind against the independent solve."""
    from reducedmech.reference import absolute

    mech = reducedmech.load(path)
    model = mech.model
    nb = len(model.bodies)
    for st in random_states(mech, 3, rng, spread=0.5):
        E, f = mech._classical.solve(np.array(st.coords), st.rates, st.params[:len(model.parameters)],
                                     system_only=True)
        drivers = {d.name: float(st.coords[i]) for i, d in enumerate(model.drivers)}
        rates = {d.name: float(st.rates[i]) for i, d in enumerate(model.drivers)}
        raw = absolute.solve(model.source, mech.body_poses(st), drivers, rates,
                             params={p.name: float(v) for p, v in zip(model.parameters, st.params)}, dps=30)
        ref = {k: {b: tuple(float(x) for x in v) for b, v in raw[k].items()}
               for k in ("acceleration", "pose", "velocity")}
        a = _centre_accelerations(mech, ref)
        rows = E[3 * nb:, :3 * nb]
        assert not np.any(E[3 * nb:, 3 * nb:])  # the constraint rows hold no reactions
        scale = np.max(np.abs(rows), axis=1) * np.max(np.abs(a)) + np.abs(f[3 * nb:])
        assert np.all(np.abs(rows @ a - f[3 * nb:]) <= 1e-10 * scale)


def test_gear_centres_are_not_pinned_together(tmp_path):
    """A gear pair does not make its centres coincide (a spring between them has a
    direction), a revolute pair does (a spring across it is refused)."""
    text = GEARED.read_text()
    ok = tmp_path / "spring_between_centres.toml"
    ok.write_text(text + '\n[[loads]]\nspring = ["crank1.O", "crank2.O"]\nk = 10\n')
    assert reducedmech.load(ok).model.loads[-1].k == 10
    bad = tmp_path / "spring_across_pin.toml"
    bad.write_text(text + '\n[[loads]]\nspring = ["crank1.O", "ground.O1"]\nk = 10\n')
    with pytest.raises(reducedmech.SpecError, match="the two ends coincide"):
        reducedmech.load(bad)


def test_reactions_have_their_named_components(rng):
    """The classical reactions have as many components as the kind names, and agree with
    the reference's for every kind (revolute, prismatic, gear)."""
    for path in (spec_path("slider_2dof"), GEARED):
        mech = reducedmech.load(path)
        st = random_states(mech, 1, rng)[0]
        cla = mech.classical(st)
        ref = reference(mech, st)
        for j in mech.model.joints:
            assert len(cla.reactions[j.name]) == len(j.reaction_names) == len(ref["reactions"][j.name])
            assert np.allclose(cla.reactions[j.name], ref["reactions"][j.name], rtol=1e-9,
                               atol=1e-9 * max(abs(v) for v in ref["reactions"][j.name]))


def test_inverse_dynamics_reports_the_tooth_force():
    """design.torque: the gear pair's reaction columns are R_mesh_x, R_mesh_y, R_mesh_Fn,
    the normal force is |F| and the driving moment reproduces the prescribed motion."""
    from reducedmech.design import torque

    mech = reducedmech.load(GEARED)
    res = torque(mech, t_end=0.02, dt=0.005)
    cols = res.columns()
    assert {"R_mesh_x", "R_mesh_y", "R_mesh_Fn", "R_O1_x", "R_O1_y"} <= set(cols)
    assert "R_mesh_M" not in cols
    fn = cols["R_mesh_Fn"]
    assert np.all(fn >= 0)
    assert np.allclose(fn, np.hypot(cols["R_mesh_x"], cols["R_mesh_y"]), rtol=1e-12)
    assert res.check["reduced"] < 1e-9 and res.check["classical"] < 1e-9


def test_prismatic_displacement_is_the_only_drivable_joint():
    model = reducedmech.load(spec_path("slider_2dof")).model
    kinds = {d.name: d.kind for d in model.drivers}
    for j in model.joints:
        if j.name in kinds:
            assert j.driver_kind == kinds[j.name] == "displacement"
    assert Revolute.not_drivable[0] == "is a revolute joint"
    assert "gear pair" in GearPair.not_drivable[0]
