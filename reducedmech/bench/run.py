"""Speed against accuracy, in one run on one machine: every way there is to get the
driving members' accelerations and the law of motion, timed apart and checked against a
50-digit reference; the charts and a summary against the targets.

``reducedmech bench [--quick] --out DIR`` or ``python -m reducedmech.bench``.
"""

import json
import os
import platform
import statistics
import sys
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .. import __version__
from ..codegen.generate import generate_files
from ..codegen.inmemory import c_module, extension_module, numpy_module
from ..io import write_atomic
from ..mechanism import load
from ..progress import Progress
from . import cli_timing
from .charness import time_c
from .derivation import derivation_cost
from .oracle import reference
from .states import random_states
from .summary import summary, targets

__all__ = ["run", "measure", "main"]


def measure(fn, per=1, repeats=7, min_time=0.02):
    """Seconds per item of ``fn()`` (which handles ``per`` items): median and minimum of
    ``repeats`` timings after a warm-up, each of enough calls to last ``min_time``."""
    fn()
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-9)
    number = max(1, int(min_time / one))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number / per)
    return {"median": statistics.median(times), "min": min(times), "repeats": repeats, "calls": number}


def _errors(values, exact):
    """Max and median of the normwise relative error of driver accelerations, over the
    states evaluated (``values`` may hold fewer rows than ``exact``: the first ones) whose
    result is finite; ``states``: how many were compared, ``nonfinite``: how many of those
    gave NaN or inf (a failed position analysis, a peer's NaN), left out of max and median."""
    v = np.asarray(values, float)
    v = v.reshape(len(v), -1)
    m = min(len(v), len(exact))
    v, x = v[:m], np.asarray(exact, float).reshape(len(exact), -1)[:m]
    rel = np.max(np.abs(v - x), axis=1) / np.max(np.abs(x), axis=1)
    fin = np.isfinite(rel)
    if not fin.any():
        return {"max": None, "median": None, "states": m, "nonfinite": m}
    return {"max": float(np.max(rel[fin])), "median": float(np.median(rel[fin])), "states": m,
            "nonfinite": int(np.sum(~fin))}


def _versions():
    out = {"python": platform.python_version(), "reducedmech": __version__}
    for name in ("numpy", "sympy", "scipy", "mpmath", "pinocchio", "mujoco"):
        try:
            mod = __import__(name)
            out[name] = getattr(mod, "__version__", "?")
        except Exception:  # noqa: BLE001 - a missing peer is reported, not an error
            out[name] = None
    return out


