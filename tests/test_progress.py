"""The progress bar of long steps (a run's integration and reactions, the GIF's frames):
drawn on a terminal only, after a few seconds."""

import io
import sys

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
