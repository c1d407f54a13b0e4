"""The augmented equations in all coordinates and coordinate partitioning
(docs/method.md section 13), against the 50-digit absolute-coordinate reference (which
has no state-dependent loads: the motor spec is left out)."""

import math

import numpy as np
import pytest

from reducedmech.bench.poses import exact_state, fivebar_near_collinear
from reducedmech.partition import equilibrated_cond
from reducedmech.tolerances import ACCURACY_BOUND

from conftest import mechanism, reference, rel_err

SPECS = ["paper_fivebar", "fourbar", "slider_crank", "slider_2dof", "watt_sixbar", "chain_sevenbody",
         "threedof_sevenbar", "slider_crank_offset", "paper_fivebar_springs"]


@pytest.mark.parametrize("name", SPECS)
def test_augmented_route_matches_the_reference_at_the_instant(name):
    mech = mechanism(name)
    st = mech.assemble()
    ref = reference(mech, st, dps=40)
    ans = mech.augmented_answer(st)
    s = len(mech.model.drivers)
    assert ans.error_estimate <= ACCURACY_BOUND
    assert rel_err(ans.accelerations[:s], [ref["driver_acc"][d.name] for d in mech.model.drivers]) < 1e-12
    assert rel_err([ans.eps[b] for b in mech.model.bodies], [ref["alpha"][b] for b in mech.model.bodies]) < 1e-12


def test_pivoted_chart_is_well_conditioned_at_the_dead_centre():
    """At the five-bar's collinear pose the driver chart's dependent block is singular;
    the chart the pivoted factorisation picks has a block of modest condition."""
    mech = mechanism("paper_fivebar")
    aug = mech.augmented
    st, _ = exact_state(mech, fivebar_near_collinear, 1e-12, [0.0, 0.0])
    x = np.array(st.coords)
    assert aug.driver_chart(x, st.params).cond > 1e11
    chart = aug.choose_chart(x, st.params)
    assert chart.cond < 20
    assert set(chart.independent) | set(chart.dependent) == set(range(len(x)))
    J = aug.jacobian(x, st.params)
    assert math.isclose(equilibrated_cond(J[:, list(chart.dependent)]), chart.cond)
    assert aug.rank_deficiency(x, st.params) > 1e-3  # the full Jacobian keeps its rank: regular physics


def test_rates_in_any_chart_satisfy_the_velocity_constraint():
    mech = mechanism("paper_fivebar")
    aug = mech.augmented
    st = mech.assemble()
    x = np.array(st.coords)
    chart = aug.choose_chart(x, st.params)
    xd = aug.rates(x, chart, [3.0, -2.0], st.params)
    assert np.allclose(xd[list(chart.independent)], [3.0, -2.0])
    assert np.max(np.abs(aug.jacobian(x, st.params) @ xd)) < 1e-13 * np.max(np.abs(xd))
