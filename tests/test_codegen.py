"""Generated NumPy and C modules: standalone use, compilation, agreement with the
symbolic evaluation, status codes, folding and byte-identical regeneration."""

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from reducedmech.codegen.check import bundled_files
from reducedmech.codegen.cload import load_c

from conftest import BUNDLED, mechanism, random_states, rel_err

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated"
FLAGS = ["-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def _module(name, folder=None):
    path = GEN / (folder or name) / f"{folder or name}.py"
    spec = importlib.util.spec_from_file_location(f"gen_{folder or name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_generated_folder_is_fresh():
    """Regenerate into memory and require byte-identical files: names first, then text."""
    files = bundled_files()
    on_disk = sorted(str(p.relative_to(GEN)) for p in GEN.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    assert sorted(files) == on_disk
    for rel, text in files.items():
        assert (GEN / rel).read_text(encoding="utf-8") == text, \
            f"generated/{rel} is stale: run python -m reducedmech.codegen.check --update"


def test_regeneration_is_deterministic(tmp_path):
    import reducedmech
    from reducedmech.codegen import generate

    mech = reducedmech.load()
    a = generate(mech, tmp_path / "a")
    b = generate(reducedmech.load(), tmp_path / "b")
    assert [Path(p).name for p in a] == [Path(p).name for p in b]
    for pa, pb in zip(sorted(a), sorted(b)):
        assert Path(pa).read_bytes() == Path(pb).read_bytes()
    for path in a:
        if Path(path).suffix == ".json" or Path(path).name.startswith("_reducedmech_runtime"):
            continue  # data, and the runtime (the same for every mechanism)
        head = Path(path).read_text().splitlines()[:4]
        assert any("reducedmech" in line and "paper_fivebar" in line for line in head), path
        assert any("Do not edit" in line for line in head), path
    assert not any(str(tmp_path) in Path(p).read_text() for p in a)  # no absolute paths


CONSISTENT = {(40.0, 60.0): (-353.312302839117, 285.714285714286, 6935.01577287066, 14.2857142857143),
              (40.0, 40.0): (403.785488958991, 285.714285714286, 3502.83911671924, 14.2857142857143)}


def test_numpy_module_standalone_in_an_empty_folder(tmp_path):
    """Copied with its runtime alone into an empty folder, imported where sympy and
    reducedmech cannot be imported, the NumPy module reproduces the table of
    docs/method.md section 12 to 1e-12."""
    shutil.copy(GEN / "paper_fivebar" / "paper_fivebar.py", tmp_path)
    shutil.copy(GEN / "paper_fivebar" / "_reducedmech_runtime.py", tmp_path)
    script = textwrap.dedent(f"""
        import sys
        for blocked in ("sympy", "reducedmech", "mpmath", "jinja2"):
            sys.modules[blocked] = None
        import math
        import numpy as np
        import paper_fivebar as pf
        x, status = pf.solve_position([math.pi / 2, math.pi], [0.05, -1.5])
        assert status == 0
        table = {CONSISTENT!r}
        for rates, expected in table.items():
            acc, eps, status = pf.accelerations(x, rates)
            for got, want in zip(eps, expected):
                assert abs(got - want) < 1e-12 * abs(want), (got, want)
        batch = np.tile(x, (3, 1))
        acc, eps, status = pf.accelerations(batch, [40.0, 60.0])
        assert acc.shape == (3, 2) and (status == 0).all()
        assert "sympy" not in [m for m in sys.modules if sys.modules[m] is not None]
        print("ok")
    """)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    res = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


C_FILES = sorted(p for p in GEN.glob("*/*.c") if not p.name.endswith("_ext.c"))


@pytest.mark.parametrize("path", C_FILES, ids=lambda p: p.stem)
@pytest.mark.parametrize("compiler", ["gcc", "g++"])
def test_c_compiles_warning_free(path, compiler, tmp_path):
    if shutil.which(compiler) is None:
        pytest.fail(f"{compiler} is not installed")
    lang = ["-std=c99"] if compiler == "gcc" else ["-x", "c++"]
    res = subprocess.run([compiler, *lang, *FLAGS, "-c", str(path), "-o", str(tmp_path / "out.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


@pytest.mark.parametrize("name", BUNDLED)
def test_c_numpy_and_symbolic_agree_at_random_states(name, rng):
    """>= 1000 random feasible states per bundled example, 1e-12 relative."""
    mech = mechanism(name)
    eqs = mech.derive()
    mod = _module(name)
    cmod = load_c(GEN / name / f"{name}.c")
    states = random_states(mech, 1000, rng)
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    p = np.array(states[0].params)
    acc_np, eps_np, st_np = mod.accelerations(X, QD, p)
    acc_c, eps_c, st_c = cmod.accelerations_batch(X, QD, p)
    assert (st_np == 0).all() and (st_c == 0).all()
    bodies = list(mech.model.bodies)
    drivers = [d.name for d in mech.model.drivers]
    for i, s in enumerate(states):
        ref = eqs.evaluate(s)
        want = [ref.accelerations[q] for q in drivers] + [ref.eps[b] for b in bodies]
        assert rel_err(np.r_[acc_np[i], eps_np[i]], want) < 1e-12
        assert rel_err(np.r_[acc_c[i], eps_c[i]], want) < 1e-12
    # The partial reduced mechanisms and the whole reduced struct, on a subset.
    for s in states[:50]:
        ref = eqs.evaluate(s)
        red_c, status = cmod.reduced(s.coords, s.rates, p)
        assert status == 0
        red_np = mod.reduced(np.array(s.coords), np.array(s.rates), p)
        for q, dname in enumerate(drivers):
            part = getattr(mod, f"partial_{dname}")(np.array(s.coords), np.array(s.rates), p)
            mu_ref = [ref.mu[(b, dname)] for b in bodies]
            scale = max(1.0, max(abs(v) for v in mu_ref))
            assert np.max(np.abs(part[0] - mu_ref)) < 1e-12 * scale
            assert np.max(np.abs(red_c["mu"][q] - mu_ref)) < 1e-12 * scale
            for k, field in enumerate(("Jstar", "Mext", "Min", "eps53"), start=1):
                want = getattr(ref, field)[dname]
                tol = 1e-12 * max(abs(want), abs(ref.Mext[dname]) if field == "Min" else 0.0, 1e-300)
                assert abs(part[k] - want) <= tol
                assert abs(red_c[field][q] - want) <= tol
        assert rel_err(red_np[7], [ref.accelerations[q] for q in drivers]) < 1e-12
        for (a, b), v in ref.coupling.items():
            qa, qb = drivers.index(a), drivers.index(b)
            assert abs(red_c["coupling"][qa][qb] - v) < 1e-12
            assert abs(red_c["Jmix"][qa][qb] - ref.Jmix[(a, b)]) < 1e-12 * max(ref.Jstar.values())


@pytest.mark.parametrize("name", BUNDLED)
def test_position_solve_and_influence_in_generated_code(name, rng):
    mech = mechanism(name)
    eqs = mech.derive()
    mod = _module(name)
    cmod = load_c(GEN / name / f"{name}.c")
    s_ = len(mech.model.drivers)
    for st in random_states(mech, 20, rng):
        guess = np.array(st.coords[s_:]) + 0.02
        x_np, status = mod.solve_position(np.array(st.coords[:s_]), guess, np.array(st.params))
        x_c, st_c = cmod.solve_position(np.array(st.coords[:s_]), guess, np.array(st.params))
        assert status == 0 and st_c == 0
        assert np.max(np.abs(x_np - st.coords)) < 1e-12
        assert np.max(np.abs(x_c - st.coords)) < 1e-12
        K, status = mod.influence(np.array(st.coords), np.array(st.params))
        ref = eqs.evaluate(st)
        want = [[ref.K[(j, q.name)] for q in mech.model.drivers] for j in mech.chain.dependent_names]
        assert rel_err(K, want) < 1e-12


def test_status_codes():
    cmod = load_c(GEN / "paper_fivebar" / "paper_fivebar.c")
    mod = _module("paper_fivebar")
    p = cmod.defaults
    # Singular: rod and beam collinear (the columns of Phi_d are parallel).
    x_sing = np.array([1.0, 2.0, 0.3, 0.3])
    acc, eps, status = cmod.accelerations(x_sing, [1.0, 1.0], p)
    assert status == 1 and np.isnan(acc).all() and np.isnan(eps).all()
    with pytest.raises(mod.SingularPoseError):
        mod.accelerations(x_sing, [1.0, 1.0])
    acc, eps, status = mod.accelerations(np.array([x_sing, [math.pi / 2, math.pi, 0.0, -math.pi / 2]]), [1.0, 1.0])
    assert list(status) == [1, 0] and np.isnan(acc[0]).all() and np.isfinite(acc[1]).all()
    # Failed assembly: crank and rocker pointing apart, the loop cannot close.
    x, status = cmod.solve_position(np.array([math.pi, 0.0]), np.array([0.0, -1.5]), p)
    assert status == 3 and np.isnan(x).all()
    with pytest.raises(mod.AssemblyError):
        mod.solve_position([math.pi, 0.0], [0.0, -1.5])
    x, status = mod.solve_position(np.array([[math.pi, 0.0], [math.pi / 2, math.pi]]), [0.0, -1.5])
    assert list(status) == [3, 0]
    # No inertia: every mass and inertia parameter zero.
    names = list(mod.PARAMETERS)
    p0 = p.copy()
    for k in ("J1A", "m3", "JC3", "J4H"):
        p0[names.index(k)] = 0.0
    acc, eps, status = cmod.accelerations(np.array([math.pi / 2, math.pi, 0.0, -math.pi / 2]), [40.0, 60.0], p0)
    assert status == 2 and np.isnan(acc).all()


def test_folded_build_matches_and_carries_fewer_terms(rng):
    mech = mechanism("paper_fivebar")
    full = _module("paper_fivebar")
    folded = _module("paper_fivebar", "paper_fivebar_folded")
    cfold = load_c(GEN / "paper_fivebar_folded" / "paper_fivebar_folded.c")
    states = random_states(mech, 200, rng)
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    a1, e1, _ = full.accelerations(X, QD)
    a2, e2, _ = folded.accelerations(X, QD)
    a3, e3, _ = cfold.accelerations_batch(X, QD)
    assert rel_err(a2, a1) < 1e-12 and rel_err(a3, a1) < 1e-12
    assert rel_err(e2, e1) < 1e-12
    for fn, ops in folded.OPERATION_COUNTS.items():
        assert ops <= full.OPERATION_COUNTS[fn]
    assert folded.OPERATION_COUNTS["accelerations_driver_chart"] < full.OPERATION_COUNTS["accelerations_driver_chart"]
    text = (GEN / "paper_fivebar_folded" / "paper_fivebar_folded.c").read_text()
    body = text.split("static const int", 1)[1]
    for name in ("mu_crank", "mu_rocker", "J1A", "m3", "JC3", "J4H", "M1", "M4"):
        assert name not in body  # parameters baked in, unit scales gone
    assert "Kb_rod" not in body  # the massless rod carries no inertia term


def test_numpy_functions_take_batches_with_leading_axes(paper, rng):
    mod = _module("paper_fivebar")
    states = random_states(paper, 12, rng)
    X = np.array([s.coords for s in states]).reshape(3, 4, 4)
    QD = np.array([s.rates for s in states]).reshape(3, 4, 2)
    acc, eps, status = mod.accelerations(X, QD)
    assert acc.shape == (3, 4, 2) and eps.shape == (3, 4, 4) and status.shape == (3, 4)
    flat, _, _ = mod.accelerations(X.reshape(12, 4), QD.reshape(12, 2))
    assert np.array_equal(acc.reshape(12, 2), flat)
    H, status = mod.second_partials(X, mod.DEFAULTS)
    assert H.shape == (3, 4, 2, 2, 2)
    assert np.allclose(H, np.swapaxes(H, -1, -2), rtol=0, atol=1e-12)


@pytest.mark.parametrize("target", ["numpy", "c"])
def test_render_context_is_plain_data(target):
    """The templates see plain data only: the context survives a JSON round trip and
    renders the same files from it."""
    import json

    from reducedmech.codegen.context import build_context
    from reducedmech.codegen.render import TARGETS, render

    derived = mechanism("slider_2dof").derive().derived
    ctx = build_context(derived, target, TARGETS[target].printer())
    assert render(target, json.loads(json.dumps(ctx))) == render(target, ctx)
