"""Loads as primitives (reducedmech.loads): the built-in kinds' lowerings against closed
forms, and two load kinds that exist only in this file — a torsional spring between two
bodies and a linear motor curve — each one class with a ``to_loads``, injected into a
parsed model and handled by every route: the derivation (accelerations, the energy
bookkeeping), the classical Newton-Euler method, the Kane peer and the member shares of
design analysis. Expected values come from the independent mpmath reference
(reducedmech/reference/absolute.py, with the new loads' moments at the state written into
its spec as plain moments), from closed forms in the state's coordinates and rates, and
from central differences of the potential along the mechanism's motion."""

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import reducedmech
from reducedmech import design
from reducedmech.loads import BodyMoment, BodyPoint, Lowering, PointForce, point_of
from reducedmech.model import GROUND, Damper, Force, Gravity, Moment, PointRef, Spring
from reducedmech.numeric import compile_program
from reducedmech.reference import absolute

from conftest import random_states, rel_err, spec_path

K_TWIST, THETA0 = 2.5, 0.3  # N m/rad, rad
M0, SLOPE = 4.0, 0.05  # N m, N m s


@dataclass(frozen=True)
class TorsionSpring:
    """A torsional spring between bodies ``a`` and ``b``: ``M = -k (phi_a - phi_b - theta0)``
    on ``a``, its reaction on ``b``; potential ``k (phi_a - phi_b - theta0)^2 / 2``."""

    a: str
    b: str
    k: float
    theta0: float

    def to_loads(self, model, kin):
        twist = kin.angle(self.a) - kin.angle(self.b) - self.theta0
        return Lowering((BodyMoment(-self.k * twist, self.a, self.b, conservative=True),), self.k * twist**2 / 2)


@dataclass(frozen=True)
class MotorCurve:
    """A motor with a linear speed-torque curve on ``on``, reacting on the ground:
    ``M = M0 - slope * omega_on`` (not conservative)."""

    on: str
    M0: float
    slope: float

    def to_loads(self, model, kin):
        return Lowering((BodyMoment(self.M0 - self.slope * kin.rate(self.on), self.on, GROUND),))


def _with_loads(mech, *loads):
    model = mech.model
    return reducedmech.Mechanism(dataclasses.replace(model, loads=model.loads + tuple(loads)))


def _fourbar():
    return reducedmech.load(spec_path("fourbar"))


def _solve_reference(path, mech, st):
    """The mpmath reference of the spec at ``path`` at the state ``st`` of ``mech``."""
    model = mech.model
    drivers = {d.name: float(st.coords[i]) for i, d in enumerate(model.drivers)}
    rates = {d.name: float(st.rates[i]) for i, d in enumerate(model.drivers)}
    params = {p.name: float(st.params[i]) for i, p in enumerate(model.parameters)}
    return absolute.solve(path, mech.body_poses(st), drivers, rates, params=params, dps=30)


# ------------------------------------------------------------------ the built-in lowerings


class FixedKinematics:
    """Kinematics of one made-up instant: numbers for the moving points' positions and
    velocities, the bodies' angles and rates; the ground's points at their coordinates."""

    def __init__(self, model, pos, vel=None, angle=None, rate=None):
        self.model, self.pos, self.vel = model, pos, vel or {}
        self._angle, self._rate = angle or {}, rate or {}

    def position(self, pt):
        return pt.local if pt.body == GROUND else self.pos[pt.key]

    def velocity(self, pt):
        return (0, 0) if pt.body == GROUND else self.vel[pt.key]

    def angle(self, body):
        return self._angle.get(body, 0)

    def rate(self, body):
        return self._rate.get(body, 0)

    def state(self, expr):
        subs = {sp.Symbol(f"phi_{b}", real=True): v for b, v in self._angle.items()}
        return sp.sympify(expr).xreplace(subs)

    def named(self, kind, label, expr, key=None):
        return expr


def _num(e, model):
    return float(sp.sympify(e).xreplace(model.parameter_values()))


