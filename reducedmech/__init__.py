"""reducedmech: symbolic partial reduced mechanisms of planar linkages, with NumPy and C
code generation (Voloder & Kljuno 2018)."""

from .errors import AssemblyError, MobilityError, ReducedMechError, SingularPoseError, SpecError
from .kinematics import SINGULAR_TOL
from .mechanism import Equations, Mechanism, ReducedResult, State, load

__version__ = "0.1.0"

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
