"""Outputs appear complete or not at all, whenever a run is stopped.

``reducedmech generate`` and ``reducedmech simulate`` are killed (SIGKILL: no chance to
clean up) at 20 random times each across the duration of a complete run, measured
first. Every file then visible in the output folder (names not starting with '.') must
be complete: the same bytes as the complete run's, and whole by its own format (Python
that compiles, C ending with its closing line, CSV with every row, an NPZ that loads,
PNG and GIF with their trailers). A following run of the same command removes the
temporaries a killed run left. SIGTERM and SIGINT remove the live temporaries at once,
print one line and exit with 143 and 130.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from reducedmech.io import TEMP_MARK

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("interrupt")

COMMANDS = {
    "generate": ["generate", "fourbar", "--target", "all", "--out"],
    "simulate": ["simulate", "fourbar", "--t-end", "0.05", "--out"],
}
#: Rows of trajectory.csv for --t-end 0.05 at the default step 1e-3: t = 0, 0.001, ..., 0.05.
ROWS = 51
KILLS = 20
SEED = 20240611


def _start(command, out, cwd):
    return subprocess.Popen([sys.executable, "-m", "reducedmech.cli", *COMMANDS[command], str(out)], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _complete_run(command, out, cwd):
    t0 = time.perf_counter()
    proc = _start(command, out, cwd)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return time.perf_counter() - t0


def _visible(out):
    return sorted(p for p in Path(out).iterdir() if not p.name.startswith(".")) if Path(out).is_dir() else []


def _temporaries(out):
    return sorted(p.name for p in Path(out).iterdir() if TEMP_MARK in p.name) if Path(out).is_dir() else []


def _check_whole(path):
    """The file is whole by its own format."""
    data = path.read_bytes()
    name = path.name
    if name.endswith(".py"):
        compile(data.decode("utf-8"), name, "exec")
        assert data.endswith(b"\n")
    elif name.endswith(".c"):
        assert data.rstrip().endswith(b"}") and data.endswith(b"\n"), name
    elif name == "_reducedmech_runtime.h":
        assert data.rstrip().endswith(b"#endif /* REDUCEDMECH_RUNTIME */"), name
    elif name.endswith(".h"):
        stem = name[:-2].upper()
        assert data.rstrip().endswith(f"#endif /* {stem}_H */".encode()), name
    elif name.endswith(".json"):
        json.loads(data)
    elif name.endswith(".csv"):
        lines = data.decode().split("\n")
        assert lines[-1] == "", "no final line end"
        header, rows = lines[0].split(","), lines[1:-1]
        assert len(rows) == ROWS, len(rows)
        assert all(len(r.split(",")) == len(header) for r in rows)
    elif name.endswith(".npz"):
        with np.load(path) as npz:
            assert len(npz["t"]) == ROWS
            for key in npz.files:
                npz[key]
    elif name.endswith(".png"):
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82"), name
    elif name.endswith(".gif"):
        assert data.startswith(b"GIF89a") and data.endswith(b"\x3b"), name
    else:
        raise AssertionError(f"unexpected output {name}")


def _check_complete(out, reference):
    for path in _visible(out):
        assert path.name in reference, f"unexpected file {path.name}"
        assert path.read_bytes() == reference[path.name], f"{path.name} differs from the complete run's"
        _check_whole(path)


@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    """Per command: the duration of a complete run and its files (bytes by name)."""
    runs = {}
    for command in COMMANDS:
        cwd = tmp_path_factory.mktemp(f"{command}-complete")
        out = cwd / "out"
        duration = _complete_run(command, out, cwd)
        reference = {p.name: p.read_bytes() for p in _visible(out)}
        for path in _visible(out):
            _check_whole(path)  # the checks hold for a complete run
        assert _temporaries(out) == []
        runs[command] = (duration, reference)
    assert set(runs["simulate"][1]) == {"trajectory.csv", "trajectory.npz", "motion.png", "energy.png",
                                        "poses.png", "animation.gif"}
    return runs


def _kill_at(command, delay, cwd):
    out = cwd / "out"
    proc = _start(command, out, cwd)
    time.sleep(delay)
    proc.kill()
    proc.communicate(timeout=300)
    return out, proc.pid


def _kills(command, complete, tmp_path_factory, workers):
    duration, reference = complete[command]
    rng = random.Random(f"{SEED}-{command}")
    delays = [rng.uniform(0.0, duration) for _ in range(KILLS)]
    cwds = [tmp_path_factory.mktemp(f"{command}-kill") for _ in delays]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        runs = list(pool.map(lambda a: _kill_at(command, *a), zip(delays, cwds)))
    for out, _ in runs:
        _check_complete(out, reference)
    # A following run removes what killed runs left: their own temporaries, and one put
    # there in the name pattern of a dead writer (one of the killed runs); a temporary
    # of a live process stays.
    out, dead_pid = runs[-1]
    out.mkdir(exist_ok=True)
    planted = out / f".{next(iter(reference))}{TEMP_MARK}{dead_pid}-abc123"
    planted.write_bytes(b"half")
    alive = out / f".other{TEMP_MARK}{os.getpid()}-def456"
    alive.write_bytes(b"in use")
    left = [o for o, _ in runs if _temporaries(o)]
    for o in {out, *left}:
        _complete_run(command, o, o.parent)
        assert _temporaries(o) == ([alive.name] if o == out else []), _temporaries(o)
        assert sorted(p.name for p in _visible(o)) == sorted(reference)
        _check_complete(o, reference)


def test_kill_generate_leaves_only_complete_files(complete, tmp_path_factory):
    _kills("generate", complete, tmp_path_factory, workers=2)


@pytest.mark.slow
def test_kill_simulate_leaves_only_complete_files(complete, tmp_path_factory):
    _kills("simulate", complete, tmp_path_factory, workers=2)


CLEANUP_SCRIPT = """
import sys, time
from pathlib import Path
from reducedmech import io

io.install_signal_cleanup()
tmp = io.temporary_path(Path(sys.argv[1]) / "result.bin")
tmp.write_bytes(b"half of it")
print(tmp, flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_signal_removes_the_live_temporaries(sig, code, word, tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", CLEANUP_SCRIPT, str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    tmp = Path(proc.stdout.readline().strip())
    assert tmp.is_file() and TEMP_MARK in tmp.name
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert err.count("\n") == 1 and err.startswith(f"reducedmech: {word}") and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_simulate_leaves_no_temporary(sig, code, complete, tmp_path):
    """A signal at a seeded random time in the second half of a run (the files are
    written there): the run stops with the signal's code and one line, or had finished."""
    duration, reference = complete["simulate"]
    rng = random.Random(f"{SEED}-{int(sig)}")
    proc = _start("simulate", tmp_path / "out", tmp_path)
    time.sleep(rng.uniform(0.5 * duration, 0.9 * duration))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode in (code, 0), err
    if proc.returncode == code:
        assert err.count("\n") == 1 and "Traceback" not in err, err
    assert _temporaries(tmp_path / "out") == []
    _check_complete(tmp_path / "out", reference)
