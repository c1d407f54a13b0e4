"""A smoke run of the benchmark (--quick) so the benchmark code keeps working; the
figures themselves are in docs/bench/ from a full run, not asserted here."""

import json

import pytest

from reducedmech.bench.run import measure, run


@pytest.mark.slow
def test_quick_benchmark_writes_everything(tmp_path):
    results = run(tmp_path, quick=True, log=lambda m: None)
    for name in ("results.json", "summary.md", "speed_accuracy.png", "stability.png", "work_precision.png",
                 "derivation.png"):
        assert (tmp_path / name).stat().st_size > 500, name
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["machine"]["cores"] and data["versions"]["numpy"]
    fb = data["mechanisms"]["paper_fivebar"]["evaluators"]
    for label in ("C via cffi, batch call", "NumPy module, batch of 1e3"):
        assert fb[label]["error"]["max"] < 1e-12  # exact against the 50-digit reference
        assert fb[label]["time"]["repeats"] >= 3 and fb[label]["time"]["min"] <= fb[label]["time"]["median"]
    assert any(t["target"].startswith("C, paper five-bar, one state") for t in results["targets"])
    assert "| target |" in (tmp_path / "summary.md").read_text()


def test_measure_reports_median_and_minimum():
    calls = []
    res = measure(lambda: calls.append(1), per=1, repeats=5, min_time=1e-4)
    assert res["repeats"] == 5 and res["min"] <= res["median"] and len(calls) >= 7
