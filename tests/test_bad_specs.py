"""The bad-input catalogue: every spec in tests/data/bad is refused as a user sees it.

Each case runs through the command line (``generate SPEC --out OUT``, or ``solve SPEC``
for what only the instant's assembly can find) and must give exit code 2 and exactly one
line on stderr: ``reducedmech: error: FILE: LOCATION: MESSAGE (WHAT TO DO)``, no
traceback, and nothing written to the output folder. Expressions that try to run code
must be rejected without being run: the file they would create must not appear.

Every case runs in a subprocess, exactly as a user runs the command (four at a time),
and once more in-process through ``reducedmech.cli.main``.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from reducedmech.cli import main

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("bad_specs")

BAD = Path(__file__).parent / "data" / "bad"

# name -> (command, location, message fragment, hint fragment). The location is the
# field path, or "line L, column C" for a syntax error: the line must start with
# "reducedmech: error: FILE: LOCATION: ". The hint is the "what to do" in parentheses.
CASES = {
    # -- syntax: line and column ------------------------------------------------------------
    "toml_missing_equals": ("generate", "line 8, column 4", "TOML syntax error: Expected '='", "fix the TOML syntax"),
    "toml_unclosed_array": ("generate", "line 18, column 38", "TOML syntax error: Unclosed array",
                            "fix the TOML syntax"),
    "toml_duplicate_table": ("generate", "line 25, column 12", "the table [bodies.rod] is declared twice",
                             "merge the two tables or rename one"),
    "toml_duplicate_point": ("generate", "line 22, column 38", "the key B is defined twice", "remove or rename one"),
    "json_trailing_comma": ("generate", "line 145, column 5", "JSON syntax error: trailing comma before ']'",
                            "remove the comma"),
    "json_single_quotes": ("generate", "line 6, column 5", "JSON syntax error: Expecting property name",
                           "double quotes"),
    "not_utf8": ("generate", "line 4, column 45", "not UTF-8 text (byte 0xE9)", "save the spec as UTF-8"),
    # -- missing required fields ------------------------------------------------------------
    "missing_name": ("generate", "name", "required field is missing", 'add name = "my_mechanism"'),
    "missing_drivers": ("generate", "drivers", "required field is missing", "add [drivers] list"),
    "missing_instant_angle": ("generate", "instant.angles.rocker", "required: the driver's value",
                              "add rocker = ... to angles under [instant]"),
    "missing_mass_m": ("generate", "bodies.beam.mass.m", "required field is missing", "give the mass in kg"),
    "json_missing_inertia_J": ("generate", "bodies.beam.inertia.J", "required field is missing",
                               "give the moment of inertia"),
    "missing_prismatic_axis": ("generate", "joints[3].axis", "required field is missing", "e.g. [1, 0]"),
    "missing_joints": ("generate", "joints", "required: a list of [[joints]]", "add [[joints]] tables"),
    "missing_guess": ("solve", "instant.guess.beam", "required: a guess for every dependent coordinate", ""),
    # -- unknown keys: did you mean ------------------------------------------------------------
    "unknown_top_key": ("generate", "angle_units", "unknown key", "did you mean 'angle_unit'?"),
    "unknown_body_key": ("generate", "bodies.beam.inertial", "unknown key", "did you mean 'inertia'?"),
    "unknown_mass_key": ("generate", "bodies.beam.mass.att", "unknown key", "did you mean 'at'?"),
    "unknown_joint_key": ("generate", "joints[1].revolut", "unknown key", "did you mean 'revolute'?"),
    "unknown_load_key": ("generate", "loads[1].reacts_on", "unknown key", "did you mean 'reacts'?"),
    "unknown_instant_key": ("generate", "instant.angle", "unknown key", "did you mean 'angles'?"),
    # -- unknown references ----------------------------------------------------------------------
    "unknown_body_ref": ("generate", "joints[1].revolute[1]", "unknown body 'rood'", "did you mean 'rod'?"),
    "unknown_point_ref": ("generate", "joints[2].revolute[0]", "body 'rod' has no point 'C'", "points: B, D"),
    "unknown_ground_point": ("generate", "joints[4].revolute[1]", "the ground has no point 'K'", "ground points: A, H"),
    "bad_point_ref": ("generate", "joints[2].revolute[0]", "'rod' is not a point reference", 'write "body.point"'),
    "unknown_load_body": ("generate", "loads[0].on", "unknown body 'crnk'", "did you mean 'crank'?"),
    "unknown_driver": ("generate", "drivers.list[1]", "unknown driver 'rockr'", "did you mean 'rocker'?"),
    "mass_at_unknown_point": ("generate", "bodies.beam.mass.at", "body 'beam' has no point 'C'", "points: D, E"),
    "inertia_about_unknown_point": ("generate", "bodies.rocker.inertia.about", "body 'rocker' has no point 'A'",
                                    'use "com" or one of H, E'),
    # -- duplicate names ----------------------------------------------------------------------------
    "duplicate_joint_body_name": ("generate", "joints[2].name", "duplicate name 'rod': the body 'rod' has it too",
                                  "rename the joint"),
    "duplicate_joint_names": ("generate", "joints[2].name", "duplicate name 'B': joints[1] has it too",
                              "rename the joint"),
    "json_duplicate_key": ("generate", "bodies.rod", "the key 'rod' appears twice", "merge the two entries"),
    "duplicate_driver": ("generate", "drivers.list[1]", "driver 'crank' is listed twice", "list each driver once"),
    "body_named_ground": ("generate", "bodies.ground", "'ground' is reserved", "rename the body"),
    # -- structure ------------------------------------------------------------------------------------
    "joint_to_itself": ("generate", "joints[2].revolute", "joins body 'rod' to itself", "two different bodies"),
    "body_joined_to_nothing": ("generate", "bodies.spare", "body 'spare' is joined to nothing", "add a joint"),
    "disconnected_mechanisms": ("generate", "bodies.arm", "bodies 'arm', 'bob' are not connected to the ground",
                                "a spec holds one mechanism"),
    # -- mass and inertia ---------------------------------------------------------------------------------
    "mass_negative": ("generate", "bodies.beam.mass.m", "mass must be positive and finite, got -4",
                      "leave out mass for a massless body"),
    "mass_zero": ("generate", "bodies.beam.mass.m", "mass must be positive and finite, got 0",
                  "leave out mass for a massless body"),
    "mass_nan": ("generate", "bodies.beam.mass.m", "nan is not a finite number", "give a finite number"),
    "json_nan_mass": ("generate", "bodies.beam.mass.m", "nan is not a finite number", "give a finite number"),
    "inertia_inf": ("generate", "bodies.rocker.inertia.J", "inf is not a finite number", "give a finite number"),
    "parameter_inf": ("generate", "parameters.J4H", "inf is not a finite number", "give a finite number"),
    "inertia_negative": ("generate", "bodies.crank.inertia.J", "must be non-negative and finite, got -0.08",
                         "give J >= 0"),
    "inertia_below_parallel_axis": ("generate", "bodies.beam.inertia.J", "J about D is smaller than m*d^2",
                                    "check the mass, the centre or J"),
    "mass_complex": ("generate", "bodies.beam.mass.m", "'sqrt(-m3)' is not a real number", "give a real, finite value"),
    "mass_divide_by_zero": ("generate", "bodies.beam.mass.m", "'m3/0' is undefined or infinite",
                            "give a real, finite value"),
    # -- parameter expressions --------------------------------------------------------------------------------
    "expr_does_not_parse": ("generate", "ground.points.H[0]", "expression '8*L)' does not parse", "use numbers"),
    "expr_unknown_parameter": ("generate", "bodies.crank.points.B[0]", "names an unknown parameter 'LL'",
                               "did you mean 'L'?"),
    "parameter_cycle": ("generate", "parameters.L", "parameters defined in a cycle: L -> L3 -> L2 -> L",
                        "give one of them a number"),
    "expr_bad_arity": ("generate", "bodies.crank.points.B[0]", "sqrt() takes 1 argument, got 2", "write sqrt(x)"),
    "expr_huge_power": ("generate", "parameters.M1", "the power with exponent 10000000000 is too large",
                        "floating-point number"),
    # -- expressions that try to run code: rejected without being run ------------------------------------------
    "code_import": ("generate", "parameters.M1", "uses attribute access ('.'), which is not allowed", "use numbers"),
    "code_attribute": ("generate", "bodies.crank.points.B[0]", "uses attribute access ('.'), which is not allowed",
                       "use numbers"),
    "code_lambda": ("generate", "parameters.J1A", "uses lambda, which is not allowed", "use numbers"),
    "code_subscript": ("generate", "bodies.beam.mass.m", "uses subscripts ('[...]'), which is not allowed",
                       "use numbers"),
    "code_comprehension": ("generate", "instant.angles.crank", "uses comprehensions, which is not allowed",
                           "use numbers"),
    "code_fstring": ("generate", "parameters.M4", "uses f-strings, which is not allowed", "use numbers"),
    # -- drivers -------------------------------------------------------------------------------------------------
    "mobility_one_driver": ("generate", "drivers.list", "has mobility 2", "name exactly 2 driver(s)"),
    "mobility_two_drivers": ("generate", "drivers.list", "has mobility 1", "name exactly 1 driver(s)"),
    "dependent_drivers": ("generate", "drivers.list", "the drivers do not control the mechanism",
                          "choose drivers that move independently"),
    "driver_is_revolute_joint": ("generate", "drivers.list[0]", "'A' is a revolute joint", "name the body"),
    "driver_slider_angle": ("generate", "drivers.list[0]", "the angle of 'piston' is not a coordinate",
                            "drive the guide's angle or the pair's displacement"),
    "zero_length_axis": ("generate", "joints[3].axis", "the prismatic axis has zero length", "e.g. [1, 0]"),
    # -- the pose: loops that cannot close, angles in the wrong unit ------------------------------------------------
    "loop_cannot_close": ("solve", "instant", "the loops cannot close: joint 'D' stays open",
                          "check the link lengths"),
    "angles_degrees_as_rad": ("generate", "instant.angles.crank", "90 rad is more than a full turn",
                              'set angle_unit = "deg"'),
    "fourbar_degrees_as_rad": ("generate", "instant.angles.crank", "40 rad is more than a full turn",
                               'set angle_unit = "deg"'),
    "angles_radians_as_deg": ("solve", "instant", "the loops cannot close",
                              'the angles look like radians: set angle_unit = "rad"'),
    # -- names: a full match of an ASCII identifier; the mechanism's name is also a module and a C prefix ---------
    "name_trailing_newline": ("generate", "name", "'fourbar\\n' is not a valid name", "use ASCII letters"),
    "name_python_keyword": ("generate", "name", "'lambda' cannot name a mechanism: it is a Python keyword",
                            "choose another"),
    "name_c_keyword": ("generate", "name", "'volatile' cannot name a mechanism: it is a C or C++ keyword",
                       "choose another"),
    "name_shadows_module": ("generate", "name", "would shadow the module 'json'", "choose another"),
    "name_shadows_numpy": ("generate", "name", "would shadow the module 'numpy'", "choose another"),
    "name_double_underscore": ("generate", "name", "it must not hold '__'", "choose another"),
    "name_leading_underscore": ("generate", "name", "it must start with a letter", "choose another"),
    "point_name_non_ascii": ("generate", "bodies.coupler.points.P\u00e9", "the non-ASCII character '\u00e9' (U+00E9)",
                             "use ASCII letters"),
    "point_name_trailing_newline": ("generate", "bodies.coupler.points.P\\n", "'P\\n' is not a valid name",
                                    "use ASCII letters"),
    "body_name_too_long": ("generate", "bodies.rocker_" + "x" * 58, "is 65 characters long (at most 64)",
                           "use a shorter name"),
    "parameter_named_like_state": ("generate", "parameters.phi_rocker", "is the name of a coordinate or rate",
                                   "rename the parameter"),
    # -- expressions: ASCII only, decimal numbers, divisions by an exact zero ---------------------------------------
    "expr_fullwidth_letter": ("generate", "bodies.coupler.mass.m", "the non-ASCII character '\uff4d' (U+FF4D)",
                              "write expressions in ASCII"),
    "expr_empty": ("generate", "bodies.coupler.mass.m", "the expression is empty", "give a number"),
    "expr_number_too_large": ("generate", "bodies.crank.points.B[0]", "the number 1e400 is too large",
                              "give a finite number"),
    "expr_hex_literal": ("generate", "bodies.crank.points.B[0]", "the number '0x1' is not written in decimal",
                         "write numbers like 12, 0.5 or 2.5e-3"),
    "point_divide_by_zero": ("generate", "bodies.crank.points.B[0]", "divides by 'a - 0.06', which is exactly 0",
                             "change the parameters or the expression"),
    "divisor_float_residue": ("generate", "bodies.coupler.mass.m", "divides by 'r - 0.05', which is exactly 0",
                              "a float residue such as 0.15 - 0.1 - 0.05 is 0 here"),
    "load_nan": ("generate", "loads[0].moment", "'M1*0/0' divides by '0', which is exactly 0",
                 "change the parameters or the expression"),
    "load_divide_by_time": ("generate", "loads[0].moment", "divides by 't', which is exactly 0 at the parameters' "
                            "values and t = 0", "change the parameters or the expression"),
    "prismatic_axis_zero_expression": ("generate", "joints[3].axis", "the prismatic axis has zero length",
                                       "e.g. [1, 0]"),
    # -- a value of the wrong type ----------------------------------------------------------------------------------
    "driver_is_table": ("generate", "drivers.list[0]", "must be the name of a body or prismatic joint (a string), "
                        "got a table", "write the name in quotes"),
    "load_on_is_list": ("generate", "loads[0].on", "must be the name of a body (a string), got a list",
                        "write the name in quotes"),
    "inertia_about_is_list": ("generate", "bodies.crank.inertia.about", "(a string), got a list",
                              "write the name in quotes"),
    "mass_boolean": ("generate", "bodies.crank.mass.m", "a boolean is not a number", "give a number"),
    "description_table": ("generate", "description", "must be a string, got a table", "in quotes"),
    "description_number": ("generate", "description", "must be a string, got a number", "in quotes"),
    "description_too_long": ("generate", "description", "is 10001 characters long (at most 10000)", "shorten it"),
    # -- numbers a float cannot hold, documents nested too deeply -----------------------------------------------------
    "toml_number_overflow": ("generate", "parameters.m1", "the number 1e309 is too large for a float",
                             "give a finite number"),
    "toml_number_underflow": ("generate", "parameters.py", "the number 1e-400 is too small for a float",
                              "give a finite number"),
    "json_number_overflow": ("generate", "parameters.m1", "the number 1e400 is too large for a float",
                             "give a finite number"),
    "toml_huge_integer": ("generate", "line 20, column 6", "TOML syntax error: a number has 5000 digits",
                          "give a finite number"),
    "json_huge_integer": ("generate", "line 18, column 11", "JSON syntax error: a number has 5000 digits",
                          "give a finite number"),
    "toml_deeply_nested": ("generate", "line 21, column 25", "TOML syntax error: nested too deeply",
                           "check the brackets"),
    "json_deeply_nested": ("generate", "line 139, column 31", "JSON syntax error: nested too deeply",
                           "check the brackets"),
    "toml_nested_too_deep": ("generate", "parameters.X" + "[0]" * 18, "nested more than 20 levels deep",
                             "a spec's values are numbers"),
    # -- caps (docs/spec.md) ---------------------------------------------------------------------------------------
    "mass_huge": ("generate", "bodies.coupler.mass.m", "mass of 1e+300 kg is beyond the cap of 1e+12 kg",
                  "check the value and its unit"),
    "inertia_huge": ("generate", "bodies.rocker.inertia.J", "beyond the cap of 1e+12 kg m^2",
                     "check the value and its unit"),
    "length_huge": ("generate", "ground.points.D[0]", "1.8e+07 m is beyond the cap of 1e+06 m",
                    "check the value and its unit"),
    "angle_huge": ("generate", "instant.angles.crank", "beyond the cap of 1e+06 rad", "check the value and its unit"),
    "rate_huge": ("generate", "instant.rates.crank", "a rate of 1e+300 rad/s or m/s is beyond the cap of 1e+08",
                  "check the value and its unit"),
    "slider_displacement_huge": ("generate", "instant.guess.guide", "1e+09 m is beyond the cap of 1e+06 m",
                                 "check the value and its unit"),
    # -- springs and dampers: signs, ends that coincide ------------------------------------------------------------
    "spring_negative_stiffness": ("generate", "loads[3].k", "stiffness must be non-negative and finite, got -200",
                                  "k >= 0"),
    "spring_negative_length": ("generate", "loads[3].length", "free length must be non-negative and finite, got -0.1",
                               "free length is >= 0"),
    "damper_negative": ("generate", "loads[3].c", "damping must be non-negative and finite, got -3", "c >= 0"),
    "spring_same_point": ("generate", "loads[3].spring", "the two ends coincide (both are coupler.P)",
                          "two points that are apart"),
    "spring_coincident_points": ("generate", "loads[3].spring", "coupler.P and coupler.Q have the same coordinates",
                                 "two points that are apart"),
    "damper_across_pin": ("generate", "loads[3].damper", "rocker.C and coupler.C are pinned together",
                          "two points that are apart"),
}


# Code that the code_* specs would run: it would create this file in the working folder.
SIDE_EFFECT = "PWNED"


def spec_file(name):
    (path,) = [p for p in (BAD / f"{name}.toml", BAD / f"{name}.json") if p.is_file()]
    return path


def command(name, out):
    cmd, *_ = CASES[name]
    args = [cmd, str(spec_file(name))]
    return args + ["--out", str(out)] if cmd == "generate" else args


def check(name, returncode, stderr, cwd, out):
    _, location, message, hint = CASES[name]
    path = spec_file(name)
    assert returncode == 2, stderr
    assert "Traceback" not in stderr
    assert stderr.endswith("\n") and stderr.count("\n") == 1, f"not one line: {stderr!r}"
    line = stderr.rstrip("\n")
    head = f"reducedmech: error: {path}: {location}: "
    assert line.startswith(head), f"{line!r} does not start with {head!r}"
    assert message in line, line
    assert hint in line and line.endswith(")"), f"no 'what to do' ({hint!r}) in {line!r}"
    assert not (out.exists() and any(out.iterdir())), f"files written: {list(out.iterdir())}"
    assert not (Path(cwd) / SIDE_EFFECT).exists(), "an expression was run"
    assert sorted(p.name for p in Path(cwd).iterdir()) in ([], ["out"])


def test_catalogue_matches_the_data():
    files = {p.stem for p in BAD.iterdir() if p.suffix in (".toml", ".json")}
    assert files == set(CASES)
    assert len(CASES) >= 30
    for name in CASES:
        head = spec_file(name).read_bytes()[:200].decode("utf-8", "replace")
        # A comment at the top says what is wrong (JSON has no comments: its description).
        assert head.startswith("# BAD: ") or '"description": "BAD: ' in head, name


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_spec_in_process(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    code = main(command(name, out))
    captured = capsys.readouterr()
    assert captured.out == ""
    check(name, code, captured.err, tmp_path, out)


@pytest.fixture(scope="module")
def user_runs(tmp_path_factory):
    """Every case run as a user runs it, in a subprocess with its own empty working
    folder; four at a time (each pays the interpreter's start-up and the imports)."""
    from concurrent.futures import ThreadPoolExecutor

    def run(name):
        cwd = tmp_path_factory.mktemp(name)
        out = cwd / "out"
        res = subprocess.run([sys.executable, "-m", "reducedmech.cli", *command(name, out)], cwd=cwd,
                             capture_output=True, text=True, timeout=300)
        return name, (res, cwd, out)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(run, sorted(CASES)))


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_spec_as_a_user_runs_it(name, user_runs):
    res, cwd, out = user_runs[name]
    assert res.stdout == ""
    check(name, res.returncode, res.stderr, cwd, out)


