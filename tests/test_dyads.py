"""The closed-form position analysis of dyads (reducedmech.dyads, docs/method.md section 14).

The expected poses come from Newton's method of reducedmech's own solver
(reducedmech.position.PositionSolver, on the chain's lambdified loop closure, sharing no
code with the generated closed forms), taken on to 30 digits in mpmath, and, for the
four-bar, from the intersection of two circles written out here; the assembly branch
from the sign of the dyad's Jacobian determinant. Both branches of every bundled example
are visited from random guesses.
"""

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from reducedmech.codegen.inmemory import c_module, numpy_module
from reducedmech.dyads import closed_form
from reducedmech.position import PositionSolver

from conftest import BUNDLED, mechanism

#: The groups of every bundled example, as its loop closure decomposes.
FORMS = {
    "paper_fivebar": ["rrr"], "fourbar": ["rrr"], "slider_crank": ["angle", "linear"], "slider_2dof": ["rrr"],
    "geared_fivebar": ["linear", "rrr"],
}


def _wrap(a):
    return np.array([math.remainder(v, 2 * math.pi) for v in np.atleast_1d(a)])


def _diff(mech, x, y):
    """Largest difference of two poses: angles modulo 2 pi [rad], displacements relative
    to the length scale."""
    s = len(mech.model.drivers)
    angle = np.array(mech.chain.coord_is_angle)[s:]
    d = np.asarray(x, float)[s:] - np.asarray(y, float)[s:]
    d[angle] = _wrap(d[angle])
    return float(np.max(np.abs(d), initial=0.0))


def _signs(solver, x):
    """The signs of the dependent blocks' determinants at ``x`` (the assembly branch)."""
    J = solver.jacobian(x)[:, solver.s:]
    return tuple(int(np.sign(np.linalg.det(J[np.ix_(r, c)]))) for r, c in solver.closure.blocks)


def _margins(solver, x):
    """|sin| of the angle between the two columns of every 2 x 2 block (1 for a 1 x 1)."""
    J = solver.jacobian(x)[:, solver.s:]
    out = []
    for r, c in solver.closure.blocks:
        B = J[np.ix_(r, c)]
        out.append(1.0 if len(c) == 1 else abs(np.linalg.det(B)) / np.prod(np.linalg.norm(B, axis=0)))
    return min(out, default=1.0)


def _polisher(mech, p):
    """Newton's pose taken on in mpmath at 30 digits (Newton stops at a residual of
    NEWTON_STOP_TOL times the length scale, which leaves up to about 1e-13 rad at a
    moderately conditioned pose), then rounded: the exact pose to the closest double."""
    chain = mech.chain
    params = list(mech.model.parameters)
    phi = sp.lambdify([list(chain.coords), params], list(chain.Phi), "mpmath")
    jac = sp.lambdify([list(chain.coords), params], chain.Phi_d, "mpmath")
    pv = [mpmath.mpf(float(v)) for v in p[:len(params)]]
    s = len(mech.model.drivers)

    def polish(x, steps=3):
        with mpmath.workdps(30):
            z = [mpmath.mpf(float(v)) for v in x]
            for _ in range(steps):
                dz = mpmath.lu_solve(mpmath.matrix(jac(z, pv)), mpmath.matrix(phi(z, pv)))
                z = z[:s] + [z[s + i] - dz[i] for i in range(len(z) - s)]
            return np.array([float(v) for v in z])
    return polish


