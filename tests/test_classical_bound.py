"""The classical route keeps the stated bound (docs/method.md section 13): towards the
dead centres of the driver chart, at distances 1e-1 ... 1e-14 rad, at rest and moving at
7 rad/s, every answer of ``Mechanism.classical`` has its driver and body accelerations
within ACCURACY_BOUND (relative, normwise) of the 50-digit reference and within its own
``error_estimate``; a pose is reported (SingularPoseError, one line) only within the
distance stated here, and exactly at the dead centre, moving, it must be reported.

The poses are built exactly in mpmath (reducedmech.bench.poses) and rounded once to
floats; the reference gets the exact driver values.
"""

import mpmath
import pytest

from reducedmech import SingularPoseError
from reducedmech.bench.poses import exact_state, fivebar_near_collinear, fourbar_near_dead_centre
from reducedmech.tolerances import ACCURACY_BOUND

from conftest import mechanism, reference, rel_err

mpmath.mp.dps = 50
DISTANCES = [10.0 ** -k for k in range(1, 15)]
CASES = {"paper_fivebar": fivebar_near_collinear, "fourbar_rocker_driven": fourbar_near_dead_centre}
RATE = 7.0
#: (case, moving) -> the distance [rad] within which the classical route may report a
#: pose. Measured: the five-bar at rest is answered everywhere (its Newton-Euler system
#: stays regular, condition about 60, and no velocity solve is needed); moving, both
#: cases report below about 6e-5 (the velocity system's condition grows like 6e-3 /
#: distance and its error feeds the accelerations); the four-bar at rest reports below
#: about 1e-3, where its driving rocker's acceleration, vanishing in proportion to the
#: distance, falls under the solve's error bound for the largest unknown.
REPORT_DISTANCE = {("paper_fivebar", False): 0.0, ("paper_fivebar", True): 1e-4,
                   ("fourbar_rocker_driven", False): 2e-3, ("fourbar_rocker_driven", True): 1e-4}


def _state(mech, name, delta, moving):
    return exact_state(mech, CASES[name], delta, [RATE if moving else 0.0 for _ in mech.model.drivers])


def _error(mech, cla, ref):
    drivers, bodies = [d.name for d in mech.model.drivers], list(mech.model.bodies)
    return max(rel_err([cla.accelerations[q] for q in drivers], [ref["driver_acc"][q] for q in drivers]),
               rel_err([cla.eps[b] for b in bodies], [ref["alpha"][b] for b in bodies]))


def _assert_one_line(exc):
    text = exc.format()
    assert "\n" not in text and text.startswith(str(exc.source)), text


@pytest.mark.parametrize("moving", [False, True], ids=["at_rest", "moving"])
@pytest.mark.parametrize("name", list(CASES))
def test_every_answer_meets_the_bound_and_reports_only_near_the_pose(name, moving):
    mech = mechanism(name)
    reported, answered = [], []
    for delta in DISTANCES:
        st, exact = _state(mech, name, delta, moving)
        try:
            cla = mech.classical(st)
        except SingularPoseError as exc:
            _assert_one_line(exc)
            reported.append(delta)
            continue
        ref = reference(mech, st, dps=50, drivers=exact, max_iter=400)
        err = _error(mech, cla, ref)
        assert cla.error_estimate <= ACCURACY_BOUND, (delta, cla.error_estimate)
        assert err <= cla.error_estimate, (delta, err, cla.error_estimate)  # the estimate bounds the error
        answered.append(delta)
    limit = REPORT_DISTANCE[(name, moving)]
    assert all(d < limit for d in reported), (reported, limit)
    if limit:
        assert min(DISTANCES) in reported, "the estimate never fired near the dead centre"
    assert max(DISTANCES) in answered


@pytest.mark.parametrize("name", list(CASES))
def test_exact_dead_centre_moving_is_reported(name):
    """At the dead centre the drivers' rates do not determine the velocities."""
    mech = mechanism(name)
    st, _ = _state(mech, name, 0, True)
    with pytest.raises(SingularPoseError) as info:
        mech.classical(st)
    _assert_one_line(info.value)
    assert "dead centre" in info.value.message and "velocities" in info.value.message


def test_exact_dead_centre_at_rest_is_answered():
    """At rest the five-bar's Newton-Euler system is regular at the collinear pose itself.
    The reference's own velocity analysis is singular there, so the answer is compared
    with the reference 1e-14 rad away: the accelerations at rest are smooth functions of
    the pose, and the two inputs differ by about that much."""
    mech = mechanism("paper_fivebar")
    st, _ = _state(mech, "paper_fivebar", 0, False)
    cla = mech.classical(st)
    near, exact = _state(mech, "paper_fivebar", 1e-14, False)
    ref = reference(mech, near, dps=50, drivers=exact, max_iter=400)
    assert cla.error_estimate <= ACCURACY_BOUND
    assert _error(mech, cla, ref) <= ACCURACY_BOUND
