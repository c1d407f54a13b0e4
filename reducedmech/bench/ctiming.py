"""CPU time per state of generated C batch functions, for comparing two builds on one
machine: the runs alternate between the modules and the best of several is kept."""

import math
import time

import numpy as np

__all__ = ["time_accelerations_batch"]


def time_accelerations_batch(modules, X, QD, pvecs, n_states, repeat=15):
    """CPU seconds per state of ``accelerations_batch`` of each loaded C module.

    ``X`` (N, n) and ``QD`` (N, s) are tiled to ``n_states`` states; ``pvecs`` holds each
    module's parameter vector (None for a folded build, whose parameters are compiled
    in). Every repetition runs each module once, in turn, so that a change of the
    machine's load hits them alike; the best of ``repeat`` is kept. Process CPU time is
    measured, less sensitive to other load than wall time.
    """
    reps = -(-n_states // len(X))
    XX = np.ascontiguousarray(np.tile(X, (reps, 1))[:n_states])
    QQ = np.ascontiguousarray(np.tile(QD, (reps, 1))[:n_states])
    pvs = [None if p is None else np.ascontiguousarray(p) for p in pvecs]
    for cm, pv in zip(modules, pvs):
        cm.accelerations_batch(XX[:10], QQ[:10], pv)  # warm up
    best = [math.inf] * len(modules)
    for _ in range(repeat):
        for k, (cm, pv) in enumerate(zip(modules, pvs)):
            t0 = time.process_time()
            cm.accelerations_batch(XX, QQ, pv)
            best[k] = min(best[k], time.process_time() - t0)
    return [b / n_states for b in best]
