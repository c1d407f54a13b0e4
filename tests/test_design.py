"""Design analysis (reducedmech.design, reducedmech.cli_design): inverse dynamics, cycle
analysis with dead centres and flywheel, member contributions, pruning, and their plots.

Every expected value comes from a route independent of the one under test: the paper's
reconstructed example (its consistent values, as in tests/test_paper_example.py), the
forward dynamics with the computed torques applied, the classical method's kinetic
energy, closed forms of the collinear (dead-centre) poses, finite differences of the body
poses, and the classical method on the re-read pruned spec.
"""

import csv
import json
import math
import tomllib

import numpy as np
import pytest

import reducedmech
from reducedmech import design
from reducedmech.cli import main
from reducedmech.mechanism import State

from conftest import DATA, SPECS, mechanism, spec_path

DESIGN = DATA / "design"
_LOADED = {}


def load(path):
    """A mechanism from a test-data file, cached for the session."""
    key = str(path)
    if key not in _LOADED:
        _LOADED[key] = reducedmech.load(path)
    return _LOADED[key]


# The paper example's consistent values: accelerations at the paper's pose for the two
# states, and the classical reactions F_B (rod on crank, x) and (X_E, Y_E) (rocker on beam).
PAPER_STATES = [
    (40.0, 60.0, -353.312302839117, 14.2857142857143, 760.883280757098, 972.870662460568, -742.857142857143),
    (40.0, 40.0, 403.785488958991, 14.2857142857143, 558.990536277603, 316.719242902208, -742.857142857143),
]


# -- inverse dynamics ---------------------------------------------------------------------

@pytest.mark.parametrize("w1, w4, e1, e4, FB, XE, YE", PAPER_STATES)
def test_inverse_dynamics_paper_pose_gives_the_papers_moments(w1, w4, e1, e4, FB, XE, YE):
    """With M1 = M4 = 0, the paper's accelerations at its pose need exactly M1 = 200 N m
    and M4 = 300 N m; both through the motion-expression route and directly."""
    mech = mechanism("paper_fivebar")
    motion = {"crank": f"pi/2 + {w1}*t + ({e1})/2*t**2", "rocker": f"pi + {w4}*t + ({e4})/2*t**2"}
    res = design.torque(mech, motion, t_end=1e-3, dt=1e-3, params={"M1": 0.0, "M4": 0.0})
    assert res.tau[0] == pytest.approx([200.0, 300.0], abs=1e-9)
    assert res.phi[0] == pytest.approx([math.pi / 2, math.pi], abs=1e-15)
    # The reactions under the motion are the paper's (classical route, tau applied).
    assert res.reactions["B"][0, 0] == pytest.approx(FB, rel=1e-11)
    assert res.reactions["E"][0] == pytest.approx([XE, YE], rel=1e-11)
    assert res.check["reduced"] < 1e-12 and res.check["classical"] < 1e-12
    # The symbolic route (Equations.inverse_dynamics) agrees.
    st = mech.assemble(mech.instant(rates={"crank": w1, "rocker": w4}), params={"M1": 0.0, "M4": 0.0})
    tau = mech.derive().inverse_dynamics(st, {"crank": e1, "rocker": e4})
    assert [tau["crank"], tau["rocker"]] == pytest.approx([200.0, 300.0], abs=1e-9)


def _forward_with(mech, res, k, raise_params):
    """Accelerations of the forward dynamics at instant k of a TorqueResult with the
    spec's own load parameters raised by the computed tau (``raise_params(tau) -> dict``)."""
    st = State(tuple(res.coords[k]), tuple(res.omega[k]),
               mech.parameter_vector(raise_params(res.tau[k])), float(res.t[k]))
    acc = mech.derive().evaluate(st).accelerations
    return np.array([acc[q] for q in res.driver_names])


