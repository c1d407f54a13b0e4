"""Random valid specs, named from an adversarial pool, build and run.

For each drawn spec (``specgen``: pendulum, double pendulum, four-bar, slider-crank,
five-bar with two drivers, Watt six-bar; parameters or plain numbers; no, some or every
kind of load) ``reducedmech generate --target all`` must succeed, the C must compile
warning-free as C99 and C++17 and define only prefixed symbols, the NumPy module must
import where only numpy is importable, and the generated NumPy and C modules must give
the accelerations of the classical Newton-Euler route and of the symbolic reduced route
at the spec's pose, whose coordinates the generator knows in closed form.

``REDUCEDMECH_SPEC_EXAMPLES`` sets the number of examples (default 25); the draws are
derandomized, so a run is repeatable.
"""

import math
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import specgen
from test_hygiene import assert_agree, build_and_check, classical_accelerations, numpy_only  # noqa: F401 (fixture)

EXAMPLES = int(os.environ.get("REDUCEDMECH_SPEC_EXAMPLES", "25"))
#: Shrinking re-runs the whole build per step (minutes); the failing spec is printed
#: instead. REDUCEDMECH_SPEC_SHRINK=1 turns it on.
PHASES = [Phase.explicit, Phase.reuse, Phase.generate] + ([Phase.shrink] if os.environ.get("REDUCEDMECH_SPEC_SHRINK") else [])


class DrawChooser:
    """A specgen chooser that draws from hypothesis (so that a failure shrinks)."""

    def __init__(self, data):
        self._data = data

    def choice(self, options):
        return self._data.draw(st.sampled_from(list(options)))

    def uniform(self, lo, hi):
        # On a grid of 10^6 steps: hypothesis's floats would bring subnormal numbers,
        # which a spec refuses as a degenerate value.
        return lo + (hi - lo) * self._data.draw(st.integers(0, 10**6)) / 10**6

    def chance(self, p=0.5):
        return self._data.draw(st.booleans())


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
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None, phases=PHASES,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data(), family=st.sampled_from(list(specgen.FAMILIES)))
def test_random_spec_builds_and_agrees(data, family, numpy_only):  # noqa: F811
    spec = specgen.draw_spec(DrawChooser(data), family)
    with tempfile.TemporaryDirectory(prefix="randspec-") as tmp:
        path = spec.write(tmp)
        try:
            mech, state, _ = build_and_check(path, Path(tmp) / "work", numpy_only)
            _check_pose(mech, state, spec)
            red = mech.derive().evaluate(state)
            assert_agree([red.accelerations[d] for d in spec.drivers], classical_accelerations(mech, state),
                         "reduced against classical")
        except BaseException:
            print(f"--- the failing spec ({spec.family}):\n{spec.text}")
            raise
