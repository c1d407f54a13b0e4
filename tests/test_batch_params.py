"""Per-state parameters in the batch entry points: ``accelerations_batch`` and
``forward_batch`` with a parameter row per state (C ``p_stride`` = N_PARAMS, through cffi
and the CPython extension; the NumPy module's functions broadcast a leading axis of p)
equal a loop of single-state calls with each row's parameters, to the last bit."""

from pathlib import Path

import numpy as np
import pytest

from reducedmech.codegen.cload import load_c
from reducedmech.codegen.extension import load_extension

from conftest import mechanism

GEN = Path(__file__).resolve().parents[1] / "generated"


@pytest.fixture(scope="module")
def fourbar():
    c = GEN / "fourbar" / "fourbar.c"
    import importlib.util

    spec = importlib.util.spec_from_file_location("fourbar_gen_np", GEN / "fourbar" / "fourbar.py")
    npmod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(npmod)
    return load_c(c), load_extension(c), npmod


def _designs(rng, n=40):
    """n parameter rows around the defaults (crank and rocker lengths, masses, loads) and
    n crank angles over a turn, with the spec's guess."""
    mech = mechanism("fourbar")
    st = mech.assemble()
    P = np.tile(np.array(st.params), (n, 1))
    P[:, 0] *= rng.uniform(0.7, 1.2, n)     # a
    P[:, 2] *= rng.uniform(0.9, 1.1, n)     # c
    P[:, 10] *= rng.uniform(0.5, 2.0, n)    # m3
    P[:, 13] *= rng.uniform(-1.0, 1.0, n)   # FPx
    drivers = rng.uniform(0.0, 2 * np.pi, (n, 1))
    qd = rng.uniform(-20.0, 20.0, (n, 1))
    guess = np.tile(np.array(st.coords[1:]), (n, 1))
    return P, drivers, qd, guess


def test_c_batches_with_a_parameter_row_per_state(fourbar, rng):
    cmod, _, _ = fourbar
    P, drv, qd, guess = _designs(rng)
    x, acc, eps, st = cmod.forward_batch(drv, qd, guess, P)
    assert np.all(st == 0)
    fwd = cmod.fn("forward")
    for k in range(len(P)):
        xk, ak, ek = np.empty(3), np.empty(1), np.empty(3)
        pk = np.ascontiguousarray(P[k])
        sk = fwd(*[cmod._ptr(np.ascontiguousarray(a)) for a in (drv[k], qd[k], guess[k], pk)], cmod._ptr(xk),
                 cmod._ptr(ak), cmod._ptr(ek))
        assert sk == st[k] and xk.tobytes() == x[k].tobytes() and ak.tobytes() == acc[k].tobytes()
        assert ek.tobytes() == eps[k].tobytes()
    a2, e2, s2 = cmod.accelerations_batch(x, qd, P)
    for k in range(len(P)):
        ak, ek, sk = cmod.accelerations(x[k], qd[k], P[k])
        assert sk == s2[k] and ak.tobytes() == a2[k].tobytes() and ek.tobytes() == e2[k].tobytes()
    # One vector (stride 0) is still one set for every state.
    a3, _, _ = cmod.accelerations_batch(x, qd, P[0])
    a4, _, _ = cmod.accelerations_batch(x, qd, np.tile(P[0], (len(P), 1)))
    assert a3.tobytes() == a4.tobytes()
    with pytest.raises(ValueError, match="expected"):
        cmod.accelerations_batch(x, qd, P[:3])


def test_extension_batches_with_a_parameter_row_per_state(fourbar, rng):
    cmod, ext, _ = fourbar
    P, drv, qd, guess = _designs(rng)
    n = len(P)
    xs, acc, eps, st = np.empty((n, 3)), np.empty((n, 1)), np.empty((n, 3)), np.empty(n, dtype=np.intc)
    assert ext.forward_batch(drv, qd, guess, P, xs, acc, eps, st) == 0
    xc, ac, ec, sc = cmod.forward_batch(drv, qd, guess, P)
    assert xs.tobytes() == xc.tobytes() and acc.tobytes() == ac.tobytes() and np.array_equal(st, sc)
    for k in range(n):
        x, a, e = ext.forward(drv[k], qd[k], guess[k], P[k])
        assert tuple(xs[k]) == x and tuple(acc[k]) == a and tuple(eps[k]) == e
    acc2 = np.empty((n, 1))
    assert ext.accelerations_batch(xs, qd, P, acc2, eps, st) == 0
    for k in range(n):
        assert (acc2[k, 0],) == ext.accelerations(xs[k], qd[k], P[k])[0]
    # One row, a tuple or None: one set for all; another number of rows is refused.
    one = np.empty((n, 1))
    ext.accelerations_batch(xs, qd, P[:1], one, eps, st)
    ref = np.empty((n, 1))
    ext.accelerations_batch(xs, qd, tuple(P[0]), ref, eps, st)
    assert one.tobytes() == ref.tobytes()
    with pytest.raises(ValueError, match="rows of parameters"):
        ext.accelerations_batch(xs, qd, P[:2], one, eps, st)


def test_numpy_module_broadcasts_a_parameter_row_per_state(fourbar, rng):
    cmod, _, npmod = fourbar
    P, drv, qd, guess = _designs(rng)
    x, acc, eps, st = npmod.forward(drv, qd, guess, P)
    assert np.all(st == 0)
    for k in range(len(P)):
        xk, ak, ek, sk = npmod.forward(drv[k:k + 1], qd[k:k + 1], guess[k:k + 1], P[k])
        assert xk.tobytes() == x[k:k + 1].tobytes() and ak.tobytes() == acc[k:k + 1].tobytes()
    a, e, s = npmod.accelerations(x, qd, P)
    for k in range(len(P)):
        ak, ek, sk = npmod.accelerations(x[k:k + 1], qd[k:k + 1], P[k])
        assert ak.tobytes() == a[k:k + 1].tobytes() and ek.tobytes() == e[k:k + 1].tobytes()
    xc, _, _, _ = cmod.forward_batch(drv, qd, guess, P)
    assert np.allclose(x, xc, rtol=0, atol=1e-12)
