"""The static runtime of the generated code (docs/codegen.md, "The runtime"): emitted as
it is stored, the same bytes for every mechanism; generated C modules of two mechanisms
link into one C or C++ program and agree there with the classical route; the runtime's
names cannot clash with a generated module's; its table matches the modules' tables;
a runtime of another version is refused."""

import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech import tolerances
from reducedmech.codegen.generate import generate_files
from reducedmech.codegen.render import TARGETS
from reducedmech.codegen.signatures import MECHANISM_FIELDS, RUNTIME_API
from reducedmech.spec.reader import check_mechanism_name

from conftest import mechanism, random_states

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated"
TEMPLATES = ROOT / "templates"
RUNTIMES = {t: TARGETS[t].runtime for t in TARGETS}  # target -> (stored file, emitted name)
STRICT = ["-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def _write(files, folder):
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder


def _compilers():
    for cc in ("gcc", "g++"):
        if shutil.which(cc) is None:
            pytest.fail(f"{cc} is not installed")


@pytest.fixture(scope="module")
def two_modules(tmp_path_factory):
    """fourbar and slider_crank generated (all targets) into two folders."""
    base = tmp_path_factory.mktemp("two")
    return {name: _write(generate_files(mechanism(name), "all"), base / name) for name in ("fourbar", "slider_crank")}


def test_runtime_is_emitted_verbatim_for_every_mechanism(two_modules):
    """Every generated folder holds each target's runtime with the stored file's bytes:
    two mechanisms here, the folded build and every checked-in folder."""
    folded = generate_files(mechanism("paper_fivebar"), "all", fold=True)
    for stored, emitted in RUNTIMES.values():
        want = (TEMPLATES / stored).read_bytes()
        assert b"{{" not in want and b"{%" not in want  # not a template: nothing is rendered into it
        copies = [two_modules[name] / emitted for name in two_modules]
        copies += [p / emitted for p in sorted(GEN.iterdir()) if p.is_dir()]
        assert len(copies) >= 7
        for path in copies:
            assert path.read_bytes() == want, f"{path} differs from {stored}"
        assert folded[emitted].encode("utf-8") == want


def test_generated_files_list_the_module_first_and_the_runtimes_last():
    names = list(generate_files(mechanism("fourbar"), "all"))
    assert names[-2:] == [RUNTIMES["numpy"][1], RUNTIMES["c"][1]]
    assert names[0] == "fourbar.py"


_MAIN = r"""
#include <stdio.h>
#include "fourbar.h"
#include "slider_crank.h"

int main(void)
{
    const double d1[FOURBAR_N_DRIVERS] = {@D1@}, g1[FOURBAR_N_DEPENDENT] = {@G1@}, qd1[FOURBAR_N_DRIVERS] = {@QD1@};
    const double d2[SLIDER_CRANK_N_DRIVERS] = {@D2@}, g2[SLIDER_CRANK_N_DEPENDENT] = {@G2@};
    const double qd2[SLIDER_CRANK_N_DRIVERS] = {@QD2@};
    double x1[FOURBAR_N_COORDS], acc1[FOURBAR_N_DRIVERS], eps1[FOURBAR_N_BODIES];
    double x2[SLIDER_CRANK_N_COORDS], acc2[SLIDER_CRANK_N_DRIVERS], eps2[SLIDER_CRANK_N_BODIES];
    int i;
    int s1 = fourbar_forward(d1, qd1, g1, fourbar_defaults, x1, acc1, eps1);
    int s2 = slider_crank_forward(d2, qd2, g2, slider_crank_defaults, x2, acc2, eps2);
    printf("%d %d", s1, s2);
    for (i = 0; i < FOURBAR_N_DRIVERS; ++i) printf(" %.17g", acc1[i]);
    for (i = 0; i < SLIDER_CRANK_N_DRIVERS; ++i) printf(" %.17g", acc2[i]);
    printf("\n");
    return 0;
}
"""


def _main_source():
    """The program's source with each mechanism's instant (drivers, rates) and a guess
    off its assembled pose; returns it and the classical accelerations there."""
    src, want = _MAIN, []
    for k, name in ((1, "fourbar"), (2, "slider_crank")):
        mech = mechanism(name)
        st = mech.assemble()
        s = len(mech.model.drivers)
        guess = np.array(st.coords[s:]) + 0.01
        for key, vals in ((f"D{k}", st.coords[:s]), (f"G{k}", guess), (f"QD{k}", st.rates)):
            src = src.replace(f"@{key}@", ", ".join(repr(float(v)) for v in vals))
        cla = mech.classical(st)
        want += [float(cla.accelerations[d.name]) for d in mech.model.drivers]
    return src, np.array(want)


@pytest.mark.parametrize("main_lang", ["c", "c++"])
def test_two_generated_c_modules_link_into_one_program(two_modules, tmp_path, main_lang):
    """Both modules compiled as C99 (and, for the C++ main, one of them as C++ too), a
    main including both headers, linked: no duplicate symbol, no global symbol outside
    the modules' prefixes, and each module's forward dynamics from a perturbed guess
    gives the classical route's accelerations."""
    _compilers()
    src, want = _main_source()
    main = tmp_path / ("main.c" if main_lang == "c" else "main.cpp")
    main.write_text(src, encoding="utf-8")
    objects = []
    for name, folder in two_modules.items():
        obj = tmp_path / f"{name}.o"
        lang = ["g++", "-x", "c++", "-std=c++17"] if (main_lang == "c++" and name == "fourbar") else ["gcc", "-std=c99"]
        res = subprocess.run([*lang, *STRICT, "-c", str(folder / f"{name}.c"), "-o", str(obj)],
                             capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", res.stderr
        objects.append((name, obj))
    compiler = ["gcc", "-std=c99"] if main_lang == "c" else ["g++", "-std=c++17"]
    inc = [f for folder in two_modules.values() for f in ("-I", str(folder))]
    exe = tmp_path / "both"
    res = subprocess.run([*compiler, *STRICT, *inc, str(main), *[str(o) for _, o in objects], "-o", str(exe), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    for name, obj in objects:
        nm = subprocess.run(["nm", "-g", "--defined-only", str(obj)], capture_output=True, text=True, check=True)
        names = [line.split()[-1] for line in nm.stdout.splitlines() if line.strip()]
        assert names and all(n.startswith(name + "_") for n in names), names
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert out[:2] == ["0", "0"], out
    got = np.array([float(v) for v in out[2:]])
    assert got.shape == want.shape
    assert np.max(np.abs(got - want)) <= 1e-9 * max(1.0, float(np.max(np.abs(want)))), (got, want)


def _identifiers(text):
    return set(re.findall(r"\b(?:reducedmech|REDUCEDMECH)_\w+|\bREDUCEDMECH_RUNTIME\b", text))


def test_runtime_names_cannot_clash_with_a_generated_module():
    """Every name the C runtime defines begins with reducedmech_ / REDUCEDMECH_, and no
    mechanism name can give a generated identifier equal to one: NAME_suffix equals
    reducedmech_rest only for NAME = reducedmech (refused) or NAME = reducedmech_<head>
    with rest = <head>_suffix; no generated suffix is such a tail."""
    text = (TEMPLATES / RUNTIMES["c"][0]).read_text(encoding="utf-8")
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    functions = set(re.findall(r"^static inline \w+ (\w+)\(", code, flags=re.M))
    defined = functions | set(re.findall(r"#define\s+(\w+)", code))
    defined |= set(re.findall(r"typedef\s+struct\s+(\w+)", code)) | set(re.findall(r"^}\s*(\w+);", code, flags=re.M))
    assert len(functions) >= 8 and "REDUCEDMECH_RUNTIME" in defined and "reducedmech_mechanism" in defined
    assert all(n.startswith(("reducedmech_", "REDUCEDMECH_")) or n == "REDUCEDMECH_RUNTIME" for n in defined), defined
    with pytest.raises(reducedmech.SpecError):
        check_mechanism_name("reducedmech")
    suffixes = set()
    for folder in GEN.iterdir():
        if folder.is_dir():
            name = folder.name
            for ext in (".c", ".h"):
                body = (folder / (name + ext)).read_text(encoding="utf-8")
                for prefix in (name + "_", name.upper() + "_"):
                    suffixes |= {m[len(prefix):] for m in re.findall(rf"\b{prefix}\w+", body)}
    suffixes |= {s.lower() for s in suffixes} | {s.upper() for s in suffixes}
    assert {"solve_position", "forward", "rt_residual", "mechanism", "N_COORDS", "WORK"} <= suffixes
    for ident in defined:
        parts = ident.split("_")
        for k in range(2, len(parts)):  # NAME = parts[:k] (longer than "reducedmech"), suffix = the rest
            tail = "_".join(parts[k:])
            assert tail not in suffixes and not tail.lower().startswith("partial_"), (ident, tail)


def test_mechanism_table_matches_the_runtime(tmp_path):
    """The generated C table is positional (C++17 has no designated initializers): the
    runtime's struct has the fields of MECHANISM_FIELDS in that order; the NumPy
    module's table has the same fields."""
    text = (TEMPLATES / RUNTIMES["c"][0]).read_text(encoding="utf-8")
    body = text.split("typedef struct reducedmech_mechanism {", 1)[1].split("} reducedmech_mechanism;", 1)[0]
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    fields = []
    for decl in body.split(";"):
        decl = decl.strip()
        if not decl:
            continue
        m = re.match(r"\w+\s*\(\*(\w+)\)", decl)
        if m:
            fields.append(m.group(1))
        else:
            fields += [re.sub(r"^.*[\s*]", "", v.strip()) for v in decl.split(",")]
    assert fields == [f for f, _ in MECHANISM_FIELDS]
    folder = _write(generate_files(mechanism("slider_crank"), "all", fold=True), tmp_path)
    mod = TARGETS["numpy"].load(folder, "slider_crank_folded")
    # (the NumPy table also holds the one-state kernels, NAME_1, and their angle flags)
    assert {f for f in vars(mod._MECHANISM) if not f.endswith("_1")} == set(fields)
    source = (folder / "slider_crank_folded.c").read_text(encoding="utf-8")
    table = source.split("static const reducedmech_mechanism slider_crank_folded_mechanism = {", 1)[1]
    assert re.findall(r"/\* (\w+) \*/", table.split("};", 1)[0]) == fields


def test_generated_constants_are_the_tolerances():
    """The runtime gets reducedmech's own numbers: the NumPy module's constants and the C
    header's macros are the values of reducedmech.tolerances (read from the files)."""
    names = ("RESIDUAL_TOL", "NEWTON_STOP_TOL", "STEP_TOL", "MAX_ANGLE_STEP", "NEWTON_MAX_ITER", "SINGULAR_TOL",
             "MASS_RDET_TOL")
    files = generate_files(mechanism("slider_crank"), "all")
    for name in names:
        want = getattr(tolerances, name)
        m = re.search(rf"^{name} = (.+)$", files["slider_crank.py"], flags=re.M)
        assert m and float(m.group(1)) == want, name
        m = re.search(rf"#define SLIDER_CRANK_{name} (\S+)", files["slider_crank.h"])
        assert m and float(m.group(1)) == want, name


def test_a_runtime_of_another_version_is_refused(tmp_path):
    _compilers()
    files = generate_files(mechanism("fourbar"), "all")
    folder = _write(files, tmp_path / "old")
    py = folder / RUNTIMES["numpy"][1]
    py.write_text(py.read_text().replace(f"API = {RUNTIME_API}", f"API = {RUNTIME_API + 1}"), encoding="utf-8")
    h = folder / RUNTIMES["c"][1]
    h.write_text(h.read_text().replace(f"#define REDUCEDMECH_RUNTIME {RUNTIME_API}",
                                       f"#define REDUCEDMECH_RUNTIME {RUNTIME_API + 1}"), encoding="utf-8")
    script = "import sys; sys.path.insert(0, sys.argv[1]); import fourbar"
    res = subprocess.run([sys.executable, "-c", script, str(folder)], capture_output=True, text=True)
    assert res.returncode != 0 and "from another version of reducedmech" in res.stderr, res.stderr
    res = subprocess.run(["gcc", "-std=c99", "-c", str(folder / "fourbar.c"), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "from another version of reducedmech" in res.stderr, res.stderr


def test_numpy_module_imported_by_path_finds_its_runtime(tmp_path):
    """Loaded by its file path from a fresh interpreter whose sys.path lacks the folder,
    the module loads the runtime beside it and solves the position from a guess."""
    folder = _write(generate_files(mechanism("fourbar"), "numpy"), tmp_path / "gen")
    mech = mechanism("fourbar")
    st = mech.assemble()
    script = textwrap.dedent(f"""
        import importlib.util, sys
        spec = importlib.util.spec_from_file_location("anything", {str(folder / "fourbar.py")!r})
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        x, status = mod.solve_position({list(st.coords[:1])!r}, {[v + 0.05 for v in st.coords[1:]]!r})
        print(int(status), *[repr(float(v)) for v in x])
    """)
    res = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out = res.stdout.split()
    assert out[0] == "0"
    assert np.max(np.abs(np.array([float(v) for v in out[1:]]) - np.array(st.coords))) < 1e-12


def test_runtime_prefixes_are_reserved_in_generated_code(tmp_path):
    """Spec names in the runtime's namespace (REDUCEDMECH_RUNTIME is its include guard, a
    macro) are renamed; the module still compiles strictly and matches the classical
    route."""
    _compilers()
    text = Path(str(reducedmech.spec.bundled_spec("fourbar"))).read_text(encoding="utf-8")
    text = re.sub(r"\bpx\b", "REDUCEDMECH_RUNTIME", text)
    text = re.sub(r"\bpy\b", "reducedmech_solve_position", text)
    spec = tmp_path / "clash.toml"
    spec.write_text(text.replace('name = "fourbar"', 'name = "clash"'), encoding="utf-8")
    mech = reducedmech.load(spec)
    files = generate_files(mech, "all")
    folder = _write(files, tmp_path / "gen")
    assert "REDUCEDMECH_RUNTIME -> v_REDUCEDMECH_RUNTIME" in files["clash.h"]
    assert "reducedmech_solve_position -> v_reducedmech_solve_position" in files["clash.h"]
    for cmd in (["gcc", "-std=c99"], ["g++", "-x", "c++", "-std=c++17"]):
        res = subprocess.run([*cmd, *STRICT, "-c", str(folder / "clash.c"), "-o", str(tmp_path / "c.o")],
                             capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", res.stderr
    from reducedmech.codegen.cload import load_c

    st = mech.assemble()
    acc, _, status = load_c(folder / "clash.c").accelerations(np.array(st.coords), np.array(st.rates))
    want = [float(mech.classical(st).accelerations[d.name]) for d in mech.model.drivers]
    assert status == 0 and np.max(np.abs(acc - want)) <= 1e-9 * max(1.0, float(np.max(np.abs(want))))


@pytest.mark.parametrize("name", ["paper_fivebar", "slider_2dof", "watt_sixbar"])
def test_runtime_newton_reaches_reducedmechs_own_pose(name, rng):
    """From the same guesses (near and up to 0.4 rad or m off), the runtime's position
    analysis in C and NumPy and reducedmech's own solver (reducedmech.position) assemble
    the same pose, which the acceptance test accepts."""
    from reducedmech.codegen.inmemory import c_module, numpy_module
    from reducedmech.position import PositionSolver

    mech = mechanism(name)
    mod, cmod = numpy_module(mech), c_module(mech)
    s = len(mech.model.drivers)
    for st in random_states(mech, 15, rng):
        p = np.array(st.params)
        solver = PositionSolver.for_chain(mech.chain, p)
        for off in (1e-3, 0.05, 0.4):
            q = np.array(st.coords[:s])
            guess = np.array(st.coords[s:]) + rng.uniform(-off, off, len(st.coords) - s)
            ref = solver.newton(q, guess)
            x_np, status_np = mod.solve_position(q[None, :], guess[None, :], p)
            x_c, status_c = cmod.solve_position(q, guess, p)
            assert ref.converged and status_np[0] == 0 and status_c == 0, (st.coords, guess)
            assert np.max(np.abs(x_c - ref.x)) < 1e-11 and np.max(np.abs(x_np[0] - ref.x)) < 1e-11
            assert solver.closes(solver.residual(x_c))


def test_the_static_runtimes_carry_the_closed_form_bound():
    """The runtimes' literal bound on the coordinates of a closed-form answer taken
    without the acceptance test is reducedmech.tolerances.CLOSED_FORM_MAX."""
    import re

    from reducedmech import tolerances
    from reducedmech.resources import template_root

    root = Path(str(template_root()))
    c = re.search(r"#define REDUCEDMECH_CLOSED_FORM_MAX (\S+)", (root / "c" / "_reducedmech_runtime.h").read_text())
    py = re.search(r"^CLOSED_FORM_MAX = (\S+)$", (root / "numpy" / "_reducedmech_runtime.py").read_text(), re.M)
    assert float(c.group(1)) == float(py.group(1)) == tolerances.CLOSED_FORM_MAX
