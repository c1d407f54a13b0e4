"""Writing output files: every file reducedmech writes goes through this module.

A file is written to a temporary name in its own folder and renamed over the target, so
a reader never sees a half-written file. Temporaries share one name pattern,
``.<target>.rmtmp-<pid>-<random>``, so that a run killed before it could clean up (a
``kill -9``) leaves names a later run recognises and removes (:func:`sweep_stale`).

The temporaries of the running process are kept in a registry; after
:func:`install_signal_cleanup` an interrupt (SIGINT) or a termination request (SIGTERM)
removes them before the process exits, so that nothing unfinished remains.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_atomic", "write_csv", "write_json", "write_npz", "save_figure", "TEMP_MARK", "temporary_path",
           "commit", "discard", "atomic_path", "live_temporaries", "remove_live_temporaries",
           "install_signal_cleanup", "sweep_stale"]

#: Every temporary file's name holds this mark (and the writer's process id after it).
TEMP_MARK = ".rmtmp-"

#: Exit codes after a signal: 128 + the signal's number, as a shell reports it.
_SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}

_LIVE: set[Path] = set()
# Reentrant: the signal handler runs in the main thread, possibly while it holds the lock.
_LIVE_LOCK = threading.RLock()


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while a temporary is created and registered: a
    signal in between would leave a temporary the cleanup does not know of."""
    held = {signal.SIGINT, signal.SIGTERM}
    can = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held) if can else None
    try:
        yield
    finally:
        if can:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _prefix(path: Path) -> str:
    return f".{path.name}{TEMP_MARK}{os.getpid()}-"


def temporary_path(path: str | os.PathLike, suffix: str = "") -> Path:
    """A fresh temporary file beside ``path`` (created empty, closed, registered as live).

    ``suffix`` ends the name (``".gif"`` for a writer that picks the format from it).
    Give it to :func:`commit` or :func:`discard` when done.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _signals_held():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_prefix(path), suffix=suffix)
        os.close(fd)
        tmp = Path(tmp)
        with _LIVE_LOCK:
            _LIVE.add(tmp)
    return tmp


def _forget(tmp: Path) -> None:
    with _LIVE_LOCK:
        _LIVE.discard(Path(tmp))


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Give the finished temporary ``tmp`` the usual file mode and rename it to ``path``."""
    tmp, path = Path(tmp), Path(path)
    os.chmod(tmp, _umask_mode())
    os.replace(tmp, path)
    _forget(tmp)
    return path


def discard(tmp: str | os.PathLike) -> None:
    """Remove a temporary file (if it is still there) and forget it."""
    tmp = Path(tmp)
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
    _forget(tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """A temporary name for a writer that wants a file name: ``with atomic_path(p) as
    tmp: write(tmp)`` renames ``tmp`` to ``p`` when the block ends normally and removes
    it when the block raises."""
    tmp = temporary_path(path, suffix=suffix)
    try:
        yield tmp
        commit(tmp, path)
    except BaseException:
        discard(tmp)
        raise


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Write text (UTF-8, ``\\n`` line ends) or bytes to ``path`` through a temporary
    file and a rename: never a half-written file."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(data)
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


def live_temporaries() -> list[Path]:
    """The temporaries of this process not yet committed or discarded."""
    with _LIVE_LOCK:
        return sorted(_LIVE)


def remove_live_temporaries() -> list[Path]:
    """Remove every live temporary of this process; returns those that were removed."""
    removed = []
    for tmp in live_temporaries():
        if tmp.exists():
            removed.append(tmp)
        discard(tmp)
    return removed


def _on_signal(signum: int, frame: Any) -> None:
    remove_live_temporaries()
    name = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}.get(signum, f"signal {signum}")
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        pass
    try:
        sys.stderr.write(f"reducedmech: {name}: stopped, no unfinished output left\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    # Exit at once: unwinding (finally blocks, atexit) could start another write.
    os._exit(_SIGNAL_EXIT.get(signum, 128 + signum))


def install_signal_cleanup() -> Callable[[], None]:
    """On SIGINT and SIGTERM remove the live temporaries, print one line and exit with
    130 or 143. Returns a function that puts the previous handlers back. Outside the
    main thread (where Python cannot set handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = {}
    for sig in _SIGNAL_EXIT:
        previous[sig] = signal.signal(sig, _on_signal)

    def restore() -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)

    return restore


def sweep_stale(folder: str | os.PathLike, target: str | None = None) -> list[Path]:
    """Remove temporaries left in ``folder`` by writers that no
    longer run (killed); returns the removed paths. A temporary of a live process is
    left alone. With ``target`` (a file name) only the temporaries of that file."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        name = entry.name
        if TEMP_MARK not in name or not name.startswith("."):
            continue
        if target is not None and not name.startswith(f".{target}{TEMP_MARK}"):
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
