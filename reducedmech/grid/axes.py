"""The design grid of a parameter sweep: ``--param NAME=START:STOP:COUNT`` (COUNT values,
both ends included, equally spaced, each rounded to 15 significant digits) or ``--param
NAME=V1,V2,...`` (a list), the designs the Cartesian product of the axes, the first axis
varying slowest.

Every value is read by the spec's rules (:func:`reducedmech.spec.parse_value`) and every
axis's extreme values put back into the spec and the spec validated, so that a value
the spec refuses (a negative mass) is refused before any work, naming ``--param NAME``.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

import numpy as np

from ..errors import SpecError

__all__ = ["Axis", "Grid", "parse_axis", "build_grid", "MAX_DESIGNS", "MAX_COUNT"]

#: The most designs one sweep evaluates (the grid's size is checked before any work).
MAX_DESIGNS = 10_000_000
#: The most values of one ``START:STOP:COUNT`` axis.
MAX_COUNT = 1_000_000


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its ``name``, its index in the parameter vector and its values."""

    name: str
    index: int
    values: tuple[float, ...]


@dataclass(frozen=True)
class Grid:
    """The designs: the Cartesian product of ``axes`` (the first axis slowest) applied to
    the parameter vector ``base`` (the spec's defaults with ``--set``)."""

    axes: tuple[Axis, ...]
    base: tuple[float, ...]

    @property
    def size(self) -> int:
        return math.prod(len(a.values) for a in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    def indices(self, start: int, stop: int) -> np.ndarray:
        """The axes' value indices (stop - start, n_axes) of the designs start..stop-1."""
        flat = np.arange(start, stop)
        return np.stack(np.unravel_index(flat, self.shape), axis=1) if self.axes else np.zeros((len(flat), 0), int)

    def values(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """The swept parameters' values of the designs start..stop-1, by name."""
        idx = self.indices(start, stop)
        return {a.name: np.asarray(a.values)[idx[:, k]] for k, a in enumerate(self.axes)}

    def params(self, start: int, stop: int) -> np.ndarray:
        """The parameter vectors (stop - start, n_params) of the designs start..stop-1."""
        P = np.tile(np.asarray(self.base, dtype=float), (stop - start, 1))
        for a, v in zip(self.axes, self.values(start, stop).values()):
            P[:, a.index] = v
        return P

    def describe(self) -> list:
        """The axes as JSON-able data (names and values)."""
        return [{"name": a.name, "values": list(a.values)} for a in self.axes]


def _number(text, where, source):
    from ..spec import parse_value

    return parse_value(text, where, source=source)


def parse_axis(text: str, source=None) -> tuple[str, tuple[float, ...]]:
    """``NAME=START:STOP:COUNT`` or ``NAME=V1,V2,...`` as ``(name, values)``; a malformed
    item raises :class:`SpecError` naming ``--param``."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name or not rest.strip():
        raise SpecError(f"expected NAME=START:STOP:COUNT or NAME=V1,V2,..., got {text!r}", source=source,
                        where="--param", hint="e.g. --param a=0.04:0.07:20 or --param m3=2,4,8")
    where = f"--param {name}"
    if ":" in rest:
        parts = rest.split(":")
        if len(parts) != 3:
            raise SpecError(f"{rest!r} is not START:STOP:COUNT", source=source, where=where,
                            hint="e.g. 0.04:0.07:20 (20 values, both ends included)")
        lo, hi = (_number(p, where, source) for p in parts[:2])
        try:
            count = int(parts[2].strip())
        except ValueError:
            raise SpecError(f"the count {parts[2].strip()!r} is not a whole number", source=source, where=where,
                            hint="START:STOP:COUNT, e.g. 0.04:0.07:20") from None
        if not 1 <= count <= MAX_COUNT:
            raise SpecError(f"the count {count} is out of range: it must be >= 1 and <= {MAX_COUNT}", source=source,
                            where=where, hint="START:STOP:COUNT, e.g. 0.04:0.07:20")
        if count > 1 and not lo < hi:
            raise SpecError(f"the range {lo:g}:{hi:g} is empty: START must be below STOP", source=source,
                            where=where, hint="e.g. 0.04:0.07:20")
        if count == 1 and lo != hi:
            raise SpecError(f"one value between {lo:g} and {hi:g}: give COUNT >= 2 or START = STOP", source=source,
                            where=where, hint="e.g. 0.04:0.07:20")
        # 15 significant digits: 0.04:0.07:4 is 0.04, 0.05, 0.06, 0.07 (not 0.060000000000000005).
        values = tuple(float(f"{v:.15g}") for v in np.linspace(lo, hi, count))
    else:
        items = [s.strip() for s in rest.split(",")]
        if any(not s for s in items):
            raise SpecError(f"{rest!r} has an empty item", source=source, where=where, hint="e.g. 2,4,8")
        values = tuple(_number(s, where, source) for s in items)
        if len(set(values)) != len(values):
            raise SpecError(f"{rest!r} repeats a value", source=source, where=where, hint="give each value once")
    return name, values


def build_grid(mech, items, base_params=None) -> Grid:
    """The :class:`Grid` of the ``--param`` strings ``items`` for ``mech``, on the parameter
    vector with ``base_params`` (name -> value, from ``--set``). Unknown or repeated names,
    malformed ranges and values the spec refuses raise :class:`SpecError` (``--param``)."""
    from ..spec import load_spec

    model = mech.model
    src = model.source
    if not items:
        raise SpecError("no parameter to sweep", source=src, where="--param",
                        hint="e.g. --param a=0.04:0.07:20 --param m3=2,4,8")
    names = [p.name for p in model.parameters]
    axes, seen = [], set()
    for text in items:
        name, values = parse_axis(text, src)
        where = f"--param {name}"
        if name not in model.defaults:
            close = difflib.get_close_matches(name, names, n=1)
            raise SpecError(f"unknown parameter {name!r}", source=src, where=where,
                            hint=f"did you mean {close[0]!r}?" if close else f"parameters: {', '.join(names)}")
        if name in seen:
            raise SpecError(f"{name!r} is swept twice", source=src, where=where, hint="give each parameter once")
        if base_params and name in base_params:
            raise SpecError(f"{name!r} is both swept and set (--set)", source=src, where=where,
                            hint="drop one of them")
        seen.add(name)
        axes.append(Axis(name, names.index(name), values))
    size = math.prod(len(a.values) for a in axes)
    if size > MAX_DESIGNS:
        raise SpecError(f"the grid has {size} designs, more than {MAX_DESIGNS}", source=src, where="--param",
                        hint="use fewer values")
    fixed = dict(base_params or {})
    plain = load_spec(src, overrides=fixed or None).defaults
    for a in axes:
        for v in sorted({min(a.values), max(a.values)}):
            try:
                checked = load_spec(src, overrides={**fixed, a.name: v})
            except SpecError as exc:
                raise SpecError(exc.message, source=exc.source, where=exc.where,
                                hint=f"with --param {a.name}={v:g}") from None
            moved = [k for k, val in checked.defaults.items() if k != a.name and val != plain[k]]
            if moved:
                raise SpecError(f"{moved[0]!r} is defined by an expression of {a.name!r}: a sweep sets every "
                                "parameter on its own", source=src, where=f"--param {a.name}",
                                hint=f"sweep {moved[0]!r} too, or give it a number in the spec")
    base = mech.parameter_vector(fixed or None, None)
    return Grid(tuple(axes), tuple(float(v) for v in base))