@pytest.mark.parametrize("name, motion, raise_params", [
    ("fourbar", ["crank=0.7 + 12*t + 300*t**2"], lambda tau: {"M1": 6.0 + tau[0]}),
    ("paper_fivebar", ["crank=pi/2 + 40*t - 150*t**2", "rocker=pi + 20*t + 0.2*sin(50*t)"],
     lambda tau: {"M1": 200.0 + tau[0], "M4": 300.0 + tau[1]}),
    # A slider driver: tau is a force along +x on the piston, the spec's gas force is -Fgas.
    (DESIGN / "slider_crank_slider_driven.toml", ["guide=0.18 + 0.03*sin(20*t)"],
     lambda tau: {"Fgas": 1500.0 - tau[0]}),
])
def test_inverse_dynamics_torques_reproduce_the_prescribed_accelerations(name, motion, raise_params):
    """The torques fed back to the forward dynamics as extra moments (the spec's moment
    or force parameters raised by tau, evaluated by Equations.evaluate) give back the
    prescribed accelerations to 1e-10."""
    mech = load(name) if not isinstance(name, str) else mechanism(name)
    res = design.torque(mech, motion, t_end=0.006, dt=0.0005)
    assert len(res.t) == 13
    # The prescribed motion itself (derivatives of the expression).
    if name == "fourbar":
        assert res.omega[:, 0] == pytest.approx(12 + 600 * res.t, abs=1e-12)
        assert res.eps[:, 0] == pytest.approx(np.full(len(res.t), 600.0), abs=1e-12)
    scale = max(np.max(np.abs(res.eps)), 1.0)
    for k in range(0, len(res.t), 3):
        acc = _forward_with(mech, res, k, raise_params)
        assert np.max(np.abs(acc - res.eps[k])) < 1e-10 * scale
    assert res.check["reduced"] < 1e-12 and res.check["classical"] < 1e-11


def test_torque_from_a_table_equals_the_expression(tmp_path):
    """A cubic spline reproduces a quadratic exactly: the table route and the expression
    route give the same torques."""
    mech = mechanism("fourbar")
    t = np.linspace(0, 0.01, 21)
    path = tmp_path / "motion.csv"
    path.write_text("t,crank\n" + "".join(f"{float(a)!r},{float(0.7 + 12 * a + 300 * a * a)!r}\n" for a in t))
    a = design.torque(mech, table=path, reactions=False)
    b = design.torque(mech, ["crank=0.7 + 12*t + 300*t**2"], t_end=0.01, dt=0.0005, reactions=False)
    assert a.t == pytest.approx(b.t)
    assert a.tau == pytest.approx(b.tau, rel=1e-9, abs=1e-9)


def test_torque_refuses_a_motion_through_a_dead_centre():
    mech = load(SPECS / "fourbar_rocker_driven.toml")
    with pytest.raises(design.DesignError, match="leaves the assembly"):
        design.torque(mech, ["rocker=1.40 + 2*t"], t_end=1.0, dt=0.01, reactions=False)


@pytest.mark.parametrize("motion, match", [
    (["crank"], "expected DRIVER=EXPRESSION"),
    (["rockr=t"], "not a driver"),
    (["crank=__import__('os').system('true')"], "not allowed"),
    (["crank=t", "crank=2*t"], "given twice"),
])
def test_motion_errors_name_the_field(motion, match):
    mech = mechanism("fourbar")
    with pytest.raises(reducedmech.SpecError, match=match) as info:
        design.torque(mech, motion, t_end=0.1, reactions=False)
    assert "--motion" in info.value.format()


# -- cycle analysis -----------------------------------------------------------------------