def _solutions(mech, rng, n_drivers=60, n_guesses=8):
    """Triples (pose, guess, indicator): the exact poses (Newton's, polished) at random
    drivers from random guesses (both branches), the guess a small perturbation of the
    pose, and the pose's smallest block indicator (poses below 0.05 are left out)."""
    s = len(mech.model.drivers)
    st0 = mech.assemble()
    p = np.array(st0.params)
    solver = PositionSolver.for_chain(mech.chain, p)
    angle = np.array(mech.chain.coord_is_angle)
    scale = solver.scale
    polish = _polisher(mech, p)
    out = []
    for _ in range(n_drivers):
        q = np.array(st0.coords[:s]) + np.where(angle[:s], rng.uniform(-1.5, 1.5, s), rng.uniform(-0.3, 0.3, s) * scale)
        for _ in range(n_guesses):
            guess = np.where(angle[s:], rng.uniform(-math.pi, math.pi, len(angle) - s),
                             np.array(st0.coords[s:]) + rng.uniform(-0.5, 0.5, len(angle) - s) * scale)
            res = solver.newton(q, guess)
            if not res.converged or _margins(solver, res.x) < 0.05:
                continue
            x = polish(res.x)
            near = x[s:] + np.where(angle[s:], 0.05, 0.01 * scale) * rng.uniform(-1, 1, len(angle) - s)
            out.append((x, near, _margins(solver, x)))
    return solver, p, out


@pytest.mark.parametrize("name", BUNDLED)
def test_the_bundled_loop_groups_are_recognised(name):
    cf = closed_form(mechanism(name).chain)
    assert [g.form for g in cf.groups] == FORMS[name] and cf.complete


def test_a_slider_on_a_turning_guide_is_recognised():
    """The inverted slider-crank of the test specs: the slot's displacement from
    |P|^2 = e^2 + s^2, the rocker from the vector."""
    cf = closed_form(mechanism("slider_crank_offset").chain)
    assert [g.form for g in cf.groups] == ["rpr"] and cf.complete


@pytest.mark.parametrize("name", [*BUNDLED, "slider_crank_offset", "watt_sixbar"])
def test_closed_form_agrees_with_newton_on_both_branches(name, rng):
    """NumPy (batch and one state) and C: the closed-form kernel answers (status 0) and
    gives the exact pose to 1e-14 rad (and length scales) on both assembly branches, at
    poses whose block indicators are at least 0.1; closer to a dead centre the allowance
    grows as the condition (1e-14 times 0.1 over the indicator), as for Newton's method."""
    mech = mechanism(name)
    mod, cmod = numpy_module(mech), c_module(mech)
    solver, p, pairs = _solutions(mech, rng)
    s = solver.s
    branches = {_signs(solver, x) for x, _, _ in pairs}
    assert len(pairs) > 100 and len(branches) >= 2, (len(pairs), branches)
    X = np.array([np.concatenate([x[:s], g]) for x, g, _ in pairs])
    solved, status = mod.closed_form(X, p)
    assert np.all(status == 0)
    xs, st = mod.solve_position(X[:, :s], X[:, s:], p)
    assert np.all(st == 0)
    worst = 0.0
    for k, (x, g, indicator) in enumerate(pairs):
        x1, _ = mod.solve_position(x[:s], g, p)  # one state, plain floats
        xc, stc = cmod.solve_position(x[:s], g, p)
        assert stc == 0
        for got in (np.concatenate([x[:s], solved[k]]), xs[k], x1, xc):
            worst = max(worst, _diff(mech, got, x) / max(1.0, 0.1 / indicator))
            assert _signs(solver, got) == _signs(solver, x)
    assert worst <= 1e-14, worst


