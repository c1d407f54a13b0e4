"""Throughput of a design sweep (``reducedmech sweep``) against the raw batch call.

``python -m reducedmech.bench.grid [--designs 2000] [--points 360] [--workers 1,2]
[--spec fourbar]`` sweeps the four-bar's crank length, rocker length and rocker mass
(a grid of about ``--designs`` designs, each over ``--points`` crank angles) and prints
one JSON object:

- ``raw_batch``: the generated C module's ``forward_batch`` with a parameter row per
  state (``p_stride`` = N_PARAMS) over the same states, through cffi: CPU states per
  second of this process (one core);
- ``kernel``: the sweep's cycle kernel alone (:mod:`reducedmech.grid.kernel`);
- ``sweep``: the whole sweep in this process (:func:`reducedmech.grid.run_sweep`), CPU
  states per second, its ratio to ``raw_batch``, and wall-clock states per second (to
  compare with ``workers``);
- ``workers``: for each worker count, wall-clock states per second of the sweep on a
  ``LocalCluster`` (processes, one thread each), the workers started and their modules
  loaded before the clock starts;
- ``load_average``: the machine's 1-, 5- and 15-minute load averages at the end.

Each route's ``includes`` says what it computes per state. A measurement, not a test:
the figures depend on the machine and its load.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import tempfile
import time

import numpy as np

__all__ = ["measure", "main", "INCLUDES"]

#: What each route computes per state (like with like: the raw batch's and the kernel's
#: inputs are ready arrays; the sweep builds its own from the grid).
INCLUDES = {
    "raw_batch": "position analysis (closed form, from the instant's guess at every state) and the exact "
                 "accelerations of the driver chart; the states' arrays (drivers, a parameter row each) built "
                 "beforehand",
    "kernel": "position analysis warm-started from the previous pose, J*_q and the driving torque at constant "
              "speed, the block determinants and singularity indicators, the transmission angles, and the "
              "per-design reductions over the turn",
    "sweep": "the kernel, the design rows of each chunk built from the grid, the summary columns, a chunk "
             "file per chunk (written and digested) and the columns assembled (no CSV or Parquet table)",
}


def _best(fn, repeats=5):
    """The least CPU seconds of ``fn()`` over ``repeats`` runs."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def measure(spec="fourbar", designs=2000, points=360, workers=(1, 2), chunk=200):
    """The figures of the module's docstring, as a dict."""
    from ..design.common import c_module
    from ..grid import make_setup, run_sweep
    from ..grid.run import _evaluator
    from ..grid.store import sweep_key
    from ..mechanism import load

    mech = load(spec)
    side = max(2, round(designs ** (1 / 3)))
    params = [f"a=0.04:0.07:{side}", f"c=0.13:0.17:{side}", f"m3=0.3:1.2:{side}"]
    setup = make_setup(mech, spec, params, points=points, chunk=chunk)
    n_states = setup.grid.size * points
    P = setup.grid.params(0, setup.grid.size)
    # The raw batch: the same states, one C call, a parameter row per state.
    cmod = c_module(mech)
    s = len(mech.model.drivers)
    drv = np.tile(np.asarray(setup.drivers0), (n_states, 1))
    drv[:, setup.driver] = np.tile(setup.angles(), setup.grid.size)
    qd = np.zeros(s)
    qd[setup.driver] = setup.omega
    PP = np.repeat(P, points, axis=0)
    guess = np.asarray(setup.guess)
    raw = _best(lambda: cmod.forward_batch(drv, qd, guess, PP))
    ev = _evaluator(setup, sweep_key(setup))
    kernel = _best(lambda: ev.kernel(P, setup.angles(), setup.drivers0, qd, setup.guess))

    def whole():
        with tempfile.TemporaryDirectory() as tmp:
            run_sweep(setup, tmp, progress=False)

    sweep = _best(whole)
    t0 = time.perf_counter()
    whole()
    wall = time.perf_counter() - t0
    out = {"spec": spec, "designs": setup.grid.size, "points": points, "states": n_states, "chunk": chunk,
           "raw_batch": {"states_per_s_per_core": round(n_states / raw), "includes": INCLUDES["raw_batch"]},
           "kernel": {"states_per_s_per_core": round(n_states / kernel), "of_raw_batch": round(raw / kernel, 3),
                      "includes": INCLUDES["kernel"]},
           "sweep": {"states_per_s_per_core": round(n_states / sweep), "of_raw_batch": round(raw / sweep, 3),
                     "wall_states_per_s": round(n_states / wall), "includes": INCLUDES["sweep"]},
           "workers": {}}
    for n in workers:
        out["workers"][str(n)] = _cluster_rate(setup, n, n_states)
    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    return out


def _cluster_rate(setup, n, n_states):
    """Wall-clock states per second of the sweep on a LocalCluster of ``n`` workers."""
    from dask.distributed import Client, LocalCluster

    from ..grid import evaluate_chunk, run_sweep

    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        # Every worker loads its module before the timing: one task pinned to each (tasks
        # left to the scheduler may all land on one worker).
        client.gather([client.submit(evaluate_chunk, setup, 0, pure=False, workers=[w])
                       for w in sorted(client.scheduler_info()["workers"])])
        best = float("inf")
        for _ in range(2):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                run_sweep(setup, tmp, progress=False, client=client)
                best = min(best, time.perf_counter() - t0)
    return {"wall_s": round(best, 3), "states_per_s": round(n_states / best)}


def main(argv=None):
    import argparse

    p = argparse.ArgumentParser(prog="python -m reducedmech.bench.grid", description=__doc__.split("\n")[0])
    p.add_argument("--spec", default="fourbar")
    p.add_argument("--designs", type=int, default=2000)
    p.add_argument("--points", type=int, default=360)
    p.add_argument("--chunk", type=int, default=200)
    p.add_argument("--workers", default="1,2", help="worker counts, e.g. 1,2 ('' for none)")
    args = p.parse_args(argv)
    workers = tuple(int(v) for v in args.workers.split(",") if v.strip())
    print(json.dumps(measure(args.spec, args.designs, args.points, workers, args.chunk), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
