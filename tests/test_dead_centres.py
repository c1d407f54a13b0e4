"""Dead centres of the driver chart: the independent checks that judge an answer there.

A dead centre of the driver chart (the dependent block ``Phi_d`` of the loop-closure
Jacobian singular) is a property of the coordinates, not of the physics: wherever the
full constraint Jacobian has full row rank and the mass matrix is positive definite on
its null space the accelerations exist and are unique, at the dead centre too.

(a) The independent law of motion (tests/reference/trajectory.py, absolute coordinates
    with multipliers, no reducedmech) against itself (energy, drift, order, step
    halving), against the 50-digit reference at the spec's instants, and against
    reducedmech's ``simulate`` before the first dead centre; it runs through the
    dead centres of ``paper_fivebar`` and ``slider_2dof``.
(b) The dead centres themselves (reducedmech.bench.poses, exact in mpmath), the physics
    there, and the 50-digit reference near and at them.
(c) The sweep: at distances 1e-1 ... 1e-14 (rad or m) of the moving driver from each
    dead centre (and at the nearest double on the feasible side), at rest and moving,
    every route's answer against the reference at exactly the doubles it received
    (drivers, rates, parameters). The bound: every OK answer within ``BOUND`` relative,
    normwise, for the drivers' and for the bodies' accelerations; SINGULAR only where
    the physics is singular or where the doubles received do not determine the answer
    to the bound (a one-ulp change of the moving driver moves it by more than a tenth of
    ``BOUND``). What the current code fails is marked ``xfail(strict=True)`` per dead
    centre, route and motion, with the reason measured.
"""

import ast
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from mpmath import mp
from reference import trajectory

import reducedmech
from reducedmech import SingularPoseError
from reducedmech.bench import poses
from reducedmech.io import write_atomic
from reducedmech.reference import absolute

from conftest import mechanism, spec_path

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("dead_centres")

#: Relative, normwise: the bound behind every status OK.
BOUND = 1e-10
#: Nominal distances of the moving driver from the dead centre [rad or m]; 0 is the
#: nearest double on the feasible side.
DISTANCES = [10.0 ** -k for k in range(1, 15)] + [0.0]
#: Half-decades, for the cases that need them.
FINE_DISTANCES = [10.0 ** (-k / 2) for k in range(2, 29)] + [0.0]
ROUTES = ("evaluate", "solve", "classical", "numpy", "c")
MOTIONS = ("at_rest", "moving")


@dataclass(frozen=True)
class Case:
    """How a spec's dead centres are reached: ``held`` drivers kept at these values
    (rounded to doubles), the only other one swept; ``chart`` a coordinate regular at the
    dead centres, scanned over ``span`` from the spec's instant, meeting ``count`` of them;
    distances above ``max_distance`` are left out (they would reach the next one)."""

    held: dict
    chart: str
    span: float
    count: int
    max_distance: float = 0.1
    rates: dict | None = None  # the moving motion's driver rates (default: the spec's)
    fine: bool = False  # half-decade distances (the hand-over zone has narrow failures)


#: The slider-crank of the bundled example driven by its slide (the piston's
#: displacement): dead centres at the top and the bottom of the stroke.
SLIDE_DRIVEN = "slider_crank_slide"
#: The same slider-crank driven by its rod's angle: the crank is solved from a 1 x 1 block
#: (``r cos(crank)``), dead at crank = +-90 deg; a 1 x 1 block's indicator must see it.
ROD_DRIVEN = "slider_crank_rod"

