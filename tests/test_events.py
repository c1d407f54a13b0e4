"""Stop events of `simulate` (reducedmech.events): located against closed forms (the
pendulum's elliptic integrals), to the stated bracket on a closed-loop mechanism, the
first of several, the run kept up to the event, and every malformed condition refused
in one line before any work."""

import math
import subprocess
import sys

import mpmath
import numpy as np
import pytest

from reducedmech.errors import ReducedMechError
from reducedmech.events import EVENT_TIME_TOL
from reducedmech.simulate import simulate

from conftest import SPECS, mechanism

G, L, AMPLITUDE = 9.81, 0.5, math.radians(60.0)  # tests/data/specs/pendulum.toml


def pendulum_time(alpha):
    """Time after the release from rest at AMPLITUDE (from the bottom) at which the
    pendulum first reaches the angle ``alpha`` from the bottom (closed form)."""
    k = math.sin(AMPLITUDE / 2)
    psi = mpmath.asin(mpmath.sin(alpha / 2) / k)
    return float(mpmath.sqrt(L / G) * (mpmath.ellipk(k * k) - mpmath.ellipf(psi, k * k)))


ROUTES = [("rk4", "c", {"dt": 1e-4}, a) for a in (0.0, -0.3, 0.7)] + [("dop853", "c", {"rtol": 1e-13}, a)
                                                                        for a in (0.0, -0.3, 0.7)] \
    + [("rk4", "numpy", {"dt": 5e-4}, -0.3)]  # the NumPy module's RK4 is the slow one


@pytest.mark.parametrize("method,backend,kw,alpha", ROUTES, ids=[f"{m}-{b}-{a}" for m, b, _, a in ROUTES])
def test_the_pendulum_stops_at_the_closed_form_time(method, backend, kw, alpha):
    mech = mechanism("pendulum")
    cond = f"phi_arm <= -pi/2 + {alpha!r}"
    full = simulate(mech, 0.6, method=method, backend=backend, progress=False, **kw)
    traj = simulate(mech, 0.6, method=method, backend=backend, progress=False, stop_when=[cond], **kw)
    want = pendulum_time(alpha)
    assert traj.status == 0 and traj.stop_event == cond
    assert abs(traj.stop_time - want) < 1e-11, (traj.stop_time, want)
    assert traj.t[-1] == traj.stop_time and traj.t[-2] < traj.stop_time
    assert traj.coords[-1, 0] <= -math.pi / 2 + alpha
    n = len(traj.t) - 1  # the run keeps what it computed, unchanged, up to the event
    assert np.array_equal(traj.t[:n], full.t[:n]) and np.array_equal(traj.coords[:n], full.coords[:n])
    assert traj.n_steps == n
    assert np.max(np.abs(traj.energy_error)) < 1e-9  # the event row carries its work and energy


def test_a_crank_angle_on_the_fourbar_is_bracketed_to_the_tolerance():
    """The bundled four-bar under its motor: the located state satisfies the condition
    and misses its boundary by no more than the angle turned in EVENT_TIME_TOL; the RK4
    and DOP853 routes agree on the time to their own accuracy."""
    mech = mechanism("fourbar")
    cond = "phi_crank >= 2*pi + 0.5"
    times = []
    for method, kw in (("rk4", {"dt": 2e-5}), ("dop853", {"rtol": 1e-12})):
        traj = simulate(mech, 0.2, method=method, progress=False, stop_when=[cond], **kw)
        over = traj.coords[-1, 0] - (2 * math.pi + 0.5)
        omega = abs(traj.rates[-1, 0])
        assert 0.0 <= over <= omega * EVENT_TIME_TOL * 1.01 + 4e-16 * abs(traj.coords[-1, 0]), (over, omega)
        times.append(traj.stop_time)
    assert abs(times[0] - times[1]) < 1e-9


def test_the_first_of_several_conditions_stops_the_run():
    mech = mechanism("pendulum")
    late, early = "phi_arm <= -pi/2 - 0.5", "dphi_arm <= -2"
    traj = simulate(mech, 0.4, dt=1e-4, progress=False, stop_when=[late, early])
    assert traj.stop_event == early
    assert traj.rates[-1, 0] <= -2 and traj.coords[-1, 0] > -math.pi / 2 - 0.5
    none = simulate(mech, 0.1, dt=1e-4, progress=False, stop_when=["phi_arm <= -3"])
    assert none.stop_event == "" and math.isnan(none.stop_time) and none.t[-1] == pytest.approx(0.1)


@pytest.mark.parametrize("text,message", [
    ("phi_arm = -1", "cannot fire at a time"),
    ("phi_arm == -1", "cannot fire at a time"),
    ("-2 <= phi_arm <= -1", "expected one comparison, found 2"),
    ("phi_armm <= -1", "phi_armm"),
    ("__import__('os').system('echo hi') >= 1", ""),
    ("l >= 0.1", "names nothing that changes"),
    ("phi_arm", "expected one comparison, found 0"),
    ("t >= 0", "holds already at the start"),
])
def test_a_malformed_condition_is_refused(text, message):
    with pytest.raises(ReducedMechError) as exc:
        simulate(mechanism("pendulum"), 0.1, dt=1e-3, progress=False, stop_when=[text])
    assert exc.value.where == f"--stop-when {text!r}"
    assert message in exc.value.format()


def test_cli_stop_when(tmp_path):
    out = tmp_path / "sim"
    spec = str(SPECS / "pendulum.toml")
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "simulate", spec, "--t-end", "1", "--dt", "1e-4",
                          "--stop-when", "phi_arm <= -pi/2", "--no-plots", "--out", str(out), "--quiet"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "stopped by --stop-when 'phi_arm <= -pi/2' at t = " in res.stdout
    data = np.load(out / "trajectory.npz")
    assert str(data["stop_event"]) == "phi_arm <= -pi/2"
    assert abs(float(data["stop_time"]) - pendulum_time(0.0)) < 1e-11
    assert data["t"][-1] == float(data["stop_time"])
    bad = subprocess.run([sys.executable, "-m", "reducedmech.cli", "simulate", spec, "--t-end", "1",
                          "--stop-when", "t >= 0", "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.count("\n") == 1 and "--stop-when 't >= 0': holds already at the start" in bad.stderr
    assert not (tmp_path / "bad").exists()
