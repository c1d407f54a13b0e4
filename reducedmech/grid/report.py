"""What a designer reads from a sweep's table: the best designs by a column, and a heat
map of a column over two swept parameters."""

from __future__ import annotations

import numpy as np

from .. import io
from .evaluate import COLUMNS

__all__ = ["best_rows", "format_best", "heat_map", "parameter_unit"]


def best_rows(columns: dict, column: str, top: int = 5) -> np.ndarray:
    """The indices of the ``top`` best designs with status ok by ``column``: largest first
    for a column a designer wants large (:data:`~reducedmech.grid.evaluate.COLUMNS`),
    else smallest first; ties in grid order."""
    values = np.asarray(columns[column], float)
    ok = (np.asarray(columns["status"]) == "ok") & np.isfinite(values)
    idx = np.flatnonzero(ok)
    key = -values[idx] if COLUMNS.get(column, ("", False))[1] else values[idx]
    return idx[np.argsort(key, kind="stable")[:top]]


def format_best(columns: dict, column: str, rows, names) -> str:
    """The rows as a small text table: the swept parameters, then ``column``."""
    head = [*names, column]
    lines = ["  " + "  ".join(f"{h:>14}" for h in head)]
    for i in rows:
        lines.append("  " + "  ".join(f"{float(columns[h][i]):>14.8g}" for h in head))
    return "\n".join(lines)


def parameter_unit(model, name: str) -> str:
    """The SI unit of a parameter from where the spec uses it: a body's mass (kg), its
    moment of inertia (kg m^2), a point coordinate (m); '' when it cannot tell."""
    for body in model.bodies.values():
        if body.mass is not None and name in {s.name for s in body.mass.free_symbols}:
            return "kg"
        if body.inertia is not None and name in {s.name for s in body.inertia.free_symbols}:
            return "kg m^2"
    points = list(model.ground.values()) + [pt for b in model.bodies.values() for pt in b.points.values()]
    for pt in points:
        for c in pt:
            if name in {s.name for s in getattr(c, "free_symbols", ())}:
                return "m"
    return ""


def _label(name, unit):
    return f"{name} [{unit}]" if unit else name


def heat_map(columns: dict, column: str, axes, units: dict, path, *, title: str = "") -> str:
    """A PNG heat map of ``column`` over the first two ``axes`` (:class:`Axis`) with more
    than one value; over further swept parameters the best value (as :func:`best_rows`
    orders) is shown. Designs whose status is not ok are blank. Returns a note of what
    the map shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shape = tuple(len(a.values) for a in axes)
    values = np.where(np.asarray(columns["status"]) == "ok", np.asarray(columns[column], float), np.nan)
    grid = values.reshape(shape)
    shown = [k for k, n in enumerate(shape) if n > 1][:2]
    if len(shown) < 2:
        raise ValueError("a heat map needs two swept parameters with more than one value")
    rest = tuple(k for k in range(len(shape)) if k not in shown)
    large = COLUMNS.get(column, ("", False))[1]
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            reduced = (np.nanmax if large else np.nanmin)(grid, axis=rest) if rest else grid
    a, b = (axes[k] for k in shown)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    mesh = ax.pcolormesh(np.asarray(b.values), np.asarray(a.values), reduced, shading="nearest", cmap="viridis")
    unit = COLUMNS.get(column, ("",))[0]
    fig.colorbar(mesh, ax=ax, label=_label(column, "" if unit == "1" else unit))
    ax.set_xlabel(_label(b.name, units.get(b.name, "")))
    ax.set_ylabel(_label(a.name, units.get(a.name, "")))
    note = ""
    if rest:
        note = f"{'largest' if large else 'smallest'} over {', '.join(axes[k].name for k in rest)}"
    ax.set_title(title + (f" ({note})" if note else ""), fontsize=10)
    fig.tight_layout()
    io.save_figure(fig, path)
    plt.close(fig)
    return note
