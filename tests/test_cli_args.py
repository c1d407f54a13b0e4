"""Numbers on the command line are checked before any work: a value an option cannot take
is one line ``reducedmech: error: ...: --flag: message (hint)``, exit code 2, no
traceback, and nothing written (the output folder is not even created).

Every refused case runs as a user runs it, in a subprocess with its own empty working
folder.
"""

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from reducedmech.cli import main

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("cli_args")

SIM = ["simulate", "fourbar", "--t-end", "0.05"]

# (id, arguments after the command's own, the option named, a fragment of the message)
REFUSED = [
    # simulate: the end time
    ("t-end-inf", ["simulate", "fourbar", "--t-end", "inf"], "--t-end", "'inf' is not a finite number"),
    ("t-end-nan", ["simulate", "fourbar", "--t-end", "nan"], "--t-end", "'nan' is not a finite number"),
    ("t-end-1e400", ["simulate", "fourbar", "--t-end", "1e400"], "--t-end", "'1e400' is not a finite number"),
    ("t-end-text", ["simulate", "fourbar", "--t-end", "soon"], "--t-end", "'soon' is not a number"),
    ("t-end-zero", ["simulate", "fourbar", "--t-end", "0"], "--t-end", "is not after the start"),
    ("t-end-negative", ["simulate", "fourbar", "--t-end", "-1"], "--t-end", "is not after the start"),
    ("t-end-too-many-steps", ["simulate", "fourbar", "--t-end", "1e6"], "--t-end", "steps, more than"),
    # simulate: the step
    ("dt-zero", SIM + ["--dt", "0"], "--dt", "is not positive"),
    ("dt-negative", SIM + ["--dt", "-1e-3"], "--dt", "is not positive"),
    ("dt-longer-than-run", SIM + ["--dt", "1"], "--dt", "longer than the run"),
    ("dt-inf", SIM + ["--dt", "inf"], "--dt", "'inf' is not a finite number"),
    ("dt-too-small", SIM + ["--dt", "1e-12"], "--dt", "steps, more than"),
    ("dt-with-adaptive", SIM + ["--dt", "1e-3", "--method", "dop853"], "--dt", "goes with --method rk4"),
    # simulate: the tolerance
    ("rtol-zero", SIM + ["--rtol", "0"], "--rtol", "outside [2.2e-14, 1)"),
    ("rtol-below-eps", SIM + ["--rtol", "1e-15"], "--rtol", "outside [2.2e-14, 1)"),
    ("rtol-one", SIM + ["--rtol", "1"], "--rtol", "outside [2.2e-14, 1)"),
    ("rtol-negative", SIM + ["--rtol", "-1e-6"], "--rtol", "outside [2.2e-14, 1)"),
    ("rtol-nan", SIM + ["--rtol", "nan"], "--rtol", "'nan' is not a finite number"),
    ("rtol-with-rk4", SIM + ["--rtol", "1e-9", "--method", "rk4"], "--rtol", "goes with an adaptive method"),
    ("dt-and-rtol", SIM + ["--dt", "1e-3", "--rtol", "1e-9"], "--dt/--rtol", "not both"),
    # simulate: the pictures
    ("frames-zero", SIM + ["--frames", "0"], "--frames", "it must be >= 1"),
    ("frames-negative", SIM + ["--frames", "-5"], "--frames", "it must be >= 1"),
    ("frames-fraction", SIM + ["--frames", "2.5"], "--frames", "'2.5' is not an integer"),
    ("frames-huge", SIM + ["--frames", "100000"], "--frames", "<= 1000"),
    ("draw-at-after-end", SIM + ["--draw-at", "0,1"], "--draw-at", "<= 0.05"),
    ("draw-at-text", SIM + ["--draw-at", "0,later"], "--draw-at", "'later' is not a number"),
    ("method-unknown", SIM + ["--method", "euler"], "--method", "invalid choice: 'euler'"),
    # --set values, read as spec values
    ("set-inf", SIM + ["--set", "a=inf"], "--set a", "'inf' is not a finite number"),
    ("set-nan", SIM + ["--set", "a=nan"], "--set a", "'nan' is not a finite number"),
    ("set-1e400", SIM + ["--set", "a=1e400"], "--set a", "'1e400' is not a finite number"),
    ("set-overflowing-product", SIM + ["--set", "a=1e300*1e300"], "--set a", "'1e300*1e300' is not a number"),
    ("set-text", SIM + ["--set", "a=long"], "--set a", "'long' is not a number"),
    ("set-code", SIM + ["--set", "a=__import__('os').getpid()"], "--set a", "is not a number"),
    ("set-hex", SIM + ["--set", "a=0x1"], "--set a", "'0x1' is not a number"),
    ("set-underscore", SIM + ["--set", "m1=1_000"], "--set m1", "'1_000' is not a number"),
    ("set-empty", SIM + ["--set", "a="], "--set a", "is not a number"),
    ("set-unknown-parameter", SIM + ["--set", "aa=0.1"], "--set aa", "did you mean 'a'?"),
    ("set-unknown-rate", SIM + ["--set", "rates.crnk=3"], "--set rates.crnk", "did you mean rates.crank?"),
    ("set-negative-mass", SIM + ["--set", "m1=-1"], "bodies.crank.mass.m", "with --set m1=-1"),
    # design subcommands
    ("cycle-points-zero", ["cycle", "fourbar", "--points", "0"], "--points", "it must be >= 4"),
    ("cycle-points-huge", ["cycle", "fourbar", "--points", "1e9"], "--points", "<= 100000"),
    ("cycle-delta-zero", ["cycle", "fourbar", "--delta", "0"], "--delta", "it must be > 0"),
    ("cycle-delta-large", ["cycle", "fourbar", "--delta", "3"], "--delta", "< 1"),
    ("cycle-delta-nan", ["cycle", "fourbar", "--delta", "nan"], "--delta", "'nan' is not a finite number"),
    ("cycle-rate-inf", ["cycle", "fourbar", "--rate", "inf"], "--rate", "'inf' is not a finite number"),
    ("cycle-rate-huge", ["cycle", "fourbar", "--rate", "1e9"], "--rate", "<= 1e+06"),
    ("members-points-negative", ["members", "fourbar", "--points", "-1"], "--points", "it must be >= 4"),
    ("members-partial-unknown", ["members", "fourbar", "--partial", "coupler"], "--partial", "is not a driver"),
    ("prune-tol-zero", ["prune", "fourbar", "--tol", "0"], "--tol", "it must be > 0"),
    ("prune-tol-one", ["prune", "fourbar", "--tol", "1"], "--tol", "< 1"),
    ("prune-tol-inf", ["prune", "fourbar", "--tol", "inf"], "--tol", "'inf' is not a finite number"),
    ("prune-points-small", ["prune", "fourbar", "--points", "2"], "--points", "it must be >= 4"),
    ("prune-timing-states-zero", ["prune", "fourbar", "--timing-states", "0"], "--timing-states", ">= 1"),
    ("torque-t-end-inf", ["torque", "fourbar", "--motion", "crank=40*t", "--t-end", "inf"], "--t-end",
     "'inf' is not a finite number"),
    ("torque-t-end-before-t0", ["torque", "fourbar", "--motion", "crank=40*t", "--t0", "1", "--t-end", "0.5"],
     "--t-end", "it must be > 1"),
    ("torque-dt-zero", ["torque", "fourbar", "--motion", "crank=40*t", "--t-end", "0.1", "--dt", "0"], "--dt",
     "it must be > 0"),
    ("torque-dt-longer-than-run", ["torque", "fourbar", "--motion", "crank=40*t", "--t-end", "0.1", "--dt", "1"],
     "--dt", "<= 0.1"),
    ("torque-t0-nan", ["torque", "fourbar", "--motion", "crank=40*t", "--t0", "nan", "--t-end", "1"], "--t0",
     "'nan' is not a finite number"),
]


