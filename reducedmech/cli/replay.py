"""Answers replayed from the cache: a command whose output its inputs alone determine
(``reducedmech solve``) stores what it printed, and the same call again prints that,
validated, without importing SymPy or deriving anything.

The key (:func:`key`) is a SHA-256 over the command and its arguments as given, the spec
file's resolved path and its bytes, the versions of the package, Python, SymPy, NumPy,
mpmath and Jinja2 and the fingerprint of the package's own code (see
:mod:`reducedmech.cache`). Any change to any of them is another key: an edited spec, a
new ``--set`` value, another checkout. The entry is the ``answer`` kind of the cache
(``reducedmech cache info|clear``), written atomically and checked against its digest on
read like every entry: a corrupt one is removed and the command runs.

Only a run that ended with exit code 0 and wrote nothing to stderr (no warning; a
progress bar is drawn past the recording) is stored, so a replay prints exactly what the
run printed.
``REDUCEDMECH_NO_CACHE=1`` turns replays off with the rest of the cache.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

__all__ = ["REPLAYED", "key", "lookup", "Recording", "recording"]

#: The commands answered from the cache, with the options each takes: flags alone, and
#: options that take a value (the next argument, or ``--opt=value``). A command line with
#: anything else (``--help``, an unknown option) is never replayed: the parser handles it.
REPLAYED = {"solve": ({"--json"}, {"--set"})}
#: Spec files larger than this are never replayed (the spec reader refuses them anyway).
_MAX_BYTES = 1 << 22
_FORMAT = 1


def _spec_and_options(command: str, args: list[str]) -> tuple[str | None, list[str]] | None:
    """The SPEC positional (None: the default) and the options as given, or None when
    the arguments are not a plain call of ``command``."""
    flags, valued = REPLAYED[command]
    spec, options, it = None, [], iter(args)
    for arg in it:
        name = arg.split("=", 1)[0]
        if arg in flags:
            options.append(arg)
        elif name in valued and "=" in arg:
            options += [name, arg.split("=", 1)[1]]
        elif arg in valued:
            value = next(it, None)
            if value is None:
                return None
            options += [arg, value]
        elif arg.startswith("-") or spec is not None:
            return None
        else:
            spec = arg
    return spec, options


def _spec_bytes(spec: str | None) -> tuple[str, bytes] | None:
    from ..bundled import resolve

    path = resolve(spec)
    try:
        if isinstance(path, (str, os.PathLike)):
            local = Path(path).resolve()
            if not local.is_file() or local.stat().st_size > _MAX_BYTES:
                return None  # a pipe or a device is read once, by the command
            return str(local), local.read_bytes()
        return str(path), path.read_bytes()
    except (OSError, ValueError):
        return None


def key(argv: list[str]) -> str | None:
    """The answer's key of a command line (the command first), or None when it is not one
    that is replayed, or the cache is off."""
    from .. import cache

    if not argv or argv[0] not in REPLAYED or not cache.enabled():
        return None
    parsed = _spec_and_options(argv[0], argv[1:])
    if parsed is None:
        return None
    spec, options = parsed
    found = _spec_bytes(spec)
    if found is None:
        return None
    where, data = found
    return cache.key("answer", _FORMAT, argv[0], options, where, hashlib.sha256(data).hexdigest(),
                     _numeric_versions())


def _numeric_versions() -> list[str]:
    from importlib import metadata

    out = []
    for dist in ("numpy", "mpmath"):
        try:
            out.append(metadata.version(dist))
        except metadata.PackageNotFoundError:
            out.append("absent")
    return out


@dataclass(frozen=True)
class Answer:
    """What a run printed, and its exit code."""

    stdout: str
    code: int

    def emit(self) -> int:
        sys.stdout.write(self.stdout)
        return self.code


def lookup(k: str | None) -> Answer | None:
    """The stored answer of key ``k``, or None (no entry, or one that does not validate)."""
    from .. import cache

    if k is None:
        return None
    payload = cache.read("answer", k)
    if payload is None:
        return None
    try:
        data = json.loads(payload.decode("utf-8"))
        if data.get("format") != _FORMAT or not isinstance(data.get("stdout"), str) or data.get("code") != 0:
            raise ValueError("not an answer")
    except (ValueError, UnicodeDecodeError, AttributeError):
        cache.drop("answer", k)
        return None
    return Answer(data["stdout"], 0)


class _Tee(io.TextIOBase):
    """A text stream that writes through to ``target`` and keeps a copy (or only notes
    that something was written)."""

    def __init__(self, target, keep: bool) -> None:
        self._target, self._keep = target, keep
        self.text: list[str] = []
        self.written = False
        #: Where a progress bar is drawn (:mod:`reducedmech.progress`): past the copy, as a
        #: bar is no output of the command.
        self.bar_stream = target

    def write(self, s: str) -> int:
        if s:
            self.written = True
            if self._keep:
                self.text.append(s)
        return self._target.write(s)

    def flush(self) -> None:
        self._target.flush()

    def isatty(self) -> bool:
        return self._target.isatty()

    def fileno(self) -> int:
        return self._target.fileno()

    @property
    def encoding(self):  # type: ignore[override]
        return getattr(self._target, "encoding", "utf-8")


@dataclass
class Recording:
    """The streams of a run being recorded under ``key``."""

    key: str
    out: _Tee
    err: _Tee

    def store(self, code: int) -> None:
        """Store the answer when the run ended with 0 and wrote nothing to stderr."""
        from .. import cache

        if code != 0 or self.err.written:
            return
        payload = json.dumps({"format": _FORMAT, "code": 0, "stdout": "".join(self.out.text)})
        cache.write("answer", self.key, payload.encode("utf-8"))


@contextlib.contextmanager
def recording(k: str | None) -> Iterator[Recording | None]:
    """Record stdout (and whether stderr was written) for key ``k``; nothing when None."""
    if k is None:
        yield None
        return
    rec = Recording(k, _Tee(sys.stdout, True), _Tee(sys.stderr, False))
    with contextlib.redirect_stdout(rec.out), contextlib.redirect_stderr(rec.err):
        yield rec