def _load_average():
    """The 1-minute load average (None where the platform has none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return None


def _machine():
    info = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cores": os.cpu_count()}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return info


# -- evaluators ------------------------------------------------------------------------
def _lambdified(mech):
    """sympy.lambdify(cse=True) of the derived exact accelerations, intermediates inlined."""
    import sympy as sp

    d = mech.derive().derived
    exprs = [d.program.inline(a) for a in d.acc]
    args = (d.coords, d.rates, d.params)
    return (sp.lambdify(args, exprs, dummify=True, modules="numpy", cse=True),
            sp.lambdify(args, exprs, dummify=True, modules="math", cse=True))


def evaluators(mech, states, quick, log):
    """Every evaluator on ``states``: {name: {"time": ..., "acc": (n, s) array, "mode": ...}}."""
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    p = np.array(states[0].params)
    n = len(states)
    out = {}
    reps = 3 if quick else 9
    mod = numpy_module(mech)
    try:
        cmod = c_module(mech)
        files = generate_files(mech, "c")
        import tempfile

        cold = np.array(mech.assemble().coords[len(mech.model.drivers):])
        with tempfile.TemporaryDirectory() as tmp:
            for fname, text in files.items():
                write_atomic(Path(tmp) / fname, text)
            c_path = next(Path(tmp) / f for f in files if f.endswith(".c") and not f.endswith("_ext.c"))
            harness = time_c(c_path, X, QD, reps=reps, cold=cold)
    except Exception as exc:  # noqa: BLE001 - no compiler: reported
        log(f"  C skipped: {exc}")
        out["C, called from C (the generated C timed by a C harness)"] = {"skipped": f"{exc}"[:300]}
        cmod, harness = None, None
    if cmod is not None:
        acc_c, _, st = cmod.accelerations_batch(X, QD, p)
        out["C, called from C, one state"] = {"time": harness["single"], "acc": harness["acc"], "anchor": True,
                                              "includes": "accelerations(x, qd) per call, all coordinates given"}
        out["C, called from C, batch"] = {"time": harness["batch"], "acc": acc_c,
                                          "includes": "accelerations_batch over all states"}
        for key, what in (("forward", "warm guess: each state's dependent coordinates + 1e-3 rad"),
                          ("forward_cold", "cold guess: the spec's pose for every state")):
            ok = harness[f"status_{key}"] == 0
            label = ("C from the drivers (position analysis + accelerations), from C" if key == "forward" else
                     "C from the drivers, cold guess (position analysis + accelerations), from C")
            out[label] = {"time": harness[key], "acc": np.where(ok[:, None], harness[f"acc_{key}"], np.nan),
                          "failed": int(np.sum(~ok)),
                          "includes": f"forward(drivers, qd, guess): Newton position analysis, then accelerations; "
                                      f"{what}"}
        out["trig floor (sin, cos of every coordinate), C"] = {"time": harness["floor"], "acc": None}
        out["C via cffi, one state per call"] = {
            "time": measure(lambda: [cmod.accelerations(X[i], QD[i], p) for i in range(min(n, 200))],
                            per=min(n, 200), repeats=reps), "acc": acc_c}
        out["C via cffi, batch call"] = {
            "time": measure(lambda: cmod.accelerations_batch(X, QD, p), per=n, repeats=reps), "acc": acc_c}
        ext = extension_module(mech)
        m = min(n, 2000)
        Xt, QDt, pt = [tuple(r) for r in X[:m]], [tuple(r) for r in QD[:m]], tuple(p)
        acc_e = np.array([ext.accelerations(Xt[i], QDt[i], pt)[0] for i in range(m)])
        out["C via the CPython extension, one state per call (tuples in and out)"] = {
            "time": measure(lambda: [ext.accelerations(Xt[i], QDt[i], pt) for i in range(m)], per=m, repeats=reps),
            "acc": acc_e}
        acc_a, eps_a = np.empty(s := QD.shape[1]), np.empty(len(mech.model.bodies))
        out["C via the CPython extension, one state per call (arrays in, into arrays)"] = {
            "time": measure(lambda: [ext.accelerations_into(X[i], QD[i], p, acc_a, eps_a) for i in range(m)],
                            per=m, repeats=reps), "acc": acc_e}
        acc_b, eps_b, st_b = np.empty((n, s)), np.empty((n, len(mech.model.bodies))), np.empty(n, dtype=np.intc)
        ext.accelerations_batch(X, QD, p, acc_b, eps_b, st_b)
        out["C via the CPython extension, batch call"] = {
            "time": measure(lambda: ext.accelerations_batch(X, QD, p, acc_b, eps_b, st_b), per=n, repeats=reps),
            "acc": acc_b.copy()}
    acc_np, _, _ = mod.accelerations(X, QD, p)
    out["NumPy module, one state per call"] = {
        "time": measure(lambda: [mod.accelerations(X[i], QD[i], p) for i in range(min(n, 100))], per=min(n, 100),
                        repeats=reps), "acc": acc_np}
    out["NumPy module, batch of 1e3"] = {"time": measure(lambda: mod.accelerations(X[:1000], QD[:1000], p),
                                                         per=min(n, 1000), repeats=reps), "acc": acc_np}
    big = 10_000 if quick else 100_000
    Xb, QDb = np.tile(X, (big // n + 1, 1))[:big], np.tile(QD, (big // n + 1, 1))[:big]
    out[f"NumPy module, batch of {big:.0e}"] = {"time": measure(lambda: mod.accelerations(Xb, QDb, p), per=big,
                                                                repeats=max(3, reps // 3)), "acc": acc_np}
    lam_np, lam_math = _lambdified(mech)
    acc_l = np.array(lam_np(X.T, QD.T, p), dtype=float).T.reshape(n, -1)
    out["sympy.lambdify(cse) of the derived expressions, batch"] = {
        "time": measure(lambda: lam_np(X.T, QD.T, p), per=n, repeats=reps), "acc": acc_l}
    out["sympy.lambdify(cse), one state per call"] = {
        "time": measure(lambda: [lam_math(X[i], QD[i], p) for i in range(min(n, 200))], per=min(n, 200), repeats=reps),
        "acc": acc_l}
    eqs = mech.derive()
    drv = [d.name for d in mech.model.drivers]
    m_eval = min(n, 100 if not quick else 20)
    acc_e = np.array([[eqs.evaluate(s).accelerations[q] for q in drv] for s in states[:m_eval]])
    out["reducedmech Equations.evaluate, one state"] = {
        "time": measure(lambda: [eqs.evaluate(s) for s in states[:20]], per=20, repeats=max(3, reps // 3)),
        "acc": acc_e}
    m_cla = min(n, 200 if not quick else 20)
    acc_k = np.array([[mech.classical(s).accelerations[q] for q in drv] for s in states[:m_cla]])
    out["classical Newton-Euler, one state (assembly + solve)"] = {
        "time": measure(lambda: [mech.classical(s) for s in states[:20]], per=20, repeats=max(3, reps // 3)),
        "acc": acc_k}
    solver = mech._classical
    npar = len(mech.model.parameters)
    systems = [solver.solve(np.array(s.coords), s.rates, s.params[:npar], system_only=True) for s in states]
    E = np.array([e for e, _ in systems])
    f = np.array([b for _, b in systems])
    idx = {b: i for i, b in enumerate(solver.bodies)}
    cols = [3 * idx[q] + 2 for q in drv if q in idx]
    if len(cols) == len(drv):
        sol = np.linalg.solve(E, f[..., None])[..., 0]
        out[f"classical, stacked numpy.linalg.solve {E.shape[1]}x{E.shape[1]} (assembly excluded)"] = {
            "time": measure(lambda: np.linalg.solve(E, f[..., None]), per=n, repeats=reps), "acc": sol[:, cols]}
    for label, e in out.items():
        e.setdefault("binding", "native" if label.startswith(("C, called", "C from the drivers", "trig")) else "python")
        key = next((k for k in _INCLUDES if label.startswith(k)), None)
        if key and "includes" not in e:
            e["includes"] = _INCLUDES[key]
    return out


#: What each of our routes includes (all coordinates given, unless the row says otherwise).
_INCLUDES = {
    "trig floor": "sin and cos of every coordinate, nothing else: the floor",
    "C via cffi, one state": "a Python loop of cffi calls (ABI mode), NumPy arrays in and out per call",
    "C via cffi, batch": "one cffi call over all states (NumPy arrays)",
    "C via the CPython extension, one state per call (tuples": "a Python loop, tuples in, tuples out",
    "C via the CPython extension, one state per call (arrays": "a Python loop, arrays in, written into arrays",
    "C via the CPython extension, batch": "one call over all states, written into arrays",
    "NumPy module, one state": "a Python loop, the generated NumPy module on one state per call",
    "NumPy module, batch": "the generated NumPy module, vectorised over the batch",
    "sympy.lambdify(cse) of the derived": "lambdify(cse) of our derived expressions (inlined), vectorised",
    "sympy.lambdify(cse), one state": "lambdify(cse, math) of our derived expressions, a Python loop",
    "reducedmech Equations.evaluate": "the symbolic route's numeric evaluate (guards, condition, eq. 53, all)",
    "classical Newton-Euler, one state": "assembly of the classical system and numpy.linalg.solve, per state",
    "classical, stacked": "numpy.linalg.solve of the stacked classical systems only (their assembly excluded)",
}


def peer_evaluators(mech, states, quick, log):
    """The peers on the paper five-bar (skipped with a message where not installed)."""
    from . import peers

    out, notes = {}, {}
    S = np.array([[*s.coords, *s.rates] for s in states])
    reps = 3 if quick else 7
    plan = [("sympy_mechanics", "adjugate", "vectorised"), ("sympy_mechanics", "lu", "vectorised"),
            ("sympy_mechanics", "adjugate", "single"), ("pinocchio_peer", "cut_E", "loop"),
            ("mujoco_peer", "E-stiff", "batch"), ("mujoco_peer", "E-default", "batch")]
    for modname, variant, mode in plan:
        try:
            mod = peers.load(modname)
        except Exception as exc:  # noqa: BLE001
            log(f"  peer {modname} skipped: {exc}")
            continue
        ok, why = mod.available()
        if not ok:
            log(f"  peer {modname} skipped: {why}")
            continue
        model = mod.build(variant=variant)
        label = f"{mod.NAME} ({variant}, {mode})"
        if mode == "single":
            m = min(len(S), 200)
            acc = np.array([mod.accelerations_single(model, S[i]) for i in range(m)])
            t = measure(lambda mod=mod, model=model, m=m: [mod.accelerations_single(model, S[i]) for i in range(m)],
                        per=m, repeats=reps)
        else:
            acc = mod.accelerations(model, S)
            t = measure(lambda mod=mod, model=model: mod.accelerations(model, S), per=len(S), repeats=reps)
        how = {"vectorised": "lambdified NumPy over all states", "single": "one call per state",
               "loop": "a Python loop, one call per state", "batch": "mujoco.batch.Batch.forward (thread pool)"}[mode]
        out[label] = {"time": t, "acc": acc, "peer": True, "binding": "python",
                      "includes": f"from Python: {how}; dependent rates from a velocity analysis, in the timing"}
        notes[label] = model.notes
    # the peers from their own languages: same models, same states
    from .peers import native

    for label, fn, modname in (("pinocchio (cut_E), constraintDynamics from C++", native.time_pinocchio_cpp,
                                "pinocchio_peer"),
                               ("mujoco (E-stiff), mj_forward from C", native.time_mujoco_c, "mujoco_peer")):
        ok, why = peers.load(modname).available()
        if not ok:
            out[label] = {"skipped": f"not installed: {why}", "peer": True}
            continue
        try:
            r = fn(S, reps=reps)
        except native.HarnessUnavailable as exc:
            log(f"  {label} skipped: {exc}")
            out[label] = {"skipped": str(exc), "peer": True}
            continue
        out[label] = {"time": r["time"], "acc": r["acc"], "peer": True, "binding": "native",
                      "includes": r["includes"]}
    return out, notes


# -- accuracy ----------------------------------------------------------------------------
def reference_accelerations(mech, states, dps=50):
    drv = [d.name for d in mech.model.drivers]
    return np.array([[reference(mech, s, dps=dps)["driver_acc"][q] for q in drv] for s in states])


# -- chart 2: stability where methods fail --------------------------------------------
def stability(quick, log):
    from reducedmech import SingularPoseError

    from .poses import exact_state, fivebar_near_collinear, fourbar_near_dead_centre

    distances = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-12, 1e-14]
    if quick:
        distances = [1e-2, 1e-6, 1e-10, 1e-14]
    cases = {"paper_fivebar": (load(), fivebar_near_collinear),
             "fourbar_rocker_driven": (load(bench_spec("fourbar_rocker_driven")), fourbar_near_dead_centre)}
    results = {}
    for name, (mech, builder) in cases.items():
        eqs = mech.derive()
        mod = numpy_module(mech)
        try:
            cmod = c_module(mech)
        except Exception:  # noqa: BLE001
            cmod = None
        drv = [d.name for d in mech.model.drivers]
        for moving in (False, True):
            rows = []
            for delta in distances:
                rates = [7.0 if moving else 0.0] * len(drv)
                st, exact = exact_state(mech, builder, delta, rates)
                ref = reference(mech, st, dps=50, drivers=exact, max_iter=400)
                want = np.array([ref["driver_acc"][q] for q in drv])
                row = {"delta": delta, "cond": mech.condition(st), "errors": {}}

                def err(values, want=want):
                    v = np.asarray(values, float)
                    if not np.all(np.isfinite(v)):
                        return None  # reported (status code, exception or NaN)
                    return float(np.max(np.abs(v - want)) / np.max(np.abs(want)))

                alone = eqs.driver_chart_accelerations(st)
                row["errors"]["driver chart alone"] = err([alone[q] for q in drv])
                try:
                    res = eqs.evaluate(st)
                    row["errors"]["reducedmech evaluate (switched)"] = err([res.accelerations[q] for q in drv])
                    row["cond_reduced"] = res.cond
                    row["route"] = res.route
                except SingularPoseError:
                    row["errors"]["reducedmech evaluate (switched)"] = None
                if cmod is not None:
                    acc, _, status = cmod.accelerations(np.array(st.coords), np.array(st.rates), np.array(st.params))
                    row["errors"]["generated C"] = err(acc) if status == 0 else None
                acc, _, status = mod.accelerations(np.array([st.coords]), np.array([st.rates]), np.array(st.params))
                row["errors"]["generated NumPy"] = err(acc[0]) if status[0] == 0 else None
                try:
                    cla = mech.classical(st)
                    row["errors"]["classical (numpy.linalg.solve)"] = err([cla.accelerations[q] for q in drv])
                except SingularPoseError:
                    row["errors"]["classical (numpy.linalg.solve)"] = None
                if name == "paper_fivebar":
                    for label, value in _peer_single(np.array([*st.coords, *st.rates])).items():
                        row["errors"][label] = err(value) if value is not None else None
                rows.append(row)
            results[f"{name}, {'moving' if moving else 'at rest'}"] = rows
        log(f"  stability: {name} done")
    # eq. (53) alone against the coupling ratio at random poses
    mech = load(bench_spec("fivebar_massive"))
    eqs = mech.derive()
    rng = np.random.default_rng(53)
    pts = []
    for st in random_states(mech, 60 if quick else 400, rng, spread=0.9, rate_scale=15.0):
        r = eqs.evaluate(st)
        exact = np.array(list(r.accelerations.values()))
        e53 = np.array(list(r.eps53.values()))
        pts.append((float(r.coupling[("crank", "rocker")]), float(np.max(np.abs(e53 - exact)) / np.max(np.abs(exact)))))
    results["eq53"] = pts
    return results


_PEER_CACHE = {}


def _peer_single(state6):
    """The paper five-bar by each installed peer, one state (None where it fails)."""
    from . import peers

    out = {}
    for modname, variant in (("sympy_mechanics", "adjugate"), ("pinocchio_peer", "cut_E"), ("mujoco_peer", "E-stiff")):
        try:
            mod = peers.load(modname)
            if not mod.available()[0]:
                continue
            key = (modname, variant)
            if key not in _PEER_CACHE:
                _PEER_CACHE[key] = mod.build(variant=variant)
            with np.errstate(all="ignore"):
                val = mod.accelerations_single(_PEER_CACHE[key], state6)
            out[f"{mod.NAME} ({variant})"] = val
        except Exception:  # noqa: BLE001 - a peer that fails at a pose is reported as failing
            out[f"{modname} ({variant})"] = None
    return out


#: The benchmark's own mechanisms beyond the bundled examples (package data in specs/,
#: copies of the test suite's specs of the same names, kept equal by tests/test_bench.py).
BENCH_SPECS = ("fourbar_rocker_driven", "fivebar_massive", "paper_fivebar_springs", "watt_sixbar",
               "threedof_sevenbar")


def bench_spec(name):
    """The path of one of :data:`BENCH_SPECS`, shipped with the package (so the benchmark
    runs from any folder after ``pip install``)."""
    if name not in BENCH_SPECS:
        raise ValueError(f"unknown benchmark spec {name!r}; one of {', '.join(BENCH_SPECS)}")
    return Path(str(resources.files(__package__).joinpath("specs", f"{name}.toml")))


# -- chart 3: work-precision of the law of motion ----------------------------------------
def work_precision(quick, log):
    from ..simulate import simulate

    mech = load(bench_spec("paper_fivebar_springs"))
    t_end = 1.0
    ref = simulate(mech, t_end, method="dop853", rtol=1e-10 if quick else 1e-13, progress=False)
    yref = np.r_[ref.coords[-1], ref.rates[-1, :2]]
    # Check the reference's right-hand side against the 50-digit solver at a few steps.
    rhs_err = 0.0
    for k in np.linspace(0, len(ref.t) - 1, 3 if quick else 8).astype(int):
        from ..mechanism import State

        st = State(tuple(ref.coords[k]), tuple(ref.rates[k, :2]), ref.params)
        want = np.array(list(reference(mech, st, dps=50)["driver_acc"].values()))
        rhs_err = max(rhs_err, float(np.max(np.abs(ref.accs[k, :2] - want)) / np.max(np.abs(want))))
    routes = {}

    def add(label, **kw):
        tr = simulate(mech, t_end, progress=False, **kw)
        if tr.status != 0:
            return
        err = float(np.max(np.abs(np.r_[tr.coords[-1], tr.rates[-1, :2]] - yref)) / np.max(np.abs(yref)))
        routes.setdefault(label, []).append({"cpu": tr.cpu_seconds, "error": err, "steps": tr.n_steps, **kw})

    dts = [8e-3, 4e-3] if quick else [1.6e-2, 8e-3, 4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4]
    for dt in dts:
        add("RK4, generated C", method="rk4", dt=dt, backend="c")
        add("RK4, generated NumPy", method="rk4", dt=dt, backend="numpy")
    tols = [1e-6] if quick else [1e-3, 1e-5, 1e-7, 1e-9, 1e-11]
    for rtol in tols:
        add("DOP853 on the generated NumPy", method="dop853", rtol=rtol, backend="numpy")
        add("DOP853 on the generated C", method="dop853", rtol=rtol, backend="c")
        add("Radau on the generated C", method="radau", rtol=rtol, backend="c")
    # Right-hand sides evaluated from Python per call: the classical method, and Kane's
    # equations of sympy.physics.mechanics (both after reducedmech's position analysis).
    from scipy.integrate import solve_ivp

    s = 2
    base = mech.assemble()
    rhs_routes = {"DOP853 on the classical method": lambda st: mech.classical(st).accelerations}
    try:
        from .peers import sympy_generic

        kane = sympy_generic.build(mech)
        rhs_routes["DOP853 on sympy.physics.mechanics (KanesMethod)"] = \
            lambda st: sympy_generic.accelerations(mech, st, model=kane)
    except Exception as exc:  # noqa: BLE001 - reported, not an error
        log(f"  KanesMethod route skipped: {exc}")
    for label, accel in rhs_routes.items():
        for rtol in ([] if quick else [1e-4, 1e-6, 1e-8]):
            guess = {"x": base.coords[s:]}

            def rhs(t, y, accel=accel, guess=guess):
                inst = mech.instant(drivers={"crank": y[0], "rocker": y[1]}, rates={"crank": y[2], "rocker": y[3]},
                                    guess=dict(zip(mech.chain.dependent_names, guess["x"])))
                st = mech.assemble(inst)
                guess["x"] = st.coords[s:]
                a = accel(st)
                return [y[2], y[3], a["crank"], a["rocker"]]

            c0 = time.process_time()
            sol = solve_ivp(rhs, (0, t_end), np.r_[base.coords[:2], base.rates], method="DOP853", rtol=rtol, atol=rtol)
            cpu = time.process_time() - c0
            err = float(np.max(np.abs(np.r_[sol.y[:2, -1], sol.y[2:, -1]] - np.r_[yref[:2], yref[4:]]))
                        / np.max(np.abs(yref)))
            routes.setdefault(label, []).append({"cpu": cpu, "error": err, "rtol": rtol})
    log("  work-precision done")
    return {"routes": routes, "reference_rhs_error": rhs_err, "t_end": t_end,
            "reference": "DOP853 at rtol 1e-13 on the generated C right-hand side, checked against the 50-digit solver"}


# -- the run --------------------------------------------------------------------------------
#: The phases of a run, as its bar counts them: two per mechanism, stability,
#: work-precision, derivation cost, the commands from the shell, the charts.
PHASES = 9


class _Log:
    """The run's log lines (``log``), written above its bar; :meth:`phase` also moves the bar."""

    def __init__(self, log, bar):
        self.log, self.bar, self.done = log, bar, 0

    def __call__(self, message):
        self.bar.write(message, emit=self.log)

    def phase(self, message):
        self.bar.update(self.done, message)
        self(message)
        self.done += 1