def test_spring_and_damper_lower_to_equal_and_opposite_pulls():
    model = _fourbar().model
    a, b = point_of(model, PointRef("coupler", "P")), point_of(model, PointRef("ground", "D"))
    ra, va = (0.3, 0.4), (1.0, -2.0)
    kin = FixedKinematics(model, {a.key: ra}, {a.key: va})
    d = (ra[0] - 0.18, ra[1] - 0.0)  # ground D = (d, 0), d = 0.18
    length = math.hypot(*d)
    e = (d[0] / length, d[1] / length)
    low = Spring(PointRef("coupler", "P"), PointRef("ground", "D"), sp.Float(100.0), sp.Float(0.1)).to_loads(model, kin)
    tension = 100.0 * (length - 0.1)
    fa, fb = low.primitives
    assert isinstance(fa, PointForce) and isinstance(fb, PointForce)
    assert (fa.point, fb.point) == (a, b) and fa.conservative and fb.conservative and fa.frame == "world"
    assert [_num(fa.fx, model), _num(fa.fy, model)] == pytest.approx([-tension * e[0], -tension * e[1]], rel=1e-14)
    assert [_num(fb.fx, model), _num(fb.fy, model)] == pytest.approx([tension * e[0], tension * e[1]], rel=1e-14)
    assert _num(low.potential, model) == pytest.approx(50.0 * (length - 0.1) ** 2, rel=1e-14)

    low = Damper(PointRef("coupler", "P"), PointRef("ground", "D"), sp.Float(3.0)).to_loads(model, kin)
    force = 3.0 * (e[0] * va[0] + e[1] * va[1])
    fa, fb = low.primitives
    assert not fa.conservative and not fb.conservative and low.potential == 0
    assert [_num(fa.fx, model), _num(fa.fy, model)] == pytest.approx([-force * e[0], -force * e[1]], rel=1e-14)
    assert [_num(fb.fx, model), _num(fb.fy, model)] == pytest.approx([force * e[0], force * e[1]], rel=1e-14)


def test_gravity_moment_and_force_lowerings():
    model = _fourbar().model
    masses = {"crank": 0.35, "coupler": 0.9, "rocker": 0.6}
    centres = {"crank": (0.01, 0.02), "coupler": (0.1, 0.15), "rocker": (0.2, 0.05)}
    keys = {b: BodyPoint(b, model.bodies[b].com).key for b in masses}
    kin = FixedKinematics(model, {keys[b]: centres[b] for b in masses}, angle={"crank": 0.7})
    low = Gravity(sp.Float(1.5), sp.Float(-9.81)).to_loads(model, kin)
    assert [p.point.body for p in low.primitives] == list(masses)
    for p in low.primitives:
        m = masses[p.point.body]
        assert p.weight and p.conservative and p.point.key == keys[p.point.body]
        assert [_num(p.fx, model), _num(p.fy, model)] == pytest.approx([1.5 * m, -9.81 * m], rel=1e-14)
    V = -sum(masses[b] * (1.5 * centres[b][0] - 9.81 * centres[b][1]) for b in masses)
    assert _num(low.potential, model) == pytest.approx(V, rel=1e-14)

    phi = sp.Symbol("phi_crank", real=True)
    (mom,) = Moment(3 * phi, "coupler", "rocker").to_loads(model, kin).primitives
    assert (mom.on, mom.reacts, mom.conservative) == ("coupler", "rocker", False)
    assert float(mom.value) == pytest.approx(2.1, rel=1e-15)
    (f,) = Force(sp.Float(2.0) * phi, sp.Float(-1.0), PointRef("coupler", "P"), "body").to_loads(model, kin).primitives
    assert f.frame == "body" and f.point == point_of(model, PointRef("coupler", "P")) and not f.weight
    assert (float(f.fx), float(f.fy)) == pytest.approx((1.4, -1.0), rel=1e-15)


def test_only_the_load_classes_know_the_load_kinds():
    """Every consumer reads primitives: no dispatch on a load kind outside model.py and
    loads.py, and the damper is named only by its class and the spec reader that builds it."""
    pkg = Path(reducedmech.__file__).parent
    kinds = r"\b(Moment|Force|Gravity|Spring|Damper)\b"
    dispatch = re.compile(r"isinstance\([^)]*" + kinds)
    offenders = [str(p.relative_to(pkg)) for p in pkg.rglob("*.py")
                 if str(p.relative_to(pkg)) not in ("model.py", "loads.py") and dispatch.search(p.read_text())]
    assert offenders == []
    users = sorted(str(p.relative_to(pkg)) for p in pkg.rglob("*.py") if re.search(r"\bDamper\b", p.read_text()))
    assert users == ["model.py", "spec/loads.py"]


# ------------------------------------------------------------------ new load kinds in every route