CASES = {
    "fourbar_rocker_driven": Case({}, "crank", 2 * math.pi, 2),
    SLIDE_DRIVEN: Case({}, "crank", 2 * math.pi, 2, max_distance=0.01),
    "paper_fivebar": Case({"crank": math.pi / 2}, "rod", -2 * math.pi, 1),
    "slider_2dof": Case({"crank": math.pi / 3}, "rod", -2 * math.pi, 1),
    "fivebar_massive": Case({"crank": math.radians(100)}, "rod", -2 * math.pi, 1),
    # three loops, three drivers, moving: the driver chart loses far more than on a dyad
    "threedof_sevenbar": Case({"crank1": math.radians(65), "crank2": math.radians(125)}, "rod3", 2 * math.pi, 1,
                              rates={"crank1": 50.0, "crank2": -50.0, "crank3": 50.0}, fine=True),
    # the dead centre is an equilibrium (spring 1 at its free length, spring 2's line
    # through H): at rest the answer vanishes there, and the forces' rounding matters
    "paper_fivebar_springs": Case({"crank": math.pi / 2}, "rod", -2 * math.pi, 1,
                                  rates={"crank": 50.0, "rocker": -50.0}, fine=True),
    ROD_DRIVEN: Case({}, "crank", 2 * math.pi, 2, max_distance=0.01, fine=True),
}
DEAD_CENTRES = [f"{name}#{k + 1}" for name, case in CASES.items() for k in range(case.count)]


