"""Fewer garbage collections while a derivation or a code generation runs
(:func:`fewer_collections`).

Both build hundreds of thousands of SymPy expressions that stay alive (the program, the
caches), almost none of them in a reference cycle. CPython's cyclic collector runs every
700 net allocations by default and each run traverses the live objects of the
generations it collects, so its cost grows with the heap: about a tenth of the code
generation of a chain of 64 four-bar loops. A first-generation threshold of 50000 keeps
the collector (cycles are still collected) at a small part of that, for a few MB more.
"""

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["fewer_collections"]

#: The first generation's threshold inside :func:`fewer_collections`.
THRESHOLD = 50_000


@contextmanager
def fewer_collections() -> Iterator[None]:
    """Raise the collector's first-generation threshold to :data:`THRESHOLD` (never
    lower it) for the ``with`` block; the thresholds are restored after it."""
    old = gc.get_threshold()
    gc.set_threshold(max(THRESHOLD, old[0]), *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)
