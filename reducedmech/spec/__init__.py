"""Reading and validating a mechanism spec (TOML or JSON) into a :class:`~reducedmech.model.Model`.

The format is documented in ``docs/spec.md``. Every error is a :class:`SpecError` that
names the file and the field path (or line and column for a syntax error), says what is
wrong and what to do.

Every value is read twice (see :mod:`reducedmech.expr`): as the model's SymPy expression
with floats, checked at the parameters' values to be real, finite and within the caps,
and exactly (decimal numbers as rationals), for the tests that float rounding could
fool: divisions by zero, a prismatic axis of zero length, the two ends of a spring at one
point, the signs of masses, inertias, stiffnesses and lengths.

One module per job: :mod:`.source` reads the file, :mod:`.reader` and :mod:`.fields`
read fields with their messages, and one module per section (parameters, bodies,
joints, loads, drivers and instant) builds its part of the model, in :mod:`.parse`.
"""

from importlib.abc import Traversable
from os import PathLike

from ..bundled import BUNDLED, bundled_spec
from ..model import Model
from .limits import CAPS, MAX_DEPTH, MAX_DESCRIPTION_LENGTH, MAX_NAME_LENGTH, MAX_SPEC_BYTES, SHADOWED_MODULES, Cap
from .parse import parse_spec
from .reader import check_mechanism_name, parse_value
from .source import read_raw

__all__ = [
    "load_spec",
    "parse_spec",
    "read_raw",
    "bundled_spec",
    "parse_value",
    "check_mechanism_name",
    "BUNDLED",
    "CAPS",
    "Cap",
    "MAX_SPEC_BYTES",
    "MAX_NAME_LENGTH",
    "MAX_DESCRIPTION_LENGTH",
    "MAX_DEPTH",
    "SHADOWED_MODULES",
]

def load_spec(path: str | PathLike[str] | Traversable, overrides: dict[str, float] | None = None) -> Model:
    """Read and validate a spec file; returns the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values before the spec
    is validated, so that a ``--set`` value is checked as if it were in the file.
    """
    raw, _ = read_raw(path)
    return parse_spec(raw, source=str(path), overrides=overrides)
