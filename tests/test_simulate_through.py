"""The law of motion through the dead centres of the driver chart (docs/method.md
section 13): ``simulate`` with an adaptive method switches to the charts of coordinate
partitioning and goes on, against the independent absolute-coordinate integration of
tests/reference/trajectory.py (which shares no code with the package)."""

import numpy as np
import pytest
from reference import trajectory

from reducedmech.simulate import simulate

from conftest import mechanism, spec_path

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("simulate_through")

#: (spec, end time, reference step, the driver chart's dead centres in that time [s])
RUNS = {"paper_fivebar": (0.03, 1e-4, [0.010438]), "slider_2dof": (0.2, 2e-4, [0.0929, 0.1110, 0.1353])}


@pytest.fixture(scope="module")
def runs():
    cache = {}

    def get(name):
        if name not in cache:
            t_end, h, _ = RUNS[name]
            ref = trajectory.integrate(trajectory.load(spec_path(name)), t_end, h)
            tr = simulate(mechanism(name), t_end, method="dop853", rtol=1e-12, progress=False)
            cache[name] = (ref, tr)
        return cache[name]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RUNS))
def test_simulate_passes_every_dead_centre_and_agrees_with_the_independent_run(name, runs):
    ref, tr = runs(name)
    t_end, _, dead = RUNS[name]
    assert tr.status == 0, tr.message
    assert tr.t[-1] == pytest.approx(t_end, abs=1e-12)
    assert len(ref.dead_centres) == len(dead)
    worst = 0.0
    for k in range(0, len(tr.t), max(1, len(tr.t) // 200)):
        q, v = ref.at(tr.t[k])
        drv, rates = ref.model.drivers_of(q, v)
        worst = max(worst, float(np.max(np.abs(drv - tr.drivers[k]))))
    assert worst < 1e-8, worst
    # the run really left the driver chart around each dead centre, and came back
    switch_times = [s[0] for s in tr.switches]
    for t_dead in dead:
        assert any(abs(ts - t_dead) < 5e-3 for ts in switch_times) or any(
            tr.chart[(tr.t > t_dead - 1e-3) & (tr.t < t_dead + 1e-3)] != 0), (t_dead, tr.switches)
    assert tr.chart[-1] == 0  # back in the driver chart at the end
    assert np.max(np.abs(tr.energy_error)) < 1e-9
    assert np.max(tr.residual) < 1e-12


@pytest.mark.slow
def test_the_driver_chart_branch_flips_across_the_dead_centre(runs):
    """Across the five-bar's dead centre the relative angle of rod and beam changes sign
    (a legitimate flip of the driver chart's assembly branch), smoothly."""
    _, tr = runs("paper_fivebar")
    names = list(tr.coord_names)
    rel = tr.coords[:, names.index("phi_beam")] - tr.coords[:, names.index("phi_rod")]
    rel = np.remainder(rel + np.pi, 2 * np.pi) - np.pi
    before, after = rel[tr.t < 0.0100], rel[tr.t > 0.0110]
    assert np.sign(before[-1]) != np.sign(after[0])
    k = np.flatnonzero(np.sign(rel[1:]) != np.sign(rel[:-1]))
    # one crossing, in the step that contains the dead centre
    assert len(k) == 1 and tr.t[k[0]] - 1e-5 <= 0.010438 <= tr.t[k[0] + 1] + 1e-5, (tr.t[k[0]], tr.t[k[0] + 1])
    assert max(abs(rel[k[0]]), abs(rel[k[0] + 1])) < 0.1  # through zero (one step of it), not a jump


@pytest.mark.slow
def test_radau_passes_the_dead_centre_too(runs):
    """The implicit Radau method goes through the five-bar's dead centre in the charts
    of partitioning as DOP853 does (its Jacobian by differences of the same right-hand
    side), to the independent run within 1e-8 rad at a tolerance of 1e-10."""
    ref, _ = runs("paper_fivebar")
    tr = simulate(mechanism("paper_fivebar"), 0.03, method="radau", rtol=1e-10, progress=False)
    assert tr.status == 0, tr.message
    assert tr.t[-1] == pytest.approx(0.03, abs=1e-12) and tr.switches
    worst = max(float(np.max(np.abs(ref.model.drivers_of(ref.at(t)[0]) - tr.drivers[k])))
                for k, t in enumerate(tr.t))
    assert worst < 1e-8, worst


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RUNS))
@pytest.mark.parametrize("method", ["dop853", "rk45", "radau"])
def test_every_adaptive_method_passes_the_dead_centres_at_every_tolerance(name, method, runs):
    """From loose to tight tolerances (the default among them), an adaptive run goes through
    every dead centre: steps that land past a chart's reach, the initial step after a chart
    switch or a hand-over included, are taken again shorter, never the end of the run. The
    run's global error stays within a few thousand times the tolerance of the independent
    run, and shrinks with it."""
    ref, _ = runs(name)
    t_end = RUNS[name][0]
    errors = []
    for rtol in (1e-5, 1e-7, None):
        tr = simulate(mechanism(name), t_end, method=method, rtol=rtol, progress=False)
        assert tr.status == 0, (rtol, tr.message)
        assert tr.t[-1] == pytest.approx(t_end, abs=1e-12)
        q, _ = ref.at(tr.t[-1])
        errors.append(float(np.max(np.abs(ref.model.drivers_of(q) - tr.drivers[-1]))))
        assert errors[-1] < 3e3 * (rtol or 1e-9) + 1e-9, (rtol, errors)
    assert errors[-1] < errors[0], errors


