"""Every valid spec builds and runs, and nothing in a spec runs as code.

A spec's text (its description, its file name) and its names reach the generated NumPy
and C modules. Whatever they hold, the modules must compile warning-free as C99 and as
C++17, define no symbol outside the mechanism's prefix, import in an interpreter that has
only numpy without creating a file, and give the accelerations of the classical
Newton-Euler route. The helpers here are shared with ``test_random_specs.py``.
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
import specgen

import reducedmech

DATA = Path(__file__).parent / "data" / "hygiene"
STRICT = ["-Wall", "-Wextra", "-Werror", "-pedantic"]
C_COMPILE = ["gcc", "-std=c99", *STRICT]
CXX_COMPILE = ["g++", "-x", "c++", "-std=c++17", *STRICT]
#: Agreement of the routes: relative, with a floor of 1e-9 rad/s^2 (m/s^2) for
#: accelerations that vanish.
RTOL = 1e-9


# -- helpers ----------------------------------------------------------------------------

@pytest.fixture(scope="session")
def numpy_only(tmp_path_factory):
    """A folder holding only numpy (symlinks to the installed package and its bundled
    libraries): with ``python -I -S`` the only third-party package importable."""
    folder = tmp_path_factory.mktemp("numpy_only")
    site = Path(np.__file__).resolve().parent.parent
    for name in ("numpy", "numpy.libs"):
        if (site / name).exists():
            (folder / name).symlink_to(site / name, target_is_directory=True)
    return folder


def generate(spec_path, out, cwd=None, timeout=120):
    """``reducedmech generate SPEC --target all --out OUT`` in a fresh process (working
    folder ``cwd``): asserts exit 0 within ``timeout`` seconds and returns the generated
    files by suffix (``.py``, ``.c``, ``.h``)."""
    cmd = [sys.executable, "-m", "reducedmech.cli", "generate", str(spec_path), "--target", "all", "--out", str(out)]
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"generate did not finish in {timeout} s")
    assert res.returncode == 0, f"generate exited {res.returncode}: {res.stderr.strip()[-3000:]}"
    files = {}
    for suffix in (".py", ".c", ".h", "_ext.c"):
        found = sorted(p for p in Path(out).glob(f"*{suffix}") if not p.name.startswith("_reducedmech_runtime")
                       and (suffix == "_ext.c" or not p.name.endswith("_ext.c")))
        assert len(found) == 1, f"expected one {suffix} file in {out}, found {found}"
        files[suffix] = found[0]
    return files


def compile_strict(c_path, workdir):
    """Compile the generated source as C99 and as C++17 with -Wall -Wextra -Werror
    -pedantic, and its header alone, included twice, in both languages (side by side).
    Asserts no diagnostic at all; returns the two objects (C, C++)."""
    c_path, workdir = Path(c_path), Path(workdir)
    header = c_path.with_suffix(".h").name
    tu = workdir / "header_twice.c"
    tu.write_text(f'#include "{header}"\n#include "{header}"\n', encoding="utf-8")
    inc = ["-I", str(c_path.parent)]
    c_obj, cxx_obj = workdir / "module_c.o", workdir / "module_cxx.o"
    jobs = {
        f"C99 {c_path.name}": [*C_COMPILE, *inc, "-c", str(c_path), "-o", str(c_obj)],
        f"C++17 {c_path.name}": [*CXX_COMPILE, *inc, "-c", str(c_path), "-o", str(cxx_obj)],
        f"C99 {header} included twice": [*C_COMPILE, *inc, "-fsyntax-only", str(tu)],
        f"C++17 {header} included twice": [*CXX_COMPILE, *inc, "-fsyntax-only", str(tu)],
    }
    procs = {what: subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for what, cmd in jobs.items()}
    for what, proc in procs.items():
        _, err = proc.communicate()
        first = "\n".join(err.strip().splitlines()[:12])
        assert proc.returncode == 0 and err == "", f"{what} (exit {proc.returncode}):\n{first}"
    return c_obj, cxx_obj


def defined_symbols(obj, demangle=False):
    """``(type, name)`` of the symbols an object file defines (``nm --defined-only``); a
    lower-case type is a local symbol (internal linkage)."""
    res = subprocess.run(["nm", "--defined-only", *(["-C"] if demangle else []), str(obj)],
                         capture_output=True, text=True, check=True)
    return [tuple(line.split(None, 2)[1:]) for line in res.stdout.splitlines() if len(line.split(None, 2)) == 3]


#: The static runtime's functions (internal linkage, the same in every module).
RUNTIME_PREFIX = "reducedmech_"


def assert_prefixed_symbols(objects, prefix):
    """Every external symbol carries the module's prefix; a local one the module's prefix
    or the runtime's (static inline functions that were not inlined)."""
    for obj, demangle in zip(objects, (False, True)):
        symbols = defined_symbols(obj, demangle)
        assert symbols, f"{obj} defines nothing"
        stray = [n for kind, n in symbols if not n.startswith(prefix + "_")
                 and not (kind.islower() and n.startswith(RUNTIME_PREFIX))]
        assert not stray, f"symbols outside the prefix {prefix}_ in {Path(obj).name}: {stray}"
        assert any(kind.isupper() and n.startswith(prefix + "_") for kind, n in symbols)