# --------------------------------------------------------------------------------------
# shared, built once per run
# --------------------------------------------------------------------------------------
class _Sweeps:
    """The mechanisms, dead centres, sweeps and route answers, built on first use."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self._mech, self._dcs, self._points, self._answers = {}, {}, {}, {}

    def spec(self, name):
        if name == ROD_DRIVEN:
            path = self.folder / f"{ROD_DRIVEN}.toml"
            if not path.exists():
                base = reducedmech.load(spec_path("slider_crank"))
                at = dict(zip(base.chain.coord_names, base.assemble().coords))
                text = poses.rechart_spec(spec_path("slider_crank"), ["rod"], name=ROD_DRIVEN, instant={
                    "angles": {"rod": math.degrees(at["rod"])}, "rates": {"rod": 3.0},
                    "guess": {"crank": math.degrees(at["crank"]), "guide": at["guide"]}})
                write_atomic(path, text)
            return path
        if name != SLIDE_DRIVEN:
            return spec_path(name)
        path = self.folder / f"{SLIDE_DRIVEN}.toml"
        if not path.exists():
            text = poses.rechart_spec(spec_path("slider_crank"), ["guide"], name=SLIDE_DRIVEN, instant={
                "displacements": {"guide": 0.2}, "guess": {"crank": 55, "rod": -13}, "rates": {"guide": -7.0}})
            write_atomic(path, text)
        return path

    def mech(self, name):
        if name not in self._mech:
            if name in (SLIDE_DRIVEN, ROD_DRIVEN):
                m = reducedmech.load(self.spec(name))
                m.derive()
                self._mech[name] = m
            else:
                self._mech[name] = mechanism(name)
        return self._mech[name]

    def params(self, name):
        mech = self.mech(name)
        npar = len(mech.model.parameters)
        return {p.name: v for p, v in zip(mech.model.parameters, mech.parameter_vector()[:npar])}

    def dead_centres(self, name):
        if name not in self._dcs:
            case, mech = CASES[name], self.mech(name)
            seed = mech.body_poses(mech.assemble())
            held = {k: float(v) for k, v in case.held.items()}
            self._dcs[name] = poses.find_dead_centres(self.spec(name), seed, held, case.chart, span=case.span,
                                                      params=self.params(name), name=name)
        return self._dcs[name]

    def dead_centre(self, label):
        name, k = label.split("#")
        return self.dead_centres(name)[int(k) - 1]

    def points(self, label):
        if label not in self._points:
            name = label.split("#")[0]
            mech, case = self.mech(name), CASES[name]
            rates = case.rates or dict(zip([d.name for d in mech.model.drivers], mech.assemble().rates))
            grid = FINE_DISTANCES if case.fine else DISTANCES
            self._points[label] = poses.sweep(mech, self.dead_centre(label),
                                              [d for d in grid if d <= case.max_distance], rates, self.folder)
        return self._points[label]

    def answers(self, label, route):
        key = (label, route)
        if key not in self._answers:
            mech = self.mech(label.split("#")[0])
            self._answers[key] = [(pt, *route_answer(mech, route, pt.state)) for pt in self.points(label)]
        return self._answers[key]


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    return _Sweeps(tmp_path_factory.mktemp("dead_centres"))


def route_answer(mech, route, st):
    """``(status, driver accelerations, body accelerations)`` of one route at a state;
    status "OK", "SINGULAR" or "ERROR ..." (any other exception or status code)."""
    drivers = [d.name for d in mech.model.drivers]
    bodies = list(mech.model.bodies)
    nan = (np.full(len(drivers), np.nan), np.full(len(bodies), np.nan))
    try:
        if route == "evaluate":
            res = mech.derive().evaluate(st)
            return "OK", [res.accelerations[q] for q in drivers], [res.eps[b] for b in bodies]
        if route == "solve":
            sol = mech.solve(st)
            part = sol.classical if sol.source == "classical" else sol.reduced
            return "OK", [sol.accelerations[q] for q in drivers], [part.eps[b] for b in bodies]
        if route == "classical":
            res = mech.classical(st)
            return "OK", [res.accelerations[q] for q in drivers], [res.eps[b] for b in bodies]
        from reducedmech.codegen.inmemory import c_module, numpy_module

        if route == "numpy":
            mod = numpy_module(mech)
            acc, eps, status = mod.accelerations(np.array([st.coords]), np.array([st.rates]), np.array(st.params))
            acc, eps, status = acc[0], eps[0], int(status[0])
        else:
            acc, eps, status = c_module(mech).accelerations(np.array(st.coords), np.array(st.rates),
                                                            np.array(st.params))
        return {0: "OK", 1: "SINGULAR"}.get(status, f"ERROR status {status}"), acc, eps
    except SingularPoseError:
        return ("SINGULAR", *nan)
    except Exception as exc:  # noqa: BLE001 - any other failure is recorded, and fails the bound
        return (f"ERROR {type(exc).__name__}: {exc}", *nan)


def verdicts(answers):
    """Every pose's (distance, status, error, floor) and the poses that break the bound:
    an OK beyond ``BOUND``, a SINGULAR where the floor is within a tenth of ``BOUND``, or
    any error. (The physics is regular at every pose of these sweeps, so it never
    excuses a SINGULAR here; test_dead_centres_found_and_physics_regular checks the
    dead centres themselves.)"""
    rows, bad = [], []
    for pt, status, acc, eps in answers:
        err = poses.normwise(acc, eps, pt.want_acc, pt.want_eps) if status == "OK" else math.nan
        rows.append((pt.distance, status, err, pt.floor))
        if status == "OK" and not err <= BOUND:
            bad.append(f"{pt.distance:g}: OK with error {err:.2g}")
        elif status == "SINGULAR" and pt.floor <= BOUND / 10:
            bad.append(f"{pt.distance:g}: SINGULAR where the answer is determined (floor {pt.floor:.2g})")
        elif status.startswith("ERROR"):
            bad.append(f"{pt.distance:g}: {status}")
    return rows, bad


# --------------------------------------------------------------------------------------
# (a) the independent law of motion
# --------------------------------------------------------------------------------------
def test_trajectory_reference_imports_nothing_of_reducedmech():
    """Only the standard library, NumPy and SciPy (its Dormand-Prince tableau)."""
    tree = ast.parse(Path(trajectory.__file__).read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0
            imported.add(node.module.split(".")[0])
    assert {"numpy", "scipy", "tomllib"} <= imported
    assert sorted(m for m in imported - {"numpy", "scipy"} if m not in sys.stdlib_module_names) == []


@pytest.mark.parametrize("name", ["paper_fivebar", "fourbar", "slider_crank", "slider_2dof", "fivebar_massive",
                                  "slider_crank_offset", "chain_sevenbody", "paper_fivebar_springs"])
def test_trajectory_accelerations_match_the_50_digit_reference(name):
    """At the spec's instant: every body's angular and the drivers' accelerations, 1e-11."""
    model = trajectory.load(spec_path(name))
    q, v = model.assemble()
    acc, _, _ = model.accelerations(0.0, q, v)
    guess = {}
    for b in model.bodies:  # the reference's pose guess: frame origins, centre - R c
        i = model.index[b.name]
        c, s = math.cos(q[i + 2]), math.sin(q[i + 2])
        guess[b.name] = (float(q[i] - (c * b.c[0] - s * b.c[1])), float(q[i + 1] - (s * b.c[0] + c * b.c[1])),
                         float(q[i + 2]))
    drv, rts = model.drivers_of(q, v)
    ref = absolute.solve(spec_path(name), guess, {d: float(x) for d, x in zip(model.drivers, drv)},
                         {d: float(x) for d, x in zip(model.drivers, rts)}, dps=30)
    with mp.workdps(30):
        want = [float(ref["alpha"][b.name]) for b in model.bodies]
        want_d = [float(ref["driver_acc"][d]) for d in model.drivers]
    got = [acc[model.index[b.name] + 2] for b in model.bodies]
    got_d = [model.coordinate(q, d)[1] @ acc - model.coordinate(q, d, v)[2] for d in model.drivers]
    assert poses.normwise(got_d, got, want_d, want) < 1e-11


