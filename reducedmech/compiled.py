"""Numeric functions of a model kept in the cache as their Python source, so that a warm
run neither rebuilds their expressions nor prints them again.

:func:`lambdified` is ``sympy.lambdify(args, exprs, dummify=True)`` of what ``build()``
returns, and :func:`from_source` the same for a function whose source a caller prints
itself (:func:`reducedmech.numeric.compile_program`). Either stores the function's source
with the globals it reads, each as a module and an attribute of that module (``numpy``,
``math``, ``mpmath`` or a builtin), under a ``code`` entry keyed by the model's canonical
content, the function's name and the options (:mod:`reducedmech.cache`). A later process
execs that source in a namespace of exactly those attributes. A function that reads any
other global (an object only the building process has) is used but not stored.

The source is what this package printed from the derivation: identifiers are the
printers' own (dummies, :class:`~reducedmech.names.IdentifierTable` names), a spec's text
never appears in it; like every entry it is validated by its digest on read.
"""

from __future__ import annotations

import builtins
import dis
import importlib
import json
from collections.abc import Callable, Sequence
from types import CodeType, FunctionType
from typing import Any

from . import cache

__all__ = ["lambdified", "from_source"]

_FORMAT = 1
#: The modules a stored function may read its globals from.
_MODULES = ("numpy", "math", "mpmath", "builtins")


def _key(model: Any, name: str, options: Sequence[Any]) -> str:
    return cache.key("code", "compiled", _FORMAT, cache.model_content(model), name, list(options))


def _global_names(code: CodeType) -> set[str]:
    names = {i.argval for i in dis.get_instructions(code) if i.opname in ("LOAD_GLOBAL", "LOAD_NAME")}
    for const in code.co_consts:
        if isinstance(const, CodeType):
            names |= _global_names(const)
    return names


def _origin(value: Any, modules: dict[str, Any]) -> tuple[str, str] | None:
    """``(module, attribute)`` whose value is ``value`` itself (attribute ``""``: the
    module), or None."""
    for mod_name, mod in modules.items():
        if value is mod:
            return mod_name, ""
    attr = getattr(value, "__name__", None)
    for mod_name, mod in modules.items():
        if isinstance(attr, str) and getattr(mod, attr, None) is value:
            return mod_name, attr
    for mod_name, mod in modules.items():
        for name, candidate in vars(mod).items():
            if candidate is value and not name.startswith("_"):
                return mod_name, name
    return None


def _portable(fn: FunctionType, source: str) -> dict[str, Any] | None:
    """The storable form of ``fn`` (its source, name and globals' origins), or None."""
    modules = {m: importlib.import_module(m) for m in _MODULES}
    origins = {}
    for name in sorted(_global_names(fn.__code__)):
        if name in fn.__globals__:
            value = fn.__globals__[name]
        elif hasattr(builtins, name):
            value = getattr(builtins, name)
        else:
            return None
        origin = _origin(value, modules)
        if origin is None:
            return None
        origins[name] = list(origin)
    return {"format": _FORMAT, "name": fn.__name__, "source": source, "globals": origins}


def _load(payload: bytes) -> Callable[..., Any]:
    data = json.loads(payload.decode("utf-8"))
    if data.get("format") != _FORMAT:
        raise ValueError("another layout")
    namespace: dict[str, Any] = {}
    for name, (mod_name, attr) in data["globals"].items():
        if mod_name not in _MODULES:
            raise ValueError(f"a global from {mod_name!r}")
        mod = importlib.import_module(mod_name)
        namespace[name] = getattr(mod, attr) if attr else mod
    exec(compile(data["source"], f"<reducedmech cached {data['name']}>", "exec"), namespace)
    fn = namespace[data["name"]]
    if not isinstance(fn, FunctionType):
        raise ValueError("not a function")
    return fn


def _memo(model: Any, name: str, options: Sequence[Any], build: Callable[[], tuple[FunctionType, str]]):
    if not cache.enabled():
        return build()[0]
    k = _key(model, name, options)
    payload = cache.read("code", k)
    if payload is not None:
        try:
            return _load(payload)
        except Exception:  # noqa: BLE001 - an entry that does not load is corrupt: rebuilt
            cache.drop("code", k)
    fn, source = build()
    stored = _portable(fn, source)
    if stored is not None:
        cache.write("code", k, json.dumps(stored).encode("utf-8"))
    return fn


def lambdified(model: Any, name: str, build: Callable[[], tuple[Any, Any]], *, modules: str = "math",
               cse: bool = False) -> Callable[..., Any]:
    """``sympy.lambdify(*build(), dummify=True, modules=modules, cse=cse)``, from the
    cache when ``model`` has stored the function ``name`` with these options."""

    def make() -> tuple[FunctionType, str]:
        import inspect

        import sympy as sp

        args, exprs = build()
        fn = sp.lambdify(args, exprs, dummify=True, modules=modules, cse=cse)
        return fn, inspect.getsource(fn)

    return _memo(model, name, ["lambdify", modules, cse], make)


def from_source(model: Any, name: str, options: Sequence[Any],
                build: Callable[[], tuple[str, str, dict[str, Any]]]) -> Callable[..., Any]:
    """A function whose source ``build()`` prints: ``(source, function name, namespace)``
    with the namespace's values taken from the allowed modules."""

    def make() -> tuple[FunctionType, str]:
        source, fname, namespace = build()
        namespace = dict(namespace)
        exec(compile(source, f"<reducedmech {name}>", "exec"), namespace)
        return namespace[fname], source

    return _memo(model, name, ["source", *options], make)
