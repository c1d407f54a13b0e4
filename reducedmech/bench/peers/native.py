"""The peers timed from their own languages: Pinocchio's ``constraintDynamics`` from C++
and MuJoCo's ``mj_forward`` from C, on the same model and the same states as their Python
routes (:mod:`.pinocchio_peer` variant ``cut_E``, :mod:`.mujoco_peer`'s MJCF).

Each harness is compiled against the headers and the shared library that the peer's
Python wheel ships (``pin``: ``cmeel.prefix/include`` and ``cmeel.prefix/lib``, Eigen's
headers from ``cmeel-eigen`` in the same prefix; ``mujoco``: ``mujoco/include`` and
``libmujoco.so.*``). The joint positions and velocities per state (the dependent rates
from the peers' own velocity analysis) are computed in Python beforehand and read from a
file; what is timed is the loop over the states of one call each, with the model and its
data built once. :func:`time_pinocchio_cpp` and :func:`time_mujoco_c` return ``{"time":
{...}, "acc": (n, 2), "includes": ...}`` or raise :class:`HarnessUnavailable` with the
reason (the row is then reported as skipped).
"""

import hashlib
import os
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["HarnessUnavailable", "time_pinocchio_cpp", "time_mujoco_c", "site_packages"]


class HarnessUnavailable(RuntimeError):
    """A native peer harness cannot be built or run here (the message says why)."""


def site_packages():
    """The folders where the peers' wheels may be installed (this interpreter's)."""
    out = [Path(sysconfig.get_paths()["purelib"]), Path(sysconfig.get_paths()["platlib"])]
    out += [Path(p) for p in sys.path if p.endswith("site-packages")]
    seen = []
    for p in out:
        if p.is_dir() and p not in seen:
            seen.append(p)
    return seen


def _find(rel):
    for sp in site_packages():
        if (sp / rel).exists():
            return sp / rel
    return None


_TIMING = r"""
static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}
static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}
"""

_PIN_CPP = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <vector>
extern "C" {
""" + _TIMING + r"""
}
using namespace pinocchio;

