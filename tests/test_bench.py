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