@pytest.fixture(scope="module")
def motions():
    """Integrations by the independent law of motion, cached by (spec, end, step)."""
    out = {}

    def get(name, t_end, h):
        key = (name, t_end, h)
        if key not in out:
            out[key] = trajectory.integrate(trajectory.load(spec_path(name)), t_end, h)
        return out[key]

    return get


#: (spec, end time, step, the driver chart's dead centres in that time [s])
LONG_RUNS = {"paper_fivebar": (0.03, 1e-4, [0.010438]), "slider_2dof": (0.2, 2e-4, [0.0929, 0.1110, 0.1353])}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LONG_RUNS))
def test_trajectory_runs_through_the_dead_centres(name, motions):
    """Through every dead centre of the driver chart: the crossings where expected (to
    the printed digits) and the same at h and h/2 to 1e-9 s; energy balance within 1e-11
    of the largest kinetic energy; the drift removed by the projections below 1e-12 m
    (positions) and 1e-9 m/s (velocities) per step; h and h/2 agree to 1e-9 (rad, m)
    and 1e-7 (rad/s, m/s) at the end."""
    t_end, h, expected = LONG_RUNS[name]
    fine, coarse = motions(name, t_end, h), motions(name, t_end, 2 * h)
    assert len(fine.dead_centres) == len(expected)
    for got, want in zip(fine.dead_centres, expected):
        assert abs(got - want) < 1e-4 + 5e-5 * (name == "slider_2dof")
    assert np.max(np.abs(np.array(fine.dead_centres) - coarse.dead_centres)) < 1e-9
    assert np.max(np.abs(fine.energy_error())) < 1e-11
    assert np.max(fine.drift) < 1e-12 and np.max(fine.vdrift) < 1e-9
    assert np.max(np.abs(fine.q[-1] - coarse.q[-1])) < 1e-9
    assert np.max(np.abs(fine.v[-1] - coarse.v[-1])) < 1e-7
    drv = fine.drivers()
    assert np.ptp(drv[:, 0]) > 0.3  # it really moves


def test_trajectory_is_eighth_order():
    """Step halving on a short span with large steps: the error falls by 2^8."""
    model = trajectory.load(spec_path("slider_2dof"))
    ends = [trajectory.integrate(model, 0.024, h).q[-1] for h in (4e-3, 2e-3, 1e-3)]
    e1, e2 = np.max(np.abs(ends[0] - ends[1])), np.max(np.abs(ends[1] - ends[2]))
    assert 256 * 0.6 < e1 / e2 < 256 * 1.6, (e1, e2)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LONG_RUNS))
def test_simulate_agrees_before_the_first_dead_centre(name, motions):
    """reducedmech's ``simulate`` (DOP853, rtol 1e-12) against the independent law of
    motion on its own output times before the first dead centre, drivers within 1e-8."""
    from reducedmech.simulate import simulate

    t_end, h, _ = LONG_RUNS[name]
    ref = motions(name, t_end, h)
    tr = simulate(mechanism(name), t_end, method="dop853", rtol=1e-12, progress=False)
    first = ref.dead_centres[0]
    before = np.flatnonzero(tr.t < first)
    assert tr.t[before[-1]] > 0.9 * first
    worst = 0.0
    for k in before:
        t = tr.t[k]
        q, _ = ref.at(t)
        worst = max(worst, float(np.max(np.abs(ref.model.drivers_of(q) - tr.drivers[k]))))
    assert worst < 1e-8