# --set on the command line is checked like the spec: (spec, --set values, location, message, hint).
SET_CASES = [
    ("paper_fivebar", ["L=abc"], "--set L", "'abc' is not a number", "give a number"),
    ("paper_fivebar", ["L=nan"], "--set L", "'nan' is not a finite number", "give a finite number"),
    ("paper_fivebar", ["L"], "--set", "expected NAME=VALUE, got 'L'", "e.g. --set L=0.12"),
    ("paper_fivebar", ["Lx=1"], "--set Lx", "unknown parameter 'Lx'", "did you mean 'L'?"),
    ("paper_fivebar", ["m3=-4"], "bodies.beam.mass.m", "mass must be positive and finite, got -4", "with --set m3=-4"),
    ("paper_fivebar", ["J1A=-1"], "bodies.crank.inertia.J", "must be non-negative", "with --set J1A=-1"),
    ("paper_fivebar", ["rates.rod=1"], "--set rates.rod", "'rod' is not one of crank, rocker",
     "rates are given for drivers"),
    ("paper_fivebar", ["angles.rockr=3"], "--set angles.rockr", "'rockr' is not one of crank, rocker",
     "did you mean angles.rocker?"),
    ("paper_fivebar", ["speed.crank=3"], "--set speed.crank", "unknown group 'speed'", "use rates.NAME"),
    ("slider_2dof", ["angles.slide=3"], "--set angles.slide", "'slide' is not one of crank",
     "angles are given for drivers"),
    ("fourbar", ["c=0.05"], "instant", "the loops cannot close", "check the link lengths"),
    ("fourbar", ["angles.crank=1e400"], "--set angles.crank", "is not a finite number", "give a finite number"),
]