def run(out, quick=False, log=print, progress=False):
    """Run the benchmark into the folder ``out``: results.json, the charts, summary.md.
    ``log`` gets a line per phase (and some within); ``progress``: a bar over the phases
    too, on a terminal (:mod:`reducedmech.progress`)."""
    bar = Progress(0, PHASES, progress, label="bench")
    try:
        results = _run(out, quick, _Log(log, bar))
        bar.finish()
        return results
    finally:
        bar.close()


def _run(out, quick, log):
    from . import charts

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "quick": quick, "machine": _machine(),
               "versions": _versions(), "mechanisms": {}}
    results["machine"]["load_before"] = _load_average()
    n_states = 100 if quick else 2000
    n_ref = 10 if quick else 1000
    rng = np.random.default_rng(2018)
    for name in ("paper_fivebar", "fourbar"):
        log.phase(f"{name}: states, evaluators")
        mech = load(name)
        states = random_states(mech, n_states, rng)
        evs = evaluators(mech, states, quick, log)
        notes = {}
        if name == "paper_fivebar":
            peer_evs, notes = peer_evaluators(mech, states, quick, log)
            evs.update(peer_evs)
        log.phase(f"{name}: 50-digit reference on {n_ref} states")
        ref = reference_accelerations(mech, states[:n_ref])
        figs = {}
        for label, e in evs.items():
            if "skipped" in e:
                figs[label] = {"skipped": e["skipped"], "peer": bool(e.get("peer"))}
                continue
            row = {"time": e["time"]}
            if e["acc"] is not None:
                row["error"] = _errors(e["acc"], ref)
                row["error_states"] = row["error"]["states"]
            for key in ("includes", "failed", "anchor", "binding"):
                if key in e:
                    row[key] = e[key]
            row["peer"] = bool(e.get("peer"))
            figs[label] = row
        results["mechanisms"][name] = {"states": n_states, "reference_states": n_ref, "evaluators": figs,
                                       "peer_notes": notes}
    log.phase("stability near singular poses")
    results["stability"] = stability(quick, log)
    log.phase("work-precision of the law of motion")
    results["work_precision"] = work_precision(quick, log)
    log.phase("derivation cost")
    results["derivation"], results["derivation_method"] = derivation_cost(quick, log)
    log.phase("commands from the shell, cold and warm")
    results["cli"] = cli_timing.measure(quick, log)
    results["targets"] = targets(results)
    results["seconds"] = time.perf_counter() - t_start
    results["machine"]["load_after"] = _load_average()
    write_atomic(out / "results.json", json.dumps(results, indent=1, default=float) + "\n")
    log.phase("charts and summary")
    charts.speed_accuracy(results, out / "speed_accuracy.png")
    charts.stability(results, out / "stability.png")
    charts.work_precision(results, out / "work_precision.png")
    charts.derivation(results, out / "derivation.png")
    write_atomic(out / "summary.md", summary(results))
    log(f"wrote {out}/results.json, summary.md and four charts in {results['seconds']:.0f} s")
    return results


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(prog="reducedmech bench", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small smoke run")
    ap.add_argument("--out", default="bench-out")
    args = ap.parse_args(argv)
    run(args.out, quick=args.quick, log=lambda m: print(m, file=sys.stderr, flush=True), progress=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
