"""Derivation cost, measured alike for every route: each derivation runs in a fresh Python
process (SymPy's caches empty for everyone), its CPU time measured inside the child by
``time.process_time`` (imports excluded, per phase), its peak resident memory by the
child's own peak resident set (``VmHWM`` read by the child at its end, or polled by the
parent until a timeout; ``ru_maxrss`` from ``os.wait4`` where there is no ``/proc``, see
:func:`_vm_hwm`), with a timeout: a route that does not finish is
reported as "did not finish in T s" with the CPU time and memory it had used.

Routes:

* ``reducedmech``: ``Mechanism(model).derive()``, then ``generate_files(mech, "all")``
  (NumPy, C, the CPython extension: the code, not its compilation);
* ``reducedmech-numpy``: the same with the NumPy module alone (``generate_files(mech,
  "numpy")``): the like of KanesMethod + ``lambdify``, which gives NumPy functions only;
* ``kane``: SymPy's ``KanesMethod`` built generically (:mod:`.peers.sympy_generic`):
  ``kanes_equations``, then ``count_ops`` of the mass matrix and forcing, then
  ``lambdify(cse=True)`` of them and of the velocity constraints (what a user needs to
  evaluate them).

``python -m reducedmech.bench.derivation ROUTE SPEC`` (``SPEC``: a bundled name, a bench
spec, a file or ``stacked:N``) prints one JSON line: the child's side.
"""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["measure_child", "derivation_cost", "ROUTES"]

ROUTES = ("reducedmech", "reducedmech-numpy", "kane")


def _load(spec):
    from ..mechanism import Mechanism, load
    from ..spec import parse_spec

    if spec.startswith("stacked:"):
        from .chains import stacked_fourbars

        n = int(spec.split(":", 1)[1])
        return Mechanism(parse_spec(stacked_fourbars(n), source=f"stacked_fourbars({n})"))
    from .run import BENCH_SPECS, bench_spec

    return load(bench_spec(spec) if spec in BENCH_SPECS else spec)


def _vm_hwm(pid="self"):
    """Peak resident set of a process's own address space (Linux ``VmHWM``; None elsewhere).

    Used instead of the ``ru_maxrss`` that ``wait4`` reports: on Linux that figure carries
    the parent's peak over ``fork`` + ``exec``, so a child of a large benchmark process would
    report the parent's size."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _child(route, spec):
    """The child's side: load, then the timed phases (CPU seconds each)."""
    import sympy  # noqa: F401 - imported before the clock starts, like everything below

    from ..codegen.generate import generate_files
    from ..mechanism import Mechanism

    mech = _load(spec)
    model = mech.model
    out = {"route": route, "spec": spec, "bodies": len(model.bodies), "dof": len(model.drivers)}
    phases = {}
    if route in ("reducedmech", "reducedmech-numpy"):
        c0 = time.process_time()
        m2 = Mechanism(model)
        m2.derive()
        phases["derive"] = time.process_time() - c0
        c0 = time.process_time()
        files = generate_files(m2, "all" if route == "reducedmech" else "numpy")
        phases["codegen"] = time.process_time() - c0
        out["loops"] = len(m2.chain.chords)
        out["files_bytes"] = sum(len(v) for v in files.values())
        from ..codegen.inmemory import numpy_module

        out["ops"] = numpy_module(m2).OPERATION_COUNTS["accelerations_driver_chart"]  # after the clock
    elif route == "kane":
        import sympy as sp
        import sympy.physics.mechanics  # noqa: F401

        from .peers import sympy_generic

        c0 = time.process_time()
        tr = sympy_generic.translate(mech)
        phases["kanes_equations"] = time.process_time() - c0
        c0 = time.process_time()
        out["ops"] = int(sp.count_ops(tr.M)) + int(sp.count_ops(tr.F))
        phases["count_ops"] = time.process_time() - c0
        c0 = time.process_time()
        sympy_generic.build(mech, translation=tr)
        phases["lambdify"] = time.process_time() - c0
        out["solver"] = tr.solver
        out["loops"] = len(tr.chords)
    elif route == "baseline":
        import sympy.physics.mechanics  # noqa: F401,F811 - the imports alone
    else:
        raise ValueError(f"unknown route {route!r}")
    from .. import cache

    out["phases"] = phases
    out["cache_enabled"] = cache.enabled()
    out["cpu_s"] = sum(phases.values())
    out["vm_hwm_bytes"] = _vm_hwm()
    return out