def test_new_load_kinds_against_the_reference(tmp_path, rng):
    """A torsional spring between the coupler and the rocker and a motor curve on the
    crank: the reduced route, the classical route (accelerations and reactions) and the
    Kane peer against the reference with the same moments as constants."""
    base = _fourbar()
    mech = _with_loads(base, TorsionSpring("coupler", "rocker", K_TWIST, THETA0), MotorCurve("crank", M0, SLOPE))
    text = Path(base.model.source).read_text(encoding="utf-8")
    for k, st in enumerate(random_states(mech, 3, rng)):
        r0 = _solve_reference(base.model.source, mech, st)
        th = {b: float(v) for b, v in r0["theta"].items()}
        twist = -K_TWIST * (th["coupler"] - th["rocker"] - THETA0)
        motor = M0 - SLOPE * float(r0["omega"]["crank"])
        path = tmp_path / f"fourbar_{k}.toml"
        path.write_text(text + f'\n[[loads]]\nmoment = {twist!r}\non = "coupler"\nreacts = "rocker"\n'
                               f'\n[[loads]]\nmoment = {motor!r}\non = "crank"\n', encoding="utf-8")
        ref = _solve_reference(path, mech, st)
        acc = float(ref["driver_acc"]["crank"])
        red = mech.derive().evaluate(st)
        cla = mech.classical(st)
        assert rel_err(red.accelerations["crank"], acc) < 1e-9
        assert rel_err(cla.accelerations["crank"], acc) < 1e-9
        reac = [c for j in mech.model.joints for c in cla.reactions[j.name]]
        reac_ref = [float(c) for j in mech.model.joints for c in ref["reactions"][j.name]]
        assert rel_err(reac, reac_ref) < 1e-9
        # The new loads matter at this state: without them the answer is another one.
        assert rel_err(base.derive().evaluate(st).accelerations["crank"], acc) > 1e-3
        if k == 0:
            pytest.importorskip("sympy.physics.mechanics")
            from reducedmech.bench.peers import sympy_generic

            assert rel_err(sympy_generic.accelerations(mech, st)["crank"], acc) < 1e-9


def test_new_load_kinds_keep_the_energy_bookkeeping(rng):
    """The torsional spring's work is in V (V gains k twist^2 / 2, its generalized force is
    -dV/dphi by central differences along the motion), the motor's in the power of the
    non-conservative loads (M omega); T does not change."""
    base = _fourbar()
    mech = _with_loads(base, TorsionSpring("coupler", "rocker", K_TWIST, THETA0), MotorCurve("crank", M0, SLOPE))

    def energy(m):
        d = m.derive().derived
        groups = [d.coords, d.rates, d.params, (d.time,)]
        return compile_program(d.program, groups, [d.kinetic, d.potential, d.power_nc])

    f1, f0 = energy(mech), energy(base)
    names = mech.chain.coord_names
    h = 1e-6
    for st in random_states(mech, 3, rng):
        args = (st.coords, st.rates, st.params, (st.t,))
        (T1, V1, P1), (T0, V0, P0) = f1(*args), f0(*args)
        x = dict(zip(names, st.coords))
        twist = x["coupler"] - x["rocker"] - THETA0
        omega = st.rates[0]
        assert T1 == pytest.approx(T0, rel=1e-15)
        assert V1 - V0 == pytest.approx(K_TWIST * twist**2 / 2, rel=1e-11, abs=1e-13)
        assert P1 - P0 == pytest.approx((M0 - SLOPE * omega) * omega, rel=1e-11)
        # Generalized force of the torsional spring: Mext with both new loads, less the
        # base loads' and the motor's (the crank is the driver: its moment enters as is).
        q_twist = mech.derive().evaluate(st).Mext["crank"] - base.derive().evaluate(st).Mext["crank"] \
            - (M0 - SLOPE * omega)
        guess = dict(zip(mech.chain.dependent_names, st.coords[1:]))
        Vs = []
        for dq in (-h, h):
            s = mech.assemble(mech.instant(drivers={"crank": st.coords[0] + dq}, guess=guess))
            xs = dict(zip(names, s.coords))
            Vs.append(K_TWIST * (xs["coupler"] - xs["rocker"] - THETA0) ** 2 / 2)
        assert q_twist == pytest.approx(-(Vs[1] - Vs[0]) / (2 * h), rel=1e-6, abs=1e-9)


def test_new_load_kinds_in_the_member_shares():
    """A torsional spring from the crank to the ground and the motor curve on the crank:
    over the cycle the crank's share of M*_ext grows by -k (phi - theta0) + M0 - slope
    omega (the crank is the driver, mu = 1), the other members' and the weights do not
    change, and the members still sum to the generated module's totals."""
    base = _fourbar()
    mech = _with_loads(base, TorsionSpring("crank", GROUND, K_TWIST, THETA0), MotorCurve("crank", M0, SLOPE))
    res1, res0 = design.members(mech, "crank", 24), design.members(base, "crank", 24)
    assert res1.check < 1e-12
    phi, omega = res1.values, res1.omega
    expected = -K_TWIST * (phi - THETA0) + M0 - SLOPE * omega
    assert np.max(np.abs(expected)) > 1.0
    assert res1.Mext["crank"][:, 0] - res0.Mext["crank"][:, 0] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    for b in ("coupler", "rocker"):
        assert res1.Mext[b][:, 0] == pytest.approx(res0.Mext[b][:, 0], rel=1e-12, abs=1e-12)
    for b in mech.model.bodies:
        assert res1.gravity[b][:, 0] == pytest.approx(res0.gravity[b][:, 0], rel=1e-12, abs=1e-12)
        assert np.any(res1.gravity[b][:, 0] != 0)