def test_Jstar_over_the_cycle_equals_the_classical_kinetic_energy():
    """J*_q(phi) of the four-bar against 2 T / omega_q^2 with T the classical method's
    kinetic energy (absolute coordinates), at 100 poses of the full turn."""
    mech = mechanism("fourbar")
    res = design.cycle(mech, "crank", 100)
    assert res.sweep.full_turn and len(res.values) == 100
    worst = 0.0
    for k in range(100):
        st = State(tuple(res.sweep.coords[k]), (res.omega,), res.sweep.params)
        T = mech.classical(st).kinetic_energy
        worst = max(worst, abs(2 * T / res.omega ** 2 - res.Jstar[k, 0]) / res.Jstar[k, 0])
    assert worst < 1e-12
    assert res.values[1] - res.values[0] == pytest.approx(2 * math.pi / 100, rel=1e-14)


@pytest.mark.parametrize("name", ["fourbar", "slider_crank"])
def test_crank_driven_examples_have_no_dead_centre_over_a_turn(name):
    res = design.cycle(mechanism(name), "crank", 360)
    assert res.sweep.full_turn
    assert res.dead_centres == []
    assert res.sweep.closure < 1e-12
    assert np.min(res.indicator) > 0.3  # far from any singular pose
    assert res.summary()["dead_centres"] == []


def test_dead_centres_of_the_rocker_driven_fourbar():
    """The rocker's limits, where crank and coupler are collinear: |C - A| = a + b or
    b - a, so by the law of cosines cos(psi) = (L^2 - d^2 - c^2) / (2 d c)."""
    a, b, c, d = 0.06, 0.20, 0.15, 0.18
    mech = load(SPECS / "fourbar_rocker_driven.toml")
    res = design.cycle(mech, "rocker", 90)
    assert not res.sweep.full_turn
    lo, hi = res.dead_centres
    psi_stretched = math.acos(((a + b) ** 2 - d * d - c * c) / (2 * d * c))
    psi_folded = math.acos(((b - a) ** 2 - d * d - c * c) / (2 * d * c))
    assert lo.side == "lower" and lo.kind == "limit" and lo.converged
    assert abs(lo.value - psi_stretched) < 1e-10
    assert abs(hi.value - psi_folded) < 1e-10
    assert (res.sweep.lower, res.sweep.upper) == (lo.value, hi.value)
    # The located poses are collinear: crank and coupler angles equal (stretched) or pi apart.
    names = mech.chain.coord_names
    for dc, offset in ((lo, 0.0), (hi, math.pi)):
        x = dict(zip(names, dc.coords))
        assert abs(math.remainder(x["crank"] - x["coupler"] - offset, 2 * math.pi)) < 1e-7
    # The sweep stays inside and the singularity indicator falls towards both ends.
    assert np.all((res.values > lo.value) & (res.values < hi.value))
    ind = res.indicator[:, 0]
    assert ind[0] < 0.2 and ind[-1] < 0.2 and ind.max() > 0.9


def test_dead_centres_of_the_slider_driven_slider_crank():
    """Driven by its piston, the slider-crank has its dead centres where crank and rod
    are collinear: s = l + r (stretched, crank at 0) and s = l - r (folded, crank at pi)."""
    r, l = 0.05, 0.18
    mech = load(DESIGN / "slider_crank_slider_driven.toml")
    res = design.cycle(mech, "guide", 60)
    assert res.unit == "m" and not res.sweep.full_turn and res.sweep.bounded == {"lower": True, "upper": True}
    lo, hi = res.dead_centres
    assert abs(lo.value - (l - r)) < 1e-10
    assert abs(hi.value - (l + r)) < 1e-10
    x_lo = dict(zip(mech.chain.coord_names, lo.coords))
    x_hi = dict(zip(mech.chain.coord_names, hi.coords))
    assert abs(math.remainder(x_hi["crank"], 2 * math.pi)) < 1e-7
    assert abs(math.remainder(x_lo["crank"] - math.pi, 2 * math.pi)) < 1e-7


