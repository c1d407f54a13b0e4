"""A smoke run of the benchmark (--quick) so the benchmark code keeps working; the
figures themselves are in docs/bench/ from a full run, not asserted here."""

import json

import pytest

from reducedmech.bench.run import BENCH_SPECS, bench_spec, measure, run

from conftest import SPECS


@pytest.mark.slow
def test_quick_benchmark_writes_everything(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # it needs nothing from the working folder
    out = tmp_path / "out"
    results = run(out, quick=True, log=lambda m: None)
    for name in ("results.json", "summary.md", "speed_accuracy.png", "stability.png", "work_precision.png",
                 "derivation.png"):
        assert (out / name).stat().st_size > 500, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    data = json.loads((out / "results.json").read_text())
    assert data["machine"]["cores"] and data["versions"]["numpy"]
    fb = data["mechanisms"]["paper_fivebar"]["evaluators"]
    for label in ("C via cffi, batch call", "NumPy module, batch of 1e3"):
        assert fb[label]["error"]["max"] < 1e-12  # exact against the 50-digit reference
        assert fb[label]["time"]["repeats"] >= 3 and fb[label]["time"]["min"] <= fb[label]["time"]["median"]
    assert any(t["target"].startswith("C, paper five-bar, one state") for t in results["targets"])
    assert "| target |" in (out / "summary.md").read_text()
    for label in ("C, called from C, one state", "C from the drivers, cold guess (position analysis + accelerations), "
                  "from C"):
        assert fb[label]["error"]["max"] < 1e-12 and fb[label]["binding"] == "native"
    for label, v in fb.items():  # every error is finite and says over how many states
        if v.get("error"):
            assert v["error"]["max"] is not None and v["error"]["states"] > 0, label
    for label in ("pinocchio (cut_E), constraintDynamics from C++", "mujoco (E-stiff), mj_forward from C"):
        assert label in fb and ("time" in fb[label] or fb[label]["skipped"])  # timed, or skipped with a reason
    assert all("derive_and_codegen_s" in d and d["peak_rss_bytes"] > 0 for d in data["derivation"])


def test_measure_reports_median_and_minimum():
    calls = []
    res = measure(lambda: calls.append(1), per=1, repeats=5, min_time=1e-4)
    assert res["repeats"] == 5 and res["min"] <= res["median"] and len(calls) >= 7


@pytest.mark.parametrize("name", BENCH_SPECS)
def test_bench_specs_are_the_test_specs(name):
    """The benchmark ships its own copies of these test specs (package data); they must
    stay the same mechanisms as the test suite's."""
    assert bench_spec(name).read_bytes() == (SPECS / f"{name}.toml").read_bytes()


def test_bench_spec_unknown_name():
    with pytest.raises(ValueError, match="unknown benchmark spec"):
        bench_spec("nope")


# -- the benchmark's parts, on tiny state counts ------------------------------------------

def _paper_states(n=12):
    import numpy as np

    from reducedmech import load
    from reducedmech.bench.states import random_states

    mech = load()
    return mech, random_states(mech, n, np.random.default_rng(7))


def test_c_harness_times_warm_and_cold_forward(tmp_path):
    """The C harness (the anchor of every ratio) times the one-state call, the batch and
    forward from a warm and from a cold guess, and hands back their accelerations."""
    import numpy as np

    from reducedmech.bench.charness import time_c
    from reducedmech.codegen.generate import generate_files
    from reducedmech.codegen.inmemory import c_module

    mech, states = _paper_states()
    for name, text in generate_files(mech, "c").items():
        (tmp_path / name).write_text(text)
    c_path = next(p for p in tmp_path.glob("*.c") if not p.name.endswith("_ext.c"))
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    cold = np.array(mech.assemble().coords[2:])
    res = time_c(c_path, X, QD, reps=3, cold=cold)
    for key in ("single", "batch", "forward", "forward_cold", "floor"):
        assert 0 < res[key]["min"] <= res[key]["median"], key
    want, _, _ = c_module(mech).accelerations_batch(X, QD, np.array(states[0].params))
    assert np.allclose(res["acc"], want, rtol=1e-13, atol=0)
    for key in ("forward", "forward_cold"):
        assert np.all(res[f"status_{key}"] == 0)
        assert np.allclose(res[f"acc_{key}"], want, rtol=1e-9, atol=0)


def test_errors_only_over_the_states_evaluated():
    import numpy as np

    from reducedmech.bench.run import _errors

    exact = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    e = _errors(exact[:2] * (1 + 1e-12), exact)  # two states evaluated of three
    assert e["states"] == 2 and e["nonfinite"] == 0 and np.isfinite(e["max"]) and e["max"] < 2e-12
    bad = exact.copy()
    bad[1] = np.nan  # a failed state is counted apart, not an inf maximum
    e = _errors(bad, exact)
    assert e["states"] == 3 and e["nonfinite"] == 1 and e["max"] == 0.0


def _fake_results(peer_native=True):
    t = lambda us: {"time": {"median": us * 1e-6, "min": us * 1e-6, "repeats": 3}}  # noqa: E731
    evs = {"C, called from C, one state": {**t(0.1), "anchor": True, "binding": "native",
                                           "error": {"max": 1e-15, "median": 1e-16, "states": 5, "nonfinite": 0}},
           "C, called from C, batch": {**t(0.1), "binding": "native"},
           "C from the drivers (position analysis + accelerations), from C": {**t(0.3), "binding": "native"},
           "C from the drivers, cold guess (position analysis + accelerations), from C": {**t(0.5),
                                                                                          "binding": "native"},
           "trig floor (sin, cos of every coordinate), C": {**t(0.05), "binding": "native"},
           "C via cffi, batch call": {**t(0.4), "binding": "python"},  # must not be the anchor
           "pinocchio (cut_E, loop)": {**t(3.0), "peer": True, "binding": "python"}}
    if peer_native:
        evs["pinocchio (cut_E), constraintDynamics from C++"] = {**t(2.0), "peer": True, "binding": "native"}
    else:
        evs["pinocchio (cut_E), constraintDynamics from C++"] = {"skipped": "no compiler", "peer": True}
    return {"mechanisms": {"paper_fivebar": {"evaluators": evs, "states": 5, "reference_states": 5}},
            "derivation": []}


def test_targets_are_anchored_on_the_c_called_from_c():
    from reducedmech.bench.summary import targets

    rows = {t["target"]: t for t in targets(_fake_results())}
    pin = next(t for k, t in rows.items() if k.startswith("pinocchio"))
    assert "C++" in pin["target"] and abs(pin["value"] - 20.0) < 1e-9 and pin["met"]  # 2.0 us / 0.1 us
    cold = rows["C from the drivers, cold guess / trig floor, paper five-bar"]
    assert abs(cold["value"] - 10.0) < 1e-9 and cold["met"] is False
    # without the C++ route: the Python one, and the skip's reason, are said
    pin = next(t for k, t in ((t["target"], t) for t in targets(_fake_results(False))) if k.startswith("pinocchio"))
    assert "loop" in pin["target"] and "no compiler" in pin["note"] and abs(pin["value"] - 30.0) < 1e-9


def test_targets_of_the_calls_from_python_and_from_the_shell():
    from reducedmech.bench.summary import EXT_ARRAYS, EXT_TUPLES, NUMPY_ONE, _cli_section, targets

    r = _fake_results()
    t = lambda us: {"time": {"median": us * 1e-6, "min": us * 1e-6, "repeats": 3}}  # noqa: E731
    evs = r["mechanisms"]["paper_fivebar"]["evaluators"]
    evs.update({EXT_TUPLES: t(0.4), EXT_ARRAYS: t(1.2), NUMPY_ONE: t(3.0)})
    r["mechanisms"]["fourbar"] = {"evaluators": {
        "trig floor (sin, cos of every coordinate), C": t(0.05),
        "C from the drivers, cold guess (position analysis + accelerations), from C": t(0.14)}}
    r["cli"] = {"solve": {"command": "reducedmech solve paper_fivebar", "cold_s": 3.0, "warm_replayed_s": 0.2,
                          "warm_new_set_s": 0.7, "repeats": 3},
                "simulate": [{"example": "fourbar", "command": "reducedmech simulate fourbar", "cold_s": 9.0,
                              "warm_s": 0.9, "integration_cpu_s": 0.002, "warm_beyond_integration_s": 0.898,
                              "exit_code": 0, "repeats": 3},
                             {"example": "slider_2dof", "command": "reducedmech simulate slider_2dof", "cold_s": 9.0,
                              "warm_s": 1.3, "integration_cpu_s": 0.2, "warm_beyond_integration_s": 1.1,
                              "exit_code": 0, "repeats": 3}]}
    rows = {row["target"]: row for row in targets(r)}
    ext = rows[f"{EXT_TUPLES}, paper five-bar"]
    assert ext["met"] and abs(ext["value"] - 0.4) < 1e-9
    assert rows[f"{EXT_ARRAYS}, paper five-bar"]["met"] is False
    assert rows[f"{NUMPY_ONE}, paper five-bar"]["met"]
    four = rows["C from the drivers, cold guess / trig floor, four-bar"]
    assert abs(four["value"] - 2.8) < 1e-9 and four["met"]
    pin = next(v for k, v in rows.items() if k.startswith("Pinocchio's Python binding"))
    assert abs(pin["value"] - 7.5) < 1e-9 and pin["met"]  # 3.0 us / 0.4 us
    assert next(v for k, v in rows.items() if k.startswith("reducedmech solve"))["met"]
    sim = next(v for k, v in rows.items() if k.startswith("reducedmech simulate"))
    assert sim["note"] == "slider_2dof" and sim["met"] is False  # the worst example decides
    text = "\n".join(_cli_section(r["cli"]))
    assert "replayed" in text and "| `reducedmech simulate slider_2dof` | 9.00 s | 1.30 s | 1.10 s |" in text


def test_summary_reports_skipped_rows_with_their_reason():
    from reducedmech.bench.summary import _evaluator_table

    lines = _evaluator_table(_fake_results(False)["mechanisms"]["paper_fivebar"], 1e-7)
    assert any("skipped" in ln and "no compiler" in ln for ln in lines)
    assert any(ln.startswith("| **C, called from C, one state**") for ln in lines)


def test_derivation_in_a_fresh_process():
    from reducedmech.bench.derivation import measure_child

    d = measure_child("reducedmech", "fourbar", timeout=300)
    assert d["finished"], d
    assert d["cache_enabled"] is False  # derived from scratch, whatever the cache holds
    assert d["phases"]["derive"] > 0 and d["phases"]["codegen"] > 0 and d["ops"] > 0
    assert 10 * 2**20 < d["peak_rss_bytes"] < 4 * 2**30


def test_derivation_timeout_is_reported_not_waited_for():
    from reducedmech.bench.derivation import measure_child

    d = measure_child("kane", "stacked:6", timeout=0.3)
    assert not d["finished"] and d["error"] == "did not finish in 0.3 s" and d["wall_s"] < 30


def test_kane_route_includes_count_ops_and_lambdify():
    from reducedmech.bench.derivation import measure_child

    d = measure_child("kane", "fourbar", timeout=300)
    assert d["finished"], d
    assert set(d["phases"]) == {"kanes_equations", "count_ops", "lambdify"} and d["ops"] > 0


@pytest.mark.parametrize("peer", ["pinocchio", "mujoco"])
def test_native_peer_harness(peer):
    """The peers from C++ / C: same model and states as their Python routes, so the same
    accelerations. Skipped only where the peer's package is not installed; with it
    installed, a harness that cannot build fails here."""
    import numpy as np

    from reducedmech.bench.peers import _common, mujoco_peer, native, pinocchio_peer

    mod = pinocchio_peer if peer == "pinocchio" else mujoco_peer
    ok, why = mod.available()
    if not ok:
        pytest.skip(why)
    S = _common.random_states(6, seed=3)
    if peer == "pinocchio":
        res = native.time_pinocchio_cpp(S, reps=3)
        want = pinocchio_peer.accelerations(pinocchio_peer.build(variant="cut_E"), S)
    else:
        res = native.time_mujoco_c(S, reps=3)
        want = mujoco_peer.accelerations_loop(mujoco_peer.build(variant="E-stiff"), S)
    assert res["acc"].shape == (6, 2) and np.allclose(res["acc"], want, rtol=1e-10, atol=1e-10)
    assert 0 < res["time"]["min"] <= res["time"]["median"] and "per state" in res["includes"]