def test_fourbar_against_the_intersection_of_two_circles(rng):
    """The four-bar's rocker and coupler from the circles about B (radius b) and D
    (radius c), both branches, the whole turn of the crank, from the spec's pose as the
    guess for the open branch and its mirror image for the crossed one."""
    mech = mechanism("fourbar")
    a, b, c, d = (mech.model.defaults[k] for k in ("a", "b", "c", "d"))
    mod, cmod = numpy_module(mech), c_module(mech)
    st0 = mech.assemble()
    rocker0, coupler0 = st0.coords[1], st0.coords[2]
    for crank in rng.uniform(-math.pi, math.pi, 200):
        Bp = np.array([a * math.cos(crank), a * math.sin(crank)])
        f = Bp - np.array([d, 0.0])
        e = math.hypot(*f)
        base = math.atan2(-f[1], -f[0])  # direction from B to D
        half = math.acos((b * b + e * e - c * c) / (2 * b * e))
        for branch, guess in ((1, (rocker0, coupler0)), (-1, (-rocker0, -coupler0))):
            coupler = base + branch * half
            Cp = Bp + b * np.array([math.cos(coupler), math.sin(coupler)])
            rocker = math.atan2(Cp[1], Cp[0] - d)
            want = np.array([crank, rocker, coupler])
            x1, _ = mod.solve_position([crank], list(guess))
            xc, _ = cmod.solve_position([crank], list(guess))
            assert _diff(mech, x1, want) <= 1e-14 and _diff(mech, xc, want) <= 1e-14, (crank, branch)


@pytest.mark.parametrize("name", ["paper_fivebar", "fourbar"])
def test_a_cold_guess_keeps_the_specs_branch(name, rng):
    """From the spec's pose as the guess for every state, the closed form stays on the
    spec's assembly branch, where Newton from the same guess may not."""
    mech = mechanism(name)
    cmod = c_module(mech)
    st0 = mech.assemble()
    p = np.array(st0.params)
    solver = PositionSolver.for_chain(mech.chain, p)
    s = solver.s
    cold = np.array(st0.coords[s:])
    want = _signs(solver, np.array(st0.coords))
    done = 0
    for _ in range(300):
        q = np.array(st0.coords[:s]) + rng.uniform(-1.5, 1.5, s)
        x, status = cmod.solve_position(q, cold, p)
        if status == 0:
            done += 1
            assert _signs(solver, x) == want
            assert solver.closes(solver.residual(x))
    assert done > 100


@pytest.mark.parametrize("name", ["paper_fivebar", "fourbar", "slider_crank", "slider_2dof"])
def test_a_closed_form_angle_winds_with_its_guess(name):
    """Every dependent angle of the closed form comes within half a turn of its guess
    (the guess after whole turns, or past pi), in the NumPy and C modules alike: the
    spec's pose with turns added to each angle's guess is that pose with those turns."""
    mech = mechanism(name)
    mod, cmod = numpy_module(mech), c_module(mech)
    st0 = mech.assemble()
    p = np.array(st0.params)
    s = len(mech.model.drivers)
    x0 = np.array(st0.coords)
    angle = np.array(mech.chain.coord_is_angle)[s:]
    for turns in (-3, -1, 1, 4):
        shift = np.where(angle, 2 * math.pi * turns, 0.0)
        guess = x0[s:] + shift + 0.01
        solved, status = mod.closed_form(np.r_[x0[:s], guess], p)
        assert int(status) == 0 and np.max(np.abs(np.asarray(solved) - (x0[s:] + shift))) < 1e-9
        for solve in (mod.solve_position, cmod.solve_position):
            x, status = solve(x0[:s], guess, p)
            assert status == 0 and np.max(np.abs(x[s:] - (x0[s:] + shift))) < 1e-9
        x, _, _, status = cmod.forward_batch(x0[None, :s], np.zeros((1, s)), guess[None], p)
        assert status[0] == 0 and np.max(np.abs(x[0, s:] - (x0[s:] + shift))) < 1e-9


def test_unreachable_drivers_fail_to_assemble_as_newton_does():
    """Drivers the five-bar cannot reach: status ASSEMBLY_FAILED (3) from the closed form,
    in NumPy and C, as from reducedmech's Newton."""
    mech = mechanism("paper_fivebar")
    mod, cmod = numpy_module(mech), c_module(mech)
    st0 = mech.assemble()
    p = np.array(st0.params)
    solver = PositionSolver.for_chain(mech.chain, p)
    q = np.array([math.pi, 0.0])  # B at (-0.3, 0), E at (1.2, -0.1): 1.5 m apart
    guess = np.array(st0.coords[2:])
    assert not solver.newton(q, guess).converged
    _, status = mod.closed_form(np.concatenate([q, guess])[None], p)
    assert status[0] == 3
    x, status = mod.solve_position(q[None], guess[None], p)
    assert status[0] == 3 and np.all(np.isnan(x))
    assert cmod.solve_position(q, guess, p)[1] == 3


