"""Shared builders for the tests: bundled and test-data mechanisms, random feasible
states, and the independent mpmath reference (tests/reference/absolute.py)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech import AssemblyError, SingularPoseError

TESTS = Path(__file__).parent
DATA = TESTS / "data"
SPECS = DATA / "specs"
sys.path.insert(0, str(TESTS))

from reference.absolute import solve as reference_solve_raw  # noqa: E402

BUNDLED = ["paper_fivebar", "fourbar", "slider_crank", "slider_2dof"]
TEST_SPECS = ["watt_sixbar", "threedof_sevenbar", "chain_sevenbody", "slider_crank_offset", "fivebar_massive"]


def spec_path(name):
    if name in BUNDLED:
        return Path(str(reducedmech.spec.bundled_spec(name)))
    return SPECS / f"{name}.toml"


_MECHS = {}


def mechanism(name):
    """A loaded and derived mechanism, cached for the session."""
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


def random_states(mech, n, rng, spread=0.35, rate_scale=10.0, params=None):
    """Feasible states near the spec's instant, on its assembly branch.

    Drivers are moved by up to ``spread`` (rad or, for sliders, that fraction of the
    length scale); states that do not assemble or are near-singular are skipped.
    """
    base = mech.assemble(params=params)
    npar = len(mech.model.parameters)
    scale = mech.chain.length_scale(base.params[:npar])
    guess = dict(zip(mech.chain.dependent_names, base.coords[len(mech.model.drivers):]))
    out = []
    tries = 0
    while len(out) < n and tries < 20 * n:
        tries += 1
        drivers = {}
        for i, d in enumerate(mech.model.drivers):
            step = spread if d.kind == "angle" else spread * 0.1 * scale
            drivers[d.name] = base.coords[i] + rng.uniform(-step, step)
        rates = {d.name: rng.uniform(-rate_scale, rate_scale) * (1 if d.kind == "angle" else 0.1 * scale)
                 for d in mech.model.drivers}
        inst = mech.instant(drivers=drivers, rates=rates, guess=guess)
        try:
            st = mech.assemble(inst, params=params)
        except AssemblyError:
            continue
        if mech.condition(st) > 1e4:
            continue
        out.append(st)
    assert len(out) == n, f"only {len(out)} feasible states of {n}"
    return out


def reference(mech, state, dps=30, drivers=None, max_iter=60):
    """The independent absolute-coordinate mpmath solve of a state (floats).

    ``drivers`` may give the driver values exactly (strings of many digits); by default
    the state's (float) driver coordinates are used.
    """
    model = mech.model
    npar = len(model.parameters)
    drivers = drivers or {d.name: state.coords[i] for i, d in enumerate(model.drivers)}
    rates = {d.name: state.rates[i] for i, d in enumerate(model.drivers)}
    params = {p.name: state.params[i] for i, p in enumerate(model.parameters)}
    res = reference_solve_raw(model.source, mech.body_poses(state), drivers, rates, params=params, dps=dps,
                              max_iter=max_iter)
    conv = lambda d: {k: (tuple(float(x) for x in v) if isinstance(v, tuple) else float(v)) for k, v in d.items()}  # noqa: E731
    return {key: conv(res[key]) for key in ("theta", "omega", "alpha", "driver_acc", "reactions")} | {
        "kinetic_energy": float(res["kinetic_energy"])}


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
