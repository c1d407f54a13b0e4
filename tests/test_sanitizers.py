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

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "generated"
HARNESS = Path(__file__).parent / "c" / "fuzz_harness.c"
C_FILES = sorted(GEN.glob("*/*.c"))
SAN_FLAGS = ["-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
             "-Wall", "-Wextra"]
ITERATIONS = 3000
#: No leak checking (the generated code does not allocate; LeakSanitizer needs ptrace,
#: which some CI sandboxes refuse); any other report aborts the run.
SAN_ENV = {"ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0:halt_on_error=1",
           "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}
#: Generated functions the harness calls; those marked optional are called when the header has them.
REQUIRED = ("residual", "jacobian", "newton_step", "influence", "second_partials", "velocities", "reduced",
            "energy", "accelerations", "solve_position", "forward", "accelerations_batch", "forward_batch",
            "simulate_rk4")
OPTIONAL = ("pose_check", "inverse_dynamics")

#: Harness check tags of the known bugs (each has its xfail test below); skipped in the
#: main run so that they do not mask other failures.
KNOWN = {
    # solve_position reports 0 ("assembled") without checking that the loops close.
    "solve_unchecked": ("closed", "closed-nan"),
    # partial_<q> reports 0 with eps53 = +-inf / NaN when J*_q = 0.
    "partial_no_inertia": ("finite-noinertia-partial",),
    # forward keeps the assembled x when the dynamics fail (status 1 or 2).
    "forward_x": ("nan-forward-x",),
    # 1-DOF modules: no NO_INERTIA check, status 0 with infinite accelerations.
    "no_inertia_1dof": ("finite-noinertia",),
}
ONE_DOF_ONLY = {"no_inertia_1dof"}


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


def n_drivers(c_path):
    prefix = Path(c_path).stem
    header = Path(c_path).with_suffix(".h").read_text(encoding="utf-8")
    return int(re.search(rf"#define {prefix.upper()}_N_DRIVERS (\d+)", header).group(1))


def _skips(c_path, *keep):
    """The check tags of the known bugs that apply to a module, but those in ``keep``."""
    one_dof = n_drivers(c_path) == 1
    return [tag for bug, tags in KNOWN.items() if bug not in keep and (one_dof or bug not in ONE_DOF_ONLY)
            for tag in tags]


@pytest.mark.slow
@pytest.mark.parametrize("path", C_FILES, ids=lambda p: p.stem)
def test_generated_c_under_sanitizers(path, harnesses):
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
    # (a 1-DOF module never reports no inertia: a known bug, see below)
    if "FUZZ_INERTIA_PARAMS" in " ".join(harness_defines(path)) and n_drivers(path) > 1:
        assert seen["accelerations"][2] > 50 and seen["reduced"][2] > 50


@pytest.mark.slow
def test_harness_catches_garbage(tmp_path):
    """The harness and the sanitizers are sharp: a module whose accelerations leave an
    output unwritten on a singular pose, return garbage instead of NaN, or write past the
    end of acc fails."""
    src = GEN / "fourbar" / "fourbar.c"
    for name, edit in [("unwritten", lambda t: t.replace("        eps[2] = NAN;\n", "", 1)),
                       ("garbage", lambda t: t.replace("        acc[0] = NAN;\n", "        acc[0] = 1.0;\n", 1)),
                       ("overflow", lambda t: t.replace("    acc[0] = acc_ddphi_crank;\n", "    acc[1] = acc_ddphi_crank;\n", 1))]:
        folder = tmp_path / name
        folder.mkdir()
        text = src.read_text(encoding="utf-8")
        bad = edit(text)
        assert bad != text
        (folder / "fourbar.c").write_text(bad, encoding="utf-8")
        shutil.copy(src.with_suffix(".h"), folder / "fourbar.h")
        exe, _ = build(folder / "fourbar.c", folder)
        res = run(exe, iterations=300, skip=_skips(src))
        if name == "overflow":
            assert res.returncode != 0 and "AddressSanitizer: stack-buffer-overflow" in res.stderr, res.stderr[-2000:]
            continue
        assert res.returncode == 1 and "FAIL [" in res.stdout, (name, res.stdout[-2000:])
        assert ("[written] accelerations" if name == "unwritten" else "[nan] accelerations") in res.stdout


# ---------------------------------------------------------------------------------------
# Known bugs: minimal reproductions, and the harness with only that bug's checks on
# ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fivebar_c():
    return load_c(GEN / "paper_fivebar" / "paper_fivebar.c")


@pytest.mark.xfail(strict=True, reason="bug: C solve_position reports status 0 (assembled) for a NaN or infinite "
                   "driver or a huge guess, with NaN coordinates or loops that do not close: it never checks the "
                   "residual after Newton stops")
def test_c_solve_position_never_reports_an_open_loop(fivebar_c):
    p = fivebar_c.defaults
    for drivers, guess in [([math.nan, math.pi], [0.0, -1.5]),     # NaN driver: x = NaN, status 0
                           ([math.pi / 2, math.inf], [0.0, -1.5]),  # infinite driver
                           ([math.pi / 2, math.pi], [1e300, -1.5])]:  # huge guess: "converged" at once
        x, status = fivebar_c.solve_position(np.array(drivers), np.array(guess), p)
        if status == 0:
            phi = np.empty(2)
            fivebar_c.fn("residual")(fivebar_c._ptr(x), fivebar_c._ptr(p), fivebar_c._ptr(phi))
            assert np.all(np.isfinite(x)) and np.max(np.abs(phi)) <= 1e-9, (drivers, guess, x, phi)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="bug: C solve_position reports status 0 without checking that the loops close")
