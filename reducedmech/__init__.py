"""reducedmech: symbolic partial reduced mechanisms of planar linkages, with NumPy and C
code generation (Voloder & Kljuno 2018).

The names below are imported on first use (PEP 562), so that a command that needs no
derivation, such as a repeated ``reducedmech solve`` answered from the cache, does not
pay for SymPy's import."""

from importlib import import_module as _import_module
from importlib import metadata as _metadata
from typing import TYPE_CHECKING, Any

from .errors import AssemblyError, MobilityError, ReducedMechError, SingularPoseError, SpecError
from .tolerances import SINGULAR_TOL

if TYPE_CHECKING:
    from .mechanism import Equations, Mechanism, ReducedResult, State, load

try:  # pyproject.toml is the one place the version is written
    __version__ = _metadata.version("reducedmech")
except _metadata.PackageNotFoundError:  # imported from a checkout that was never installed
    __version__ = "0+unknown"

#: The public names that live in :mod:`reducedmech.mechanism`, imported when first asked for.
_FROM_MECHANISM = ("load", "Mechanism", "Equations", "ReducedResult", "State")

__all__ = [
    "load",
    "Mechanism",
    "Equations",
    "ReducedResult",
    "State",
    "SINGULAR_TOL",
    "ReducedMechError",
    "SpecError",
    "AssemblyError",
    "MobilityError",
    "SingularPoseError",
    "__version__",
]


def __getattr__(name: str) -> Any:
    if name in _FROM_MECHANISM:
        value = getattr(_import_module(".mechanism", __name__), name)
        globals()[name] = value
        return value
    try:  # a submodule, as ``import reducedmech`` once gave them all
        return _import_module(f".{name}", __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
