"""The exact reduced accelerations against the classical Newton-Euler method and the
independent absolute-coordinate mpmath reference (tests/reference/absolute.py), at
generic states; eq. (53) alone against them; invariance under the scales mu_q."""

import math

import pytest

from conftest import BUNDLED, TEST_SPECS, dyad_angles, mechanism, random_states, reference, rel_err

ALL = BUNDLED + TEST_SPECS


@pytest.mark.parametrize("name", ALL)
def test_reduced_equals_classical_and_reference(name, rng):
    mech = mechanism(name)
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    bodies = list(mech.model.bodies)
    for st in random_states(mech, 4, rng):
        red = eqs.evaluate(st)
        cla = mech.classical(st)
        ref = reference(mech, st)
        acc_ref = [ref["driver_acc"][q] for q in drivers]
        assert rel_err([red.accelerations[q] for q in drivers], acc_ref) < 1e-9
        assert rel_err([cla.accelerations[q] for q in drivers], acc_ref) < 1e-9
        assert rel_err([red.eps[b] for b in bodies], [ref["alpha"][b] for b in bodies]) < 1e-9
        assert rel_err([red.omega[b] for b in bodies], [ref["omega"][b] for b in bodies]) < 1e-12
        assert rel_err([cla.eps[b] for b in bodies], [ref["alpha"][b] for b in bodies]) < 1e-9
        reac = [c for j in mech.model.joints for c in cla.reactions[j.name]]
        reac_ref = [c for j in mech.model.joints for c in ref["reactions"][j.name]]
        assert rel_err(reac, reac_ref) < 1e-9
        # J*_q is twice the kinetic energy of partial mechanism q per unit rate squared:
        # T = 1/2 sum_qr M_qr qd_q qd_r, checked against the reference's kinetic energy.
        T = 0.5 * sum(red.Jstar[q] * st.rates[i] ** 2 for i, q in enumerate(drivers))
        T += sum(red.Jmix[(drivers[i], drivers[k])] * st.rates[i] * st.rates[k]
                 for i in range(len(drivers)) for k in range(i + 1, len(drivers)))
        assert abs(T - ref["kinetic_energy"]) < 1e-10 * max(ref["kinetic_energy"], 1e-12)


def _fivebar_state(mech, crank, rocker, branch, rates):
    L = mech.model.defaults["L"]
    B = (3 * L * math.cos(crank), 3 * L * math.sin(crank))
    E = (8 * L + 4 * L * math.cos(rocker), -L + 4 * L * math.sin(rocker))
    sol = dyad_angles(B, E, 4 * L, 4 * L, branch)
    if sol is None:
        return None
    rod, from_E = sol
    inst = mech.instant(drivers={"crank": crank, "rocker": rocker}, guess={"rod": rod, "beam": from_E + math.pi},
                        rates={"crank": rates[0], "rocker": rates[1]})
    st = mech.assemble(inst)
    return st if mech.condition(st) < 1e3 else None


def test_generic_fivebar_poses_both_branches(rng):
    """Random feasible driver angles, both assembly branches, random rates, gravity and
    massive members: exact reduced = classical = reference to 1e-9, while eq. (53) alone
    differs wherever the coupling ratio is not zero."""
    mech = mechanism("fivebar_massive")
    eqs = mech.derive()
    seen = {+1: 0, -1: 0}
    coupled = 0
    while min(seen.values()) < 6:
        branch = int(rng.choice([-1, 1]))
        st = _fivebar_state(mech, rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi), branch,
                            rng.uniform(-30, 30, size=2))
        if st is None or seen[branch] >= 6:
            continue
        seen[branch] += 1
        red = eqs.evaluate(st)
        cla = mech.classical(st)
        ref = reference(mech, st)
        acc_ref = [ref["driver_acc"][q] for q in ("crank", "rocker")]
        assert rel_err([red.accelerations["crank"], red.accelerations["rocker"]], acc_ref) < 1e-9
        assert rel_err([cla.accelerations["crank"], cla.accelerations["rocker"]], acc_ref) < 1e-9
        ratio = red.coupling[("crank", "rocker")]
        if ratio > 1e-3:
            coupled += 1
            err53 = rel_err([red.eps53["crank"], red.eps53["rocker"]], acc_ref)
            assert err53 > 1e-6, "eq. (53) alone should not be exact where the mixed terms do not vanish"
    assert coupled >= 10


@pytest.mark.parametrize("name", ["fivebar_massive", "slider_2dof", "fourbar", "slider_crank", "threedof_sevenbar"])
def test_results_do_not_depend_on_mu(name, rng):
    mech = mechanism(name)
    eqs = mech.derive()
    drivers = [d.name for d in mech.model.drivers]
    mu = {q: 2.5 for q in drivers}
    for st in random_states(mech, 3, rng):
        one = eqs.evaluate(st)
        st25 = type(st)(st.coords, st.rates, st.params[:len(mech.model.parameters)] + tuple(mu[q] for q in drivers))
        other = eqs.evaluate(st25)
        assert rel_err([other.accelerations[q] for q in drivers], [one.accelerations[q] for q in drivers]) < 1e-13
        assert rel_err([other.eps53[q] for q in drivers], [one.eps53[q] for q in drivers]) < 1e-13
        for q in drivers:
            assert abs(other.Jstar[q] - 2.5**2 * one.Jstar[q]) < 1e-13 * abs(one.Jstar[q])
            assert abs(other.Mext[q] - 2.5 * one.Mext[q]) <= 1e-13 * max(abs(one.Mext[q]), 1e-300)
            for b in mech.model.bodies:
                assert abs(other.mu[(b, q)] - 2.5 * one.mu[(b, q)]) <= 1e-13 * max(abs(one.mu[(b, q)]), 1e-300)


def test_slider_turns_with_its_guide():
    """Paper Fig. 3: a slider's reduction factor equals its guide's."""
    mech = mechanism("slider_crank_offset")
    res = mech.derive().evaluate()
    joint = next(j for j in mech.model.joints if j.kind == "prismatic")
    for q in res.Jstar:
        assert res.mu[(joint.first.body, q)] == pytest.approx(res.mu[(joint.second.body, q)], rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("name,limit", [("paper_fivebar", 2.0), ("threedof_sevenbar", 30.0),
                                        ("chain_sevenbody", 30.0), ("watt_sixbar", 30.0)])
def test_derivation_time_limit(name, limit):
    """Time limits: the paper five-bar in under 2 s, a 3-DOF mechanism in under 30 s.
    (A fresh derivation, not the cached one.)"""
    import reducedmech

    from conftest import spec_path

    eqs = reducedmech.load(spec_path(name)).derive()
    assert eqs.derive_seconds < limit