int main(int argc, char **argv)
{
    /* header: n, L, J1A, m3, JC3, J4H, M1, M4, accuracy, mu, max_iter; then q (n x 4), v (n x 4) */
    double h[11];
    FILE *f = std::fopen(argv[1], "rb");
    if (!f || std::fread(h, sizeof(double), 11, f) != 11) return 1;
    size_t n = (size_t)h[0], reps = (size_t)std::atoi(argv[2]);
    double L = h[1], J1 = h[2], m3 = h[3], JC3 = h[4], J4 = h[5];
    std::vector<double> qs(n * 4), vs(n * 4), acc(n * 2), best(reps);
    if (std::fread(qs.data(), sizeof(double), n * 4, f) != n * 4) return 1;
    if (std::fread(vs.data(), sizeof(double), n * 4, f) != n * 4) return 1;
    std::fclose(f);
    auto at = [](double x, double y) { return SE3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(x, y, 0.0)); };
    auto rotor = [](double J) {
        Eigen::Matrix3d I = Eigen::Matrix3d::Zero();
        I(2, 2) = J;
        return Inertia(0.0, Eigen::Vector3d::Zero(), I);
    };
    Model m;
    JointIndex jA = m.addJoint(0, JointModelRZ(), at(0.0, 0.0), "A");
    m.appendBodyToJoint(jA, rotor(J1), SE3::Identity());
    JointIndex jB = m.addJoint(jA, JointModelRZ(), at(3 * L, 0.0), "B");
    JointIndex jD = m.addJoint(jB, JointModelRZ(), at(4 * L, 0.0), "D");
    m.appendBodyToJoint(jD, Inertia(m3, Eigen::Vector3d(2 * L, 0.0, 0.0), Eigen::Vector3d(JC3, JC3, JC3).asDiagonal()),
                        SE3::Identity());
    JointIndex jH = m.addJoint(0, JointModelRZ(), at(8 * L, -L), "H");
    m.appendBodyToJoint(jH, rotor(J4), SE3::Identity());
    m.gravity.setZero();
    typedef std::vector<RigidConstraintModel, Eigen::aligned_allocator<RigidConstraintModel>> CMs;
    typedef std::vector<RigidConstraintData, Eigen::aligned_allocator<RigidConstraintData>> CDs;
    CMs cms;
    cms.push_back(RigidConstraintModel(CONTACT_3D, m, jD, at(4 * L, 0.0), jH, at(4 * L, 0.0), LOCAL));
    CDs cds;
    cds.push_back(RigidConstraintData(cms[0]));
    Data d(m);
    initConstraintDynamics(m, d, cms, cds);
    ProximalSettings prox(h[8], h[9], (int)h[10]);
    Eigen::VectorXd tau = Eigen::VectorXd::Zero(m.nv), q(m.nq), v(m.nv);
    int iA = m.joints[jA].idx_v(), iH = m.joints[jH].idx_v();
    tau[iA] = h[6];
    tau[iH] = h[7];
    double sink = 0.0;
    for (size_t r = 0; r < reps + 1; ++r) {
        double t0 = now_s();
        for (size_t k = 0; k < n; ++k) {
            q = Eigen::Map<const Eigen::VectorXd>(&qs[4 * k], 4);
            v = Eigen::Map<const Eigen::VectorXd>(&vs[4 * k], 4);
            const Eigen::VectorXd &a = constraintDynamics(m, d, q, v, tau, cms, cds, prox);
            acc[2 * k] = a[iA];
            acc[2 * k + 1] = a[iH];
        }
        if (r) best[r - 1] = (now_s() - t0) / n;
        sink += acc[0];
    }
    std::qsort(best.data(), reps, sizeof(double), cmp_d);
    f = std::fopen(argv[3], "wb");
    if (!f) return 1;
    std::fwrite(acc.data(), sizeof(double), n * 2, f);
    std::fclose(f);
    std::printf("%.6e %.6e %g\n", best[reps / 2], best[0], sink);
    return 0;
}
"""

_MJ_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <mujoco/mujoco.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
""" + _TIMING + r"""
int main(int argc, char **argv)
{
    /* argv: model.xml states.bin reps out.bin iA iH; states: n, then qpos (n x nq), qvel (n x nv), qfrc (nv) */
    char err[1000];
    mjModel *m = mj_loadXML(argv[1], NULL, err, sizeof err);
    if (!m) { fprintf(stderr, "%s\n", err); return 1; }
    mjData *d = mj_makeData(m);
    size_t n, k, r, reps = (size_t)atoi(argv[3]);
    int iA = atoi(argv[5]), iH = atoi(argv[6]), nq = m->nq, nv = m->nv;
    double hn, t0, sink = 0.0;
    FILE *f = fopen(argv[2], "rb");
    if (!f || fread(&hn, sizeof hn, 1, f) != 1) return 1;
    n = (size_t)hn;
    double *qs = malloc(n * nq * sizeof *qs), *vs = malloc(n * nv * sizeof *vs), *acc = malloc(2 * n * sizeof *acc);
    double *best = malloc((reps + 1) * sizeof *best);
    if (fread(qs, sizeof *qs, n * nq, f) != n * nq || fread(vs, sizeof *vs, n * nv, f) != n * nv) return 1;
    if (fread(d->qfrc_applied, sizeof(mjtNum), nv, f) != (size_t)nv) return 1;
    fclose(f);
    for (r = 0; r < reps + 1; ++r) {
        t0 = now_s();
        for (k = 0; k < n; ++k) {
            memcpy(d->qpos, qs + k * nq, nq * sizeof(mjtNum));
            memcpy(d->qvel, vs + k * nv, nv * sizeof(mjtNum));
            mju_zero(d->qacc_warmstart, nv);
            mj_forward(m, d);
            acc[2 * k] = d->qacc[iA];
            acc[2 * k + 1] = d->qacc[iH];
        }
        if (r) best[r - 1] = (now_s() - t0) / n;
        sink += acc[0];
    }
    qsort(best, reps, sizeof(double), cmp_d);
    f = fopen(argv[4], "wb");
    if (!f) return 1;
    fwrite(acc, sizeof(double), 2 * n, f);
    fclose(f);
    printf("%.6e %.6e %g\n", best[reps / 2], best[0], sink);
    mj_deleteData(d);
    mj_deleteModel(m);
    return 0;
}
"""


def _cache_dir():
    root = os.environ.get("REDUCEDMECH_BENCH_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "reducedmech-bench")
    return Path(root)


def _build(src_text, cmd_of, timeout):
    """Compile ``src_text`` by ``cmd_of(src, exe)`` into a cached executable (keyed by the
    source and the command: the C++ harness takes about a minute and 2 GB to compile)."""
    key = hashlib.sha256((src_text + "\0" + " ".join(cmd_of("SRC", "EXE"))).encode()).hexdigest()[:16]
    exe = _cache_dir() / f"harness-{key}"
    if exe.exists():
        return exe
    exe.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=exe.parent) as tmp:
        suffix = ".cpp" if "++" in cmd_of("SRC", "EXE")[0] else ".c"
        src, out = Path(tmp) / f"harness{suffix}", Path(tmp) / "harness"
        src.write_text(src_text)
        _compile(cmd_of(str(src), str(out)), timeout)
        os.replace(out, exe)
    return exe


def _compile(cmd, timeout):
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError as exc:
        raise HarnessUnavailable(f"no compiler: {exc}") from None
    except subprocess.TimeoutExpired:
        raise HarnessUnavailable(f"the compile did not finish in {timeout} s") from None
    if res.returncode:
        tail = " ".join(res.stderr.strip().splitlines()[-3:])[:400]
        raise HarnessUnavailable(f"the compile failed: {tail}")


def _run(exe, args, outp, n, env=None):
    res = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, env=env, timeout=600)
    if res.returncode:
        raise HarnessUnavailable(f"the harness failed (exit {res.returncode}): {res.stderr.strip()[:300]}")
    med, mn = (float(v) for v in res.stdout.split()[:2])
    return med, mn, np.fromfile(outp, dtype=np.float64).reshape(n, 2)


