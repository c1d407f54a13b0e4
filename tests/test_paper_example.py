"""The paper's worked example (section 8), as reconstructed in
docs/method.md section 12: its table of consistent values, the intermediate
quantities of both partial reduced mechanisms, and the paper's own printed numbers
from its inconsistent inputs."""

import pytest

from conftest import rel_err

# docs/method.md section 12, consistent values: (omega1, omega4) -> eps1..eps4, F_B, X_E, Y_E.
CONSISTENT = {
    (40.0, 60.0): (-353.312302839117, 285.714285714286, 6935.01577287066, 14.2857142857143,
                   760.883280757098, 972.870662460568, -742.857142857143),
    (40.0, 40.0): (403.785488958991, 285.714285714286, 3502.83911671924, 14.2857142857143,
                   558.990536277603, 316.719242902208, -742.857142857143),
}
PAPER_MIX = (1236.59305993691, 285.714285714286, 6127.44479495268, 14.2857142857143,
             336.908517350158, 1194.95268138801, -742.857142857143)
BODIES = ("crank", "rod", "beam", "rocker")


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("rates", list(CONSISTENT))
def test_reduced_route_reproduces_consistent_values(paper, rates):
    res = paper.derive().evaluate(paper.instant(rates={"crank": rates[0], "rocker": rates[1]}))
    expected = CONSISTENT[rates]
    for body, value in zip(BODIES, expected[:4]):
        assert _rel(res.eps[body], value) < 1e-12, body
    assert _rel(res.accelerations["crank"], expected[0]) < 1e-12
    assert _rel(res.accelerations["rocker"], expected[3]) < 1e-12


@pytest.mark.parametrize("rates", list(CONSISTENT))
def test_classical_route_reproduces_consistent_values_and_reactions(paper, rates):
    res = paper.classical(paper.instant(rates={"crank": rates[0], "rocker": rates[1]}))
    expected = CONSISTENT[rates]
    for body, value in zip(BODIES, expected[:4]):
        assert _rel(res.eps[body], value) < 1e-12, body
    F_B = res.reactions["B"][0]  # force of the rod on the crank at B, along +x
    X_E, Y_E = res.reactions["E"]  # force of the rocker on the beam at E
    assert _rel(F_B, expected[4]) < 1e-12
    assert _rel(X_E, expected[5]) < 1e-12
    assert _rel(Y_E, expected[6]) < 1e-12
    assert abs(res.reactions["B"][1]) < 1e-9 * abs(F_B)  # the massless rod is a two-force member


def test_intermediate_quantities_of_both_partial_mechanisms(paper):
    res = paper.derive().evaluate()
    assert _rel(res.mu[("beam", "crank")], 0.75) < 1e-14  # mu_3,I (eq. 68)
    assert _rel(res.Jstar["crank"], 0.198125) < 1e-14  # J*_I = 0.08 + 0.75^2 * 0.21 (eq. 73)
    assert abs(res.mu[("beam", "rocker")]) < 1e-15  # mu_3,II = 0: member 3 translates (eq. 77)
    assert _rel(res.Jstar["rocker"], 0.84) < 1e-14  # J*_II = 0.2 + 4 * 0.4^2 (eq. 80)
    assert abs(res.Jmix[("crank", "rocker")]) < 1e-15  # M_14 = 0: eq. (53) exact at this pose
    assert _rel(res.eps53["crank"], res.accelerations["crank"]) < 1e-12
    assert _rel(res.eps53["rocker"], res.accelerations["rocker"]) < 1e-12
    # The velocity analysis of eq. (55)-(56): omega3 = 3/4 omega1, omega2 = -omega4.
    assert _rel(res.omega["beam"], 30.0) < 1e-14
    assert _rel(res.omega["rod"], -60.0) < 1e-14


def test_paper_printed_numbers_from_its_inconsistent_inputs(paper):
    """The paper prints omega4 = 40 but uses omega2 = -omega4 = -60 (eq. 56) and
    omega4^2 = 3600 in eq. (64), (69), while eq. (58) takes omega4^2 = 1600. Feeding
    the state omega1 = 40, omega4 = 60 with the primary acceleration of member 3 taken
    from eq. (58) as printed, 4 eps3^omega = 4*1600 + 4*(-60)^2 (eq. 67: 5200), the
    reduced route reproduces the paper's eps1..eps4; the reactions then follow from its
    force equations (62), (64), (66)."""
    eps3_omega = (4 * 40.0**2 + 4 * (-60.0) ** 2) / 4  # eq. (58) with eps1 = 0, as printed
    assert eps3_omega == 5200.0  # eq. (67)
    res = paper.derive().evaluate(paper.instant(rates={"crank": 40.0, "rocker": 60.0}),
                                  overrides={"acc0_beam": eps3_omega})
    eps = [res.eps[b] for b in BODIES]
    for value, printed in zip(eps, PAPER_MIX[:4]):
        assert _rel(value, printed) < 1e-12
    L, J1A, omega4 = 0.1, 0.08, 60.0
    F_B = (200.0 - J1A * eps[0]) / (3 * L)  # eq. (62)
    X_E = F_B + 4.0 * (4 * L * omega4**2 - eps[2] * 2 * L)  # eq. (64)
    Y_E = (0.2 * eps[3] - 300.0) / (4 * L)  # eq. (66)
    assert rel_err([F_B, X_E, Y_E], PAPER_MIX[4:]) < 1e-12
    # Eq. (75)'s 1236.7491 comes only from rounding J*_I to 0.1981:
    assert abs((200 - 0.75 * 0.05 * 5200 + 1600 * 0.2 * 0.75) / 0.1981 - 1236.7491) < 1e-4