def measure_child(route, spec, timeout=120.0):
    """Run one route's derivation of ``spec`` in a fresh interpreter: the child's figures
    plus ``peak_rss_bytes`` (its own peak resident set, see :func:`_vm_hwm`), ``child_cpu_s`` (user + system, imports
    included) and ``finished`` (False: ``timeout`` s passed and the child was killed)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        # the child imports this same reducedmech (not another install found from its folder)
        root = str(Path(__file__).resolve().parents[2])
        # and derives from scratch: no derivation or generated code from the cache
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])]),
               "REDUCEDMECH_NO_CACHE": "1"}
        proc = subprocess.Popen([sys.executable, "-m", "reducedmech.bench.derivation", route, spec], stdout=out,
                                stderr=err, start_new_session=True, env=env)
        t0 = time.perf_counter()
        hwm = None
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            hwm = _vm_hwm(proc.pid) or hwm
            if time.perf_counter() - t0 > timeout:
                os.killpg(proc.pid, signal.SIGKILL)
                pid, status, ru = os.wait4(proc.pid, 0)
                break
            time.sleep(0.02)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        text, etext = out.read(), err.read()
    scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: KiB on Linux, bytes on macOS
    base = {"route": route, "spec": spec, "peak_rss_bytes": hwm or ru.ru_maxrss * scale,
            "ru_maxrss_bytes": ru.ru_maxrss * scale,
            "child_cpu_s": ru.ru_utime + ru.ru_stime, "wall_s": wall, "timeout_s": timeout}
    if proc.returncode == 0 and text.strip():
        child = json.loads(text.strip().splitlines()[-1])
        if child.get("vm_hwm_bytes"):
            base["peak_rss_bytes"] = child["vm_hwm_bytes"]
        return {**child, **base, "finished": True}
    if wall > timeout:
        return {**base, "finished": False, "error": f"did not finish in {timeout:g} s"}
    return {**base, "finished": False, "error": (etext.strip().splitlines() or ["failed"])[-1][:200]}


def derivation_cost(quick, log, timeout=None):
    """Both routes on the bundled mechanisms, the bench specs and the stacked four-bars:
    rows for the summary and the chart (one per mechanism, each route's child figures)."""
    items = [("fourbar", "fourbar"), ("paper_fivebar", "paper_fivebar"), ("slider_crank", "slider_crank"),
             ("watt_sixbar", "watt_sixbar"), ("threedof_sevenbar", "threedof_sevenbar")]
    if quick:
        items = items[:2]
    items += [(f"stacked four-bars n={n}", f"stacked:{n}") for n in (range(1, 2) if quick else range(1, 7))]
    timeout = timeout or (60.0 if quick else 90.0)
    baseline = measure_child("baseline", "fourbar", timeout)
    rows = []
    for label, spec in items:
        ours = measure_child("reducedmech", spec, timeout)
        row = {"mechanism": label, "spec": spec, "bodies": ours.get("bodies"), "loops": ours.get("loops"),
               "dof": ours.get("dof"), "ops_accelerations": ours.get("ops"), "files_bytes": ours.get("files_bytes"),
               "peak_rss_bytes": ours["peak_rss_bytes"], "finished": ours["finished"]}
        if ours["finished"]:
            row.update(derive_s=ours["phases"]["derive"], codegen_s=ours["phases"]["codegen"],
                       derive_and_codegen_s=ours["cpu_s"])
        else:
            row["error"] = ours["error"]
        npy = measure_child("reducedmech-numpy", spec, timeout)
        if npy["finished"]:
            row.update(derive_numpy_s=npy["cpu_s"], numpy_codegen_s=npy["phases"]["codegen"])
        if spec != "slider_crank":  # the generic Kane translation has revolute pairs only
            k = measure_child("kane", spec, timeout)
            row["kane_peak_rss_bytes"] = k["peak_rss_bytes"]
            if k["finished"]:
                row.update(kane_s=k["cpu_s"], kane_phases=k["phases"], kane_ops=k["ops"], kane_solver=k["solver"])
            else:
                row.update(kane_error=k["error"], kane_cpu_s_at_stop=k["child_cpu_s"])
        rows.append(row)
        log(f"  derivation: {label}: {row.get('derive_and_codegen_s', float('nan')):.2f} s CPU"
            + (f", KanesMethod {row['kane_s']:.2f} s" if "kane_s" in row else
               (f", KanesMethod: {row['kane_error']}" if "kane_error" in row else "")))
    meta = {"baseline_rss_bytes": baseline["peak_rss_bytes"], "timeout_s": timeout,
            "method": "each route in a fresh `python -m reducedmech.bench.derivation ROUTE SPEC`: CPU time "
                      "(time.process_time) of the derivation phases inside the child, imports excluded; peak RSS "
                      "the child's own VmHWM (on Linux ru_maxrss of a child carries its parent's peak over fork + "
                      "exec), imports included; the imports alone: baseline_rss_bytes"}
    return rows, meta


if __name__ == "__main__":
    print(json.dumps(_child(sys.argv[1], sys.argv[2])))
