"""Scale: the same mechanisms with links from 1e-6 m to 1e3 m and masses from 1e-6 kg to
1e4 kg, scaled geometrically (similar mechanisms), against the 50-digit absolute-
coordinate reference (conftest.reference).

A similarity with length factor lam and mass factor sig multiplies lengths by lam, masses
by sig, inertias by sig lam^2, forces by sig lam, moments by sig lam^2, gravity by lam,
stiffness and damping by sig, slider displacements and rates by lam; angles, angular
rates and the time are unchanged, so every angular acceleration is unchanged and every
slider acceleration scales by lam. Floating point is (almost) scale-free, so the
relative accuracy must be the same at every scale: below 1e-10 everywhere, with the same
singularity indicator and condition number (the singularity threshold is relative, so no
scaled version is reported singular).

Routes: the package's position analysis (Mechanism.assemble), the exact reduced route
(Equations.evaluate), the generated NumPy and C modules (accelerations, solve_position),
and the classical Newton-Euler route.
"""

import math

import numpy as np
import pytest
from test_properties import PROPS, kind_of

import reducedmech
from reducedmech import SingularPoseError, State
from reducedmech.codegen.inmemory import c_module, numpy_module

from conftest import mechanism, random_states, reference, rel_err

LENGTHS = [1e-6, 1e-3, 1.0, 1e3]
MASSES = [1e-6, 1.0, 1e4]
#: The paper's five-bar (bundled; lengths through L), and the parametric props specs.
CASES = ["paper_fivebar", "fourbar", "fivebar", "slider_crank", "slider_2dof"]
#: (power of the length factor, power of the mass factor) of each kind of parameter.
POWERS = {"pos": (1, 0), "l0": (1, 0), "gravity": (1, 0), "force": (1, 1), "inertia": (2, 1), "moment": (2, 1),
          "mass": (0, 1), "k": (0, 1), "cd": (0, 1), "direction": (0, 0), "angle": (0, 0)}
TOL = 1e-10

_CACHE = {}


def case(name):
    """(mechanism, generated NumPy module, C module, base states at unit scale)."""
    if name not in _CACHE:
        mech = mechanism("paper_fivebar") if name == "paper_fivebar" else reducedmech.load(PROPS / f"{name}.toml")
        mech.derive()
        rng = np.random.default_rng(7)
        states = [mech.assemble()] + random_states(mech, 2, rng)
        _CACHE[name] = (mech, numpy_module(mech), c_module(mech), states)
    return _CACHE[name]


def scaled(mech, state, lam, sig):
    """The similar mechanism's parameters and state (its pose re-assembled at that scale
    by Mechanism.assemble, from the scaled pose as the guess)."""
    params = {}
    for name, value in mech.model.defaults.items():
        a, b = POWERS[kind_of(name)]
        params[name] = value * lam ** a * sig ** b
    slide = [d.kind != "angle" for d in mech.model.drivers]
    nd = len(slide)
    drivers = {d.name: state.coords[i] * (lam if slide[i] else 1.0) for i, d in enumerate(mech.model.drivers)}
    rates = {d.name: state.rates[i] * (lam if slide[i] else 1.0) for i, d in enumerate(mech.model.drivers)}
    guess = {n: state.coords[nd + i] * (1.0 if n in mech.model.bodies else lam)
             for i, n in enumerate(mech.chain.dependent_names)}
    st = mech.assemble(mech.instant(drivers=drivers, rates=rates, guess=guess), params=params)
    return params, st


def _coord_factors(mech, lam):
    return np.array([lam if n not in mech.model.bodies else 1.0 for n in mech.chain.coord_names])


def _acc_factors(mech, lam):
    return np.array([lam if d.kind != "angle" else 1.0 for d in mech.model.drivers])


