"""The bars of the long steps beyond the run: a derivation's phases, the code
generation's, a cycle's poses, the benchmark's phases and the command line's (drawn
on a terminal only; from the library only when asked)."""

import io

import numpy as np
from test_progress import Terminal, _forced

from conftest import mechanism


def _bar_done(text, label):
    """The bar labelled ``label`` was drawn and reached its end, on one line that ends."""
    return f"{label} [" in text and "100.0%" in text and text.endswith("\n") and f"{label} [{'#' * 30}]" in text


def test_a_derivation_draws_its_phases_when_asked_only(monkeypatch):
    from reducedmech.dynamics import derive

    model = mechanism("fourbar").model
    stream = Terminal()
    _forced(monkeypatch, stream)
    derive(model, progress=True)
    text = stream.getvalue()
    assert _bar_done(text, "deriving") and "influence coefficients" in text and "mass matrix" in text
    quiet = Terminal()
    _forced(monkeypatch, quiet)
    derive(model)  # the library's default: no bar
    log = io.StringIO()
    _forced(monkeypatch, log)
    derive(model, progress=True)  # off a terminal: none
    assert quiet.getvalue() == "" and log.getvalue() == ""


def test_the_code_generation_draws_its_phases_and_functions(monkeypatch):
    from reducedmech.codegen.generate import _render_files
    from reducedmech.progress import asked

    mech = mechanism("fourbar")
    log = io.StringIO()
    _forced(monkeypatch, log)
    with asked():
        plain = _render_files(mech, "numpy", False)
    assert log.getvalue() == ""  # off a terminal: nothing
    stream = Terminal()
    _forced(monkeypatch, stream)
    with asked():
        drawn = _render_files(mech, "numpy", False)
    text = stream.getvalue()
    assert drawn == plain
    assert _bar_done(text, "generating numpy") and "numpy: functions" in text and "accelerations" in text
    assert "numpy: rendering" in text and text.count("\n") == 1  # the tree's derivation inside draws no bar


def test_a_cycle_draws_its_poses_and_gives_the_same_numbers(monkeypatch):
    from reducedmech.design import cycle

    mech = mechanism("fourbar")
    plain = cycle(mech, points=24)
    stream = Terminal()
    _forced(monkeypatch, stream)
    drawn = cycle(mech, points=24, progress=True)
    assert _bar_done(stream.getvalue(), "cycle")
    for name in ("Jstar", "tau", "cond", "indicator"):
        assert np.array_equal(getattr(plain, name), getattr(drawn, name)), name
    log = io.StringIO()
    _forced(monkeypatch, log)
    cycle(mech, points=24, progress=True)
    assert log.getvalue() == ""


def test_the_benchmark_moves_its_bar_over_its_phases(monkeypatch, tmp_path):
    """bench.run: a line per phase (in the log) and, on a terminal, the bar over them."""
    from reducedmech.bench import run as bench

    def fake(out, quick, log):
        for k in range(bench.PHASES):
            log.phase(f"phase {k}")
            log("  a line within it")
        return {"phases": bench.PHASES}

    monkeypatch.setattr(bench, "_run", fake)
    for stream, drawn in ((Terminal(), True), (io.StringIO(), False)):
        _forced(monkeypatch, stream)
        lines = []
        assert bench.run(tmp_path, quick=True, log=lines.append, progress=True) == {"phases": bench.PHASES}
        assert lines[0] == "phase 0" and lines[-2] == f"phase {bench.PHASES - 1}" and len(lines) == 2 * bench.PHASES
        assert _bar_done(stream.getvalue(), "bench") is drawn and (stream.getvalue() == "") is not drawn


def test_the_command_line_draws_on_stderr_only(monkeypatch, capsys, tmp_path):
    """``reducedmech solve``: its bars on a terminal's stderr, none in its stdout; none
    on a stderr that is a log. (A cache of its own: a stored answer would be replayed.)"""
    from reducedmech.cli import main

    monkeypatch.setenv("REDUCEDMECH_CACHE", str(tmp_path / "cache"))
    stream = Terminal()
    _forced(monkeypatch, stream)
    assert main(["solve", "fourbar"]) == 0
    out = capsys.readouterr().out
    assert _bar_done(stream.getvalue(), "solving") and "\r" not in out and "accelerations" in out
    log = io.StringIO()
    _forced(monkeypatch, log)
    assert main(["solve", "fourbar"]) == 0
    assert log.getvalue() == "" and "\r" not in capsys.readouterr().out
