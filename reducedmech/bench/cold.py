"""Forward dynamics in C from a warm and from a cold guess against the trig floor.

``python -m reducedmech.bench.cold [NAME ...]`` prints, per bundled mechanism, the median
nanoseconds per state of ``forward`` warm-started (the guess 1e-3 rad off each state's
pose), cold-started (the spec's pose as the guess for every state) and of the trig floor
(sin and cos of every coordinate), timed in C (:func:`~reducedmech.bench.charness.time_c`).
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from ..codegen.generate import generate_files
from ..io import write_atomic
from ..mechanism import load
from ..spec import bundled_spec
from .charness import time_c
from .states import random_states

__all__ = ["cold_forward"]


def cold_forward(name, n=2000, reps=15, seed=1):
    """``{"forward", "forward_cold", "floor", ...}`` of :func:`time_c` for the bundled
    mechanism ``name`` on ``n`` random states near its spec's instant."""
    mech = load(bundled_spec(name))
    states = random_states(mech, n, np.random.default_rng(seed))
    X = np.array([s.coords for s in states])
    QD = np.array([s.rates for s in states])
    cold = mech.assemble().coords[len(mech.model.drivers):]
    with tempfile.TemporaryDirectory() as tmp:
        files = generate_files(mech, "c")
        for fname, text in files.items():
            write_atomic(Path(tmp) / fname, text)
        return time_c(Path(tmp) / f"{mech.model.name}.c", X, QD, reps=reps, cold=cold)


def main(argv=None):
    names = (argv if argv is not None else sys.argv[1:]) or ["paper_fivebar", "fourbar"]
    for name in names:
        res = cold_forward(name)
        floor = res["floor"]["median"]
        print(f"{name}: floor {floor * 1e9:.1f} ns, forward warm {res['forward']['median'] * 1e9:.1f} ns "
              f"({res['forward']['median'] / floor:.2f}x), forward cold {res['forward_cold']['median'] * 1e9:.1f} ns "
              f"({res['forward_cold']['median'] / floor:.2f}x), accelerations {res['single']['median'] * 1e9:.1f} ns "
              f"({res['single']['median'] / floor:.2f}x)")


if __name__ == "__main__":
    main()