# --------------------------------------------------------------------------------------
# (b) the dead centres and the reference there
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_dead_centres_found_and_physics_regular(name, sweeps):
    """The finder meets the expected dead centres, each a fold of the moving driver, and
    the physics is regular at every one (full row rank, mass positive definite on the
    constraint manifold)."""
    dcs = sweeps.dead_centres(name)
    assert len(dcs) == CASES[name].count
    for dc in dcs:
        kin = dc.kin
        with mp.workdps(kin.dps):
            assert abs(kin.chart_det(dc.z, kin.drivers)) < 1e-30
            assert abs(kin.chart_det(dc.z, list(dc.held) + [dc.chart])) > 1e-6
        assert dc.regularity.sigma_C > 1e-2 and dc.regularity.lambda_ratio > 1e-3


def test_known_dead_centres_in_closed_form(sweeps):
    """Closed forms: the slide-driven slider-crank's stroke ends at ``l -+ r``; the
    rocker-driven four-bar's rocker extremes where crank and coupler are collinear
    (``|AC| = b -+ a``); the paper five-bar's (crank at 90 deg) where ``|BE| = 8L``."""
    with mp.workdps(40):
        ends = sorted(float(dc.drivers["guide"]) for dc in sweeps.dead_centres(SLIDE_DRIVEN))
        assert ends == pytest.approx([0.18 - 0.05, 0.18 + 0.05], abs=1e-15)
        for dc in sweeps.dead_centres("fourbar_rocker_driven"):
            phi = float(dc.drivers["rocker"])
            C = np.array([0.18 + 0.15 * math.cos(phi), 0.15 * math.sin(phi)])
            assert min(abs(np.linalg.norm(C) - 0.26), abs(np.linalg.norm(C) - 0.14)) < 1e-14
        dc = sweeps.dead_centres("paper_fivebar")[0]
        phi = float(dc.drivers["rocker"])
        E = np.array([0.8 + 0.4 * math.cos(phi), -0.1 + 0.4 * math.sin(phi)])
        assert abs(np.linalg.norm(E - [0.0, 0.3]) - 0.8) < 1e-14


@pytest.mark.parametrize("name", ["fourbar", "slider_crank", "watt_sixbar", "chain_sevenbody", "slider_crank_offset"])
def test_crank_driven_examples_have_no_dead_centre(name):
    """Over a full turn of the crank the driver chart stays regular (its scaled
    determinant away from zero, one sign)."""
    mech = mechanism(name)
    values, ind = poses.chart_scan(spec_path(name), mech.body_poses(mech.assemble()), {}, "crank", steps=72)
    assert values[-1] - values[0] == pytest.approx(2 * math.pi)
    assert np.min(np.abs(ind)) > 1e-3 and (np.all(ind > 0) or np.all(ind < 0))


