"""The names of the static runtime files that every generated module ships beside it, by
target (no Jinja2 or SymPy here: a module loaded from the cache needs only these)."""

__all__ = ["RUNTIME_FILES"]

#: target -> the runtime's file name in a generated folder.
RUNTIME_FILES = {"numpy": "_reducedmech_runtime.py", "c": "_reducedmech_runtime.h"}
