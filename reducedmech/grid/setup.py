"""A sweep's :class:`~reducedmech.grid.evaluate.SweepSetup` from a mechanism and the
command line's choices, every choice checked (one :class:`ReducedMechError` naming the
option) before any work."""

from __future__ import annotations

from pathlib import Path

from ..design.common import DesignError, driver_index, is_angle
from ..errors import SpecError
from .axes import build_grid
from .evaluate import SweepSetup

__all__ = ["make_setup", "default_chunk", "CHUNK_STATES"]

#: Poses per chunk by default (a chunk is one task and one file): 200 designs of 360
#: poses; fewer designs for more poses, so that a chunk's arrays stay small.
CHUNK_STATES = 72_000


def default_chunk(points: int) -> int:
    """Designs per chunk for ``points`` poses per design (:data:`CHUNK_STATES`)."""
    return max(1, CHUNK_STATES // max(int(points), 1))


def make_setup(mech, spec, params, *, set_params=None, instant=None, driver=None, points=360, rate=None,
               delta=None, chunk=None) -> SweepSetup:
    """The setup of sweeping the ``--param`` strings ``params`` over ``mech`` (loaded from
    ``spec``: a file path or a bundled name), on the parameters ``set_params`` (name ->
    value) and the ``instant`` of ``--set``; ``chunk`` designs per chunk (default
    :func:`default_chunk`)."""
    model = mech.model
    q = driver_index(mech, driver)
    if not is_angle(mech, q):
        raise SpecError(f"{model.drivers[q].name!r} is a displacement: a sweep turns an angle driver through a "
                        "full turn", source=model.source, where="--driver", hint="name a crank (an angle driver)")
    if points < 8:
        raise SpecError(f"{points} poses per turn is too few", source=model.source, where="--points",
                        hint="e.g. --points 360")
    chunk = default_chunk(points) if chunk is None else chunk
    if chunk < 1:
        raise SpecError(f"{chunk} designs per chunk", source=model.source, where="--chunk", hint="e.g. --chunk 200")
    grid = build_grid(mech, params, set_params)
    inst = instant or model.instant
    omega = float(inst.rates[model.drivers[q].name]) if rate is None else float(rate)
    if delta is not None and omega == 0:
        raise DesignError("the flywheel needs a nonzero speed", source=model.source, where="--rate",
                          hint="give the driver's speed: --rate W")
    st = mech.assemble(inst, set_params or None)
    s = len(model.drivers)
    path = Path(spec) if spec is not None else None
    spec_ref = str(path.resolve()) if path is not None and path.is_file() else (spec or model.name)
    return SweepSetup(spec_ref, model.spec_hash, grid, q, int(points), omega, None if delta is None else float(delta),
                      tuple(float(v) for v in st.coords[:s]), tuple(float(v) for v in st.coords[s:]), int(chunk))
