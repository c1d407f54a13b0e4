"""Generated modules for the running process: the NumPy module imported from its
rendered text, the C module compiled into the cache and loaded through cffi."""

import hashlib
import marshal
import sys
import types
from pathlib import Path

from .. import cache
from ..io import write_atomic
from .generate import generate_files

__all__ = ["numpy_module", "c_module", "extension_module"]

_CACHE = {}


def numpy_module(mechanism, fold=False):
    """The generated NumPy module of a mechanism, imported from memory (cached)."""
    per_mech = mechanism.__dict__.setdefault("_generated_modules", {})
    if ("numpy", fold) in per_mech:
        return per_mech[("numpy", fold)]
    per_mech[("numpy", fold)] = mod = _numpy_module(mechanism, fold)
    return mod


#: The name the runtime is imported by in a generated NumPy module, and the name the
#: runtime of the in-memory modules is registered under (a mechanism name holds no ``__``).
_RUNTIME_IMPORT = "_reducedmech_runtime"
_RUNTIME_MODULE = "reducedmech_generated__runtime"


def _bytecode(text, filename):
    """``compile(text, filename, "exec")``, its code object kept in the cache (marshalled,
    like a ``.pyc``; the key holds Python's version) by the text's digest."""
    k = cache.key("code", "bytecode", hashlib.sha256(text.encode()).hexdigest(), filename)
    return cache.memo("code", k, lambda: compile(text, filename, "exec"), marshal.dumps, marshal.loads)


def _runtime(text):
    """The NumPy runtime imported from its text, once per process and text."""
    key = ("numpy-runtime", hashlib.sha256(text.encode()).hexdigest())
    if key not in _CACHE:
        mod = types.ModuleType(_RUNTIME_MODULE)
        mod.__file__ = f"<generated {_RUNTIME_IMPORT}.py>"
        sys.modules[mod.__name__] = mod  # its error classes pickle by this name
        exec(_bytecode(text, mod.__file__), mod.__dict__)
        _CACHE[key] = mod
    return _CACHE[key]


def _numpy_module(mechanism, fold):
    from .files import RUNTIME_FILES

    files = generate_files(mechanism, "numpy", fold=fold)
    runtime = _runtime(files.pop(RUNTIME_FILES["numpy"]))
    (name, text), = files.items()
    key = ("numpy", hashlib.sha256(text.encode()).hexdigest())
    if key not in _CACHE:
        mod = types.ModuleType(f"reducedmech_generated_{name[:-3]}")
        mod.__file__ = f"<generated {name}>"
        sys.modules[mod.__name__] = mod  # dataclass-free module, but keep pickling of errors sane
        # The module imports its runtime by name: this process's runtime, for the import only.
        saved = sys.modules.get(_RUNTIME_IMPORT)
        sys.modules[_RUNTIME_IMPORT] = runtime
        try:
            exec(_bytecode(text, mod.__file__), mod.__dict__)
        finally:
            if saved is None:
                del sys.modules[_RUNTIME_IMPORT]
            else:
                sys.modules[_RUNTIME_IMPORT] = saved
        _CACHE[key] = mod
    return _CACHE[key]


def c_module(mechanism, fold=False):
    """The generated C module of a mechanism, compiled (cached by content) and loaded."""
    per_mech = mechanism.__dict__.setdefault("_generated_modules", {})
    if ("c", fold) in per_mech:
        return per_mech[("c", fold)]
    per_mech[("c", fold)] = mod = _c_module(mechanism, fold)
    return mod


def extension_module(mechanism, fold=False):
    """The generated CPython extension of a mechanism (``NAME_ext``), built (cached by
    content) and imported."""
    per_mech = mechanism.__dict__.setdefault("_generated_modules", {})
    if ("ext", fold) not in per_mech:
        from .extension import load_extension

        per_mech[("ext", fold)] = load_extension(_c_sources(mechanism, fold))
    return per_mech[("ext", fold)]


def _c_sources(mechanism, fold):
    """The generated C files of a mechanism written once into the cache (by content); the
    path of its NAME.c."""
    from .cload import _cache_dir

    files = generate_files(mechanism, "c", fold=fold)
    digest = hashlib.sha256("".join(files[k] for k in sorted(files)).encode()).hexdigest()[:16]
    folder = Path(_cache_dir()) / f"src-{digest}"
    folder.mkdir(parents=True, exist_ok=True)
    for fname, text in files.items():
        path = folder / fname
        if not path.exists():
            write_atomic(path, text)
    return next(folder / f for f in files if f.endswith(".c") and not f.endswith("_ext.c"))


def _c_module(mechanism, fold):
    from .cload import load_c

    c_path = _c_sources(mechanism, fold)
    key = ("c", c_path.parent.name)
    if key not in _CACHE:
        _CACHE[key] = load_c(c_path)
    return _CACHE[key]