def pinocchio_paths():
    """(include folders, library folder) of the ``pin`` wheel, or raise HarnessUnavailable."""
    prefix = _find("cmeel.prefix")
    if prefix is None or not (prefix / "include" / "pinocchio").is_dir():
        raise HarnessUnavailable("the pin wheel's headers (cmeel.prefix/include/pinocchio) are not installed")
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen" / "Core").exists():
        raise HarnessUnavailable("Eigen's headers are not installed (pip install cmeel-eigen: they go into "
                                 "cmeel.prefix/include/eigen3)")
    lib = prefix / "lib"
    if not list(lib.glob("libpinocchio_default.so*")):
        raise HarnessUnavailable("the pin wheel's libpinocchio_default.so is missing")
    return [prefix / "include", eigen], lib


def time_pinocchio_cpp(states, reps=7, cxx=None, mu=1e-8, max_iter=10, accuracy=1e-12, compile_timeout=900):
    """Pinocchio's ``constraintDynamics`` per state from C++ on the ``cut_E`` model of
    :mod:`.pinocchio_peer` (the same inertias, contact and ProximalSettings)."""
    from . import pinocchio_peer
    from ._common import DEFAULTS, as_states

    incs, lib = pinocchio_paths()
    s = as_states(states)
    model = pinocchio_peer.build(variant="cut_E", mu=mu, max_iter=max_iter, accuracy=accuracy)
    q, v = pinocchio_peer._qv(model, s)
    p = DEFAULTS
    head = [len(s), p["L"], p["J1A"], p["m3"], p["JC3"], p["J4H"], p["M1"], p["M4"], accuracy, mu, max_iter]
    cxx = cxx or os.environ.get("CXX", "g++")
    defs = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
            "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "-DNDEBUG"]
    exe = _build(_PIN_CPP, lambda src, exe: [cxx, "-std=c++17", "-O2", *defs, *(f"-I{i}" for i in incs), src,
                                             "-o", exe, f"-L{lib}", "-lpinocchio_default", f"-Wl,-rpath,{lib}"],
                 compile_timeout)
    with tempfile.TemporaryDirectory() as tmp:
        data, outp = Path(tmp) / "states.bin", Path(tmp) / "acc.bin"
        data.write_bytes(np.array(head, float).tobytes() + np.ascontiguousarray(q).tobytes()
                         + np.ascontiguousarray(v).tobytes())
        med, mn, acc = _run(exe, [data, reps, outp], outp, len(s))
    return {"time": {"median": med, "min": mn, "repeats": reps}, "acc": acc,
            "includes": "constraintDynamics per state from C++ (-O2), model and data built once; q and v "
                        "(dependent rates from a velocity analysis) computed beforehand, not timed"}


def mujoco_paths():
    """(include folder, shared library) of the ``mujoco`` wheel, or raise HarnessUnavailable."""
    pkg = _find("mujoco")
    if pkg is None or not (pkg / "include" / "mujoco" / "mujoco.h").exists():
        raise HarnessUnavailable("the mujoco wheel's headers (mujoco/include/mujoco/mujoco.h) are not installed")
    libs = sorted(p for p in pkg.glob("libmujoco.so*") if "filament" not in p.name)
    if not libs:
        raise HarnessUnavailable("the mujoco wheel's libmujoco.so is missing")
    return pkg / "include", libs[-1]


def time_mujoco_c(states, variant="E-stiff", reps=7, cc=None, compile_timeout=300):
    """MuJoCo's ``mj_forward`` per state from C on :mod:`.mujoco_peer`'s MJCF (``variant``)."""
    from . import mujoco_peer
    from ._common import as_states

    inc, lib = mujoco_paths()
    s = as_states(states)
    model = mujoco_peer.build(variant=variant)
    q, v = mujoco_peer._qv(model, s)
    cc = cc or os.environ.get("CC", "cc")
    exe = _build(_MJ_C, lambda src, exe: [cc, "-std=c11", "-O2", f"-I{inc}", src, "-o", exe, str(lib),
                                          f"-Wl,-rpath,{lib.parent}", "-lm"], compile_timeout)
    with tempfile.TemporaryDirectory() as tmp:
        data, outp, xml = Path(tmp) / "states.bin", Path(tmp) / "acc.bin", Path(tmp) / "model.xml"
        xml.write_text(model.xml)
        data.write_bytes(np.array([len(s)], float).tobytes() + np.ascontiguousarray(q).tobytes()
                         + np.ascontiguousarray(v).tobytes() + np.ascontiguousarray(model.qfrc, float).tobytes())
        med, mn, acc = _run(exe, [xml, data, reps, outp, model.dof["A"], model.dof["H"]], outp, len(s))
    return {"time": {"median": med, "min": mn, "repeats": reps}, "acc": acc,
            "includes": f"mj_forward per state from C (-O2), {variant} MJCF, qacc_warmstart zeroed per state; "
                        "qpos and qvel (dependent rates from a velocity analysis) computed beforehand, not timed"}
