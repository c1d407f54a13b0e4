"""The command line, in-process through main() and, for errors, as a user runs it."""

import json
import subprocess
import sys

import pytest

from reducedmech.cli import main

CONSISTENT_60 = {"crank": -353.312302839117, "rocker": 14.2857142857143}


def test_solve_json_holds_both_methods(capsys):
    assert main(["solve", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for q, v in CONSISTENT_60.items():
        assert abs(out["accelerations"][q] - v) < 1e-12 * abs(v)
        assert abs(out["classical"]["accelerations"][q] - v) < 1e-12 * abs(v)
    assert abs(out["reduced"]["Jstar"]["crank"] - 0.198125) < 1e-14
    assert abs(out["classical"]["reactions"]["B"][0] - 760.883280757098) < 1e-9


def test_solve_set_overrides_rates_and_parameters(capsys):
    assert main(["solve", "--json", "--set", "rates.rocker=40"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["accelerations"]["crank"] - 403.785488958991) < 1e-9
    # Doubling both applied moments doubles the accelerations at rest.
    assert main(["solve", "--json", "--set", "rates.crank=0", "--set", "rates.rocker=0"]) == 0
    a = json.loads(capsys.readouterr().out)["accelerations"]
    assert main(["solve", "--json", "--set", "rates.crank=0", "--set", "rates.rocker=0",
                 "--set", "M1=400", "--set", "M4=600"]) == 0
    b = json.loads(capsys.readouterr().out)["accelerations"]
    assert abs(b["crank"] - 2 * a["crank"]) < 1e-9 * abs(a["crank"])


def test_solve_text_and_derive(capsys):
    assert main(["solve", "fourbar"]) == 0
    text = capsys.readouterr().out
    assert "classical" in text and "crank" in text
    assert main(["derive"]) == 0
    text = capsys.readouterr().out
    assert "Jstar_crank" in text and "eps53_rocker" in text and "K_crank_beam" in text
    assert main(["derive", "--latex"]) == 0
    assert "\\" in capsys.readouterr().out


def test_generate_and_check(tmp_path, capsys):
    assert main(["generate", "slider_crank", "--target", "numpy", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "slider_crank.py").is_file()
    assert main(["generate", "slider_crank", "--target", "numpy", "--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "slider_crank.py").write_text("stale")
    assert main(["generate", "slider_crank", "--target", "numpy", "--out", str(tmp_path), "--check"]) == 2
    assert "differs" in capsys.readouterr().err


def test_demo_is_the_default(tmp_path, capsys):
    assert main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "-353.312302839" in out and "14.285714285" in out
    names = sorted(p.name for p in tmp_path.iterdir())
    assert {"paper_fivebar.c", "paper_fivebar.h", "paper_fivebar.py"} <= set(names)
    assert all(n.startswith(("paper_fivebar.", "paper_fivebar_ext.", "_reducedmech_runtime.")) for n in names), names
    # (and no temporaries left)


@pytest.mark.parametrize("args,needle", [
    (["solve", "--set", "nope=1"], "unknown parameter 'nope'"),
    (["solve", "--set", "rates.rod=1"], "'rod' is not one of crank, rocker"),
    (["solve", "no/such/spec.toml"], "cannot read the spec"),
])
def test_user_errors_exit_2_with_one_line(args, needle, tmp_path):
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", *args], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2
    assert needle in res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_version_is_the_installed_distributions(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"reducedmech {version('reducedmech')}\n"


def test_main_puts_the_signal_handlers_back(tmp_path, capsys):
    """main() removes its temporaries on SIGINT/SIGTERM while it runs, and leaves the
    caller's handlers as they were."""
    import signal

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert main(["solve", "fourbar", "--json"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


@pytest.mark.parametrize("sig,code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_after_the_command_finished_still_exits_with_its_code(sig, code):
    """As the program (``entry``), a signal that arrives after main() returned ends in
    the one line and 130 or 143, never in a KeyboardInterrupt or death by the signal."""
    script = ("import os, signal, sys, time; sys.argv = ['reducedmech', '--version']; "
              "import reducedmech.cli as cli; main = cli.main; "
              f"cli.main = lambda: (main(), os.kill(os.getpid(), signal.{sig}), time.sleep(5))[0]; cli.entry()")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert res.returncode == code, res.stderr
    assert res.stderr.strip().count("\n") == 0 and "stopped" in res.stderr


def test_the_program_ends_without_interpreter_finalization():
    """The program ends with its code once the output is flushed: the interpreter's
    finalization, which puts the default signal actions back (a SIGINT there would kill
    the finished process), does not run; here an exit hook that would signal the process
    never runs, and the code is main()'s."""
    script = ("import atexit, os, signal, sys; sys.argv = ['reducedmech', '--version']; "
              "atexit.register(lambda: os.kill(os.getpid(), signal.SIGINT)); "
              "import reducedmech.cli as cli; cli.entry()")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("reducedmech ") and res.stderr == ""


def test_every_subcommand_is_a_module_that_imports_alone():
    """``reducedmech.cli.<command>`` each import in a fresh interpreter on their own
    (no import circle) and have add_parser and run."""
    from reducedmech.cli import COMMANDS

    code = ("import importlib, sys; m = importlib.import_module(sys.argv[1]); "
            "assert callable(m.add_parser) and callable(m.run)")
    for name in COMMANDS:
        res = subprocess.run([sys.executable, "-c", code, f"reducedmech.cli.{name}"], capture_output=True, text=True)
        assert res.returncode == 0, (name, res.stderr)


def test_version_without_metadata_is_the_packages(monkeypatch):
    """Run from a source tree without installed metadata, --version falls back to
    reducedmech.__version__."""
    from importlib import metadata

    import reducedmech
    from reducedmech import cli

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    assert cli.version() == reducedmech.__version__