def test_near_a_dead_centre_newton_answers():
    """Within DYAD_MARGIN_TOL of the five-bar's dead centre (rod and beam nearly
    stretched out) the kernel hands over (status 1) and the position analysis still
    assembles, by Newton, reducedmech's own pose."""
    mech = mechanism("paper_fivebar")
    mod, cmod = numpy_module(mech), c_module(mech)
    L = mech.model.defaults["L"]
    p = np.array(mech.assemble().params)
    solver = PositionSolver.for_chain(mech.chain, p)
    crank = math.pi / 2
    Bp = np.array([0.0, 3 * L])
    H = np.array([8 * L, -L])
    base = math.atan2(*(Bp - H)[::-1])  # the rocker pointing from H at B: B and E closest
    for eps in (1e-7, 1e-6, 1e-5):
        lo, hi = base, base + math.pi  # |B - E| grows from 4.94 L to 12.94 L along this half turn
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            E = H + 4 * L * np.array([math.cos(mid), math.sin(mid)])
            lo, hi = (mid, hi) if np.linalg.norm(E - Bp) < 8 * L * (1 - eps) else (lo, mid)
        rocker = 0.5 * (lo + hi)
        E = H + 4 * L * np.array([math.cos(rocker), math.sin(rocker)])
        line = math.atan2(*(E - Bp)[::-1])
        q, guess = np.array([crank, rocker]), np.array([line + 0.01, line - 0.01 - math.pi])
        ref = solver.newton(q, guess)
        assert ref.converged
        _, status = mod.closed_form(np.concatenate([q, guess])[None], p)
        assert status[0] == 1
        x, st = cmod.solve_position(q, guess, p)
        x_np, st_np = mod.solve_position(q, guess, p)
        assert st == 0 and _diff(mech, x, ref.x) < 1e-9 and _diff(mech, x_np, ref.x) < 1e-9


def test_closed_form_names_do_not_clash_with_spec_names(tmp_path):
    """A four-bar whose parameters are called as the closed form's intermediates
    (dyad0_A, phi_coupler_closed, ...): the generated C compiles warning-free and its
    position analysis still gives reducedmech's own pose."""
    import subprocess
    from pathlib import Path

    from reducedmech.codegen.cload import load_c
    from reducedmech.codegen.generate import generate
    from reducedmech.mechanism import load

    text = Path(mechanism("fourbar").model.source).read_text()
    renames = {"b": "phi_coupler_closed", "c": "dyad0_A", "d": "dyad0_h2", "a": "dyad0_root"}
    lines = []
    for line in text.splitlines():
        for old, new in renames.items():
            if line.startswith(f"{old} = "):
                line = new + line[len(old):]
            line = line.replace(f'"{old}"', f'"{new}"').replace(f'"{old}/2"', f'"{new}/2"')
        lines.append(line)
    spec = tmp_path / "fourbar.toml"
    spec.write_text("\n".join(lines) + "\n")
    mech = load(spec)
    assert set(renames.values()) <= {p.name for p in mech.model.parameters}
    assert [g.form for g in closed_form(mech.chain).groups] == ["rrr"]
    generate(mech, tmp_path, target="c")
    res = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", "fourbar.c", "-o",
                          "fourbar.o"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    st = mech.assemble()
    s = len(mech.model.drivers)
    x, status = load_c(tmp_path / "fourbar.c").solve_position(np.array(st.coords[:s]), np.array(st.coords[s:]) + 0.1)
    assert status == 0 and _diff(mech, x, st.coords) < 1e-14
