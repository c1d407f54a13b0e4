"""Writing output files: every file reducedmech writes goes through this module.

A file is written to a temporary name in its own folder and renamed over the target, so
a reader never sees a half-written file. Temporaries share one name pattern,
``.<target>.rmtmp-<pid>-<random>``, so that a run killed before it could clean up (a
``kill -9``) leaves names a later run recognises and removes (:func:`sweep_stale`).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ["write_atomic", "write_csv", "write_json", "write_npz", "save_figure", "TEMP_MARK", "temporary_path",
           "sweep_stale"]

#: Every temporary file's name holds this mark (and the writer's process id after it).
TEMP_MARK = ".rmtmp-"


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def temporary_path(path: str | os.PathLike) -> Path:
    """A fresh temporary file beside ``path`` (created empty, closed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}{TEMP_MARK}{os.getpid()}-", suffix="")
    os.close(fd)
    return Path(tmp)


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Write text (UTF-8, ``\\n`` line ends) or bytes to ``path`` through a temporary
    file and a rename: never a half-written file."""
    path = Path(path)
    tmp = temporary_path(path)
    try:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(data)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return path


def write_csv(path: str | os.PathLike, columns: Mapping[str, Any]) -> Path:
    """Columns (name -> 1-D array) as CSV with 17 significant digits."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names]) if names else np.zeros((0, 0))
    lines = [",".join(names)] + [",".join(f"{v:.17g}" for v in row) for row in data]
    return write_atomic(path, "\n".join(lines) + "\n")


def write_json(path: str | os.PathLike, payload: Any) -> Path:
    return write_atomic(path, json.dumps(payload, indent=2, allow_nan=True) + "\n")


def write_npz(path: str | os.PathLike, **arrays: Any) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return write_atomic(path, buf.getvalue())


def save_figure(fig: Any, path: str | os.PathLike, dpi: int = 110) -> Path:
    """Render a matplotlib figure to PNG in memory, then write it atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return write_atomic(path, buf.getvalue())


def sweep_stale(folder: str | os.PathLike) -> list[Path]:
    """Remove temporaries left in ``folder`` by writers that no longer run (killed);
    returns the removed paths. A temporary of a live process is left alone."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        name = entry.name
        if TEMP_MARK not in name or not name.startswith("."):
            continue
        pid_text = name.split(TEMP_MARK, 1)[1].split("-", 1)[0]
        if pid_text.isdigit() and (int(pid_text) == os.getpid() or _alive(int(pid_text))):
            continue
        try:
            entry.unlink()
            removed.append(entry)
        except OSError:
            pass
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
