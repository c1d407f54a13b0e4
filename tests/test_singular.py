"""Dead centres of the driver chart at distances 1e-1 ... 1e-14 rad: every answer with
status OK meets the stated bound (ACCURACY_BOUND, relative, normwise, drivers and bodies)
against a 50-digit reference; at rest every pose is answered (the physics is regular
there: the augmented route takes over from the driver chart); moving, a pose is reported
only within the documented distance, where the drivers' rates no longer determine the
dependent rates to the bound. The poses are built here in mpmath from the geometry."""

import mpmath
import numpy as np
import pytest

from reducedmech import SingularPoseError
from reducedmech.bench.poses import exact_state, fivebar_near_collinear, fourbar_near_dead_centre
from reducedmech.codegen.cload import load_c
from reducedmech.tolerances import ACCURACY_BOUND

from conftest import mechanism, reference, rel_err

mpmath.mp.dps = 50
DISTANCES = [0.3, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-9, 1e-10, 1e-12, 1e-14]
#: The documented distances [rad] (docs/method.md section 13) within which a pose may be
#: reported, at rest and moving. Moving, the drivers' rates no longer fix the dependent
#: rates to the bound; at rest, the four-bar's driving rocker has an acceleration that
#: vanishes at the dead centre (in proportion to the distance), so its relative error
#: grows as the distance shrinks, whatever the method.
REPORT_DISTANCE = {"paper_fivebar": (0.0, 1e-5), "fourbar_rocker_driven": (1e-3, 1e-5)}

CASES = {"paper_fivebar": fivebar_near_collinear, "fourbar_rocker_driven": fourbar_near_dead_centre}


def _state(mech, builder, delta, moving):
    """The pose built exactly in mpmath, rounded once to floats (no float position
    analysis: its error is amplified by the same condition number again), and the exact
    driver values for the reference."""
    return exact_state(mech, builder, delta, [7.0 if moving else 0.0 for _ in mech.model.drivers])


@pytest.mark.parametrize("moving", [False, True], ids=["at_rest", "moving"])
@pytest.mark.parametrize("name", list(CASES))
def test_every_answer_meets_the_bound_and_reports_only_near_the_pose(name, moving):
    mech = mechanism(name)
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    routes = set()
    for delta in DISTANCES:
        st, exact = _state(mech, CASES[name], delta, moving)
        ref = reference(mech, st, dps=50, drivers=exact, max_iter=400)
        want = [ref["driver_acc"][q] for q in drivers]
        want_eps = [ref["alpha"][b] for b in mech.model.bodies]
        try:
            res = eqs.evaluate(st)
        except SingularPoseError as exc:
            assert delta < REPORT_DISTANCE[name][moving], (delta, exc.format())
            assert "dead centre" in exc.format() and "\n" not in exc.format()
            continue
        routes.add(res.route)
        assert res.error_estimate <= ACCURACY_BOUND
        err = max(rel_err([res.accelerations[q] for q in drivers], want),
                  rel_err([res.eps[b] for b in mech.model.bodies], want_eps))
        assert err <= ACCURACY_BOUND, (delta, res.route, err)
        sol = mech.solve(st)
        assert sol.source == res.route
        assert rel_err([sol.accelerations[q] for q in drivers], want) <= ACCURACY_BOUND
    assert routes == {"reduced", "augmented"}  # both routes were exercised


@pytest.mark.parametrize("name", ["paper_fivebar"])
def test_generated_code_reports_singular_poses(name):
    mech = mechanism(name)
    from test_codegen import GEN, _module

    cmod = load_c(GEN / name / f"{name}.c")
    mod = _module(name)
    near, _ = _state(mech, CASES[name], 1e-10, True)
    far, _ = _state(mech, CASES[name], 3e-2, True)
    acc, eps, status = cmod.accelerations(near.coords, near.rates, near.params)
    assert status == 1 and np.isnan(acc).all()
    acc, eps, status = cmod.accelerations(far.coords, far.rates, far.params)
    assert status == 0 and np.isfinite(acc).all()
    with pytest.raises(mod.SingularPoseError):
        mod.accelerations(np.array(near.coords), np.array(near.rates))
    acc, eps, status = mod.accelerations(np.array([near.coords, far.coords]), np.array([near.rates, far.rates]))
    assert list(status) == [1, 0] and np.isnan(acc[0]).all() and np.isfinite(acc[1]).all()
