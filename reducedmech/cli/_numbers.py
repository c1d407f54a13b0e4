"""Numbers on the command line: argparse types that accept only finite numbers, and
range checks that run before any work (one line naming the option, exit code 2)."""

from __future__ import annotations

import argparse
import math

from ..errors import ReducedMechError

__all__ = ["ArgumentError", "number", "integer", "numbers", "check_range", "checked"]


class ArgumentError(ReducedMechError):
    """A number on the command line outside the range its option allows."""


def number(hint: str):
    """An argparse type: a finite float (``inf``, ``nan``, ``1e400`` refused)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number ({hint})") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number ({hint})")
        return v

    parse.__name__ = "number"
    return parse


def integer(hint: str):
    """An argparse type: an integer (``12``, also ``1e3`` when it is whole)."""

    def parse(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            pass
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer ({hint})") from None
        if not math.isfinite(v) or v != int(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer ({hint})")
        return int(v)

    parse.__name__ = "integer"
    return parse


def numbers(hint: str):
    """An argparse type: a comma-separated list of finite floats (at least one)."""
    one = number(hint)

    def parse(text: str) -> list[float]:
        items = [t for t in (s.strip() for s in text.split(",")) if t]
        if not items:
            raise argparse.ArgumentTypeError(f"{text!r} holds no number ({hint})")
        return [one(t) for t in items]

    parse.__name__ = "numbers"
    return parse


def check_range(command: str, flag: str, value, *, low=None, high=None, low_open=False, high_open=False,
                hint: str = "") -> None:
    """Raise :class:`ArgumentError` unless ``low <= value <= high`` (``<`` where open);
    ``None`` (an option left out) passes."""
    if value is None:
        return
    below = low is not None and (value <= low if low_open else value < low)
    above = high is not None and (value >= high if high_open else value > high)
    if below or above:
        lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
        hi = "" if high is None else f"{'<' if high_open else '<='} {high:g}"
        need = " and ".join(p for p in (lo, hi) if p)
        raise ArgumentError(f"{value:g} is out of range: it must be {need}", source=command, where=flag,
                            hint=hint or None)


def checked(command: str, fn, *args, **kw):
    """Call ``fn`` (a library check); a :class:`ReducedMechError` it raises is given the
    command as its source when it has none."""
    try:
        return fn(*args, **kw)
    except ReducedMechError as exc:
        if exc.source is None:
            exc.source = command
        raise
