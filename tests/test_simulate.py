"""The law of motion: energy, order of convergence, minimal coordinates, agreement with
an independent integration of the classical method, C against NumPy, stops at dead
centres, continuous angles, a seven-body three-loop mechanism, and the outputs."""

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import reducedmech.spec
from reducedmech.simulate import simulate

from conftest import SPECS, mechanism, rel_err


def test_conservative_energy_with_the_adaptive_route():
    """Paper five-bar held by springs, no other loads: relative energy error after 2 s
    below 1e-9 with DOP853 at rtol 1e-12; loop-closure residual below 1e-12 throughout."""
    mech = mechanism("paper_fivebar_springs")
    tr = simulate(mech, 2.0, method="dop853", rtol=1e-12, progress=False)
    assert tr.status == 0 and tr.t[-1] == pytest.approx(2.0)
    assert np.max(np.ptp(tr.coords, axis=0)) > 0.3  # it really moves
    assert np.max(np.abs(tr.work)) < 1e-14  # conservative: no work of other loads
    assert abs(tr.energy_error[-1]) < 1e-9
    assert np.max(tr.residual) < 1e-12


def test_rk4_is_fourth_order():
    mech = mechanism("paper_fivebar_springs")
    ref = simulate(mech, 1.0, method="dop853", rtol=1e-13, progress=False)
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        tr = simulate(mech, 1.0, method="rk4", dt=dt)
        assert tr.status == 0 and np.max(tr.residual) < 1e-12
        errs.append(np.max(np.abs(np.r_[tr.coords[-1], tr.rates[-1, :2]] - np.r_[ref.coords[-1], ref.rates[-1, :2]])))
    for a, b in zip(errs, errs[1:]):
        assert 16 * 0.8 < a / b < 16 * 1.2, errs


def test_c_and_numpy_rk4_agree():
    mech = mechanism("paper_fivebar_springs")
    c = simulate(mech, 1.0, method="rk4", dt=1e-3, backend="c")
    n = simulate(mech, 1.0, method="rk4", dt=1e-3, backend="numpy")
    assert c.status == n.status == 0
    assert np.max(np.abs(c.coords - n.coords)) < 1e-10 * np.max(np.abs(n.coords))
    assert np.max(np.abs(c.rates - n.rates)) < 1e-10 * np.max(np.abs(n.rates))


def _classical_integration(mech, t_end, rtol=1e-12, params=None):
    """Independent route: scipy's DOP853 on the classical Newton-Euler accelerations."""
    base = mech.assemble(params=params)
    s = len(mech.model.drivers)
    names = [d.name for d in mech.model.drivers]
    guess = {"x": base.coords[s:]}

    def rhs(t, y):
        inst = mech.instant(drivers=dict(zip(names, y[:s])), rates=dict(zip(names, y[s:])),
                            guess=dict(zip(mech.chain.dependent_names, guess["x"])))
        st = dataclasses.replace(mech.assemble(inst, params=params), t=t)
        guess["x"] = st.coords[s:]
        acc = mech.classical(st).accelerations
        return np.r_[y[s:], [acc[q] for q in names]]

    y0 = np.r_[base.coords[:s], base.rates]
    return solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=rtol)


def test_paper_loads_agree_with_the_classical_method_until_the_dead_centre():
    """Under the paper's loads from the paper's instant the five-bar reaches a dead
    centre of its driver chart (rod and beam collinear) at t = 0.01044 s and passes it
    (tests/test_simulate_through.py checks the run beyond against an independent one);
    over [0, 0.009] s the reduced route agrees with an independent integration of the
    classical method to 1e-8."""
    mech = mechanism("paper_fivebar")
    full = simulate(mech, 0.05, method="dop853", rtol=1e-12, progress=False)
    assert full.status == 0 and full.t[-1] == pytest.approx(0.05), full.message
    assert any(0.0100 < s[0] < 0.0115 for s in full.switches), full.switches
    tr = simulate(mech, 0.009, method="dop853", rtol=1e-12, progress=False)
    ref = _classical_integration(mech, 0.009)
    assert tr.status == 0 and ref.success
    got = np.r_[tr.coords[-1, :2], tr.rates[-1, :2]]
    assert rel_err(got, ref.y[:, -1]) < 1e-8


def test_time_and_state_dependent_loads_agree_with_the_classical_method():
    mech = mechanism("fourbar_motor")
    tr = simulate(mech, 0.12, method="dop853", rtol=1e-12, progress=False)
    ref = _classical_integration(mech, 0.12)
    assert tr.status == 0
    assert rel_err(np.r_[tr.coords[-1, :1], tr.rates[-1, :1]], ref.y[:, -1]) < 1e-8


