"""Answers replayed from the cache (reducedmech.cli.replay): a repeated ``solve`` prints
what the first printed, without SymPy; any change of its inputs is a new answer; a
corrupt entry is removed and never printed; a run that warned is not stored."""

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from reducedmech import cache
from reducedmech.cli import main, replay
from reducedmech.spec import bundled_spec

#: Runs ``main`` on the arguments and says on stderr whether SymPy was imported.
PROBE = ("import sys; from reducedmech.cli import main; code = main(sys.argv[1:]); "
         "print('SYMPY' if 'sympy' in sys.modules else 'NO-SYMPY', file=sys.stderr); sys.exit(code)")


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("REDUCEDMECH_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("REDUCEDMECH_NO_CACHE", raising=False)
    return tmp_path / "cache"


def _run(store, *args, env=None):
    env = {**os.environ, "REDUCEDMECH_CACHE": str(store), **(env or {})}
    return subprocess.run([sys.executable, "-c", PROBE, *args], env=env, capture_output=True, text=True, timeout=300)


def _answers(store):
    return sorted((store / "answer").glob("*.entry")) if (store / "answer").is_dir() else []


def test_a_repeated_solve_is_replayed_without_sympy(store, tmp_path):
    spec = tmp_path / "five.toml"
    shutil.copyfile(str(bundled_spec("paper_fivebar")), spec)
    first = _run(store, "solve", str(spec), "--set", "M1=150")
    assert first.returncode == 0 and first.stderr.strip() == "SYMPY", first.stderr
    again = _run(store, "solve", str(spec), "--set", "M1=150")
    assert again.returncode == 0 and again.stderr.strip() == "NO-SYMPY"
    assert again.stdout == first.stdout
    assert len(_answers(store)) == 1


def test_every_input_is_part_of_the_key(store, tmp_path):
    """Another --set value, another flag, an edited spec: each derives its own answer,
    and the answers differ where the inputs make them differ."""
    spec = tmp_path / "five.toml"
    shutil.copyfile(str(bundled_spec("paper_fivebar")), spec)
    base = _run(store, "solve", str(spec), "--json")
    other = _run(store, "solve", str(spec), "--json", "--set", "M1=150")
    assert base.stderr.strip() == other.stderr.strip() == "SYMPY"
    assert json.loads(base.stdout)["accelerations"] != json.loads(other.stdout)["accelerations"]
    text = spec.read_text(encoding="utf-8")
    assert "M1 = 200" in text
    spec.write_text(text.replace("M1 = 200", "M1 = 150"), encoding="utf-8")
    edited = _run(store, "solve", str(spec), "--json")
    assert edited.stderr.strip() == "SYMPY"  # not the stored answer of the old file
    assert json.loads(edited.stdout)["accelerations"] == json.loads(other.stdout)["accelerations"]
    assert len(_answers(store)) == 3


def test_a_corrupt_answer_is_removed_and_never_printed(store):
    first = _run(store, "solve", "fourbar")
    [entry] = _answers(store)
    data = entry.read_bytes()
    entry.write_bytes(data.replace(b"fourbar", b"FOURBAR"))  # digest no longer matches
    again = _run(store, "solve", "fourbar")
    assert again.stderr.strip() == "SYMPY" and again.stdout == first.stdout
    [entry] = _answers(store)
    assert entry.read_bytes() == data  # rebuilt by the run


def test_an_entry_that_validates_but_is_no_answer_is_dropped(store):
    k = replay.key(["solve", "fourbar"])
    cache.write("answer", k, b'{"format": 1, "code": 2, "stdout": "forged"}')
    assert replay.lookup(k) is None
    assert not _answers(store)


def test_what_is_not_replayed(store, monkeypatch):
    assert replay.key(["solve", "fourbar", "--help"]) is None
    assert replay.key(["solve", "fourbar", "paper_fivebar"]) is None
    assert replay.key(["solve", "--set"]) is None
    assert replay.key(["solve", "no/such/spec.toml"]) is None
    assert replay.key(["simulate", "fourbar"]) is None
    assert replay.key(["solve", "fourbar", "--set=M1=1"]) == replay.key(["solve", "fourbar", "--set", "M1=1"])
    monkeypatch.setenv("REDUCEDMECH_NO_CACHE", "1")
    assert replay.key(["solve", "fourbar"]) is None


def test_a_run_that_fails_or_writes_to_stderr_is_not_stored(store, capsys):
    assert main(["solve", "fourbar", "--set", "nope=1"]) == 2
    assert not _answers(store)
    with replay.recording(replay.key(["solve", "fourbar"])) as rec:
        print("an answer")
        print("a warning", file=sys.stderr)
        rec.store(0)
    assert not _answers(store)
    assert capsys.readouterr().out == "an answer\n"  # the streams still reach the user


def test_in_process_replay_prints_the_same(store, capsys):
    assert main(["solve", "slider_crank", "--json"]) == 0
    first = capsys.readouterr().out
    assert len(_answers(store)) == 1
    assert main(["solve", "slider_crank", "--json"]) == 0
    assert capsys.readouterr().out == first


def test_cache_info_counts_answers(store, capsys):
    assert main(["solve", "fourbar"]) == 0
    capsys.readouterr()
    assert main(["cache", "info", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kinds"]["answer"]["entries"] == 1
    assert main(["cache", "clear"]) == 0
    assert "1 replayed answers" in capsys.readouterr().out
    assert not Path(store / "answer").exists() or not _answers(store)


def test_a_spec_from_a_pipe_is_read_by_the_command_alone(store, tmp_path):
    fifo = tmp_path / "spec.fifo"
    os.mkfifo(fifo)
    assert replay.key(["solve", str(fifo)]) is None  # returns at once: the pipe is not read


def test_a_spec_edited_during_the_run_stores_no_answer(store, tmp_path, monkeypatch, capsys):
    spec = tmp_path / "five.toml"
    shutil.copyfile(str(bundled_spec("paper_fivebar")), spec)
    import reducedmech.cli as cli

    real = cli.run_command

    def edit_then_run(args):
        code = real(args)
        spec.write_text(spec.read_text(encoding="utf-8").replace("M1 = 200", "M1 = 150"), encoding="utf-8")
        return code

    monkeypatch.setattr(cli, "run_command", edit_then_run)
    assert main(["solve", str(spec)]) == 0
    assert not _answers(store)


def test_a_progress_bar_is_drawn_past_the_recording(store, monkeypatch, capsys):
    from reducedmech.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    k = replay.key(["solve", "fourbar"])
    with replay.recording(k) as rec:
        bar = Progress(0.0, 1.0, True, label="solving")
        bar.start -= 10.0  # long enough to be drawn
        bar.update(0.5)
        bar.close()
        print("the answer")
        rec.store(0)
    assert "50.0%" in term.getvalue()  # the user saw the bar
    assert replay.lookup(k).stdout == "the answer\n"  # the answer holds no bar
