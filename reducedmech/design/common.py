"""What the design tools share: their error, the generated modules of a mechanism and
the named outputs of their functions, the driver lookups and the position solver."""

import difflib

import numpy as np

from ..errors import ReducedMechError, SpecError
from ..position import PositionSolver

__all__ = ["DesignError", "numpy_module", "c_module", "time_kw", "reduced", "pose_check", "driver_index",
           "is_angle", "solver", "REDUCED_OUTPUTS"]

#: The items ``reduced(x, qd, p)`` of a generated NumPy module returns, in order, for a
#: module without ``OUTPUTS`` (generated before the names were written into it).
REDUCED_OUTPUTS = ("mu", "Jstar", "Mext", "Min", "eps53", "Jmix", "coupling", "acc", "omega", "eps", "status")


class DesignError(ReducedMechError):
    """A design analysis that cannot be done as asked (a motion that leaves the assembly,
    a sweep that cannot start, ...)."""


def numpy_module(mech, fold=False):
    """The generated NumPy module of ``mech`` (rendered once per Mechanism object)."""
    from ..codegen.inmemory import numpy_module as build

    return build(mech, fold=fold)


def c_module(mech, fold=False):
    """The generated C module of ``mech``, compiled and loaded (needs a C compiler, cffi)."""
    from ..codegen.inmemory import c_module as build

    return build(mech, fold=fold)


def time_kw(mod, t):
    """The time argument of a generated function: ``{"t": t}`` if the loads depend on time."""
    return {"t": t} if getattr(mod, "TIME_DEPENDENT", False) else {}


def reduced(mod, x, qd, p, **kw):
    """The generated module's ``reduced(x, qd, p)`` as a dict of its named outputs
    (``mod.OUTPUTS["reduced"]``, or :data:`REDUCED_OUTPUTS` for an older module)."""
    names = (getattr(mod, "OUTPUTS", None) or {}).get("reduced", REDUCED_OUTPUTS)
    return dict(zip(names, mod.reduced(x, qd, p, **kw), strict=True))


def pose_check(mod, x, p):
    """Block determinants and squared singularity indicators of the loop-closure Jacobian
    from the generated module's ``pose_check`` (its first two outputs). Batched; returns
    ``(dets, sing)``."""
    out = mod.pose_check(x, p)
    return np.asarray(out[0], float), np.asarray(out[1], float)


def driver_index(mech, driver, where="--driver"):
    """The index of the driver named ``driver`` (0 for None); a user's error names ``where``."""
    names = [d.name for d in mech.model.drivers]
    if driver is None:
        return 0
    if driver not in names:
        close = difflib.get_close_matches(str(driver), names, n=1)
        raise SpecError(f"{driver!r} is not a driver of {mech.model.name}", source=mech.model.source, where=where,
                        hint=f"did you mean {close[0]!r}?" if close else f"drivers: {', '.join(names)}")
    return names.index(driver)


def is_angle(mech, i):
    """Whether driver ``i`` is an angle (else a displacement)."""
    return mech.model.drivers[i].kind == "angle"


def solver(mech, pvec):
    """The position solver of ``mech``'s loop closure at the parameter vector ``pvec``."""
    return PositionSolver.for_chain(mech.chain, pvec)
