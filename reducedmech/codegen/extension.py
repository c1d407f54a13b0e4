"""Build and import the generated CPython extension ``NAME_ext`` (``NAME_ext.c`` beside
``NAME.c``): one shared library on the stable ABI (``Py_LIMITED_API`` 3.11), compiled
with the system C compiler (``cc``, override with ``CC``) against this interpreter's
headers into the cache folder, keyed by the sources' hash and the flags.

>>> from reducedmech.codegen.extension import load_extension
>>> ext = load_extension("generated/paper_fivebar/paper_fivebar.c")
>>> acc, eps = ext.accelerations(x, qd)
"""

import hashlib
import importlib.util
import os
import sys
import sysconfig
from pathlib import Path

__all__ = ["build_extension", "load_extension", "EXT_CFLAGS"]

#: The extension's flags: the module's own C99 flags (Python's headers are C99-clean).
EXT_CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC"]

_LOADED = {}


def build_extension(c_path, cc=None):
    """Compile ``NAME.c`` and ``NAME_ext.c`` (header and runtime beside them) into
    ``NAME_ext.abi3.so`` in the cache; returns its path."""
    from .cload import _cache_dir, compile_sealed
    from .files import RUNTIME_FILES

    c_path = Path(c_path)
    name = c_path.stem
    ext_path = c_path.with_name(f"{name}_ext.c")
    runtime = c_path.parent / RUNTIME_FILES["c"]
    cc = cc or os.environ.get("CC", "cc")
    include = sysconfig.get_paths()["include"]
    flags = EXT_CFLAGS + ["-I", include, "-I", str(c_path.parent)]
    parts = [p.read_bytes() for p in (c_path, c_path.with_suffix(".h"), ext_path, runtime) if p.is_file()]
    digest = hashlib.sha256(b"\0".join(parts) + " ".join([cc, *flags]).encode()).hexdigest()[:16]
    folder = _cache_dir() / f"ext-{name}-{digest}"
    out = folder / f"{name}_ext.abi3.so"
    folder.mkdir(parents=True, exist_ok=True)
    return compile_sealed(out, [cc, *flags, "-shared", str(c_path), str(ext_path)], ext_path)


def load_extension(c_path, cc=None):
    """Build (cached) and import the extension of the generated C module ``c_path``."""
    so = build_extension(c_path, cc)
    if so not in _LOADED:
        name = Path(c_path).stem + "_ext"
        spec = importlib.util.spec_from_file_location(name, so)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        sys.modules.setdefault(name, mod)
        _LOADED[so] = mod
    return _LOADED[so]