def test_flywheel_of_the_slider_crank_from_the_energy_balance():
    """At constant speed the torque's deviation integrates to E(phi) = Fgas (s - s0)
    + (V - V0) + omega^2 (J* - J*0) / 2 (the work of the constant gas force, the weight,
    the mechanism's own kinetic energy); the flywheel follows J_fly = dE / (delta w^2) - mean J*."""
    from reducedmech.codegen.inmemory import numpy_module

    mech = mechanism("slider_crank")
    res = design.cycle(mech, "crank", 360, delta=0.02)
    fw = res.flywheel
    w = res.omega
    X = res.sweep.coords
    p = np.array(res.sweep.params)
    s = X[:, list(mech.chain.coord_names).index("guide")]
    _, V, _, _ = numpy_module(mech).energy(X, np.full((len(X), 1), w), p)
    J = res.Jstar[:, 0]
    E_indep = 1500.0 * (s - s[0]) + (V - V[0]) + 0.5 * w * w * (J - J[0])
    dE, E, frac = design.energy_fluctuation(res.tau[:, 0])
    assert E[::16] == pytest.approx(E_indep, abs=1e-8 * np.ptp(E_indep))
    # The fine grid's extrema are at least those of the coarse one, and close to them.
    assert np.ptp(E_indep) <= dE < np.ptp(E_indep) * (1 + 1e-3)
    assert fw.dE == pytest.approx(dE, rel=1e-14)
    assert fw.tau_mean == pytest.approx(25.0, rel=1e-12)  # -M1: the other loads do no work over a turn
    assert fw.J_required == pytest.approx(fw.dE / (0.02 * w * w), rel=1e-14)
    assert fw.J_mean == pytest.approx(np.mean(J), rel=1e-14)
    assert fw.J_fly == pytest.approx(fw.J_required - fw.J_mean, rel=1e-14)
    # The gas force dominates: dE is close to Fgas * 2 r = 150 J.
    assert 149.0 < fw.dE < 152.0


def test_flywheel_needs_a_full_turn():
    with pytest.raises(design.DesignError, match="does not turn fully"):
        design.cycle(load(SPECS / "fourbar_rocker_driven.toml"), "rocker", 20, delta=0.02)


def test_two_driver_cycle_reports_mixed_inertia_and_coupling():
    mech = mechanism("paper_fivebar")
    res = design.cycle(mech, "crank", 72)
    k = 0  # the paper's pose: the mixed term vanishes
    assert res.Jstar[k] == pytest.approx([0.198125, 0.84], rel=1e-12)
    assert abs(res.Jmix[k, 0, 1]) < 1e-14 and abs(res.coupling[k, 0, 1]) < 1e-14
    assert np.max(res.coupling[:, 0, 1]) > 0.1
    ev = mech.derive().evaluate(State(tuple(res.sweep.coords[7]), (res.omega, 0.0), res.sweep.params))
    assert res.Jmix[7, 0, 1] == pytest.approx(ev.Jmix[("crank", "rocker")], rel=1e-12)
    assert res.coupling[7, 0, 1] == pytest.approx(ev.coupling[("crank", "rocker")], rel=1e-12)


# -- member contributions -----------------------------------------------------------------

def test_member_contributions_sum_to_the_totals_and_match_finite_differences():
    mech = mechanism("fourbar")
    res = design.members(mech, "crank", 36)
    assert res.check < 1e-12
    # The crank turns about its fixed pivot: its share is J1A, whatever the pose.
    assert res.Jstar["crank"][:, 0] == pytest.approx(np.full(36, 5.0e-4), rel=1e-13)
    # The coupler's share from central differences of the body poses (independent of K).
    m2, JC2, com = 0.9, 3.5e-3, np.array([0.095, 0.025])
    h = 1e-6
    poses_of_cycle = design.sweep(mech, "crank", 36).coords
    for k in (0, 11, 23):
        x = poses_of_cycle[k]
        guess = dict(zip(mech.chain.dependent_names, x[1:]))
        poses = []
        for dphi in (-h, h):
            st = mech.assemble(mech.instant(drivers={"crank": x[0] + dphi}, guess=guess))
            X, Y, th = mech.body_poses(st)["coupler"]
            c, s = math.cos(th), math.sin(th)
            poses.append((np.array([X + c * com[0] - s * com[1], Y + s * com[0] + c * com[1]]), th))
        dr = (poses[1][0] - poses[0][0]) / (2 * h)
        K = (poses[1][1] - poses[0][1]) / (2 * h)
        assert res.Jstar["coupler"][k, 0] == pytest.approx(m2 * dr @ dr + JC2 * K * K, rel=1e-8)
    # The crank carries the moment M1 = 6 N m and its weight.
    assert np.mean(res.Mext["crank"][:, 0] - res.gravity["crank"][:, 0]) == pytest.approx(6.0, rel=1e-12)
    shares = res.shares()
    assert sum(r["Jstar_share"] for r in shares) == pytest.approx(1.0, rel=1e-12)
    assert "coupler" in res.table()