@pytest.mark.parametrize("label", DEAD_CENTRES)
def test_sweep_poses_and_reference(label, sweeps):
    """The poses: the distances are the nominal ones rounded once, the state's
    coordinates are those of reducedmech's chain at that pose (the reference itself
    checks that its state has exactly the drivers' values and rates asked for); at the
    farthest pose, moving, the reference asked in the regular chart agrees with the
    reference asked in the driver chart; and at rest the reference's accelerations tend
    to those at the exact dead centre like sqrt(distance)."""
    pts = sweeps.points(label)
    dc = sweeps.dead_centre(label)
    mech = sweeps.mech(label.split("#")[0])
    for pt in pts:
        ulp = math.ulp(float(dc.drivers[dc.moving])) + math.ulp(max(pt.distance, 1e-300))
        assert abs(pt.exact_distance - pt.distance) <= 2 * ulp
        assert pt.exact_distance > 0
        assert (np.max(np.abs(pt.state.rates)) > 0) == (pt.motion == "moving")
    pt = pts[len(pts) // 2]  # one pose checks the map to reducedmech's coordinates
    z, _, _ = poses.pose_at_distance(dc, pt.distance, dc.approach)
    with mp.workdps(dc.kin.dps):
        for b, (x, y, th) in mech.body_poses(pt.state).items():
            i = dc.kin.index[b]
            assert max(abs(x - float(z[i])), abs(y - float(z[i + 1])), abs(th - float(z[i + 2]))) < 1e-14
    far = next(p for p in pts if p.motion == "moving")  # the farthest: the driver chart is regular there
    z, drivers, _ = poses.pose_at_distance(dc, far.distance, dc.approach)
    direct = absolute.solve(dc.kin.spec, dc.kin.pose(z), drivers, {k: mp.mpf(v) for k, v in far.rates.items()},
                            params={k: mp.mpf(v) for k, v in sweeps.params(label.split("#")[0]).items()}, dps=30)
    with mp.workdps(30):
        want = [float(direct["driver_acc"][d.name]) for d in mech.model.drivers]
        want_eps = [float(direct["alpha"][b]) for b in mech.model.bodies]
    assert poses.normwise(far.want_acc, far.want_eps, want, want_eps) < 1e-14  # the chart's rates and read-back
    rates = {d: 0.0 for d in dc.kin.drivers if d != dc.moving}
    at_dc = poses.reference_at_dead_centre(dc, {**rates, dc.chart: 0.0}, sweeps.folder)
    with mp.workdps(dc.kin.dps):
        eps0 = np.array([float(at_dc["alpha"][b]) for b in mech.model.bodies])
    # continuity of the at-rest answer into the dead centre (relative to the sweep's
    # scale: at an equilibrium the answer at the dead centre itself vanishes)
    scale = max([np.linalg.norm(eps0)] + [np.linalg.norm(p.want_eps) for p in pts if p.motion == "at_rest"])
    for pt in pts:
        if pt.motion == "at_rest" and pt.distance > 0:
            gap = np.linalg.norm(pt.want_eps - eps0) / scale
            assert gap < 50 * math.sqrt(pt.exact_distance), (pt.distance, gap)


@pytest.mark.parametrize("label", DEAD_CENTRES)
def test_reference_answers_moving_exactly_at_the_dead_centre(label, sweeps):
    """Exactly at the dead centre the driver chart cannot state the velocities: with the
    held drivers at rest and the regular chart's coordinate moving, the mechanism moves
    while every driver's rate is zero. The reference answers there (in the regular
    chart), with finite accelerations, also with the held drivers at the spec's rates."""
    dc = sweeps.dead_centre(label)
    mech = sweeps.mech(label.split("#")[0])
    kin = dc.kin
    rates = dict(zip([d.name for d in mech.model.drivers], mech.assemble().rates))
    for held_rates in ({d: 0.0 for d in dc.held}, {d: rates[d] for d in dc.held}):
        res = poses.reference_at_dead_centre(dc, {**held_rates, dc.chart: 1.0}, sweeps.folder)
        with mp.workdps(kin.dps):
            zd = [v for b in kin.bodies for v in res["velocity"][b]]
            drv_rates = [sum(g * v for g, v in zip(kin.coordinate(dc.z, d)[1], zd)) for d in kin.drivers]
            if not any(held_rates.values()):
                assert max(abs(r) for r in drv_rates) < 1e-30 and max(abs(v) for v in zd) > 1e-3
            assert all(mp.isfinite(res["alpha"][b]) for b in mech.model.bodies)


# --------------------------------------------------------------------------------------
# (c) every route against the bound
# --------------------------------------------------------------------------------------
#: What the current code fails, measured: (dead centre, route, motion) -> reason.
#: The generated code has the driver chart only (the augmented route is not generated yet):
#: near a dead centre it reports SINGULAR where the inputs still determine the answer.
#: (dead centre, route, motion) -> why the route is expected to fail there (none now).
XFAIL: dict = {}


def _params():
    out = []
    for label in DEAD_CENTRES:
        for route in ROUTES:
            for motion in MOTIONS:
                marks = []
                reason = XFAIL.get((label, route, motion))
                if reason:
                    marks.append(pytest.mark.xfail(strict=True, reason=reason))
                out.append(pytest.param(label, route, motion, marks=marks, id=f"{label}-{route}-{motion}"))
    return out


@pytest.mark.parametrize(("label", "route", "motion"), _params())
def test_route_meets_the_bound_near_dead_centres(label, route, motion, sweeps):
    answers = [a for a in sweeps.answers(label, route) if a[0].motion == motion]
    rows, bad = verdicts(answers)
    assert not bad, f"{label} {route} {motion}: " + "; ".join(bad)
