"""reducedmech.io: atomic writes, the registry of live temporaries, the sweep of the
temporaries of killed writers, and the writers of CSV, JSON, NPZ and PNG."""

import csv
import json
import os
import signal
import stat
import subprocess
import sys

import numpy as np
import pytest

from reducedmech import io


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_write_atomic_text_and_bytes(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    io.write_atomic(target, "one\ntwo\n")
    assert target.read_bytes() == b"one\ntwo\n"
    io.write_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~_umask()  # not mkstemp's 0600
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.txt"]
    assert io.live_temporaries() == []


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with io.atomic_path(target) as tmp:
            tmp.write_text("half")
            assert tmp.name.startswith(f".a.txt{io.TEMP_MARK}{os.getpid()}-")
            assert tmp in io.live_temporaries()
            raise RuntimeError("writer failed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    assert io.live_temporaries() == []


def test_temporary_path_is_registered_until_committed(tmp_path):
    tmp = io.temporary_path(tmp_path / "movie.gif", suffix=".gif")
    assert tmp.name.endswith(".gif") and tmp.is_file() and tmp in io.live_temporaries()
    tmp.write_bytes(b"GIF89a;")
    io.commit(tmp, tmp_path / "movie.gif")
    assert (tmp_path / "movie.gif").read_bytes() == b"GIF89a;"
    assert io.live_temporaries() == []


def test_remove_live_temporaries(tmp_path):
    a = io.temporary_path(tmp_path / "a.csv")
    b = io.temporary_path(tmp_path / "b.csv")
    b.unlink()  # already gone: not reported, still forgotten
    assert io.remove_live_temporaries() == [a]
    assert list(tmp_path.iterdir()) == [] and io.live_temporaries() == []


def test_sweep_removes_only_the_temporaries_of_dead_writers(tmp_path):
    dead = _dead_pid()
    stale = tmp_path / f".trajectory.csv{io.TEMP_MARK}{dead}-abc"
    stale.write_text("half")
    other_stale = tmp_path / f".other.png{io.TEMP_MARK}{dead}-def"
    other_stale.write_text("half")
    mine = tmp_path / f".x.csv{io.TEMP_MARK}{os.getpid()}-ghi"  # this process: alive
    mine.write_text("in use")
    plain = tmp_path / "result.csv"
    plain.write_text("keep")
    not_hidden = tmp_path / f"y{io.TEMP_MARK}{dead}-jkl"  # not our pattern (no leading dot)
    not_hidden.write_text("keep")
    assert io.sweep_stale(tmp_path, target="trajectory.csv") == [stale]
    assert io.sweep_stale(tmp_path) == [other_stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, plain.name, not_hidden.name])
    assert io.sweep_stale(tmp_path / "missing") == []


def test_csv_json_npz_round_trip(tmp_path):
    t = np.linspace(0.0, 1.0, 7)
    cols = {"t": t, "x": np.sin(t) / 3}
    io.write_csv(tmp_path / "a.csv", cols)
    with open(tmp_path / "a.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["x"]) for r in rows] == list(np.sin(t) / 3)  # 17 digits: exact round trip
    io.write_json(tmp_path / "a.json", {"v": [1.5, float("nan")]})
    back = json.loads((tmp_path / "a.json").read_text())
    assert back["v"][0] == 1.5 and np.isnan(back["v"][1])
    io.write_npz(tmp_path / "a.npz", t=t, name="x")
    with np.load(tmp_path / "a.npz") as npz:
        assert np.array_equal(npz["t"], t) and str(npz["name"]) == "x"


def test_save_figure_writes_a_whole_png(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    FigureCanvasAgg(fig)
    fig.subplots().plot([0, 1], [1, 0])
    io.save_figure(fig, tmp_path / "a.png")
    data = (tmp_path / "a.png").read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]


def test_install_signal_cleanup_puts_the_handlers_back():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    restore = io.install_signal_cleanup()
    assert signal.getsignal(signal.SIGTERM) is not before[1]
    restore()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
