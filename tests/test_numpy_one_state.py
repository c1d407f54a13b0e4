"""The generated NumPy module's one-state path (plain floats and ``math``) against its
batch path (NumPy arrays): the same program, so the same numbers, statuses and errors,
for every generated function of every committed module, at assembled states, at a dead
centre and at inputs Python's floats refuse (NaN, a division by zero)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from reducedmech.bench.states import random_states
from reducedmech.codegen.render import load_numpy

from conftest import mechanism

GEN = Path(__file__).resolve().parents[1] / "generated"
MODULES = sorted(p.name for p in GEN.iterdir() if (p / f"{p.name}.py").is_file())


def _module(name):
    return load_numpy(GEN / name, name)


def _inputs(x, qd, p, qdd):
    return {"x": x, "qd": qd, "p": p, "qdd": qdd, "xd": np.concatenate([qd, np.linspace(-1, 1, len(x) - len(qd))])}


def _close(a, b):
    """Equal to the last bit, or to 4 units in the last place (math's and NumPy's sin and
    cos may round differently)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    both_nan = np.isnan(a) & np.isnan(b)
    ulp = np.spacing(np.maximum(np.abs(a), np.abs(b)))
    return bool(np.all(both_nan | (a == b) | (np.abs(a - b) <= 4 * ulp)))


@pytest.mark.parametrize("name", MODULES)
def test_one_state_equals_the_batch_path(name, rng):
    mod = _module(name)
    iface = json.loads((GEN / name / f"{name}.json").read_text(encoding="utf-8"))
    base = mechanism(name.replace("_folded", ""))
    st = base.assemble()
    s = len(st.rates)
    p = None if mod.FOLDED else np.array(st.params)
    checked = 0
    for _ in range(8):
        qd = rng.uniform(-8, 8, s)
        x = np.array(st.coords)
        inputs = _inputs(x, qd, p, rng.uniform(-50, 50, s))
        for fname, f in iface["functions"].items():
            if f["runtime"]:
                continue
            args = [inputs[a] for a in f["inputs"]]
            kw = {"t": 0.3} if f["scalars"] else {}
            one = getattr(mod, fname)(*args, **kw)
            batch = getattr(mod, fname)(*[a[None] for a in args], **kw)
            assert len(one) == len(batch)
            for a, b in zip(one[:-1], batch[:-1]):
                assert np.shape(a) == np.shape(b)[1:], fname
                assert _close(a, np.asarray(b)[0]), (fname, a, b)
            assert int(one[-1]) == int(batch[-1][0]) == 0
            checked += 1
    assert checked >= 8 * 12
    # the runtime's one-state entries
    x = np.array(st.coords)
    g = x[s:] + 1e-3
    one = mod.forward(x[:s], qd, g, *([] if mod.FOLDED else [p]))
    batch = mod.forward(x[None, :s], qd[None], g[None], *([] if mod.FOLDED else [p]))
    for a, b in zip(one[:3], batch[:3]):
        assert _close(a, b[0])
    assert np.asarray(one[0]).shape == (len(x),)


@pytest.mark.parametrize("name", ["paper_fivebar", "slider_2dof"])
def test_one_state_errors_match_the_batch_statuses(name):
    mod = _module(name)
    st = mechanism(name).assemble()
    s = len(st.rates)
    p = np.array(st.params)
    x = np.array(st.coords)
    cases = {"nan": np.where(np.arange(len(x)) == 0, np.nan, x), "zeros": np.zeros(len(x))}
    for xs in cases.values():
        for fname in ("accelerations_driver_chart", "reduced", "influence", "accelerations"):
            args = (xs, np.ones(s)) if fname != "influence" else (xs,)
            batch = getattr(mod, fname)(*[a[None] for a in args], p)
            status = int(np.asarray(batch[-1])[0])
            if status == 0:
                one = getattr(mod, fname)(*args, p)
                assert int(one[-1]) == 0 and all(_close(a, np.asarray(b)[0]) for a, b in zip(one[:-1], batch[:-1]))
            else:
                with pytest.raises(mod.SingularPoseError):
                    getattr(mod, fname)(*args, p)
    far = np.array({"paper_fivebar": [0.0, 0.0], "slider_2dof": [0.0, 100.0]}[name])  # the loops cannot close
    with pytest.raises(mod.AssemblyError):
        mod.solve_position(far, x[s:], p)
    status = mod.solve_position(far[None], x[None, s:], p)[1]
    assert int(status[0]) == mod.STATUS_ASSEMBLY_FAILED


def test_one_state_takes_tuples_and_lists():
    mod = _module("paper_fivebar")
    st = mechanism("paper_fivebar").assemble()
    want = mod.accelerations(np.array(st.coords), np.array(st.rates))
    for conv in (tuple, list):
        got = mod.accelerations(conv(st.coords), conv(st.rates))
        assert all(np.array_equal(a, b) for a, b in zip(got, want))


@pytest.mark.parametrize("name", ["paper_fivebar", "paper_fivebar_folded", "slider_2dof", "geared_fivebar"])
def test_one_state_accelerations_equal_the_batch_bit_for_bit(name):
    """At random assembled states the one-state ``accelerations`` and driver-chart kernel
    (plain floats) give the batch path's numbers to the last bit, and the same types:
    the operations are the same wherever math's and NumPy's sine and cosine agree on the
    coordinates (platforms' libraries may round differently; those states are left out)."""
    mod = _module(name)
    states = random_states(mechanism(name.replace("_folded", "")), 30, np.random.default_rng(11))
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    p = () if mod.FOLDED else (np.array(states[0].params),)
    batch = mod.accelerations(X, QD, *p), mod.accelerations_driver_chart(X, QD, *p)
    compared = agreeing = 0
    for i, x in enumerate(X):
        if not all(math.sin(v) == np.sin(v) and math.cos(v) == np.cos(v) for v in x.tolist()):
            continue
        agreeing += 1
        for fn, (acc_b, eps_b, st_b) in zip((mod.accelerations, mod.accelerations_driver_chart), batch):
            if st_b[i] != mod.STATUS_OK:
                continue
            for xs, qds in ((x, QD[i]), (tuple(x), list(QD[i]))):
                acc, eps, st = fn(xs, qds, *p)
                assert type(acc) is type(eps) is np.ndarray and acc.dtype == eps.dtype == np.float64
                assert acc.tobytes() == acc_b[i].tobytes() and eps.tobytes() == eps_b[i].tobytes(), (fn.__name__, i)
                assert type(st) is np.int32 and st == 0
            compared += 1
    if not agreeing:
        pytest.skip("math and NumPy round sine or cosine differently here at every state")
    assert compared >= agreeing  # the driver chart answers at most of these well-conditioned states