def _run(argv, cwd):
    return subprocess.run([sys.executable, "-m", "reducedmech.cli", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


@pytest.fixture(scope="module")
def refused_runs(tmp_path_factory):
    """Every refused case in a subprocess of its own (two at a time)."""

    def one(case):
        name, argv, _, _ = case
        cwd = tmp_path_factory.mktemp(name)
        out = cwd / "out"
        return name, (_run(argv + ["--out", str(out / "reduced.toml") if argv[0] == "prune" else str(out)], cwd),
                      cwd, out)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(one, REFUSED))


@pytest.mark.parametrize("name,argv,flag,message", REFUSED, ids=[c[0] for c in REFUSED])
def test_refused_before_any_work(name, argv, flag, message, refused_runs):
    res, cwd, out = refused_runs[name]
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stderr.endswith("\n") and res.stderr.count("\n") == 1, f"not one line: {res.stderr!r}"
    line = res.stderr.rstrip("\n")
    assert line.startswith("reducedmech: error: "), line
    if flag:
        assert f": {flag}: " in line, line
    assert message in line, line
    assert line.endswith(")"), f"no hint in parentheses: {line!r}"
    assert res.stdout == ""
    assert not out.exists(), f"written: {sorted(p.name for p in out.rglob('*'))}"
    assert sorted(p.name for p in cwd.iterdir()) == []


def test_set_values_in_any_decimal_spelling(capsys):
    """``--set M1=3e2``, ``+300.0`` and `` 300 `` are the instant of ``--set M1=300``."""
    runs = []
    for value in ("300", "3e2", "+300.0", " 300 "):
        assert main(["solve", "--json", "--set", f"M1={value}"]) == 0
        runs.append(json.loads(capsys.readouterr().out)["accelerations"])
    assert main(["solve", "--json"]) == 0
    default = json.loads(capsys.readouterr().out)["accelerations"]
    assert runs[0] != default  # M1 = 300 is not the spec's value: the setting took effect
    assert all(r == runs[0] for r in runs)


def test_usage_errors_are_one_line(tmp_path):
    res = _run(["simulate", "fourbar", "--out", str(tmp_path / "out")], tmp_path)  # no --t-end
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert "reducedmech: error: simulate: the following arguments are required: --t-end" in res.stderr
    res = _run(["generate", "fourbar", "--no-such-option"], tmp_path)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "unrecognized arguments" in res.stderr
    assert not (tmp_path / "out").exists()


BLOCK_SCIPY = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError(f"No module named {name!r}")
sys.meta_path.insert(0, Block())
from reducedmech.cli import main

sys.exit(main(sys.argv[1:]))
"""


def test_a_missing_extra_is_named_before_any_work(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-c", BLOCK_SCIPY, "simulate", "fourbar", "--t-end", "0.05", "--rtol",
                          "1e-9", "--out", str(out)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    assert res.stderr == ("reducedmech: error: simulate --method dop853 needs scipy: "
                          "pip install 'reducedmech[sim]'\n")
    assert not out.exists()
