"""Rendering the templates: one registry of targets, one jinja environment.

Templates are found, from a source checkout, in its top-level ``templates/`` folder,
else in the package data ``reducedmech.templates`` (that folder, mapped into the
wheel). Each target has one static runtime file there, written beside the generated
files as it is (the same bytes for every mechanism).
"""

import json
from dataclasses import dataclass
from pathlib import Path

import jinja2

from ..resources import template_root
from .context import interface
from .files import RUNTIME_FILES
from .printers import CMechPrinter, NumpyMechPrinter

__all__ = ["Target", "TARGETS", "environment", "render", "runtime_text", "load_numpy", "load_c"]


def load_numpy(folder, name):
    """Import the generated NumPy module ``name`` written into ``folder`` (its runtime beside it)."""
    import importlib.util
    import sys

    path = Path(folder) / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"reducedmech_loaded_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def load_c(folder, name):
    """Compile (cached) and load the generated C module ``name`` written into ``folder``."""
    from .cload import load_c as load

    return load(Path(folder) / f"{name}.c")


@dataclass(frozen=True)
class Target:
    """A code-generation target: its printer, its templates (template -> file name
    pattern), its static runtime (file in the templates -> file name), whether the
    interface is written beside the code as JSON, and its build step (``load(folder,
    name)``: build the written files and load the module)."""

    name: str
    printer: type
    templates: tuple
    runtime: tuple
    load: object
    interface_file: str | None = None


TARGETS = {
    "numpy": Target("numpy", NumpyMechPrinter, (("numpy/MECHANISM.py.jinja", "{name}.py"),),
                    ("numpy/_reducedmech_runtime.py", RUNTIME_FILES["numpy"]), load_numpy),
    "c": Target("c", CMechPrinter, (("c/MECHANISM.h.jinja", "{name}.h"), ("c/MECHANISM.c.jinja", "{name}.c"),
                                    ("c/MECHANISM_ext.c.jinja", "{name}_ext.c")),
                ("c/_reducedmech_runtime.h", RUNTIME_FILES["c"]), load_c, interface_file="{name}.json"),
}


class _Loader(jinja2.BaseLoader):
    def get_source(self, environment, template):
        path = template_root()
        for part in template.split("/"):
            path = path.joinpath(part)
        if not path.is_file():
            raise jinja2.TemplateNotFound(template)
        return path.read_text(encoding="utf-8"), None, lambda: True


_ENV = None


def environment():
    global _ENV
    if _ENV is None:
        _ENV = jinja2.Environment(
            loader=_Loader(),
            undefined=jinja2.StrictUndefined,
            trim_blocks=True,
            lstrip_blocks=True,
            keep_trailing_newline=True,
            autoescape=False,
        )
    return _ENV


def runtime_text(target):
    """The static runtime file of ``target``: ``(file name, text)``, as it is stored."""
    source, name = TARGETS[target].runtime
    path = template_root()
    for part in source.split("/"):
        path = path.joinpath(part)
    return name, path.read_bytes().decode("utf-8")


def render(target, context):
    """Render every file of ``target``: returns ``{file name: text}``, the module's own
    files first, then the runtime."""
    env = environment()
    spec = TARGETS[target]
    files = {pattern.format(name=context["name"]): env.get_template(tpl).render(**context)
             for tpl, pattern in spec.templates}
    if spec.interface_file:
        files[spec.interface_file.format(name=context["name"])] = json.dumps(interface(context), indent=1) + "\n"
    name, text = runtime_text(target)
    files[name] = text
    return files
