"""Loop closure, influence coefficients and second partials, checked by finite
differences of the position solve (an independent route: it never uses K or H)."""

import math

import numpy as np
import pytest

from reducedmech.program import block_triangular

from conftest import BUNDLED, TEST_SPECS, dyad_angles, mechanism, random_states, rel_err


def _assemble_at(mech, base, drivers):
    guess = dict(zip(mech.chain.dependent_names, base.coords[len(mech.model.drivers):]))
    inst = mech.instant(drivers=dict(zip([d.name for d in mech.model.drivers], drivers)), guess=guess)
    return np.array(mech.assemble(inst, params={p.name: v for p, v in zip(mech.model.parameters, base.params)}).coords)


def _fd_partials(mech, st, h1=1e-6, h2=1e-4):
    s = len(mech.model.drivers)
    q0 = np.array(st.coords[:s])
    K = np.zeros((len(st.coords) - s, s))
    H = np.zeros((len(st.coords) - s, s, s))
    f0 = _assemble_at(mech, st, q0)[s:]
    for q in range(s):
        e = np.eye(s)[q]
        K[:, q] = (_assemble_at(mech, st, q0 + h1 * e)[s:] - _assemble_at(mech, st, q0 - h1 * e)[s:]) / (2 * h1)
        for r in range(s):
            f = np.eye(s)[r]
            if q == r:
                H[:, q, q] = (_assemble_at(mech, st, q0 + h2 * e)[s:] - 2 * f0
                              + _assemble_at(mech, st, q0 - h2 * e)[s:]) / h2**2
            else:
                H[:, q, r] = (_assemble_at(mech, st, q0 + h2 * (e + f))[s:]
                              - _assemble_at(mech, st, q0 + h2 * (e - f))[s:]
                              - _assemble_at(mech, st, q0 - h2 * (e - f))[s:]
                              + _assemble_at(mech, st, q0 - h2 * (e + f))[s:]) / (4 * h2**2)
    return K, H


@pytest.mark.parametrize("name", BUNDLED + TEST_SPECS)
def test_influence_coefficients_and_second_partials_match_finite_differences(name, rng):
    mech = mechanism(name)
    eqs = mech.derive()
    d = eqs.derived
    for st in random_states(mech, 3, rng):
        res = eqs.evaluate(st)
        K_fd, H_fd = _fd_partials(mech, st)
        K = np.array([[res.K[(j, q)] for q in d.driver_names] for j in d.dependent_names])
        H = np.array([[[res.H[(j, d.driver_names[min(a, b)], d.driver_names[max(a, b)])]
                        for b in range(len(d.driver_names))] for a in range(len(d.driver_names))]
                      for j in d.dependent_names])
        assert rel_err(K, K_fd) < 1e-7
        assert rel_err(H, H_fd) < 1e-5  # mixed partials included


def test_primary_acceleration_is_the_full_quadratic_form(paper, rng):
    """eps^omega_j = sum_q sum_r H[j,q,r] qd_q qd_r with the mixed terms (docs/method.md section 2):
    setting the driver accelerations to zero leaves exactly this."""
    eqs = paper.derive()
    d = eqs.derived
    st = random_states(paper, 1, rng)[0]
    res = eqs.evaluate(st)
    subs = dict(zip(d.coords, st.coords)) | dict(zip(d.rates, st.rates)) | dict(zip(d.params, st.params))
    for j in d.dependent_names:
        quad = sum(res.H[(j, d.driver_names[min(a, b)], d.driver_names[max(a, b)])] * st.rates[a] * st.rates[b]
                   for a in range(2) for b in range(2))
        diag = sum(res.H[(j, q, q)] * st.rates[i] ** 2 for i, q in enumerate(d.driver_names))
        eps0 = float(d.program.inline(d.eps_omega[j]).xreplace(subs))
        assert abs(eps0 - quad) < 1e-9 * max(abs(quad), 1.0)
        assert abs(quad - diag) > 1e-6 * abs(quad)  # the paper's diagonal-only eq. (10) is incomplete


def test_pivot_free_solve_at_the_paper_pose(paper):
    """SymPy's LUsolve divides by Phi_d[0, 0] = -4L sin(phi_rod), zero at the paper's own
    pose (docs/method.md section 10); the block adjugate solve does not."""
    d = paper.derive().derived
    st = paper.assemble()
    subs = dict(zip(d.coords, st.coords)) | dict(zip(d.params, st.params))
    assert abs(float(d.chain.Phi_d[0, 0].xreplace(subs))) < 1e-15
    res = paper.derive().evaluate(st)
    assert all(math.isfinite(v) for v in res.K.values())
    assert abs(res.K[("beam", "crank")] - 0.75) < 1e-15


def test_multi_loop_jacobian_splits_into_dyad_blocks():
    mech = mechanism("chain_sevenbody")
    blocks = block_triangular(mech.chain.Phi_d)
    assert [len(r) for r, _ in blocks] == [2, 2, 2]


def test_guesses_pick_the_assembly_branch(paper):
    """Both branches of the five-bar at one driver pose, the dependent angles from the
    circle intersection (independent closed form)."""
    L = 0.1
    B = (0.0, 3 * L)
    E = (4 * L, -L)
    for branch in (+1, -1):
        rod, from_E = dyad_angles(B, E, 4 * L, 4 * L, branch)
        beam = from_E + math.pi
        inst = paper.instant(guess={"rod": rod + 0.05, "beam": beam - 0.05})
        x = paper.assemble(inst).coords
        assert abs(math.remainder(x[2] - rod, 2 * math.pi)) < 1e-12
        assert abs(math.remainder(x[3] - beam, 2 * math.pi)) < 1e-12