#: The generated RK4's step [s] per spec (C and NumPy alike).
RK4_STEP = {"paper_fivebar": 1e-5, "slider_2dof": 2.5e-5}


@pytest.mark.slow
@pytest.mark.parametrize("name,backend", [("paper_fivebar", "c"), ("slider_2dof", "c"), ("paper_fivebar", "numpy")])
def test_generated_rk4_passes_every_dead_centre_and_agrees_with_the_independent_run(name, backend, runs):
    """The generated modules' fixed-step RK4 leaves the drivers' chart for all
    coordinates around each dead centre, comes back, and stays on the independent run.
    The NumPy module's RK4 (the same algorithm as C's, step for step; the two agree in
    tests/test_simulate.py) runs the five-bar only: its Python loop over the slider's
    8000 steps costs a minute and a half."""
    from reducedmech.codegen.inmemory import c_module, numpy_module

    ref, _ = runs(name)
    t_end, _, dead = RUNS[name]
    mech = mechanism(name)
    st = mech.assemble()
    s = len(mech.model.drivers)
    x0 = np.array(st.coords)
    dt = RK4_STEP[name]
    nsteps = int(round(t_end / dt))
    mod = c_module(mech) if backend == "c" else numpy_module(mech)
    t, x, xd, acc, chart, status, done = mod.simulate_rk4(x0[:s], np.array(st.rates), x0[s:], np.array(st.params),
                                                         0.0, dt, nsteps)
    assert int(status) == 0 and int(done) == nsteps
    chart = np.asarray(chart)
    worst = 0.0
    for k in range(0, nsteps + 1, max(1, nsteps // 300)):
        q, v = ref.at(t[k])
        drv, rates = ref.model.drivers_of(q, v)
        worst = max(worst, float(np.max(np.abs(drv - x[k, :s]))), float(np.max(np.abs(rates - xd[k, :s]))) * dt)
    assert worst < 5e-8, worst
    for t_dead in dead:  # in all coordinates across each dead centre
        k = int(round(t_dead / dt))
        assert chart[k] == 1, (t_dead, t[np.nonzero(np.diff(chart))[0] + 1])
    assert chart[0] == 0 and chart[-1] == 0
    # the loops stay closed
    resid, _ = numpy_module(mech).residual(x, np.array(st.params))
    assert np.max(np.abs(resid)) < 1e-12
