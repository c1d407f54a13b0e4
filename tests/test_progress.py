"""The progress bar of long steps (a run's integration and reactions, the GIF's frames,
the stages of a derivation, a code generation, a cycle and the benchmark): drawn on a
terminal only, after a few seconds."""

import io
import sys

import numpy as np

from reducedmech.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _shown(stream, monkeypatch, enabled=True, elapsed=10.0):
    monkeypatch.setattr(sys, "stderr", stream)
    bar = Progress(0.0, 1.0, enabled)
    bar.start -= elapsed  # a step that has run this long
    bar.last -= elapsed
    bar.update(0.5)
    bar.close()
    return stream.getvalue()


def test_a_terminal_gets_the_bar(monkeypatch):
    text = _shown(Terminal(), monkeypatch)
    assert text.startswith("\r") and "50.0%" in text and "t = 0.5 s" in text and text.endswith("\n")


def test_a_pipe_or_a_log_gets_nothing(monkeypatch):
    assert _shown(io.StringIO(), monkeypatch) == ""


def test_short_steps_and_quiet_runs_print_nothing(monkeypatch):
    assert _shown(Terminal(), monkeypatch, elapsed=0.0) == ""
    assert _shown(Terminal(), monkeypatch, enabled=False) == ""


def test_the_gif_writer_reports_its_frames(monkeypatch, tmp_path):
    """plots.animate draws its bar over the frames (labelled with the file) on a terminal."""
    import pytest

    pytest.importorskip("matplotlib")
    from reducedmech import plots, progress
    from reducedmech.simulate import simulate

    from conftest import mechanism

    mech = mechanism("fourbar")
    traj = simulate(mech, 0.02, dt=1e-3, progress=False)
    monkeypatch.setattr(progress, "SHOW_AFTER", -1.0)
    stream = Terminal()
    monkeypatch.setattr(sys, "stderr", stream)
    n = plots.animate(mech, traj, tmp_path / "a.gif", frames=5)
    assert n == 5 and (tmp_path / "a.gif").is_file()
    assert "writing a.gif [" in stream.getvalue()


def _forced(monkeypatch, stream):
    """Bars drawn at once (no two-second wait) on ``stream`` as the stderr."""
    from reducedmech import progress

    monkeypatch.setattr(progress, "SHOW_AFTER", -1.0)
    monkeypatch.setattr(progress, "REDRAW", -1.0)
    monkeypatch.setattr(sys, "stderr", stream)


def test_a_stage_reaches_its_end_and_its_inner_stages_draw_nothing(monkeypatch):
    from reducedmech.progress import part, stage, step

    stream = Terminal()
    _forced(monkeypatch, stream)
    with stage("deriving", 3, True):
        step("first order")
        with stage("inner", 5, True):  # a stage inside a stage: the outer bar only
            step("hidden")
        step("second order")
        part(1, 2, "half of it")
        step("mass matrix")
    text = stream.getvalue()
    assert "deriving [" in text and "first order" in text and "half of it" in text and "hidden" not in text
    assert "inner" not in text and "50.0%" in text and "100.0%" in text and text.endswith("\n")
    assert text.count("\n") == 1


def test_a_stage_draws_only_when_asked_and_on_a_terminal(monkeypatch):
    from reducedmech.progress import asked, stage, step

    for stream, enabled, ask, drawn in ((Terminal(), False, False, False), (Terminal(), False, True, True),
                                        (io.StringIO(), True, True, False)):
        _forced(monkeypatch, stream)
        with asked(ask):
            with stage("generating", 2, enabled):
                step("functions")
        assert ("generating [" in stream.getvalue()) is drawn and (stream.getvalue() == "") is not drawn
    step("outside any stage")  # nothing to move: no error


def test_a_line_written_above_the_bar(monkeypatch):
    stream = Terminal()
    _forced(monkeypatch, stream)
    bar = Progress(0, 2, True, label="bench")
    bar.update(1, "fourbar")
    bar.write("fourbar: states, evaluators")
    bar.finish()
    lines = stream.getvalue().split("\n")
    assert lines[0].endswith("fourbar: states, evaluators") and "100.0%" in lines[1]
    log = io.StringIO()  # off a terminal: the line alone, no bar
    _forced(monkeypatch, log)
    bar = Progress(0, 2, True, label="bench")
    bar.update(1)
    bar.write("derivation cost")
    bar.finish()
    assert log.getvalue() == "derivation cost\n"


def _same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_the_numpy_rk4_reports_its_steps_with_the_same_steps(monkeypatch):
    """The NumPy RK4 with its bar drawn (the runtime's step callback) gives the run
    without a bar bit for bit; off a terminal nothing is drawn."""
    from reducedmech.simulate import simulate

    from conftest import mechanism

    mech = mechanism("slider_crank")
    plain = simulate(mech, 0.06, dt=2e-3, backend="numpy", progress=False)
    stream = Terminal()
    _forced(monkeypatch, stream)
    barred = simulate(mech, 0.06, dt=2e-3, backend="numpy")
    text = stream.getvalue()
    assert "simulating [" in text and "100.0%" in text and "t = 0.06 s" in text and text.endswith("\n")
    for name in ("t", "coords", "rates", "accs", "omega", "eps", "T", "V", "work", "residual", "chart"):
        assert _same_bits(getattr(plain, name), getattr(barred, name)), name
    assert (plain.status, plain.n_steps) == (barred.status, barred.n_steps)
    log = io.StringIO()
    _forced(monkeypatch, log)
    simulate(mech, 0.06, dt=2e-3, backend="numpy")
    assert log.getvalue() == ""


def test_the_runtime_rk4_callback_continues_the_same_steps():
    """The runtime's simulate_rk4 with a callback: one call per step, at the step times,
    and the same trajectory bit for bit as without it."""
    from reducedmech.codegen.inmemory import numpy_module

    from conftest import mechanism

    mech = mechanism("fourbar")
    mod = numpy_module(mech)
    st = mech.assemble()
    s = len(mech.model.drivers)
    x0, p = np.array(st.coords), np.array(st.params)
    args = (x0[:s], np.array(st.rates), x0[s:], p, 0.0, 1e-3, 40)
    times = []
    with_cb = mod._runtime.simulate_rk4(mod._MECHANISM, *args, progress=times.append)
    without = mod.simulate_rk4(*args)
    assert len(times) == 40 and np.allclose(times, with_cb[0][1:], rtol=1e-12, atol=0.0)
    for a, b in zip(with_cb, without):
        assert _same_bits(a, b)