def test_member_contributions_with_springs_and_sliders_sum_to_the_totals():
    for path in (SPECS / "paper_fivebar_springs.toml", SPECS / "slider_crank_offset.toml",
                 DESIGN / "slider_crank_slider_driven.toml"):
        res = design.members(load(path), None, 24)
        assert res.check < 1e-12, path.name


# -- pruning ------------------------------------------------------------------------------

def _error_by_classical(original, pruned, X, QD):
    """The relative change of the driver accelerations, both by the classical method."""
    p0 = original.parameter_vector()
    p1 = pruned.parameter_vector()
    a0 = np.array([[original.classical(State(tuple(x), tuple(v), p0)).accelerations[d.name]
                    for d in original.model.drivers] for x, v in zip(X, QD)])
    a1 = np.array([[pruned.classical(State(tuple(x), tuple(v), p1)).accelerations[d.name]
                    for d in pruned.model.drivers] for x, v in zip(X, QD)])
    return float(np.max(np.max(np.abs(a1 - a0), axis=0) / np.max(np.abs(a0), axis=0)))


def test_prune_the_light_crank_of_a_fourbar(tmp_path):
    mech = load(DESIGN / "fourbar_light_crank.toml")
    out = tmp_path / "pruned.toml"
    res = design.prune(mech, 1e-3, points=90, out=out, timing=True, timing_states=20_000)
    assert res.pruned == {"crank": "massless"}
    assert res.consistency < 1e-12
    text = out.read_text()
    assert text.startswith("# Reduced by `reducedmech prune` from fourbar_light_crank.toml with --tol 0.001: "
                           "crank massless.\n")
    # The original's header comments are kept, as comments.
    original = (DESIGN / "fourbar_light_crank.toml").read_text().splitlines()
    assert "# The original's header:\n" + original[0] + "\n" in text
    raw = tomllib.loads(text)
    assert "mass" not in raw["bodies"]["crank"] and "inertia" not in raw["bodies"]["crank"]
    assert "mass" in raw["bodies"]["coupler"] and raw["name"] == "fourbar_light_crank_pruned"
    # Re-run with the written spec, by the classical method: the same error, within the bound.
    again = reducedmech.load(out)
    assert again.model.bodies["crank"].massless
    measured = _error_by_classical(mech, again, res.states_x, res.states_qd)
    assert measured == pytest.approx(res.measured, rel=0.03)
    assert res.predicted == pytest.approx(res.measured, rel=1e-6)
    assert 1e-6 < measured < 1e-3
    # Fewer operations; the timings are there (their ratio depends on the machine's load).
    assert res.ops["numpy"]["pruned"] < res.ops["numpy"]["original"]
    assert res.timings["c"]["original"] > 0 and res.timings["c"]["pruned"] > 0
    assert res.speedup("c") > 0
    assert "holds" in res.report()