@pytest.mark.parametrize("sig", MASSES, ids=lambda v: f"m{v:g}")
@pytest.mark.parametrize("lam", LENGTHS, ids=lambda v: f"L{v:g}")
@pytest.mark.parametrize("name", CASES)
def test_same_relative_accuracy_at_every_scale(name, lam, sig):
    mech, mod, cmod, states = case(name)
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    bodies = list(mech.model.bodies)
    cf, af = _coord_factors(mech, lam), _acc_factors(mech, lam)
    for base in states:
        params, st = scaled(mech, base, lam, sig)
        # Position analysis at scale: the similar pose.
        assert np.max(np.abs(np.array(st.coords) / cf - base.coords)) < 1e-12
        ref = reference(mech, st, dps=50)
        want_acc = np.array([ref["driver_acc"][q] for q in drivers])
        want_eps = np.array([ref["alpha"][b] for b in bodies])
        # The exact reduced route: never reported singular, 1e-10 against the reference.
        red = eqs.evaluate(st)
        got_acc = np.array([red.accelerations[q] for q in drivers])
        assert rel_err(got_acc / af, want_acc / af) < TOL
        assert rel_err([red.eps[b] for b in bodies], want_eps) < TOL
        # Similarity: the same angular accelerations and indicators as at unit scale.
        one = eqs.evaluate(base)
        assert rel_err(got_acc / af, [one.accelerations[q] for q in drivers]) < TOL
        assert red.singularity == pytest.approx(one.singularity, rel=1e-9)
        assert red.cond == pytest.approx(one.cond, rel=1e-6)
        assert mech.condition(st) == pytest.approx(mech.condition(base), rel=1e-6)
        # The generated NumPy and C modules: status 0, the same accuracy, and their own
        # position analysis lands on the same pose.
        x, qd, p = np.array(st.coords), np.array(st.rates), np.array(st.params)
        for module in (mod, cmod):
            acc, eps, status = module.accelerations(x, qd, p)
            assert status == 0
            assert rel_err(acc / af, want_acc / af) < TOL and rel_err(eps, want_eps) < TOL
            s = len(drivers)
            xs, status = module.solve_position(x[:s], x[s:] * (1 + 1e-3), p)
            assert status == 0 and np.max(np.abs((xs - x) / cf)) < 1e-12 * (1 + np.max(np.abs(base.coords)))
        T, V, power, status = mod.energy(x, qd, p)
        T1, V1, power1, _ = mod.energy(np.array(base.coords), np.array(base.rates), np.array(base.params))
        assert status == 0 and T == pytest.approx(T1 * sig * lam * lam, rel=1e-12)
        assert power == pytest.approx(power1 * sig * lam * lam, rel=1e-10, abs=1e-12 * abs(T1 * sig * lam * lam))


@pytest.mark.parametrize("name", CASES)
def test_classical_route_at_every_scale(name):
    """The classical Newton-Euler route at every scale: not reported singular, 1e-10
    against the reference, and Mechanism.solve keeps its answer beside the reduced one.
    (It used to test cond(E) > 1e14 on the raw, unit-dependent matrix and reported
    regular poses of the 1e-6 m and 1e3 m copies singular; see the report.)"""
    mech, _, _, states = case(name)
    drivers = [d.name for d in mech.model.drivers]
    failures = []
    for lam in LENGTHS:
        for sig in MASSES:
            params, st = scaled(mech, states[0], lam, sig)
            ref = reference(mech, st, dps=50)
            af = _acc_factors(mech, lam)
            try:
                cla = mech.classical(st)
            except SingularPoseError as exc:
                failures.append(f"L={lam:g} m={sig:g}: {exc.message}")
                continue
            err = rel_err(np.array([cla.accelerations[q] for q in drivers]) / af,
                          np.array([ref["driver_acc"][q] for q in drivers]) / af)
            if not err < TOL:
                failures.append(f"L={lam:g} m={sig:g}: relative error {err:.3g}")
            reac = [c for j in mech.model.joints for c in cla.reactions[j.name]]
            reac_ref = [c for j in mech.model.joints for c in ref["reactions"][j.name]]
            if not rel_err(reac, reac_ref) < TOL:
                failures.append(f"L={lam:g} m={sig:g}: reactions off by {rel_err(reac, reac_ref):.3g}")
            sol = mech.solve(st)
            if sol.classical is None:
                failures.append(f"L={lam:g} m={sig:g}: Mechanism.solve dropped the classical answer")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("name", ["fourbar", "slider_2dof"])
def test_classical_condition_number_is_unit_free(name):
    """Similar mechanisms are equally well conditioned: the reported condition number of
    the classical system must not change with the units (as the reduced route's does not)."""
    mech, _, _, states = case(name)
    one = mech.classical(states[0]).cond
    conds = {}
    for lam in LENGTHS:
        for sig in MASSES:
            _, st = scaled(mech, states[0], lam, sig)
            conds[(lam, sig)] = mech.classical(st).cond
    bad = {k: v for k, v in conds.items() if not v < 10 * one}
    assert not bad, f"unit scale {one:.3g}; {bad}"


def test_dead_centre_answer_at_small_scale():
    """At rest 1e-10 rad from a dead centre the driver chart fails and Mechanism.solve
    answers by the augmented equations in all coordinates (test_singular); the same pose
    of a 1e-6 scale copy (1 um links, 1 ug masses) must get the same answer: the route's
    error estimate and its conditioning are free of units."""
    from test_singular import CASES as SINGULAR_CASES
    from test_singular import _state

    mech = mechanism("paper_fivebar")
    st, exact = _state(mech, SINGULAR_CASES["paper_fivebar"], 1e-10, False)
    unit = mech.solve(st)
    assert unit.source == "augmented"
    lam = sig = 1e-6
    params = {n: v * lam ** POWERS[kind_of(n)][0] * sig ** POWERS[kind_of(n)][1]
              for n, v in mech.model.defaults.items()}
    small = State(st.coords, st.rates, mech.parameter_vector(params))
    sol = mech.solve(small)
    assert sol.source == "augmented" and math.isfinite(sol.accelerations["crank"])
    assert sol.reduced.error_estimate <= 1e-10