def test_angles_are_continuous_over_ten_turns():
    mech = mechanism("fourbar")
    tr = simulate(mech, 3.0, method="rk4", dt=2e-4)
    assert tr.status == 0
    crank = tr.coords[:, 0]
    assert crank[-1] > 20 * np.pi  # ten turns and more, not wrapped
    assert np.max(np.abs(np.diff(tr.coords, axis=0))) < 0.5
    assert np.max(tr.residual) < 1e-12


def test_seven_bodies_three_loops_with_spring_and_damper():
    mech = mechanism("chain_sevenbody")
    tr = simulate(mech, 1.0, method="dop853", rtol=1e-11, progress=False)
    assert tr.status == 0 and tr.t[-1] == pytest.approx(1.0)
    assert np.max(tr.residual) < 1e-12
    assert np.max(np.abs(tr.energy_error)) < 1e-8  # E(t) - E(0) = work of the damper and the motor
    assert abs(tr.work[-1]) > 1e-3  # the damper and the moment did work
    rk = simulate(mech, 1.0, method="rk4", dt=1e-4)
    assert rk.status == 0
    assert rel_err(rk.coords[-1], tr.coords[-1]) < 1e-7


def test_fixed_step_cli_goes_through_the_dead_centre(tmp_path):
    """The paper five-bar's dead centre of the driver chart (t = 0.010438 s) is no stop for
    the fixed-step route: it goes on in all coordinates and comes back, and says so."""
    out = tmp_path / "sim"
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "simulate", "--t-end", "0.02", "--dt", "1e-5",
                          "--out", str(out), "--frames", "12"], capture_output=True, text=True,
                         cwd=tmp_path)  # not the checkout: the installed package, not its sources
    assert res.returncode == 0, res.stderr
    assert "drivers -> all coordinates" in res.stdout and "all coordinates -> drivers" in res.stdout
    data = np.load(out / "trajectory.npz")
    assert int(data["status"]) == 0 and data["t"][-1] == pytest.approx(0.02)
    switches = data["switch_times"]
    assert len(switches) == 2 and switches[0] < 0.010438 < switches[1], switches
    assert np.all(np.isfinite(data["T"])) and np.all(np.isfinite(data["eps_beam"]))
    # the energy balance carries across both switches: no jump, only the steady drift of
    # the trapezoid rule on the power
    err = data["energy_error"]
    assert np.max(np.abs(err)) < 1e-6 and np.max(np.abs(np.diff(err))) < 1e-8


def test_a_stop_exits_2_with_one_line_and_keeps_the_steps(tmp_path):
    """A run that stops (a slider-crank whose only mass is the piston: its reduced inertia
    vanishes at the dead centre, the crank's acceleration grows without bound and the
    fixed step loses the loop closure) exits 2 with one line and keeps the steps before."""
    text = (Path(reducedmech.spec.bundled_spec("slider_crank"))).read_text(encoding="utf-8")
    for line in ('mass = { m = "m1", at = [0.008, 0] }\n', 'inertia = { J = "J1A", about = "A" }\n',
                 'mass = { m = "m2", at = [0.055, 0] }\n', 'inertia = { J = "JC2", about = "com" }\n'):
        assert line in text
        text = text.replace(line, "")
    text = re.sub(r"^(m1|J1A|m2|JC2) = .*\n", "", text, flags=re.M)
    spec = tmp_path / "light_slider_crank.toml"
    spec.write_text(text.replace('name = "slider_crank"', 'name = "light_slider_crank"'), encoding="utf-8")
    out = tmp_path / "sim"
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "simulate", str(spec), "--t-end", "0.02",
                          "--dt", "1e-3", "--out", str(out), "--quiet", "--frames", "4"], capture_output=True,
                         text=True, cwd=tmp_path)
    assert res.returncode == 2
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in res.stderr
    assert "crank =" in err[0] and "stopped" in err[0]
    rows = (out / "trajectory.csv").read_text().strip().splitlines()
    data = np.load(out / "trajectory.npz")
    assert int(data["status"]) != 0 and 1 < len(data["t"]) == len(rows) - 1 < 20