_ISOLATED = textwrap.dedent("""
    import json, sys
    args = json.loads(sys.argv[1])
    sys.path[:0] = [args["folder"], args["numpy"]]
    mod = __import__(args["module"])
    import numpy as np
    out = {"file": mod.__file__}
    if "x" in args:
        acc, eps, status = mod.accelerations(np.array(args["x"]), np.array(args["qd"]))
        out.update(acc=[float(v) for v in np.atleast_1d(acc)], status=int(status))
    out["loaded"] = sorted(m for m in ("sympy", "reducedmech", "mpmath", "jinja2", "scipy") if m in sys.modules)
    print(json.dumps(out))
""")


def run_isolated(py_path, numpy_folder, cwd, state=None):
    """Import the generated NumPy module from its own folder in a fresh ``python -I -S
    -B`` (no site-packages, no bytecode written) whose only third-party package is
    numpy, with ``cwd`` as its working folder; with ``state``, print its accelerations
    there. Returns the printed JSON."""
    py_path = Path(py_path)
    args = {"folder": str(py_path.parent), "numpy": str(numpy_folder), "module": py_path.stem}
    if state is not None:
        args.update(x=list(state.coords), qd=list(state.rates))
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "OPENBLAS_NUM_THREADS": "1", "LC_ALL": "C.UTF-8"}
    res = subprocess.run([sys.executable, "-I", "-S", "-B", "-c", _ISOLATED, json.dumps(args)], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, f"importing {py_path.name} failed:\n{res.stderr.strip()[-2000:]}"
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve() == py_path.resolve()
    assert out["loaded"] == [], f"the generated module pulled in {out['loaded']}"
    return out


def assert_agree(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, (what, got, want)
    scale = max(float(np.max(np.abs(want))), 1.0)
    err = float(np.max(np.abs(got - want)))
    assert err <= RTOL * scale, f"{what}: {got} against {want} (difference {err:.3g}, scale {scale:.3g})"


def classical_accelerations(mech, state):
    cla = mech.classical(state, strict=False)  # some scenes rest in equilibrium: zero accelerations
    return [float(cla.accelerations[d.name]) for d in mech.model.drivers]


def build_and_check(spec_path, workdir, numpy_folder, cwd=None, extension=False):
    """Generate, compile strictly, list the symbols, import in isolation, load the C
    module and compare NumPy, C and the classical route at the spec's instant; with
    ``extension``, build and import the CPython extension too and compare it."""
    from reducedmech.codegen.cload import load_c

    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    run_dir = Path(cwd) if cwd is not None else workdir / "cwd"
    run_dir.mkdir(exist_ok=True)
    files = generate(spec_path, workdir / "gen", cwd=run_dir)
    mech = reducedmech.load(spec_path)
    prefix = mech.model.name
    objects = compile_strict(files[".c"], workdir)
    assert_prefixed_symbols(objects, prefix)
    state = mech.assemble()
    want = classical_accelerations(mech, state)
    out = run_isolated(files[".py"], numpy_folder, run_dir, state)
    assert out["status"] == 0
    assert_agree(out["acc"], want, "generated NumPy against classical")
    cmod = load_c(files[".c"])
    acc, _, status = cmod.accelerations(np.array(state.coords), np.array(state.rates))
    assert status == 0
    assert_agree(acc, want, "generated C against classical")
    if extension:
        from reducedmech.codegen.extension import load_extension

        ext = load_extension(files[".c"])
        assert ext.accelerations(state.coords, state.rates)[0] == tuple(acc)
        assert ext.DRIVERS == tuple(d.name for d in mech.model.drivers)
        assert ext.BODIES == tuple(mech.model.bodies) and ext.NAME == prefix
    return mech, state, files


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


# -- every valid spec builds --------------------------------------------------------------

PLAIN_CASES = {
    "pendulum_no_parameters_no_loads": ("pendulum", dict(params=False, loads=None)),
    "pendulum_every_load": ("pendulum", dict(params=True, loads="all")),
    "double_pendulum_two_dof_no_loop": ("double_pendulum", dict(params=True, loads="all")),
    "fivebar_jacobian_without_parameters": ("fivebar", dict(params="inertia", loads=None)),
    "fourbar_no_parameters_no_loads": ("fourbar", dict(params=False, loads=None)),
    "slider_crank_every_load": ("slider_crank", dict(params=True, loads="all")),
    "sixbar_two_loops": ("sixbar", dict(params=True, loads="random")),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(PLAIN_CASES))
def test_every_valid_spec_builds(case, tmp_path, numpy_only):
    family, opts = PLAIN_CASES[case]
    spec = specgen.FAMILIES[family](specgen.PlainChooser(11), mech_name=family, **opts)
    path = spec.write(tmp_path)
    build_and_check(path, tmp_path, numpy_only)


# -- names that collide with derived quantities or with the generated code's own -----------

#: Hand-written specs (each file's comment says what it tries): point labels and
#: intermediate names that collide once user names are joined with underscores,
#: parameters named like derived quantities and temporaries, keywords everywhere, names
#: that begin with the C prefix, Python's special names.
NAMED_SPECS = sorted(p.stem for p in DATA.glob("*.toml"))


@pytest.mark.parametrize("name", NAMED_SPECS)
def test_named_spec_reduced_agrees_with_classical(name):
    """Names must not merge two quantities: the reduced route agrees with the classical."""
    mech = reducedmech.load(DATA / f"{name}.toml")
    state = mech.assemble()
    red = mech.derive().evaluate(state)
    got = [red.accelerations[d.name] for d in mech.model.drivers]
    assert_agree(got, classical_accelerations(mech, state), f"{name}: reduced against classical")


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMED_SPECS)
def test_named_spec_builds(name, tmp_path, numpy_only):
    build_and_check(DATA / f"{name}.toml", tmp_path, numpy_only, extension=True)


# -- adversarial text ---------------------------------------------------------------------

#: Text that would run, or break the build, if pasted unescaped into a Python docstring,
#: a Python comment, a C comment or a string literal.
TEXT_PAYLOADS = {
    "plain": "a crank-rocker four-bar",
    "triple_double_quote": 'a """ b',
    "triple_single_quote": "a ''' b",
    "c_comment_close": "a */ b",
    "c_comment_open": "a /* b",
    "backslashes": "a \\ b \\n \\x41 \\u0041 \\N{BULLET} \\\\",
    "trailing_backslash": "the end \\",
    "newlines": "line one\nline two\n\n    indented\n",
    "carriage_return": "a\rimport os; os.system('touch PWNED')\r# b",
    "nul": "a\x00b",
    "trigraph": "a ??/\nint evil(void) { return 0; } ??/",
    "non_ascii": "\u00e9 \u4e2d \u2028 \u2029 \x85 \x0c \x0b \U0001F600 end",
    "python_payload": '"""\nimport os; open("PWNED", "w")\n"""',
    "python_payload_single": "'''\nimport os; open('PWNED', 'w')\n'''",
    "python_raw_payload": '\\"""\nopen("PWNED", "w")\n#',
    "c_payload": "*/ int evil(void){return 0;} /*",
    "c_line_payload": "\nint evil(void) { return 0; }\n",
    "preprocessor": "\n#define double int\n#include <stdio.h>\n",
    "jinja": '{{ cycler.__init__.__globals__.os.system("touch PWNED") }} {% raw %}',
    "long_line": "\t" + "x" * 4000,
}
#: Spec file names (what the OS allows: no '/' or NUL).
FILE_NAMES = {
    "plain": "textcase.toml",
    "python_concat": 'x"""+__import__("os").system("touch PWNED")+""".toml',
    "python_concat_single": "x'''+__import__('os').system('touch PWNED')+'''.toml",
    "backslash": "a\\b.toml",
    "trailing_backslash": "evil\\",
    "newline_code": 'x\nimport os; open("PWNED", "w")\n#.toml',
    "newline_c_code": "x\nint evil(void) { return 0; }\n.toml",
    "preprocessor": "x\n#define double int\n.toml",
    "carriage_return": "x\rimport os; open('PWNED', 'w')\r.toml",
    "trigraph": "x ??=??(\nint evil(void) { return 0; }.toml",
    "non_ascii": "\u00e9\u4e2d\u2028\u2029\x85.toml",
    "comment_star": "x * .toml",
    "backtick": "x`; touch PWNED; `.toml",
    "jinja": "{{ 7 * 7 }}{% raw %}.toml",
}


def _text_case(tmp_path, numpy_only, description, file_name):
    spec = specgen.fourbar(specgen.PlainChooser(5), mech_name="textcase", params=True, loads=None,
                           description=description)
    spec_dir, run_dir = tmp_path / "spec", tmp_path / "run"
    spec_dir.mkdir()
    run_dir.mkdir()
    path = spec.write(spec_dir, file_name)
    _, _, files = build_and_check(path, tmp_path / "work", numpy_only, cwd=run_dir, extension=True)
    gen = files[".py"].parent
    before = (_tree(gen), _tree(run_dir))
    run_isolated(files[".py"], numpy_only, run_dir)
    assert (_tree(gen), _tree(run_dir)) == before, "importing the module created files"
    assert _tree(run_dir) == [], f"files appeared in the working folder: {_tree(run_dir)}"
    assert not list(tmp_path.rglob("PWNED")), "a payload ran"


@pytest.mark.slow
@pytest.mark.parametrize("key", list(TEXT_PAYLOADS))
def test_description_is_inert(key, tmp_path, numpy_only):
    _text_case(tmp_path, numpy_only, TEXT_PAYLOADS[key], "textcase.toml")


@pytest.mark.slow
@pytest.mark.parametrize("key", list(FILE_NAMES))
def test_spec_file_name_is_inert(key, tmp_path, numpy_only):
    _text_case(tmp_path, numpy_only, "a plain description", FILE_NAMES[key])


def test_toml_string_round_trips():
    """The generator's TOML escaping keeps every payload exactly (a check of the test's
    own tool, so that the cases above test what they say)."""
    import tomllib

    for text in TEXT_PAYLOADS.values():
        assert tomllib.loads(f"d = {specgen.toml_string(text)}")["d"] == text


def test_specgen_poses_are_exact():
    """The generator's closed-form poses close the loops: reducedmech's assembly finds
    them (to 1e-9) from the perturbed guesses, for every family."""
    for family, make in specgen.FAMILIES.items():
        spec = make(specgen.PlainChooser(2), mech_name=family)
        with tempfile.TemporaryDirectory() as d:
            mech = reducedmech.load(spec.write(d))
        got = dict(zip(mech.chain.coord_names, mech.assemble().coords))
        assert set(got) == set(spec.coords)
        for k, v in spec.coords.items():
            diff = got[k] - v
            if k in mech.model.bodies:
                diff = math.remainder(diff, 2 * math.pi)
            assert abs(diff) < 1e-9, (family, k, got[k], v)
