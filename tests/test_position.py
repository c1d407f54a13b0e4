"""The position solver (reducedmech.position) against closed-form position solutions.

The loop closures here are written out by hand (a four-bar, a slider-crank), so the
solver is tested through its protocol alone; the expected poses are the closed forms of
the two assembly branches (circle intersections, law of cosines), the dead centres those
of the collinear poses. The last tests run the same solver on the bundled examples'
chains (PositionSolver.for_chain) against the same closed forms.
"""

import math

import numpy as np
import pytest

import reducedmech
from reducedmech import tolerances
from reducedmech.position import PositionSolver

# The bundled four-bar's and slider-crank's geometry [m].
A, B, C, D = 0.06, 0.20, 0.15, 0.18  # crank, coupler, rocker, ground
R, L = 0.05, 0.18  # crank, rod


def _u(t):
    return np.array([math.cos(t), math.sin(t)])


def _wrap(v):
    return np.array([math.remainder(a, 2 * math.pi) for a in np.atleast_1d(v)])


# -- closed forms -----------------------------------------------------------------------

def fourbar_closed(crank, branch):
    """Coupler and rocker angles of the four-bar A-B-C-D (A at the origin, D = (d, 0)) for
    a crank angle: C is where the circles about B (radius b) and D (radius c) meet;
    ``branch`` +1 is the open one (C above the line BD), -1 the crossed one."""
    Bp = A * _u(crank)
    f = Bp - np.array([D, 0.0])
    e = math.hypot(*f)
    gamma = math.acos((e * e + C * C - B * B) / (2 * e * C))
    rocker = math.atan2(f[1], f[0]) - branch * gamma
    Cp = np.array([D, 0.0]) + C * _u(rocker)
    coupler = math.atan2(*(Cp - Bp)[::-1])
    return coupler, rocker


def fourbar_rocker_limits():
    """The rocker angles where crank and coupler are collinear: |AC| = b + a (stretched)
    and b - a (folded), by the law of cosines in the triangle A-D-C."""
    return tuple(math.acos(((B + s * A) ** 2 - D * D - C * C) / (2 * D * C)) for s in (1, -1))


def slider_closed(crank, branch):
    """Slider displacement and rod angle of the in-line slider-crank: ``branch`` +1 with
    the piston beyond the crank's foot (cos rod > 0), -1 the other one."""
    sin_rod = -R * math.sin(crank) / L
    rod = math.asin(sin_rod) if branch > 0 else math.pi - math.asin(sin_rod)
    return R * math.cos(crank) + L * math.cos(rod), rod


def slider_driven_closed(s, branch):
    """Crank and rod angles of the slider-crank for a piston at ``s``: the circles about A
    (radius r) and C = (s, 0) (radius l) meet at B; ``branch`` +1 with B above the guide."""
    crank = branch * math.acos((R * R + s * s - L * L) / (2 * R * s))
    Bp = R * _u(crank)
    rod = math.atan2(-Bp[1], s - Bp[0])
    return crank, rod


# -- hand-written loop closures (the solver's protocol) -------------------------------------

class FourBar:
    """Loop closure A + a u(crank) + b u(coupler) = D + c u(rocker); ``x`` in the order
    ``order`` of (crank, coupler, rocker), drivers first."""

    def __init__(self, order=("crank", "coupler", "rocker")):
        self.order = order

    def _named(self, x):
        return dict(zip(self.order, x))

    def residual(self, x, p):
        a, b, c, d = p
        v = self._named(x)
        return np.array([a * math.cos(v["crank"]) + b * math.cos(v["coupler"]) - d - c * math.cos(v["rocker"]),
                         a * math.sin(v["crank"]) + b * math.sin(v["coupler"]) - c * math.sin(v["rocker"])])

    def jacobian(self, x, p):
        a, b, c, d = p
        v = self._named(x)
        cols = {"crank": (-a * math.sin(v["crank"]), a * math.cos(v["crank"])),
                "coupler": (-b * math.sin(v["coupler"]), b * math.cos(v["coupler"])),
                "rocker": (c * math.sin(v["rocker"]), -c * math.cos(v["rocker"]))}
        return np.array([cols[k] for k in self.order]).T


