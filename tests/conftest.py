"""Shared builders for the tests: bundled and test-data mechanisms, random feasible
states, and the independent mpmath reference (reducedmech.reference.absolute, also
importable as tests/reference/absolute.py; docs/method.md section 11)."""

import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech import SingularPoseError
from reducedmech.bench.oracle import reference as _reference
from reducedmech.bench.states import random_states

# The tests' entries stay out of the user's own cache (CI sets its own folder).
os.environ.setdefault("REDUCEDMECH_CACHE", os.path.join(tempfile.gettempdir(), f"reducedmech-tests-{os.getuid()}"))

TESTS = Path(__file__).parent
DATA = TESTS / "data"
SPECS = DATA / "specs"
sys.path.insert(0, str(TESTS))  # the test modules import this file as ``conftest``

BUNDLED = ["paper_fivebar", "fourbar", "slider_crank", "slider_2dof", "geared_fivebar"]
TEST_SPECS = ["watt_sixbar", "threedof_sevenbar", "chain_sevenbody", "slider_crank_offset", "fivebar_massive"]


def spec_path(name):
    if name in BUNDLED:
        return Path(str(reducedmech.spec.bundled_spec(name)))
    return SPECS / f"{name}.toml"


_MECHS = {}


def mechanism(name):
    """A loaded and derived mechanism, cached for the whole test run."""
    if name not in _MECHS:
        mech = reducedmech.load(spec_path(name))
        mech.derive()
        _MECHS[name] = mech
    return _MECHS[name]


def rel_err(a, b):
    """Max-norm relative error of a against the reference b."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def reference(mech, state, dps=30, drivers=None, max_iter=60):
    """The independent absolute-coordinate mpmath solve of a state (floats); ``drivers``
    may give the driver values exactly (strings of many digits)."""
    return _reference(mech, state, dps=dps, drivers=drivers, max_iter=max_iter)


def dyad_angles(P, Q, a, b, branch):
    """Angles of two links of lengths a (from P) and b (from Q) meeting at a point: the
    two circle intersections, picked by ``branch`` (+1 or -1). Independent of reducedmech."""
    d = math.dist(P, Q)
    if not abs(a - b) < d < a + b:
        return None
    base = math.atan2(Q[1] - P[1], Q[0] - P[0])
    alpha = math.acos((a * a + d * d - b * b) / (2 * a * d))
    ang_a = base + branch * alpha
    X = (P[0] + a * math.cos(ang_a), P[1] + a * math.sin(ang_a))
    ang_b = math.atan2(X[1] - Q[1], X[0] - Q[0])
    return ang_a, ang_b


@pytest.fixture(scope="session")
def paper():
    return mechanism("paper_fivebar")


@pytest.fixture
def rng():
    return np.random.default_rng(20181203)


__all__ = ["mechanism", "rel_err", "random_states", "reference", "dyad_angles", "SingularPoseError"]
