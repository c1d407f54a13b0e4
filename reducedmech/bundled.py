"""The bundled example specs (package data in ``reducedmech/examples``) and how a SPEC
argument names one: no SymPy here, so the cache can find a spec's bytes before any
derivation is imported."""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from os import PathLike
from pathlib import Path

from .errors import SpecError

__all__ = ["BUNDLED", "DEFAULT", "bundled_spec", "resolve"]

#: The bundled examples, by name.
BUNDLED = ("paper_fivebar", "fourbar", "slider_crank", "slider_2dof", "geared_fivebar")
#: The example a command uses when no spec is given.
DEFAULT = "paper_fivebar"


def bundled_spec(name: str = DEFAULT) -> Traversable:
    """Path of a bundled example spec (package data)."""
    if name not in BUNDLED:
        raise SpecError(f"no bundled example {name!r}", hint=f"choose one of {', '.join(BUNDLED)}")
    return resources.files("reducedmech.examples").joinpath(f"{name}.toml")


def resolve(path: str | PathLike[str] | Traversable | None) -> str | PathLike[str] | Traversable:
    """The file a SPEC argument names: the default example for None, a bundled example for
    its name (unless a file of that name exists), else the path itself."""
    if path is None:
        return bundled_spec()
    if str(path) in BUNDLED and not Path(str(path)).exists():
        return bundled_spec(str(path))
    return path
