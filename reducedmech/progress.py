"""A one-line progress bar on stderr for the steps that can take more than a few seconds
(a run's integration, its reactions, the GIF's frames), drawn on a terminal only: a log
or a pipe gets none of its carriage-return lines."""

import sys
import time

__all__ = ["Progress", "SHOW_AFTER"]

#: Seconds a step runs before its bar appears: short steps print nothing.
SHOW_AFTER = 2.0


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class Progress:
    """Progress from ``t0`` to ``t1`` (a time [s], or a count), labelled ``label``; the
    time reached is shown for ``label == "simulating"``."""

    def __init__(self, t0, t1, enabled, label="simulating"):
        self.t0, self.t1, self.label = t0, t1, label
        self.enabled = bool(enabled) and _is_terminal(sys.stderr)
        self.start = time.perf_counter()
        self.last = self.start
        self.shown = False

    def update(self, t):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.start > SHOW_AFTER and (not self.shown or now - self.last > 0.25):
            frac = min(1.0, (t - self.t0) / (self.t1 - self.t0)) if self.t1 != self.t0 else 1.0
            bar = "#" * int(30 * frac)
            shown = f"  t = {t:.4g} s" if self.label == "simulating" else ""
            sys.stderr.write(f"\r  {self.label} [{bar:<30}] {100 * frac:5.1f}%{shown}")
            sys.stderr.flush()
            self.last = now
            self.shown = True

    def close(self):
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
