"""Random valid specs, named from an adversarial pool, build and run.

For each drawn spec (``specgen``: pendulum, double pendulum, four-bar, slider-crank,
five-bar with two drivers, Watt six-bar; parameters or plain numbers; no, some or every
kind of load) ``reducedmech generate --target all`` must succeed, the C must compile
warning-free as C99 and C++17 and define only prefixed symbols, the NumPy module must
import where only numpy is importable, and the generated NumPy and C modules must give
the accelerations of the classical Newton-Euler route, as must the symbolic reduced
route, at the spec's pose, whose coordinates the generator knows in closed form.

Hypothesis draws the family and a seed of specgen's own stream: a seed makes a whole,
independent spec (hypothesis's mutations of one drawn spec would spend the few examples
on near-copies), and a failure prints the seed that rebuilds it. The draws are
derandomized, so a run is repeatable; ``REDUCEDMECH_SPEC_EXAMPLES`` sets the number of
examples (default 24, spread evenly over the families).
"""

import math
import os
import tempfile
from pathlib import Path

import pytest
import specgen
from hypothesis import HealthCheck, Phase, given, note, settings
from hypothesis import strategies as st
from test_hygiene import assert_agree, build_and_check, classical_accelerations, numpy_only  # noqa: F401 (fixture)

EXAMPLES = int(os.environ.get("REDUCEDMECH_SPEC_EXAMPLES", "24"))
PER_FAMILY = max(1, math.ceil(EXAMPLES / len(specgen.FAMILIES)))


def _check_pose(mech, state, spec):
    """reducedmech's assembly lands on the generator's closed-form pose."""
    got = dict(zip(mech.chain.coord_names, state.coords))
    assert set(got) == set(spec.coords)
    for name, want in spec.coords.items():
        diff = got[name] - want
        if name in mech.model.bodies:
            diff = math.remainder(diff, 2 * math.pi)
        assert abs(diff) < 1e-9, f"coordinate {name}: assembled {got[name]}, closed form {want}"


@pytest.mark.slow
@pytest.mark.parametrize("family", list(specgen.FAMILIES))
@settings(max_examples=PER_FAMILY, deadline=None, derandomize=True, database=None,
          phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_random_spec_builds_and_agrees(family, seed, numpy_only):  # noqa: F811
    spec = specgen.draw_spec(specgen.RandomChooser(seed), family)
    note(f"the spec, specgen.draw_spec(specgen.RandomChooser({seed}), {family!r}):\n{spec.text}")
    with tempfile.TemporaryDirectory(prefix="randspec-") as tmp:
        mech, state, _ = build_and_check(spec.write(tmp), Path(tmp) / "work", numpy_only)
        _check_pose(mech, state, spec)
        red = mech.derive().evaluate(state)
        assert_agree([red.accelerations[d] for d in spec.drivers], classical_accelerations(mech, state),
                     "reduced against classical")
