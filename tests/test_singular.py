"""Singular poses (dead centres) at distances 1e-2 ... 1e-10 rad: below the threshold
every route reports, above it the answer matches a 50-digit reference to within
100 * cond * 2.2e-16 relative. The poses are built here in mpmath from the geometry."""

import mpmath
import numpy as np
import pytest

from reducedmech import SINGULAR_TOL, SingularPoseError
from reducedmech.bench.poses import exact_state, fivebar_near_collinear, fourbar_near_dead_centre
from reducedmech.codegen.cload import load_c

from conftest import mechanism, reference, rel_err

mpmath.mp.dps = 50
DISTANCES = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-9, 1e-10]


CASES = {"paper_fivebar": fivebar_near_collinear, "fourbar_rocker_driven": fourbar_near_dead_centre}


def _state(mech, builder, delta, moving):
    """The pose built exactly in mpmath, rounded once to floats (no float position
    analysis: its error is amplified by the same condition number again), and the exact
    driver values for the reference."""
    return exact_state(mech, builder, delta, [7.0 if moving else 0.0 for _ in mech.model.drivers])


@pytest.mark.parametrize("moving", [False, True], ids=["at_rest", "moving"])
@pytest.mark.parametrize("name", list(CASES))
def test_dead_centre_reported_below_threshold_accurate_above(name, moving):
    """``cond`` is the condition number of the reduced solve as reported with the result:
    the larger of the equilibrated loop-closure Jacobian's and the equilibrated mass
    matrix's (near the five-bar's dead centre ``M = T^T M_abs T`` squares the first)."""
    mech = mechanism(name)
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    reported, answered = [], []
    for delta in DISTANCES:
        st, exact = _state(mech, CASES[name], delta, moving)
        ref = reference(mech, st, dps=50, drivers=exact, max_iter=400)
        want = np.array([ref["driver_acc"][q] for q in drivers])
        try:
            res = eqs.evaluate(st)
        except SingularPoseError as exc:
            assert exc.cond > 1e8 and "singular" in exc.format()
            reported.append(delta)
            if moving:
                with pytest.raises(SingularPoseError):
                    mech.solve(st)  # moving through a dead centre: no answer is offered
            else:
                sol = mech.solve(st)  # at rest the classical route stays regular: offered, flagged
                assert sol.source == "classical" and sol.singular is not None
                got = [sol.classical.eps[b] for b in mech.model.bodies]
                assert rel_err(got, [ref["alpha"][b] for b in mech.model.bodies]) < 1e-8
            continue
        got = np.array([res.accelerations[q] for q in drivers])
        bound = 100 * res.cond * 2.2e-16
        assert np.max(np.abs(got - want)) <= bound * np.max(np.abs(want)), (delta, res.cond)
        answered.append(delta)
    assert all(d in reported for d in DISTANCES if d < SINGULAR_TOL)  # below the threshold: always reported
    assert all(d in answered for d in DISTANCES if d >= 1e-3)
    assert all(a > r for a in answered for r in reported)  # one threshold, no flip-flopping


@pytest.mark.parametrize("name", ["paper_fivebar"])
def test_generated_code_reports_singular_poses(name):
    mech = mechanism(name)
    from test_codegen import GEN, _module

    cmod = load_c(GEN / name / f"{name}.c")
    mod = _module(name)
    near, _ = _state(mech, CASES[name], 1e-10, True)
    far, _ = _state(mech, CASES[name], 1e-3, True)
    acc, eps, status = cmod.accelerations(near.coords, near.rates, near.params)
    assert status == 1 and np.isnan(acc).all()
    acc, eps, status = cmod.accelerations(far.coords, far.rates, far.params)
    assert status == 0 and np.isfinite(acc).all()
    with pytest.raises(mod.SingularPoseError):
        mod.accelerations(np.array(near.coords), np.array(near.rates))
    acc, eps, status = mod.accelerations(np.array([near.coords, far.coords]), np.array([near.rates, far.rates]))
    assert list(status) == [1, 0] and np.isnan(acc[0]).all() and np.isfinite(acc[1]).all()
