"""The output folder of a command: refused before any work when it cannot be one,
cleared of the temporaries of killed runs, and filled with complete files only.
"""

from __future__ import annotations

from pathlib import Path

from .. import io
from ._common import OutputError

__all__ = ["Outputs", "check_folder", "check_file", "check_trace"]


def check_folder(out) -> Path:
    """``--out`` as a folder path: refused (before any work) when it names a file."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: cannot write the output: it is a file, not a folder", where="--out",
                          hint="--out must name a folder you can write to")
    return out


def check_file(out) -> Path:
    """``--out`` as a file path: refused when it names a folder."""
    out = Path(out)
    if out.is_dir():
        raise OutputError(f"{out}: cannot write the output: it is a folder", where="--out",
                          hint="--out must name a file you can write to")
    return out


def check_trace(command, mech, names) -> None:
    """``--trace BODY.POINT``: refused (before any work) unless a named body point."""
    import difflib

    from ..errors import ReducedMechError
    from ..points import point_names

    known = point_names(mech.model)
    for name in names:
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            raise ReducedMechError(f"{name!r} is not a body point", source=command, where="--trace",
                                   hint=f"did you mean {close[0]}?" if close else f"points: {', '.join(known)}")


class Outputs:
    """The files one command writes into the folder ``out``.

    Use as a context manager: on entry the temporaries of earlier runs that were killed
    are removed (:func:`reducedmech.io.sweep_stale`) and the folder is created. Every
    writer writes through :mod:`reducedmech.io` (a temporary, then a rename), so a name
    that appears in ``out`` is a complete file. ``written`` lists the names.
    """

    def __init__(self, out):
        self.out = check_folder(out)
        self.written: list[str] = []

    def __enter__(self) -> Outputs:
        io.sweep_stale(self.out)
        self.out.mkdir(parents=True, exist_ok=True)
        return self

    def __exit__(self, *exc) -> None:
        return None

    def path(self, name: str) -> Path:
        """The path of ``name`` in the folder, recorded as written."""
        self.written.append(name)
        return self.out / name

    def draw(self, name: str, writer, *args, **kw):
        """``writer(*args, path, **kw)`` (a plot of :mod:`reducedmech.plots`) writes ``name``."""
        return writer(*args, self.path(name), **kw)

    def describe(self) -> str:
        """``wrote DIR/a, DIR/b`` for the report."""
        return "  wrote " + ", ".join(str(self.out / w) for w in self.written)