def test_prune_the_paper_fivebar(tmp_path):
    """The rod is already massless: it is no candidate; within 1e-3 nothing else can go.
    A loose tolerance prunes something, and the bound holds for the re-read spec."""
    mech = mechanism("paper_fivebar")
    res = design.prune(mech, 1e-3, points=60, out=tmp_path / "p.toml", timing=False)
    assert "rod" not in {c.body for c in res.candidates}
    assert res.pruned == {} and res.measured == 0.0 and res.predicted == 0.0
    again = reducedmech.load(tmp_path / "p.toml")
    assert _error_by_classical(mech, again, res.states_x[::6], res.states_qd[::6]) == 0.0
    loose = design.prune(mech, 0.3, points=60, out=tmp_path / "q.toml", timing=False)
    assert loose.pruned and loose.measured < 0.3
    measured = _error_by_classical(mech, reducedmech.load(tmp_path / "q.toml"), loose.states_x, loose.states_qd)
    assert measured == pytest.approx(loose.measured, rel=0.03)
    assert measured < 0.3


@pytest.mark.parametrize("path", sorted(str(p) for p in (SPECS.glob("*.toml"))) +
                         [str(spec_path(n)) for n in ("paper_fivebar", "fourbar", "slider_crank", "slider_2dof")] +
                         [str(p) for p in sorted(DESIGN.glob("*.toml"))])
def test_toml_writer_round_trips_the_specs(path):
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    text = design.dump_toml(raw, ["a header"])
    assert text.startswith("# a header\n")
    assert tomllib.loads(text) == raw


def test_toml_writer_values():
    data = {"s": "quote \" and \\ and\nnewline", "f": 1e-08, "i": -3, "b": True, "l": [1, "x", [2.5]],
            "t": {"inner": {"x": 1}, "leaf": {"a": 1, "b": "y"}}, "aot": [{"k": 1, "m": {"n": 2}}, {"k": 2}],
            "weird key": 1.0, "empty": {}}
    assert tomllib.loads(design.dump_toml(data)) == data


# -- generated-module outputs, plots and files ------------------------------------------------

class _FakeReduced:
    """A stand-in generated module whose ``reduced`` returns its inputs' tags in the
    order its ``OUTPUTS`` names them (or, without OUTPUTS, in the historical order)."""

    ORDER = ("mu", "Jstar", "Mext", "Min", "eps53", "Jmix", "coupling", "acc", "omega", "eps", "status")

    def __init__(self, order=None):
        self.order = order or self.ORDER
        if order is not None:
            self.OUTPUTS = {"reduced": order, "accelerations": ("acc", "eps", "status")}

    def reduced(self, x, qd, p):
        return tuple(f"value of {n}" for n in self.order)


@pytest.mark.parametrize("order", [None, tuple(reversed(_FakeReduced.ORDER)),
                                   ("status", "acc", "Jstar", "Jmix", "Mext", "Min", "coupling", "mu", "eps53",
                                    "omega", "eps")])
def test_reduced_outputs_are_read_by_name(order):
    from reducedmech.design.common import reduced

    out = reduced(_FakeReduced(order), None, None, None)
    assert out == {n: f"value of {n}" for n in _FakeReduced.ORDER}


def test_reduced_outputs_of_the_generated_module_match_the_symbolic_route():
    """The named outputs of the real generated module, against Equations.evaluate."""
    from reducedmech.design.common import numpy_module, reduced

    mech = mechanism("paper_fivebar")
    st = mech.assemble(mech.instant(rates={"crank": 40.0, "rocker": 60.0}))
    out = reduced(numpy_module(mech), np.array(st.coords), np.array(st.rates), np.array(st.params))
    ev = mech.derive().evaluate(st)
    assert out["acc"] == pytest.approx([ev.accelerations["crank"], ev.accelerations["rocker"]], rel=1e-12)
    assert out["Jstar"] == pytest.approx([0.198125, 0.84], rel=1e-12)
    assert int(out["status"]) == 0


