"""Reactions along a run and the shaking force and moment (reducedmech.reactions):
against the 30-digit absolute-coordinate reference at sampled steps, and against the
momentum balance (the frame-free loads less the rates of the linear and angular momentum,
with the centres' accelerations from SymPy's derivatives of their positions and the
run's own accelerations)."""

import numpy as np
import pytest
import sympy as sp

from reducedmech import State
from reducedmech.kinematics import rot
from reducedmech.simulate import simulate

from conftest import SPECS, mechanism, reference

CASES = ["fourbar", "slider_crank", "paper_fivebar_springs"]


def _run(name):
    mech = mechanism(name)
    return mech, simulate(mech, 0.05, dt=1e-4, progress=False, reactions=True)


@pytest.mark.parametrize("name", CASES)
def test_reactions_along_a_run_agree_with_the_reference(name):
    mech, traj = _run(name)
    s = len(mech.model.drivers)
    for k in np.linspace(0, len(traj.t) - 1, 4).astype(int):
        st = State(tuple(traj.coords[k]), tuple(traj.rates[k, :s]), traj.params, float(traj.t[k]))
        ref = reference(mech, st)
        scale = max(np.max(np.abs(np.asarray(v, dtype=float))) for v in ref["reactions"].values())
        for j, want in ref["reactions"].items():
            got = traj.reactions.values[j][k]
            assert np.max(np.abs(got - np.asarray(want, dtype=float))) <= 1e-10 * scale, (j, k, got, want)


def _momentum_rates(mech, traj):
    """``(dP/dt, dH_O/dt, F_free, M_free)`` at every step point: the rates of the linear
    and angular momentum about the world origin from the centres' accelerations
    ``a = J xdd + d(J)/dt xd`` (SymPy's derivatives of the centres' positions), and the
    loads that do not act through the frame (gravity; the four-bar's force at P)."""
    model, chain = mech.model, mech.chain
    pv = model.parameter_values()
    x = list(chain.coords)
    xd = sp.symbols(f"xd0:{len(x)}", real=True)
    xdd = sp.symbols(f"xdd0:{len(x)}", real=True)
    gravity = next((ld for ld in model.loads if type(ld).__name__ == "Gravity"), None)
    g = sp.Matrix([gravity.gx, gravity.gy]).xreplace(pv) if gravity else sp.zeros(2, 1)
    P, H, F, M = sp.zeros(2, 1), 0, sp.zeros(2, 1), 0
    for b, body in model.bodies.items():
        if body.mass is None:
            if body.inertia is not None:
                H += sp.sympify(body.inertia).xreplace(pv) * sum(sp.diff(chain.theta[b], c) * v
                                                              for c, v in zip(x, xdd))
            continue
        m = sp.sympify(body.mass).xreplace(pv)
        r = (chain.origin[b] + rot(chain.theta[b], sp.Matrix(body.com))).xreplace(pv)
        v = r.jacobian(x) * sp.Matrix(xd)
        a = r.jacobian(x) * sp.Matrix(xdd) + v.jacobian(x) * sp.Matrix(xd)
        alpha = sum(sp.diff(chain.theta[b], c) * w for c, w in zip(x, xdd))
        J = sp.sympify(body.inertia or 0).xreplace(pv)
        P += m * a
        H += m * (r[0] * a[1] - r[1] * a[0]) + J * alpha
        F += m * g
        M += r[0] * m * g[1] - r[1] * m * g[0]
    for ld in model.loads:
        if type(ld).__name__ == "Force":
            assert ld.frame == "world"
            fx, fy = (sp.sympify(c).xreplace(pv) for c in (ld.fx, ld.fy))
            pt = chain.origin[ld.at.body] + rot(chain.theta[ld.at.body], sp.Matrix(model.point_local(ld.at)))
            pt = pt.xreplace(pv)
            F += sp.Matrix([fx, fy])
            M += pt[0] * fy - pt[1] * fx
    fn = sp.lambdify([x, xd, xdd], [P[0], P[1], H, F[0], F[1], M], modules="math")
    out = np.array([fn(traj.coords[k], traj.rates[k], traj.accs[k]) for k in range(len(traj.t))], dtype=float)
    return out[:, :2], out[:, 2], out[:, 3:5], out[:, 5]


@pytest.mark.parametrize("name", CASES)
def test_the_shaking_force_and_moment_balance_the_momentum(name):
    mech, traj = _run(name)
    dP, dH, F_free, M_free = _momentum_rates(mech, traj)
    rr = traj.reactions
    want_F, want_M = F_free - dP, M_free - dH
    scale_F = max(np.max(np.abs(want_F)), np.max(np.abs(dP)), 1e-300)
    scale_M = max(np.max(np.abs(want_M)), np.max(np.abs(dH)), 1e-300)
    assert np.max(np.abs(rr.shaking_force - want_F)) <= 1e-8 * scale_F
    assert np.max(np.abs(rr.shaking_moment - want_M)) <= 1e-8 * scale_M


def test_the_shaking_force_is_the_sum_of_the_ground_reactions_and_the_frame_loads():
    """The four-bar: the ground pins A (ground first) and D (ground second) and the
    motor's stator (the moment M1 on the crank reacts on the ground)."""
    mech, traj = _run("fourbar")
    R = traj.reactions.values
    A, D = R["A"], R["D"]  # A: revolute ground.A - crank.A: the crank's force on the ground
    np.testing.assert_allclose(traj.reactions.shaking_force, A - D, rtol=0, atol=1e-9 * np.max(np.abs(A)))
    pv = mech.model.defaults
    d = pv["d"]
    moment = d * (-D[:, 1]) - pv["M1"]  # A at the origin; D = (d, 0); the stator takes -M1
    np.testing.assert_allclose(traj.reactions.shaking_moment, moment, rtol=0, atol=1e-9 * np.max(np.abs(moment)))


def test_cli_writes_the_reactions(tmp_path):
    from reducedmech.cli import main

    out = tmp_path / "sim"
    assert main(["simulate", str(SPECS / "slider_crank_offset.toml"), "--t-end", "0.01", "--dt", "1e-4",
                 "--reactions", "--no-gif", "--out", str(out), "--quiet"]) == 0
    data = np.load(out / "trajectory.npz")
    for col in ("F_shake_x", "F_shake_y", "F_shake_abs", "M_shake"):
        assert col in data and np.all(np.isfinite(data[col]))
    assert any(k.startswith("R_") and k.endswith("_abs") for k in data.files)
    assert (out / "reactions.png").is_file()