class SliderCrank:
    """Loop closure r u(crank) + l u(rod) = (s, 0); ``x`` in the order ``order`` of
    (crank, s, rod), drivers first."""

    def __init__(self, order=("crank", "s", "rod")):
        self.order = order

    def residual(self, x, p):
        r, l = p
        v = dict(zip(self.order, x))
        return np.array([r * math.cos(v["crank"]) + l * math.cos(v["rod"]) - v["s"],
                         r * math.sin(v["crank"]) + l * math.sin(v["rod"])])

    def jacobian(self, x, p):
        r, l = p
        v = dict(zip(self.order, x))
        cols = {"crank": (-r * math.sin(v["crank"]), r * math.cos(v["crank"])), "s": (-1.0, 0.0),
                "rod": (-l * math.sin(v["rod"]), l * math.cos(v["rod"]))}
        return np.array([cols[k] for k in self.order]).T


def fourbar_solver(driver="crank"):
    order = ("crank", "coupler", "rocker") if driver == "crank" else ("rocker", "crank", "coupler")
    return PositionSolver(FourBar(order), (A, B, C, D), 1, [True, True, True], B)


def slider_solver(driver="crank"):
    order = ("crank", "s", "rod") if driver == "crank" else ("s", "crank", "rod")
    return PositionSolver(SliderCrank(order), (R, L), 1, [k != "s" for k in order], L)


# -- one pose ---------------------------------------------------------------------------------

@pytest.mark.parametrize("branch", [1, -1])
@pytest.mark.parametrize("crank", np.linspace(-3.0, 3.1, 9))
def test_newton_solves_the_fourbar_on_the_branch_of_its_guess(crank, branch):
    tr = fourbar_solver()
    coupler, rocker = fourbar_closed(crank, branch)
    res = tr.newton([crank], [coupler + 0.15, rocker - 0.2])
    assert res.converged
    assert np.max(np.abs(_wrap(res.x[1:] - [coupler, rocker]))) < 1e-13
    assert np.max(np.abs(res.residual)) <= tolerances.RESIDUAL_TOL * tr.scale


@pytest.mark.parametrize("branch", [1, -1])
@pytest.mark.parametrize("crank", [0.0, 0.7, 2.0, -2.5])
def test_newton_solves_the_slider_crank(crank, branch):
    tr = slider_solver()
    s, rod = slider_closed(crank, branch)
    res = tr.newton([crank], [s + 0.01, rod + 0.1])
    assert res.converged
    # Newton stops once the residual is below NEWTON_STOP_TOL (1e-13) of the length scale.
    assert abs(res.x[1] - s) < 1e-13 and abs(_wrap(res.x[2] - rod)[0]) < 1e-12


def test_newton_reports_a_loop_that_cannot_close():
    """The rocker just outside its range (past the stretched dead centre): no pose."""
    tr = fourbar_solver("rocker")
    lo, _ = fourbar_rocker_limits()
    x0 = tr.newton([lo + 0.2], [1.0, 0.8])
    assert x0.converged
    res = tr.newton([lo - 1e-3], x0.x[1:])
    assert not res.converged
    assert np.max(np.abs(res.residual)) > tolerances.RESIDUAL_TOL * tr.scale


def test_the_acceptance_test_is_the_residual_against_the_length_scale():
    tr = fourbar_solver()
    limit = tolerances.RESIDUAL_TOL * tr.scale
    assert tr.closes([0.0, 0.99 * limit]) and tr.closes([-limit, 0.0])
    assert not tr.closes([0.0, 1.01 * limit])
    assert not tr.closes([np.nan, 0.0]) and not tr.closes([np.inf, 0.0])


def test_newton_steps_are_limited_in_angle():
    """From a guess 2.5 rad off, a full Newton step would turn the angles by more than
    MAX_ANGLE_STEP: it is shortened to that, all components alike."""
    tr = fourbar_solver()
    coupler, rocker = fourbar_closed(0.5, 1)
    x = np.array([0.5, coupler + 2.5, rocker - 2.5])
    r = tr.residual(x)
    full = np.linalg.solve(tr.jacobian(x)[:, 1:], -r)
    step = tr.step(x, r)
    assert np.max(np.abs(full)) > tolerances.MAX_ANGLE_STEP
    assert np.max(np.abs(step)) == pytest.approx(tolerances.MAX_ANGLE_STEP, rel=1e-15)
    assert step == pytest.approx(full * tolerances.MAX_ANGLE_STEP / np.max(np.abs(full)), rel=1e-14)


# -- along a path -----------------------------------------------------------------------------

