"""Joint friction (``[[loads]] friction = "JOINT"``): the pendulum with pin friction
against its hand-derived equation of motion, integrated by SciPy; revolute and prismatic
friction against the same loads written out as state-dependent moments and forces; the
energy balance with the dissipated work; and the spec's mistakes."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import reducedmech
from reducedmech.errors import SpecError
from reducedmech.mechanism import Mechanism
from reducedmech.model import GROUND, Force, JointFriction, Moment, PointRef
from reducedmech.simulate import simulate
from reducedmech.spec import load_spec

from conftest import SPECS

EXAMPLES = Path(reducedmech.__file__).parent / "examples"


def _spec(tmp_path, base, extra, name="friction"):
    path = tmp_path / f"{name}.toml"
    path.write_text(base.read_text(encoding="utf-8") + "\n" + extra, encoding="utf-8")
    return path


def test_the_pendulum_with_pin_friction_follows_its_hand_derived_equation(tmp_path):
    """m l^2 theta'' = -m g l cos(theta) - c theta' - C tanh(theta' / v_s)."""
    m, length, g, c, C, vs = 2.0, 0.5, 9.81, 0.05, 0.3, 0.05
    path = _spec(tmp_path, SPECS / "pendulum.toml",
                 f'[[loads]]\nfriction = "O"\nviscous = {c}\ncoulomb = {C}\nspeed = {vs}\n')

    def rhs(t, y):
        return [y[1], (-m * g * length * math.cos(y[0]) - c * y[1] - C * math.tanh(y[1] / vs)) / (m * length ** 2)]

    ref = solve_ivp(rhs, (0.0, 2.0), [math.radians(-30.0), 0.0], method="DOP853", rtol=1e-13, atol=1e-14,
                    dense_output=True)
    mech = reducedmech.load(path)
    for kw in ({"method": "dop853", "rtol": 1e-12}, {"method": "rk4", "dt": 1e-4}):
        traj = simulate(mech, 2.0, progress=False, **kw)
        want = ref.sol(traj.t)
        assert np.max(np.abs(traj.coords[:, 0] - want[0])) < 1e-9
        assert np.max(np.abs(traj.rates[:, 0] - want[1])) < 1e-8
        assert np.max(np.abs(traj.energy_error)) < 1e-10  # the dissipated work is in the balance
        assert traj.work[-1] < -1.0  # and it is a loss


FRICTION = {
    "fourbar": '[[loads]]\nfriction = "B"\nviscous = 0.02\ncoulomb = 0.1\nspeed = 0.01\n\n'
               '[[loads]]\nfriction = "D"\nviscous = 0.02\ncoulomb = 0.1\nspeed = 0.01\n',
    "slider_crank": '[[loads]]\nfriction = "guide"\nviscous = 3\ncoulomb = 20\nspeed = 0.02\n',
}


def _written_out(base):
    """The same friction as the spec's own moment and force loads."""
    def resist(v, c, C, vs):
        return -(c * v + C * sp.tanh(v / vs))

    sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731  (the spec's state symbols)
    if base == "fourbar":  # B = [crank.B, coupler.B]; D = [rocker.D, ground.D]
        rel = sym("dphi_crank") - sym("dphi_coupler")
        return [Moment(resist(rel, 0.02, 0.1, 0.01), "crank", "coupler"),
                Moment(resist(sym("dphi_rocker"), 0.02, 0.1, 0.01), "rocker", GROUND)]
    return [Force(resist(sym("ds_guide"), 3.0, 20.0, 0.02), sp.Integer(0), PointRef("piston", "C"), "world")]


@pytest.mark.parametrize("base", sorted(FRICTION))
def test_friction_is_the_loads_it_stands_for(tmp_path, base):
    """Revolute friction between two moving bodies and against the ground (joint D names
    the rocker first), prismatic friction on a ground guide: the same run as the moments
    and forces written out; the energy balance holds with the dissipated work; friction
    changes the motion."""
    path = _spec(tmp_path, EXAMPLES / f"{base}.toml", FRICTION[base])
    model = load_spec(path)
    kept = tuple(ld for ld in model.loads if not isinstance(ld, JointFriction))
    assert len(kept) < len(model.loads)
    written = Mechanism(replace(model, loads=kept + tuple(_written_out(base))))
    runs = [simulate(m, 0.05, method="dop853", rtol=1e-11, progress=False)
            for m in (Mechanism(model), written, Mechanism(replace(model, loads=kept)))]
    with_friction, by_hand, free = runs
    assert np.max(np.abs(with_friction.energy_error)) < 1e-8
    n = min(len(with_friction.t), len(by_hand.t))
    assert np.array_equal(with_friction.t[:n], by_hand.t[:n])
    assert np.max(np.abs(with_friction.coords[:n] - by_hand.coords[:n])) < 1e-12
    assert np.max(np.abs(with_friction.coords[-1] - free.coords[-1])) > 1e-4  # it does act


@pytest.mark.parametrize("extra,where,message", [
    ('[[loads]]\nfriction = "X"\nviscous = 1\n', "loads[1].friction", "'X' is not a joint"),
    ('[[loads]]\nfriction = "O"\n', "loads[1]", "needs viscous, coulomb or both"),
    ('[[loads]]\nfriction = "O"\ncoulomb = -1\n', "loads[1].coulomb", "negative"),
    ('[[loads]]\nfriction = "O"\ncoulomb = 1\nspeed = 0\n', "loads[1].speed", ""),
    ('[[loads]]\nfriction = "O"\nviscous = 1\nstiction = 2\n', "loads[1].stiction", "unknown"),
])
def test_friction_mistakes_name_the_field(tmp_path, extra, where, message):
    path = _spec(tmp_path, SPECS / "pendulum.toml", extra)
    with pytest.raises(SpecError) as exc:
        reducedmech.load(path)
    assert exc.value.where == where and message in exc.value.format()
