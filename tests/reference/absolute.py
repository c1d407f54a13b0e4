"""The independent absolute-coordinate reference, re-exported: it lives in the package
(:mod:`reducedmech.reference.absolute`) so that the benchmark runs from an installed
copy; test modules may import it from here or from there."""

from reducedmech.reference.absolute import *  # noqa: F403
from reducedmech.reference.absolute import __all__  # noqa: F401