@pytest.mark.parametrize("branch", [1, -1])
def test_continuation_over_a_turn_stays_on_its_branch(branch):
    tr = fourbar_solver()
    q0 = 0.3
    x = tr.newton([q0], np.array(fourbar_closed(q0, branch)) + 0.05).x
    sign = np.sign(tr.indicator(x))
    for k in range(1, 73):
        q = q0 + 2 * math.pi * k / 72
        x, ok = tr.advance(x, [q])
        assert ok and x[0] == q
        assert np.max(np.abs(_wrap(x[1:] - fourbar_closed(q, branch)))) < 1e-12
        assert np.sign(tr.indicator(x)) == sign


def test_continuation_of_the_slider_crank_and_its_extrapolation():
    """Long steps (a quarter turn) are halved as needed and still land on the branch."""
    tr = slider_solver()
    x = tr.newton([0.0], [R + L, 0.0]).x
    for q in (math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi):
        x, ok = tr.advance(x, [q])
        s, rod = slider_closed(q, 1)
        assert ok and abs(x[1] - s) < 1e-14 and abs(_wrap(x[2] - rod)[0]) < 1e-12


@pytest.mark.parametrize("side", ["stretched", "folded"])
def test_continuation_stops_at_a_dead_centre_and_the_fold_search_locates_it(side):
    """The rocker-driven four-bar: the tracking stops just inside the rocker's range, and
    the fold search lands on the closed-form limit, crank and coupler collinear."""
    tr = fourbar_solver("rocker")
    lo, hi = fourbar_rocker_limits()
    mid = 0.5 * (lo + hi)
    x = tr.newton([mid], [1.2, 0.9]).x
    target, limit, offset = (lo - 0.1, lo, 0.0) if side == "stretched" else (hi + 0.1, hi, math.pi)
    last, ok = tr.advance(x, [target])
    assert not ok
    assert tr.closes(tr.residual(last))
    assert 0.0 <= (last[0] - limit) * np.sign(mid - limit) < 1e-4
    z, converged = tr.fold(last, 0)
    assert converged
    assert abs(z[0] - limit) < 1e-12
    assert abs(_wrap(z[1] - z[2] - offset)[0]) < 1e-7  # crank and coupler collinear
    assert abs(tr.indicator(z)) <= tolerances.FOLD_INDICATOR_TOL


def test_fold_search_with_a_displacement_driver():
    """The slider-driven slider-crank: its dead centres are at s = l + r and l - r."""
    tr = slider_solver("slider")
    s0 = 0.2
    x = tr.newton([s0], list(slider_driven_closed(s0, 1))).x
    assert np.max(np.abs(_wrap(x[1:] - slider_driven_closed(s0, 1)))) < 1e-13
    for target, limit in ((0.3, L + R), (0.05, L - R)):
        last, ok = tr.advance(x, [target])
        assert not ok
        z, converged = tr.fold(last, 0)
        assert converged and abs(z[0] - limit) < 1e-12 * L


# -- the solver on the chains of the bundled examples ----------------------------------------------

def test_chain_adapter_solves_the_bundled_fourbar():
    mech = reducedmech.load("fourbar")
    tr = PositionSolver.for_chain(mech.chain, mech.parameter_vector())
    names = list(mech.chain.coord_names)
    assert tr.s == 1 and tr.n == 3 and all(tr.angles)
    st = mech.assemble()
    guess = np.array(st.coords[1:])
    for crank in (0.2, 1.0, 2.5, -1.5):
        x = tr.newton([crank], guess)
        assert x.converged
        coupler, rocker = fourbar_closed(crank, 1)
        got = dict(zip(names, x.x))
        assert abs(_wrap(got["coupler"] - coupler)[0]) < 1e-13 and abs(_wrap(got["rocker"] - rocker)[0]) < 1e-13
        guess = x.x[1:]


def test_chain_adapter_solves_the_bundled_slider_crank():
    mech = reducedmech.load("slider_crank")
    tr = PositionSolver.for_chain(mech.chain, mech.parameter_vector())
    names = list(mech.chain.coord_names)
    assert [tr.angles[names.index(k)] for k in ("crank", "rod", "guide")] == [True, True, False]
    x = np.array(mech.assemble().coords)
    for crank in np.linspace(1.0, 1.0 + 2 * math.pi, 13)[1:]:
        x, ok = tr.advance(x, [crank])
        s, rod = slider_closed(crank, 1)
        got = dict(zip(names, x))
        assert ok and abs(got["guide"] - s) < 1e-14 and abs(_wrap(got["rod"] - rod)[0]) < 1e-12
