"""Optional dependencies: import one, or say in one line which extra installs it.

The extras of the package: ``[sim]`` (scipy: the adaptive integrators, motion tables),
``[plot]`` (matplotlib and pillow: the charts, the drawings and the animated GIF),
``[c]`` (cffi: the generated C module called from Python), ``[all]`` (those three) and
``[sweep]`` (dask, distributed, pyarrow, tqdm: design sweeps on Dask, Parquet tables, the
progress bar).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import ReducedMechError

__all__ = ["EXTRAS", "MissingExtraError", "require", "available"]

#: Extra -> the distributions it installs.
EXTRAS = {"sim": ("scipy",), "plot": ("matplotlib", "pillow"), "c": ("cffi",),
          "all": ("scipy", "matplotlib", "pillow", "cffi"), "sweep": ("dask", "distributed", "pyarrow", "tqdm")}

#: Import name -> distribution name, where they differ.
_DISTRIBUTION = {"PIL": "pillow"}


class MissingExtraError(ReducedMechError):
    """An optional dependency is not installed; the message names the extra."""


def available(module_name: str) -> bool:
    """Whether ``module_name`` can be imported."""
    try:
        importlib.import_module(module_name)
    except ImportError:
        return False
    return True


def require(module_name: str, extra: str, purpose: str) -> ModuleType:
    """Import and return ``module_name``, or raise :class:`MissingExtraError`, e.g.
    ``simulate --method dop853 needs scipy: pip install 'reducedmech[sim]'``.

    ``extra`` is one of :data:`EXTRAS`; ``purpose`` says what needs the module.
    """
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}: one of {', '.join(EXTRAS)}")
    try:
        return importlib.import_module(module_name)
    except ImportError:
        dist = _DISTRIBUTION.get(module_name.split(".")[0], module_name.split(".")[0])
        raise MissingExtraError(f"{purpose} needs {dist}: pip install 'reducedmech[{extra}]'") from None
