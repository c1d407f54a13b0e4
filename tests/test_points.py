"""Point kinematics: the generated ``points`` kernel (NumPy and C) and the paths along a
run (reducedmech.points), against the four-bar's closed-form coupler curve (two circles,
conftest.dyad_angles) and its central differences; the run's paths against the kernel,
and through a dead centre against the differences of the run's own positions."""

import math

import numpy as np
import pytest

from reducedmech.codegen.cload import load_c
from reducedmech.codegen.inmemory import numpy_module
from reducedmech.simulate import simulate

from conftest import TESTS, dyad_angles, mechanism

GENERATED = TESTS.parent / "generated"

pytest.importorskip("cffi")


def coupler_point(theta, p):
    """The four-bar's coupler point P at the crank angle ``theta`` (open branch), in
    closed form: B on the crank circle, C where the circles about B (b) and D (c) meet."""
    a, b, c, d, px, py = (p[k] for k in ("a", "b", "c", "d", "px", "py"))
    B = np.array([a * math.cos(theta), a * math.sin(theta)])
    rocker = dyad_angles((d, 0.0), B, c, b, -1)[0]
    C = np.array([d + c * math.cos(rocker), c * math.sin(rocker)])
    u = (C - B) / b
    return B + px * u + py * np.array([-u[1], u[0]])


def _states(mech, n=90):
    """Poses over a crank turn (the generated Newton from the spec's pose, continued)."""
    mod = numpy_module(mech)
    st = mech.assemble()
    guess = np.array(st.coords[1:])
    xs = []
    for theta in np.linspace(0.0, 2 * math.pi, n, endpoint=False) + 0.1:
        x, _ = mod.solve_position(np.array([theta]), guess)
        guess = x[1:]
        xs.append(x)
    return np.array(xs), np.array(st.params)


def test_the_generated_coupler_point_is_the_closed_form_coupler_curve_with_its_derivatives():
    mech = mechanism("fourbar")
    pv = mech.model.defaults
    mod = numpy_module(mech)
    cmod = load_c(GENERATED / "fourbar" / "fourbar.c")
    X, p = _states(mech)
    names = [f"{b}.{q}" for b, body in mech.model.bodies.items() for q in body.points]
    index = names.index("coupler.P")
    omega, alpha, h = 12.0, -30.0, 1e-3
    n = len(X)
    qd, qdd = np.full((n, 1), omega), np.full((n, 1), alpha)
    pos, vel, acc, status = mod.points(X, qd, qdd, p)
    assert np.all(status == 0)
    c_out = [np.empty((len(names), 2)) for _ in range(3)]
    fn, ptr = cmod.fn("points"), cmod._ptr
    for i, theta in enumerate(X[:, 0]):
        want = coupler_point(theta, pv)
        assert np.max(np.abs(pos[i, index] - want)) < 1e-12
        f = [coupler_point(theta + k * h, pv) for k in (-2, -1, 1, 2)]  # five-point stencils, fourth order
        d1 = (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)
        d2 = (-f[0] + 16 * f[1] - 30 * want + 16 * f[2] - f[3]) / (12 * h ** 2)
        assert np.max(np.abs(vel[i, index] - omega * d1)) <= 1e-7 * np.max(np.abs(omega * d1))
        a_fd = omega ** 2 * d2 + alpha * d1
        assert np.max(np.abs(acc[i, index] - a_fd)) <= 1e-7 * np.max(np.abs(a_fd))
        xi = np.ascontiguousarray(X[i])
        assert fn(ptr(xi), ptr(qd[i]), ptr(qdd[i]), ptr(p), *(ptr(a) for a in c_out)) == 0
        for got, want_np in zip(c_out, (pos[i], vel[i], acc[i])):
            assert np.max(np.abs(got - want_np)) <= 1e-13 * max(1.0, np.max(np.abs(want_np)))


def test_the_runs_paths_are_the_kernels_and_follow_the_positions_through_a_dead_centre():
    """The paper five-bar through its dead centre at t = 0.01044 s: the generated RK4
    answers there in all coordinates; the paths' velocities and accelerations are the
    central differences of their own positions (fourth order), off the dead centre they
    are the kernel's."""
    mech = mechanism("paper_fivebar")
    dt = 2e-6
    traj = simulate(mech, 0.0125, dt=dt, progress=False)
    assert traj.status == 0 and np.any(traj.chart == 1)
    pts = traj.points
    pos, vel, acc = pts.pos, pts.vel, pts.acc
    v_fd = (-pos[4:] + 8 * pos[3:-1] - 8 * pos[1:-3] + pos[:-4]) / (12 * dt)
    a_fd = (-pos[4:] + 16 * pos[3:-1] - 30 * pos[2:-2] + 16 * pos[1:-3] - pos[:-4]) / (12 * dt ** 2)
    assert np.max(np.abs(vel[2:-2] - v_fd)) <= 1e-6 * np.max(np.abs(vel))
    assert np.max(np.abs(acc[2:-2] - a_fd)) <= 1e-3 * np.max(np.abs(acc))
    mod = numpy_module(mech)
    regular = traj.chart == 0
    s = len(mech.model.drivers)
    kpos, kvel, kacc, st = mod.points(traj.coords[regular], traj.rates[regular, :s], traj.accs[regular, :s],
                                      np.array(traj.params))
    assert np.all(st == 0)
    assert np.max(np.abs(kpos - pos[regular])) < 1e-12
    assert np.max(np.abs(kvel - vel[regular])) <= 1e-9 * np.max(np.abs(vel))
    assert np.max(np.abs(kacc - acc[regular])) <= 1e-9 * np.max(np.abs(acc))
    cols = traj.columns()
    assert np.array_equal(cols["beam.E_x"], pos[:, pts.names.index("beam.E"), 0])
