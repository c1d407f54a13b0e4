"""The generated C of every bundled example under AddressSanitizer and
UndefinedBehaviorSanitizer, driven by a fuzz harness (tests/c/fuzz_harness.c) that
calls every generated function with random inputs — states near the spec's assembled
pose, moderate values, no inertia, NaN, +-inf, huge and tiny values — and checks the
status codes, that outputs are NaN on a nonzero status and finite on status 0 (finite
moderate inputs), that every output is written, that batches equal the single calls and
that a state reported assembled closes the loops.

The harness is generic: it is compiled per module with the module's header forced in
(-include) and a few -D defines read from the header (its NAME_N_* sizes, the partial
mechanisms' names, which optional functions it has) and from the bundled spec (an
assembled state, the indices of the mass and inertia parameters).
"""

import math
import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech.codegen.cload import load_c

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("sanitizers")]

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated"
HARNESS = Path(__file__).parent / "c" / "fuzz_harness.c"
C_FILES = sorted(p for p in GEN.glob("*/*.c") if not p.name.endswith("_ext.c"))
SAN_FLAGS = ["-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
             "-Wall", "-Wextra"]
ITERATIONS = 3000
#: No leak checking (the generated code does not allocate; LeakSanitizer needs ptrace,
#: which some CI sandboxes refuse); any other report aborts the run.
SAN_ENV = {"ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0:halt_on_error=1",
           "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}
#: Generated functions the harness calls; those marked optional are called when the header has them.
REQUIRED = ("residual", "jacobian", "newton_step", "influence", "second_partials", "velocities", "reduced",
            "energy", "accelerations_driver_chart", "accelerations",
            "solve_position", "forward", "accelerations_batch", "forward_batch",
            "simulate_rk4")
OPTIONAL = ("pose_check", "inverse_dynamics")

#: Check tags (see tests/c/fuzz_harness.c) of known, not yet fixed bugs: skipped in the
#: main run so that they do not mask other failures. None are open: the six bugs this
#: harness found (solve_position reporting an open loop or an overflow as assembled,
#: partial_<q> and the 1-DOF accelerations without a NO_INERTIA check, forward keeping x
#: on a failure) are fixed, and their reproductions are regression tests.
KNOWN = {}


def _prototypes(header, prefix):
    """Function name (without the prefix) -> its parameter list, from the cdef block."""
    block = header.split("/* cdef-begin */", 1)[1].split("/* cdef-end */", 1)[0]
    block = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    return {m.group(1): m.group(2) for m in re.finditer(rf"\b(?:int|size_t)\s+{prefix}_(\w+)\s*\(([^)]*)\)", block)}


def _spec_name(header):
    m = re.search(r"from the spec (\w+)\.(?:toml|json)", header)
    return m.group(1) if m else None


def harness_defines(c_path):
    """The -include and -D flags of the harness for one generated module."""
    c_path = Path(c_path)
    prefix = c_path.stem
    header = c_path.with_suffix(".h").read_text(encoding="utf-8")
    source = c_path.read_text(encoding="utf-8")
    protos = _prototypes(header, prefix)
    missing = [f for f in REQUIRED if f not in protos]
    assert not missing, f"{prefix}.h lacks {missing}: the fuzz harness needs updating"
    partials = sorted((f for f in protos if f.startswith("partial_")), key=lambda f: header.index(f"{prefix}_{f}("))
    assert partials, f"{prefix}.h declares no partial_<driver> function"
    flags = ["-include", str(c_path.with_suffix(".h")), f"-DMECH={prefix}", f"-DMECH_UP={prefix.upper()}",
             "-DFUZZ_PARTIALS=" + " ".join(f"X({f[len('partial_'):]})" for f in partials)]
    blocks = [int(k) for k in re.findall(r"\bdets\[(\d+)\]\s*=", source)]
    flags.append(f"-DFUZZ_N_BLOCKS={max(blocks) + 1 if blocks else 1}")
    flags += [f"-DFUZZ_HAVE_{f}" for f in OPTIONAL if f in protos]
    newton_outs = re.findall(r"\*\s*(?:\w+_RESTRICT\s+)?(\w+)\s*(?:,|$)", protos["newton_step"])
    if "resid" in newton_outs:
        flags.append("-DFUZZ_NEWTON_RESID")
    # Time-dependent modules take a time argument t after p in some functions.
    for f, args in protos.items():
        if re.search(r"\bdouble\s+t\b", args):
            flags.append(f"-DTA_{'partial' if f.startswith('partial_') else f}=0.25,")
    # An assembled state of the spec, and the mass/inertia parameters.
    spec = _spec_name(header)
    if spec in reducedmech.spec.BUNDLED:
        mech = reducedmech.load(spec)
        st = mech.assemble()
        coords = re.findall(r"\*\s+x\[(\d+)\] = (\w+)", header)
        assert [n for _, n in coords] == [str(c) for c in mech.chain.coords], "coordinate order"
        flags.append("-DFUZZ_X0=" + ",".join(repr(float(v)) for v in st.coords))
        flags.append("-DFUZZ_QD0=" + ",".join(repr(float(v)) for v in st.rates))
        params = dict((name, int(i)) for i, name in re.findall(r"\*\s+p\[(\d+)\] = (\w+) =", header))
        inertial = set()
        for body in mech.model.bodies.values():
            for e in (body.mass, body.inertia):
                if e is not None:
                    inertial |= {s.name for s in e.free_symbols}
        idx = sorted(params[n] for n in inertial if n in params)
        if idx:
            flags.append("-DFUZZ_INERTIA_PARAMS=" + ",".join(map(str, idx)))
    return flags


def build(c_path, out_dir):
    """Compile the harness with one generated module under the sanitizers; returns the
    executable and the compiler's stderr."""
    c_path = Path(c_path)
    exe = Path(out_dir) / f"fuzz_{c_path.stem}"
    cmd = ["gcc", *SAN_FLAGS, *harness_defines(c_path), "-I", str(c_path.parent), str(HARNESS), str(c_path),
           "-lm", "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"
    return exe, res.stderr


def run(exe, iterations=ITERATIONS, seed=0, skip=()):
    env = {**os.environ, **SAN_ENV}
    return subprocess.run([str(exe), str(iterations), str(seed), *skip], capture_output=True, text=True, env=env,
                          timeout=120)


def statuses(stdout):
    """Function -> {status: count} from the harness summary."""
    out = {}
    for m in re.finditer(r"^statuses (\w+): (.*)$", stdout, flags=re.M):
        out[m.group(1)] = {int(k) if k != "other" else k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", m.group(2))}
    return out


@pytest.fixture(scope="session")
def harnesses(tmp_path_factory):
    """Every module's harness, compiled in parallel once per session: name -> (exe, compiler stderr)."""
    if shutil.which("gcc") is None:
        pytest.fail("gcc is not installed")
    out = tmp_path_factory.mktemp("fuzz")
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        built = dict(zip([p.stem for p in C_FILES], pool.map(lambda p: build(p, out), C_FILES)))
    return built


def _skips(c_path, *keep):
    """The check tags of the known bugs, but those in ``keep``."""
    return [tag for bug, tags in KNOWN.items() if bug not in keep for tag in tags]


@pytest.mark.parametrize("path", C_FILES, ids=lambda p: p.stem)
def test_generated_c_under_sanitizers(path, harnesses):
    """Every generated function of the module, fuzzed: the harness compiles warning-free,
    the process exits 0 with an empty stderr (no ASan/UBSan report) and no check failed;
    the fuzzing reached every status of interest."""
    exe, cc_err = harnesses[path.stem]
    assert cc_err == "", f"warnings compiling the harness with {path.name}:\n{cc_err}"
    res = run(exe, skip=_skips(path))
    assert res.stderr == "", f"sanitizer report (exit {res.returncode}):\n{res.stderr[-6000:]}"
    assert res.returncode == 0, res.stdout[-6000:]
    assert re.search(rf"{ITERATIONS} iterations, \d+ calls, \d+ checks, 0 failures", res.stdout), res.stdout
    # The fuzzing reached the interesting branches: regular and singular poses, assembled
    # and failed position analyses, no inertia, integrated motions.
    seen = statuses(res.stdout)
    assert set(seen) >= {"accelerations", "reduced", "solve_position", "forward", "simulate_rk4",
                         "accelerations_batch", "forward_batch", *[f for f in seen if f.startswith("partial_")]}
    assert seen["accelerations"][0] > 100 and seen["accelerations"][1] > 100
    assert seen["solve_position"][0] > 100 and seen["solve_position"][1] + seen["solve_position"][3] > 50
    assert seen["forward_batch"][0] > 100 and seen["forward_batch"][3] > 0
    assert seen["simulate_rk4"][0] > 50
    if "FUZZ_INERTIA_PARAMS" in " ".join(harness_defines(path)):
        assert seen["accelerations"][2] > 50 and seen["reduced"][2] > 50
        assert all(seen[f][2] > 50 for f in seen if f.startswith("partial_"))


def test_harness_catches_garbage(tmp_path):
    """The harness and the sanitizers are sharp: a module whose accelerations leave an
    output unwritten on a singular pose, return garbage instead of NaN, or write past the
    end of acc fails."""
    src = GEN / "fourbar" / "fourbar.c"
    for name, edit in [("unwritten", lambda t: t.replace("        eps[2] = NAN;\n", "", 1)),
                       ("garbage", lambda t: t.replace("        acc[0] = NAN;\n", "        acc[0] = 1.0;\n", 1)),
                       ("overflow", lambda t: t.replace("    acc[0] = ddphi_crank;\n",
                                                        "    acc[1] = ddphi_crank;\n", 1))]:
        folder = tmp_path / name
        folder.mkdir()
        text = src.read_text(encoding="utf-8")
        bad = edit(text)
        assert bad != text
        (folder / "fourbar.c").write_text(bad, encoding="utf-8")
        shutil.copy(src.with_suffix(".h"), folder / "fourbar.h")
        shutil.copy(src.parent / "_reducedmech_runtime.h", folder)
        exe, _ = build(folder / "fourbar.c", folder)
        res = run(exe, iterations=300, skip=_skips(src))
        if name == "overflow":
            assert res.returncode != 0 and "AddressSanitizer: stack-buffer-overflow" in res.stderr, res.stderr[-2000:]
            continue
        assert res.returncode == 1 and "FAIL [" in res.stdout, (name, res.stdout[-2000:])
        assert ("[written] accelerations" if name == "unwritten" else "[nan] accelerations") in res.stdout


# ---------------------------------------------------------------------------------------
# Regression tests of the bugs the harness found (minimal reproductions)
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fivebar_c():
    return load_c(GEN / "paper_fivebar" / "paper_fivebar.c")


def test_solve_position_never_reports_an_open_loop(fivebar_c):
    """Found by the harness (check "closed"): solve_position reported 0 (assembled) for a
    NaN or infinite driver (C: NaN coordinates) and for a huge angle guess (C and NumPy:
    the relative step test passed at once, the loops open by 0.5 m); it never checked the
    residual once Newton stopped."""
    from test_codegen import _module

    mod = _module("paper_fivebar")
    p = fivebar_c.defaults
    failures = []
    for drivers, guess in [([math.nan, math.pi], [0.0, -1.5]),     # NaN driver: C gives x = NaN, status 0
                           ([math.pi / 2, math.inf], [0.0, -1.5]),  # infinite driver: the same
                           ([math.pi / 2, math.pi], [1e17, -1.5]),  # huge angle guess: "converged" at once
                           ([math.pi / 2, math.pi], [1e300, -1.5])]:
        for route, (x, status) in [("C", fivebar_c.solve_position(np.array(drivers), np.array(guess), p)),
                                   ("NumPy", mod.solve_position(np.array([drivers]), np.array([guess]), p))]:
            x, status = np.ravel(x), int(np.ravel(status)[0])
            if status == 0:
                phi, _ = mod.residual(x, p)
                if not (np.all(np.isfinite(x)) and np.max(np.abs(phi)) <= 1e-9):
                    failures.append(f"{route} solve_position({drivers}, guess {guess}) -> status 0, x = {x}, "
                                    f"residual {phi}")
    assert not failures, "\n".join(failures)


def test_partial_without_inertia_reports_no_inertia(fivebar_c):
    """Found by the harness (check "finite", no-inertia inputs): partial_<q> returned 0
    with eps53 = inf or NaN when J*_q = 0, where reduced and accelerations report
    NO_INERTIA (2)."""
    from test_codegen import _module

    mod = _module("paper_fivebar")
    p = fivebar_c.defaults.copy()
    for k, name in enumerate(mod.PARAMETERS):
        if name in ("J1A", "m3", "JC3", "J4H"):
            p[k] = 0.0
    x = np.array([math.pi / 2, math.pi, 0.0, -math.pi / 2])
    qd = np.array([40.0, 60.0])
    acc, eps, status = fivebar_c.accelerations(x, qd, p)
    assert status == 2  # the whole mechanism: reported
    out = fivebar_c.ffi.new("paper_fivebar_partial_t *")
    status = fivebar_c.fn("partial_crank")(fivebar_c._ptr(x), fivebar_c._ptr(qd), fivebar_c._ptr(p), out)
    assert status == 2 and math.isnan(out.eps53), (status, out.Jstar, out.eps53)
    res = mod.partial_crank(x[None, :], qd, p)  # a batch of one: no exception, the status
    assert res[-1][0] == 2 and np.isnan(res[4][0]), res


def test_c_forward_outputs_nan_on_failure(fivebar_c):
    """Found by the harness (check "nan"): forward kept the assembled x when the dynamics
    failed after a successful position analysis, although the header promises NaN
    outputs on every nonzero status."""
    p = fivebar_c.defaults.copy()
    p[1:5] = 0.0  # J1A, m3, JC3, J4H: no inertia
    x = np.empty(4)
    acc = np.empty(2)
    eps = np.empty(4)
    drivers, guess, qd = (np.array(v) for v in ([math.pi / 2, math.pi], [0.05, -1.5], [40.0, 60.0]))
    status = fivebar_c.fn("forward")(*[fivebar_c._ptr(a) for a in (drivers, qd, guess, p, x, acc, eps)])
    assert status == 2 and np.isnan(acc).all()
    assert np.isnan(x).all(), x


def test_one_dof_generated_code_reports_no_inertia():
    """Found by the harness (check "finite", no-inertia inputs): the generated code of a
    1-DOF mechanism had no NO_INERTIA check and returned 0 with infinite accelerations
    (symmetric_solve's acc_det for one driver was the bare symbol M_q_q, never assigned,
    so the code generator emitted no check); the symbolic route reports it."""
    from test_codegen import _module

    mech = reducedmech.load("fourbar")
    st = mech.assemble()
    c = load_c(GEN / "fourbar" / "fourbar.c")
    mod = _module("fourbar")
    p = c.defaults.copy()
    for k, name in enumerate(mod.PARAMETERS):
        if name in ("m1", "J1A", "m2", "JC2", "m3", "JC3"):
            p[k] = 0.0
    with pytest.raises(reducedmech.SingularPoseError, match="no inertia"):  # the symbolic route reports it
        mech.derive().evaluate(reducedmech.State(st.coords, st.rates, tuple(p)))
    acc, eps, status = c.accelerations(np.array(st.coords), np.array(st.rates), p)
    assert status == 2 and np.isnan(acc).all(), (acc, status)
    acc, eps, status = mod.accelerations(np.array([st.coords]), np.array(st.rates), p)
    assert status[0] == 2 and np.isnan(acc).all(), (acc, status)


def test_solve_position_with_overflowing_lengths():
    from test_codegen import _module

    c = load_c(GEN / "fourbar" / "fourbar.c")
    mod = _module("fourbar")
    names = list(mod.PARAMETERS)
    failures = []
    for changes, drivers, guess in [({"b": -1e154, "d": -1e300}, [0.0], [0.5915819521262877, -1e-300]),
                                    ({"d": -1e300}, [3.3152496333761317], [1e300, 2.024708500393987])]:
        p = c.defaults.copy()
        for name, value in changes.items():
            p[names.index(name)] = value
        with np.errstate(all="ignore"):
            for route, (x, status) in [("C", c.solve_position(np.array(drivers), np.array(guess), p)),
                                       ("NumPy", mod.solve_position(np.array([drivers]), np.array([guess]), p))]:
                x, status = np.ravel(x), int(np.ravel(status)[0])
                if status == 0:
                    phi, _ = mod.residual(x, p)
                    if not (np.all(np.isfinite(x)) and np.max(np.abs(phi)) <= 1e-9 * 1e300):
                        failures.append(f"{route}: {changes}, guess {guess} -> status 0, x = {x}, residual {phi}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("name", ["fourbar", "slider_crank", "slider_2dof"])
def test_harness_solve_position_wild_inputs(name, harnesses):
    exe, _ = harnesses[name]
    res = run(exe, skip=_skips(GEN / name / f"{name}.c", "solve_overflow"))
    assert res.returncode == 0, res.stdout[-3000:]