def test_harness_solve_position_checks(harnesses):
    exe, _ = harnesses["paper_fivebar"]
    res = run(exe, iterations=600, skip=_skips(GEN / "paper_fivebar" / "paper_fivebar.c", "solve_unchecked"))
    assert res.returncode == 0, res.stdout[-3000:]


@pytest.mark.xfail(strict=True, reason="bug: partial_<q> (C and NumPy) returns status 0 with eps53 = inf/NaN when "
                   "J*_q = 0 (no inertia), where reduced and accelerations return NO_INERTIA (2)")
def test_partial_without_inertia_reports_no_inertia(fivebar_c):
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


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="bug: partial_<q> returns status 0 with non-finite eps53 when J*_q = 0")
def test_harness_partial_no_inertia_checks(harnesses):
    exe, _ = harnesses["paper_fivebar"]
    res = run(exe, iterations=600, skip=_skips(GEN / "paper_fivebar" / "paper_fivebar.c", "partial_no_inertia"))
    assert res.returncode == 0, res.stdout[-3000:]


@pytest.mark.xfail(strict=True, reason="bug: forward (C) keeps the assembled x when the dynamics fail (status 1 "
                   "or 2), although the header promises NaN outputs on a nonzero status")
def test_c_forward_outputs_nan_on_failure(fivebar_c):
    p = fivebar_c.defaults.copy()
    p[1:5] = 0.0  # J1A, m3, JC3, J4H: no inertia
    x = np.empty(4)
    acc = np.empty(2)
    eps = np.empty(4)
    drivers, guess, qd = (np.array(v) for v in ([math.pi / 2, math.pi], [0.05, -1.5], [40.0, 60.0]))
    status = fivebar_c.fn("forward")(*[fivebar_c._ptr(a) for a in (drivers, qd, guess, p, x, acc, eps)])
    assert status == 2 and np.isnan(acc).all()
    assert np.isnan(x).all(), x


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="bug: forward keeps the assembled x on a nonzero status")
def test_harness_forward_x_checks(harnesses):
    exe, _ = harnesses["paper_fivebar"]
    res = run(exe, iterations=600, skip=_skips(GEN / "paper_fivebar" / "paper_fivebar.c", "forward_x"))
    assert res.returncode == 0, res.stdout[-3000:]


@pytest.mark.xfail(strict=True, reason="bug: the generated code of a 1-DOF mechanism has no NO_INERTIA check: with "
                   "no inertia it returns status 0 and infinite accelerations (symmetric_solve's acc_det for s = 1 "
                   "is the bare symbol M_q_q, never assigned, so the code generator emits no check)")
def test_one_dof_generated_code_reports_no_inertia():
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


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="bug: 1-DOF generated code returns status 0 and inf accelerations without inertia")
def test_harness_one_dof_no_inertia_checks(harnesses):
    path = GEN / "fourbar" / "fourbar.c"
    exe, _ = harnesses["fourbar"]
    res = run(exe, iterations=600, skip=_skips(path, "no_inertia_1dof"))
    assert res.returncode == 0, res.stdout[-3000:]