@pytest.mark.parametrize("spec,sets,location,message,hint", SET_CASES, ids=[f"{c[0]}-{c[1][0]}" for c in SET_CASES])
def test_bad_set_values(spec, sets, location, message, hint, capsys):
    assert main(["solve", spec] + [a for s in sets for a in ("--set", s)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{spec}.toml: {location}: " in err and message in err and hint in err, err


def test_set_parameter_moves_the_parameters_defined_from_it(tmp_path, capsys):
    """--set a parameter: the parameters given as expressions of it follow it."""
    import json

    spec = (Path(__file__).parent.parent / "reducedmech" / "examples" / "paper_fivebar.toml").read_text()
    spec = spec.replace("M4 = 300.0", 'M4 = "1.5*M1"')
    path = tmp_path / "linked.toml"
    path.write_text(spec)
    assert main(["solve", str(path), "--json", "--set", "rates.crank=0", "--set", "rates.rocker=0"]) == 0
    a = json.loads(capsys.readouterr().out)["accelerations"]
    assert main(["solve", str(path), "--json", "--set", "rates.crank=0", "--set", "rates.rocker=0",
                 "--set", "M1=400"]) == 0
    b = json.loads(capsys.readouterr().out)["accelerations"]
    for q in a:  # both moments doubled (M4 = 1.5 M1): the accelerations at rest double
        assert abs(b[q] - 2 * a[q]) < 1e-9 * abs(a[q])


# -- what a spec path may be: a regular file (a symlink to one is fine) of at most 1 MB --------------------
# Checked before the file is opened, so that a FIFO cannot block and a device cannot stream forever.


def _refused_path(spec, tmp_path, message, hint):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "generate", str(spec), "--out", str(out)],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert res.stdout == "" and "Traceback" not in res.stderr
    assert res.stderr.count("\n") == 1, res.stderr
    line = res.stderr.rstrip("\n")
    assert line.startswith(f"reducedmech: error: {spec}: cannot read the spec: ") or \
        line.startswith(f"reducedmech: error: {spec}: the spec is "), line
    assert message in line and hint in line and line.endswith(")"), line
    assert not out.exists()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes here")
def test_spec_that_is_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    _refused_path(fifo, tmp_path, "it is a FIFO (named pipe), not a regular file",
                  "give the path of a .toml or .json file")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero here")
def test_spec_symlink_to_a_device_is_refused_at_once(tmp_path):
    link = tmp_path / "spec.toml"
    link.symlink_to("/dev/zero")
    _refused_path(link, tmp_path, "it is a character device, not a regular file",
                  "give the path of a .toml or .json file")


def test_spec_that_is_a_folder(tmp_path):
    folder = tmp_path / "spec.toml"
    folder.mkdir()
    _refused_path(folder, tmp_path, "it is a folder", "give the path of a .toml or .json file")


def test_spec_larger_than_a_megabyte(tmp_path):
    big = tmp_path / "big.toml"
    text = (Path(__file__).parent.parent / "reducedmech" / "examples" / "fourbar.toml").read_text()
    big.write_text(text + "#" * (1_000_001 - len(text.encode())))
    assert big.stat().st_size == 1_000_001
    _refused_path(big, tmp_path, "the spec is 1000001 bytes long (at most 1000000)", "a spec is a short text file")


def test_output_folder_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    assert main(["generate", "fourbar", "--target", "numpy", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out must name a folder" in err
    assert target.read_text() == "not a folder"
