"""Numeric functions kept in the cache as source (reducedmech.compiled): a warm process
gets the same function without lambdify, bit for bit; a corrupt entry is rebuilt; a
function that reads a global of the building process only is not stored."""

import numpy as np
import pytest
import sympy as sp

import reducedmech
from reducedmech import cache, compiled, points


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("REDUCEDMECH_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("REDUCEDMECH_NO_CACHE", raising=False)
    return tmp_path / "cache"


def _entries(store):
    return sorted((store / "code").glob("*.entry")) if (store / "code").is_dir() else []


def _no_lambdify(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("lambdify called on a warm cache")

    monkeypatch.setattr(sp, "lambdify", refuse)


def test_a_warm_point_evaluator_is_the_same_function_without_lambdify(store, monkeypatch):
    cold = reducedmech.load("slider_2dof")
    f_cold = points.evaluator(cold)
    rng = np.random.default_rng(3)
    n = len(cold.chain.coords)
    X, XD, XDD = (rng.normal(size=(50, n)) for _ in range(3))
    p = cold.parameter_vector()
    expect = f_cold(X, XD, XDD, p)
    _no_lambdify(monkeypatch)
    warm = reducedmech.load("slider_2dof")  # another model object: found by its content
    got = points.evaluator(warm)(X, XD, XDD, p)
    for a, b in zip(expect, got):
        assert np.array_equal(a, b)


def test_a_warm_solve_prints_nothing_new_and_agrees_bit_for_bit(store, monkeypatch):
    first = reducedmech.load("paper_fivebar")
    st = first.assemble()
    expect = first.derive().evaluate(st)
    poses = first.body_poses(st)
    _no_lambdify(monkeypatch)
    monkeypatch.setattr("reducedmech.numeric._source", lambda *a: (_ for _ in ()).throw(AssertionError("printed")))
    again = reducedmech.load("paper_fivebar")
    st2 = again.assemble()
    assert st2 == st
    got = again.derive().evaluate(st2)
    assert got.accelerations == expect.accelerations and got.mu == expect.mu and got.Jstar == expect.Jstar
    assert again.body_poses(st2) == poses


def test_a_corrupt_entry_is_rebuilt(store):
    model = reducedmech.load("fourbar").model
    x = sp.Symbol("x", real=True)
    build = lambda: ((x,), [sp.sin(x) ** 2])  # noqa: E731
    f = compiled.lambdified(model, "test.sin2", build)
    [entry] = [e for e in _entries(store)]
    data = entry.read_bytes()
    entry.write_bytes(data[:-3] + b"xyz")
    g = compiled.lambdified(model, "test.sin2", build)
    assert g(0.7) == f(0.7) == [np.sin(0.7) ** 2]
    assert cache.read("code", entry.name[:-len(".entry")]) is not None  # a whole entry again


def test_a_function_of_a_foreign_global_is_used_not_stored(store):
    model = reducedmech.load("fourbar").model
    secret = object()

    def build():
        return "def _f(a):\n    return [a, SECRET]\n", "_f", {"SECRET": secret}

    f = compiled.from_source(model, "test.foreign", [], build)
    assert f(1.0) == [1.0, secret]
    assert not _entries(store)


def test_keys_tell_models_and_names_apart(store):
    a, b = reducedmech.load("fourbar").model, reducedmech.load("slider_crank").model
    assert compiled._key(a, "n", []) != compiled._key(b, "n", [])
    assert compiled._key(a, "n", []) != compiled._key(a, "m", [])
    assert compiled._key(a, "n", ["lambdify", "math", False]) != compiled._key(a, "n", ["lambdify", "numpy", False])
    assert cache.model_content(a) == cache.model_content(reducedmech.load("fourbar").model)
