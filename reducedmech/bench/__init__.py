"""Benchmarks: every route to the driving members' accelerations and the law of motion,
timed and checked against the 50-digit reference, with the charts (``reducedmech bench``
or ``python -m reducedmech.bench``; see :mod:`reducedmech.bench.run`)."""