def test_plots_and_animation_are_written_whole(tmp_path):
    """Every chart is a PNG, the animation a GIF with the frames asked for, and no
    temporary file is left beside them."""
    from PIL import Image

    from reducedmech import plots
    from reducedmech.io import TEMP_MARK

    mech = mechanism("fourbar")
    res = design.torque(mech, ["crank=0.7 + 12*t"], t_end=0.05, dt=0.005)
    cyc = design.cycle(mech, "crank", 24)
    design.plot_torque(res, tmp_path / "torque.png")
    design.plot_cycle(cyc, tmp_path / "cycle.png")
    design.plot_members(design.members(mech, cyc=cyc), tmp_path / "members.png")
    assert plots.animate(mech, res, tmp_path / "motion.gif", frames=6, fps=10) == 6
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["cycle.png", "members.png", "motion.gif", "torque.png"]
    assert not any(TEMP_MARK in n for n in names)
    for n in ("cycle.png", "members.png", "torque.png"):
        assert (tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(tmp_path / "motion.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames == 6
        assert gif.info["duration"] == 100


# -- command line -------------------------------------------------------------------------

def test_cli_torque_cycle_members_prune(tmp_path, capsys):
    out = tmp_path / "tq"
    assert main(["torque", "fourbar", "--motion", "crank=0.7+12*t", "--t-end", "0.05", "--dt", "0.005",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "tau min" in text and "check" in text
    with open(out / "torque.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 11
    for col in ("t", "phi_crank", "omega_crank", "eps_crank", "tau_crank", "R_A_x", "R_D_y"):
        assert col in rows[0]
    assert (out / "torque.png").stat().st_size > 1000
    summary = json.loads((out / "torque.json").read_text())
    assert summary["check"]["reduced"] < 1e-12

    assert main(["cycle", str(SPECS / "fourbar_rocker_driven.toml"), "--points", "40", "--out",
                 str(tmp_path / "cy"), "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "dead centre (lower, limit): rocker = 1.3333872336659" in text
    cy = json.loads((tmp_path / "cy" / "cycle.json").read_text())
    assert len(cy["dead_centres"]) == 2 and not cy["full_turn"]

    assert main(["cycle", "slider_crank", "--driver", "crank", "--points", "72", "--delta", "0.02",
                 "--out", str(tmp_path / "cy2")]) == 0
    text = capsys.readouterr().out
    assert "dead centres in driver coordinates: none" in text and "J_fly" in text
    assert (tmp_path / "cy2" / "cycle.png").exists()

    assert main(["members", "fourbar", "--points", "24", "--out", str(tmp_path / "mem")]) == 0
    assert "coupler" in capsys.readouterr().out
    assert (tmp_path / "mem" / "members_crank.png").exists()

    assert main(["prune", str(DESIGN / "fourbar_light_crank.toml"), "--tol", "1e-3", "--points", "24",
                 "--no-timing", "--out", str(tmp_path / "pr.toml")]) == 0
    assert "crank (massless)" in capsys.readouterr().out
    assert tomllib.loads((tmp_path / "pr.toml").read_text())["name"] == "fourbar_light_crank_pruned"


@pytest.mark.parametrize("argv, match", [
    (["torque", "fourbar", "--motion", "crank=foo*t", "--t-end", "1"], "--motion crank"),
    (["torque", "fourbar", "--t-end", "-1"], "--t-end"),
    (["cycle", "fourbar", "--driver", "rocker"], "--driver"),
    (["cycle", str(SPECS / "fourbar_rocker_driven.toml"), "--delta", "0.02", "--points", "12"], "--delta"),
    (["prune", "fourbar", "--tol", "-1"], "--tol"),
    (["members", "fourbar", "--partial", "nope", "--points", "8"], "--partial"),
    (["cycle", "fourbar", "--points", "8", "--out", "/proc/no/such/dir"], "--out"),
])
def test_cli_errors_are_one_line_and_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("reducedmech: error:") and match in err and err.count("\n") == 1