def test_plots_and_animation_are_written(tmp_path):
    from PIL import Image

    from reducedmech.cli import main

    out = tmp_path / "run"
    assert main(["simulate", str(SPECS / "paper_fivebar_springs.toml"), "--t-end", "0.5", "--dt", "1e-3",
                 "--out", str(out), "--quiet", "--frames", "24"]) == 0
    names = ("trajectory.csv", "trajectory.npz", "motion.png", "energy.png", "poses.png", "animation.gif")
    for name in names:
        assert (out / name).stat().st_size > 1000, name
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # and nothing else: no temporary left
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 24
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    for col in ("t", "phi_crank", "dphi_rocker", "ddphi_beam", "omega_rod", "eps_beam", "T", "V", "energy_error"):
        assert col in header


@pytest.mark.parametrize("kw,where", [
    (dict(t_end=float("inf")), "--t-end"),
    (dict(t_end=float("nan")), "--t-end"),
    (dict(t_end=0.0), "--t-end"),
    (dict(t_end=0.05, dt=0.0), "--dt"),
    (dict(t_end=0.05, dt=-1e-3), "--dt"),
    (dict(t_end=0.05, dt=0.06), "--dt"),
    (dict(t_end=0.05, dt=1e-12), "--dt"),
    (dict(t_end=0.05, method="dop853", rtol=0.0), "--rtol"),
    (dict(t_end=0.05, method="dop853", rtol=1e-15), "--rtol"),
    (dict(t_end=0.05, method="dop853", rtol=1.0), "--rtol"),
    (dict(t_end=0.05, method="dop853", dt=1e-3), "--dt"),
    (dict(t_end=0.05, method="rk4", rtol=1e-9), "--rtol"),
])
def test_settings_that_cannot_run_are_refused_not_replaced(kw, where):
    """A zero step or tolerance is refused, not silently replaced by the default."""
    from reducedmech.errors import ReducedMechError

    mech = mechanism("fourbar")
    kw = dict(kw)
    t_end = kw.pop("t_end")
    with pytest.raises(ReducedMechError) as info:
        simulate(mech, t_end, progress=False, **kw)
    assert info.value.where == where


def test_one_step_as_long_as_the_run():
    """A step as long as the run is allowed: one RK4 step, which agrees with two half
    steps to the method's local error (order dt^5)."""
    mech = mechanism("paper_fivebar_springs")
    one = simulate(mech, 0.01, dt=0.01)
    two = simulate(mech, 0.01, dt=0.005)
    assert one.n_steps == 1 and len(one.t) == 2 and two.n_steps == 2
    assert np.max(np.abs(one.coords[-1] - one.coords[0])) > 1e-2  # it moved
    assert rel_err(one.coords[-1], two.coords[-1]) < 1e-7


def test_the_work_of_the_power_is_fourth_order_on_the_rk4_grid():
    """The RK4 route's bookkeeping of the non-conservative work: the corrected trapezoid
    rule on P(t) = cos(3t) + t^2 (work sin(3t)/3 + t^3/3) converges with order 4."""
    from reducedmech.simulate import _work_of_power

    errs = []
    for n in (50, 100, 200):
        t = np.linspace(0.0, 2.0, n + 1)
        exact = np.sin(3 * t) / 3 + t**3 / 3
        errs.append(np.max(np.abs(_work_of_power(t, np.cos(3 * t) + t**2) - exact)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7), (errs, orders)
    assert _work_of_power(np.array([0.0, 1.0, 3.0]), np.ones(3))[-1] == pytest.approx(3.0)  # uneven: trapezoid


def test_a_step_too_coarse_for_the_motion_is_flagged(tmp_path):
    """The bundled four-bar's motor spins it up to about 150 rad/s in 0.4 s: RK4 at the
    default step 1e-3 s misses its final angle by several rad (against a tight DOP853
    run), and the run says so, on stderr too, naming the fix; at 2e-5 s it agrees to
    1e-5 rad and says nothing."""
    mech = mechanism("fourbar")
    ref = simulate(mech, 0.4, method="dop853", rtol=1e-12, progress=False)
    coarse = simulate(mech, 0.4, dt=1e-3, method="rk4", progress=False)
    fine = simulate(mech, 0.4, dt=2e-5, method="rk4", progress=False)
    assert abs(coarse.coords[-1, 0] - ref.coords[-1, 0]) > 1.0
    assert abs(fine.coords[-1, 0] - ref.coords[-1, 0]) < 1e-5
    warning = coarse.accuracy_warning()
    assert warning is not None and "smaller --dt" in warning and "dop853" in warning
    assert fine.accuracy_warning() is None
    assert ref.accuracy_warning() is None
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "simulate", "fourbar", "--t-end", "0.4",
                          "--no-plots", "--out", str(tmp_path / "o"), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0
    assert re.fullmatch(r"reducedmech: warning: the energy balance is off by .* --method dop853\n", res.stderr)
