"""Transmission angles and mechanical advantages over a cycle
(reducedmech.design.transmission), against closed forms: the law of cosines of the
four-bar, the rod angle of the in-line slider-crank, and the four-bar's output angle from
two circles (conftest.dyad_angles) differentiated by central differences."""

import math

import numpy as np
import pytest

from reducedmech import design
from reducedmech.design.transmission import transmission_joints

from conftest import dyad_angles, mechanism


@pytest.mark.parametrize("name,joints", [("fourbar", ["C"]), ("paper_fivebar", ["D"]), ("slider_crank", ["C"]),
                                         ("pendulum", [])])
def test_the_joints_with_a_transmission_angle(name, joints):
    assert [tj.joint for tj in transmission_joints(mechanism(name).model)] == joints


def _fourbar():
    mech = mechanism("fourbar")
    return mech, design.cycle(mech, points=360), mech.model.defaults


def test_the_fourbars_transmission_angle_is_the_law_of_cosines():
    _, res, p = _fourbar()
    a, b, c, d = p["a"], p["b"], p["c"], p["d"]
    theta = res.values
    bd2 = (d - a * np.cos(theta)) ** 2 + (a * np.sin(theta)) ** 2
    want = np.arccos((b * b + c * c - bd2) / (2 * b * c))
    mu = res.transmission["C"]
    assert np.max(np.abs(mu - want)) < 1e-12
    sm = res.summary()["transmission"]["C"]
    quality = np.minimum(want, np.pi - want)
    assert sm["min"] == pytest.approx(quality.min(), abs=1e-12)
    assert sm["at"] == theta[np.argmin(quality)]
    assert "transmission angle at joint C" in res.report()
    assert np.array_equal(res.columns()["transmission_C"], mu)


def test_the_fourbars_mechanical_advantage_is_the_inverse_velocity_ratio():
    mech, res, p = _fourbar()
    a, b, c, d = p["a"], p["b"], p["c"], p["d"]

    def rocker(theta):  # the open branch: C above the line B-D (the spec's pose)
        B = (a * math.cos(theta), a * math.sin(theta))
        return dyad_angles((d, 0.0), B, c, b, -1)[0]

    names = mech.chain.dependent_names
    k = names.index("rocker")
    h = 1e-6
    for i in range(0, 360, 17):
        theta = float(res.values[i])
        assert abs(math.remainder(rocker(theta) - res.sweep.coords[i, 1 + k], 2 * math.pi)) < 1e-9  # same branch
        rate = (rocker(theta + h) - rocker(theta - h)) / (2 * h)
        assert res.advantage[i, k] == pytest.approx(1 / abs(rate), rel=1e-7)
    sm = res.summary()["advantage"]["rocker"]
    assert sm["min"] == res.advantage[:, k].min() and sm["max"] == res.advantage[:, k].max()


def test_the_slider_cranks_transmission_angle_is_ninety_less_the_rod_angle():
    mech = mechanism("slider_crank")
    res = design.cycle(mech, points=120)
    p = mech.model.defaults
    beta = np.arcsin(p["r"] * np.sin(res.values) / p["l"])  # the rod's angle to the slide (in-line)
    mu = res.transmission["C"]
    assert np.max(np.abs(np.minimum(mu, np.pi - mu) - (np.pi / 2 - np.abs(beta)))) < 1e-12
