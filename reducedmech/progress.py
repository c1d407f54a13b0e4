"""A one-line progress bar on stderr for the steps that can take more than a few seconds
(a run's integration, its reactions, the GIF's frames, a cycle's poses, the benchmark's
phases, a large derivation and its code generation), drawn on a terminal only: a log or
a pipe gets none of its carriage-return lines.

:class:`Progress` is the only thing that draws. A long step of the library that is
called from deep inside others (a derivation, a code generation) opens a :func:`stage`
and marks its phases with :func:`step` and :func:`part`; its bar is drawn when the
caller asks (``progress=True``, or an enclosing :func:`asked`, which the command line
opens), never by default when the library is imported. Only one bar at a time: the
stages inside a stage draw none of their own (the enclosing bar keeps moving).
"""

import contextlib
import contextvars
import functools
import sys
import time

__all__ = ["Progress", "SHOW_AFTER", "asked", "stage", "staged", "step", "part"]

#: Seconds a step runs before its bar appears: short steps print nothing.
SHOW_AFTER = 2.0
#: The least time between two redraws [s].
REDRAW = 0.25

#: Whether the caller asked the library's long steps for their bars (:func:`asked`).
_ASKED = contextvars.ContextVar("reducedmech_progress_asked", default=False)
#: The innermost open :func:`stage` (None outside any).
_STAGE = contextvars.ContextVar("reducedmech_progress_stage", default=None)


def _is_terminal(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _bar_stream():
    """The stream a bar is drawn on: stderr, past a recorder of what the command prints
    (:mod:`reducedmech.cli.replay`), to which a bar is no output."""
    return getattr(sys.stderr, "bar_stream", sys.stderr)


class Progress:
    """Progress from ``t0`` to ``t1`` (a time [s], or a count), labelled ``label``; the
    time reached is shown for ``label == "simulating"``, else the ``note`` of the last
    :meth:`update` (what is being done)."""

    def __init__(self, t0, t1, enabled, label="simulating"):
        self.t0, self.t1, self.label = t0, t1, label
        self.enabled = bool(enabled) and _is_terminal(sys.stderr)
        self.start = time.perf_counter()
        self.last = self.start
        self.shown = False
        self.t, self.note = t0, ""

    def update(self, t, note=None):
        if not self.enabled:
            return
        self.t = t
        if note is not None:
            self.note = note
        now = time.perf_counter()
        if now - self.start > SHOW_AFTER and (not self.shown or now - self.last > REDRAW):
            self._draw()
            self.last = now

    def _draw(self):
        t = self.t
        frac = min(1.0, (t - self.t0) / (self.t1 - self.t0)) if self.t1 != self.t0 else 1.0
        bar = "#" * int(30 * frac)
        if self.label == "simulating":
            shown = f"  t = {t:.4g} s"
        else:
            shown = f"  {self.note}" if self.note else ""
        # Padded to the longest line drawn, so that a shorter note leaves no tail behind.
        line = f"  {self.label} [{bar:<30}] {100 * frac:5.1f}%{shown}"
        width = max(len(line), getattr(self, "_width", 0))
        self._width = width
        _bar_stream().write(f"\r{line:<{width}}")
        _bar_stream().flush()
        self.shown = True

    def write(self, message, emit=None):
        """A line of text above the bar (the bar, once shown, is drawn again below it):
        ``emit(message)``, by default a line on stderr, whether or not the bar is drawn."""
        if self.shown:
            _bar_stream().write("\r" + " " * getattr(self, "_width", 0) + "\r")
            _bar_stream().flush()
        if emit is None:
            sys.stderr.write(f"{message}\n")
        else:
            emit(message)
        if self.shown:
            self._draw()
        sys.stderr.flush()

    def finish(self):
        """The end reached: drawn full (when the bar is shown), then closed."""
        self.update(self.t1)
        self.close()

    def close(self):
        """End the bar's line, drawn once more as it stands (when it is shown)."""
        if self.shown:
            self._draw()
            _bar_stream().write("\n")
            _bar_stream().flush()
            self.shown = False
        self.enabled = False


@contextlib.contextmanager
def asked(enabled=True):
    """Within this block the library's long steps (:func:`stage`: a derivation, a code
    generation) draw their bars, on a terminal; ``asked(False)`` changes nothing. The
    command line opens it around a command (``--quiet`` passes False)."""
    token = _ASKED.set(bool(enabled) or _ASKED.get())
    try:
        yield
    finally:
        _ASKED.reset(token)


@contextlib.contextmanager
def stage(label, total, enabled=False):
    """A bar over the ``total`` phases of a long step, drawn when ``enabled`` or
    :func:`asked` (and the stderr is a terminal, after :data:`SHOW_AFTER`); the code in
    the block marks its phases with :func:`step` and :func:`part`. The stages opened
    inside draw nothing. The bar is drawn full at the end of the block (not after an
    exception)."""
    bar = Progress(0, total, (enabled or _ASKED.get()) and _STAGE.get() is None, label=label)
    state = {"bar": bar, "done": -1}
    tokens = _ASKED.set(False), _STAGE.set(state)
    try:
        yield bar
        bar.finish()
    finally:
        _STAGE.reset(tokens[1])
        _ASKED.reset(tokens[0])
        bar.close()


def step(note):
    """In a :func:`stage`: the next phase, ``note``, begins (the ones before are done)."""
    state = _STAGE.get()
    if state is not None:
        state["done"] += 1
        state["bar"].update(max(state["done"], 0), note)


def part(k, n, note=None):
    """In a :func:`stage`: ``k`` of the ``n`` parts of the current phase are done (the
    bar moves within the phase; ``note``: the part now running)."""
    state = _STAGE.get()
    if state is not None and n:
        state["bar"].update(max(state["done"], 0) + min(k, n) / n, note)


def staged(label, total):
    """Decorate a long function with a :func:`stage` of ``total`` phases labelled
    ``label``: it takes the keyword ``progress`` (default False: no bar unless an
    enclosing :func:`asked`)."""

    def wrap(fn):
        @functools.wraps(fn)
        def inner(*args, progress=False, **kwargs):
            with stage(label, total, progress):
                return fn(*args, **kwargs)

        return inner

    return wrap
