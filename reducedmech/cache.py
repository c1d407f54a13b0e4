"""The content-hash cache of derivations, generated code, compiled libraries and the
answers of commands replayed (:mod:`reducedmech.cli.replay`).

An entry is keyed by a SHA-256 over everything its content depends on: the mechanism's
canonical content (:func:`model_content`: every field of the parsed spec, with the
``--set`` values already in it, numbers exactly), the target, the package version and
the fingerprint of the package's own code (:func:`code_fingerprint`, so an edited
checkout never reads what older code wrote). Nothing else enters a key, so the same spec
at the same path gives the same entry in every process.

Where it lives: ``$REDUCEDMECH_CACHE`` when set, else the platform's user cache folder
(``$XDG_CACHE_HOME/reducedmech`` or ``~/.cache/reducedmech`` on Linux,
``~/Library/Caches/reducedmech`` on macOS, ``%LOCALAPPDATA%\\reducedmech\\Cache`` on
Windows). ``REDUCEDMECH_NO_CACHE=1`` turns the derivation, code and answer entries off (the
compiled libraries are always cached: a shared library must be a file to be loaded).

Safe when several processes share it: an entry is written to a temporary file and
renamed into place, so a reader sees a whole entry or none; two writers of one key write
the same bytes. Validated on read: an entry file starts with its payload's SHA-256, a
compiled library has a ``.sha256`` seal beside it; an entry whose digest does not match,
that does not parse or that does not load is removed and rebuilt, never used.

The cache holds what this package wrote into the user's own folder; like ``__pycache__``
it is trusted by its owner (the derivations are pickles). Nothing from a spec is ever
executed: a spec's text reaches an entry only as data.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pickle
import platform
import shutil
import sys
import weakref
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path, PurePath
from typing import Any, TypeVar

from .io import write_atomic
from .resources import template_root

__all__ = ["FORMAT", "KINDS", "root", "enabled", "folder", "code_fingerprint", "model_content", "key",
           "read", "write", "drop", "memo", "seal_as", "sealed", "info", "clear"]

#: The layout version of the entries; part of every key.
FORMAT = 1
#: The kinds of entry, one subfolder each: pickled derivations, generated files, compiled
#: libraries, and the printed answers of commands replayed (:mod:`reducedmech.cli.replay`).
KINDS = ("derive", "code", "lib", "answer")
_MAGIC = b"reducedmech-cache 1\n"
_SUFFIX = ".entry"

T = TypeVar("T")


def root() -> Path:
    """The cache folder (not created)."""
    env = os.environ.get("REDUCEDMECH_CACHE")
    if env:
        return Path(env).expanduser()
    home = Path.home()
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
        return base / "reducedmech" / "Cache"
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "reducedmech"
    return Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "reducedmech"


def enabled() -> bool:
    """False when ``REDUCEDMECH_NO_CACHE`` is set to anything but ``""`` or ``0``."""
    return os.environ.get("REDUCEDMECH_NO_CACHE", "") in ("", "0")


def folder(kind: str) -> Path:
    """The folder of one kind of entry, created."""
    if kind not in KINDS:
        raise ValueError(f"unknown cache kind {kind!r}")
    path = root() / kind
    path.mkdir(parents=True, exist_ok=True)
    return path


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of the package's own sources and templates (their paths and bytes)."""
    h = hashlib.sha256()
    package = Path(__file__).resolve().parent
    templates = Path(str(template_root()))
    for base in (package, templates):
        for path in sorted(p for p in base.rglob("*") if p.is_file() and p.suffix in (".py", ".jinja", ".h")):
            h.update(str(path.relative_to(base)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@lru_cache(maxsize=1)
def _versions() -> list[str]:
    """The versions the entries depend on: this package's, Python's, SymPy's (the
    derivation and the printers) and Jinja2's (the rendering)."""
    from importlib import metadata

    from . import __version__

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "absent"

    return [__version__, platform.python_version(), version("sympy"), version("jinja2")]


def _canonical(obj: Any) -> Any:
    """A JSON-able form of a model's value that tells apart everything that differs:
    SymPy objects by ``srepr`` (exact numbers, assumptions), floats by ``repr``."""
    import sympy as sp

    if isinstance(obj, sp.Basic):
        return ["sympy", sp.srepr(obj)]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return [type(obj).__qualname__] + [[f.name, _canonical(getattr(obj, f.name))] for f in dataclasses.fields(obj)]
    if isinstance(obj, dict):
        return ["dict"] + [[_canonical(k), _canonical(v)] for k, v in obj.items()]
    if isinstance(obj, (list, tuple)):
        return [type(obj).__name__] + [_canonical(v) for v in obj]
    if isinstance(obj, float):
        return ["float", repr(obj)]
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if hasattr(obj, "__dict__"):
        return [type(obj).__qualname__] + [[k, _canonical(v)] for k, v in sorted(vars(obj).items())]
    return [type(obj).__qualname__, repr(obj)]


def model_content(model: Any) -> str:
    """The canonical content of a :class:`~reducedmech.model.Model`: every field, with
    the ``--set`` values it was loaded with; of its source only the file's name (which
    the generated code's header quotes), so a spec moved or copied keeps its entries.
    Worked out once per model object (a model is frozen)."""
    memo = _contents.get(id(model))
    if memo is not None and memo[0]() is model:
        return memo[1]
    named = dataclasses.replace(model, source=PurePath(str(model.source)).name) if model.source else model
    content = json.dumps(_canonical(named), separators=(",", ":"))
    key = id(model)
    try:
        ref = weakref.ref(model, lambda _: _contents.pop(key, None))
    except TypeError:  # not weakly referable: not remembered
        return content
    _contents[key] = (ref, content)
    return content


#: ``id(model) -> (weak reference, content)`` of the models seen (dropped with the model).
_contents: dict[int, tuple[Any, str]] = {}


def key(kind: str, *parts: Any) -> str:
    """The entry key of ``parts`` (JSON-able) for ``kind``, with the format, the package
    version and the code fingerprint."""
    text = json.dumps([FORMAT, kind, _versions(), code_fingerprint(), *parts], separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _entry(kind: str, k: str) -> Path:
    return folder(kind) / f"{k}{_SUFFIX}"


def _drop(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def read(kind: str, k: str) -> bytes | None:
    """The payload of an entry, or None when it is missing or does not validate (a
    corrupt entry is removed)."""
    path = _entry(kind, k)
    try:
        data = path.read_bytes()
    except OSError:
        return None
    head, digest, payload = data[:len(_MAGIC)], data[len(_MAGIC):len(_MAGIC) + 65], data[len(_MAGIC) + 65:]
    if head != _MAGIC or digest != hashlib.sha256(payload).hexdigest().encode() + b"\n":
        _drop(path)
        return None
    return payload


def drop(kind: str, k: str) -> None:
    """Remove an entry (one that its reader found unusable)."""
    _drop(_entry(kind, k))


def write(kind: str, k: str, payload: bytes) -> None:
    """Store an entry (atomically: a temporary file renamed into place). A cache that
    cannot be written is skipped, never an error."""
    try:
        write_atomic(_entry(kind, k), _MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload)
    except OSError:
        pass


def memo(kind: str, k: str, build: Callable[[], T], dump: Callable[[T], bytes],
         load: Callable[[bytes], T]) -> T:
    """The entry's value when it validates and loads, else ``build()`` stored."""
    if not enabled():
        return build()
    payload = read(kind, k)
    if payload is not None:
        try:
            return load(payload)
        except Exception:  # an entry that does not load is corrupt: rebuilt below
            _drop(_entry(kind, k))
    value = build()
    try:
        data = dump(value)
    except (pickle.PicklingError, TypeError, AttributeError, ValueError):
        return value  # not storable (e.g. holds a compiled function): used, not cached
    write(kind, k, data)
    return value


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def seal_as(built: Path, path: Path) -> None:
    """Write the ``.sha256`` seal of the library ``built`` for its final name ``path``
    (before ``built`` is renamed there, so a reader never sees an unsealed library
    that is complete)."""
    write_atomic(Path(f"{path}.sha256"), _digest(Path(built)) + "\n")


def sealed(path: Path) -> bool:
    """Whether a compiled library exists and matches its seal; a library that does not is
    removed, so that it is rebuilt."""
    seal_path = Path(f"{path}.sha256")
    try:
        ok = seal_path.read_text(encoding="utf-8").strip() == _digest(path)
    except OSError:
        ok = False
    if not ok:
        _drop(path)
    return ok


def info() -> dict[str, Any]:
    """``{"root": path, "kinds": {kind: {"entries": n, "bytes": b}}}``."""
    base = root()
    kinds = {}
    for kind in KINDS:
        files = [p for p in (base / kind).rglob("*") if p.is_file()] if (base / kind).is_dir() else []
        entries = sum(1 for p in files if p.suffix in (_SUFFIX, ".so") and not p.name.startswith("."))
        kinds[kind] = {"entries": entries, "bytes": sum(p.stat().st_size for p in files)}
    return {"root": str(base), "kinds": kinds}


def clear() -> dict[str, Any]:
    """Remove every entry (the kinds' folders; nothing else in the root); returns what
    :func:`info` said before."""
    before = info()
    base = root()
    for kind in KINDS:
        shutil.rmtree(base / kind, ignore_errors=True)
    return before
