"""reducedmech: symbolic partial reduced mechanisms of planar linkages, with NumPy and C
code generation (Voloder & Kljuno 2018)."""

from importlib import metadata as _metadata

from .errors import AssemblyError, MobilityError, ReducedMechError, SingularPoseError, SpecError
from .kinematics import SINGULAR_TOL
from .mechanism import Equations, Mechanism, ReducedResult, State, load

try:  # pyproject.toml is the one place the version is written
    __version__ = _metadata.version("reducedmech")
except _metadata.PackageNotFoundError:  # imported from a checkout that was never installed
    __version__ = "0+unknown"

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
