"""Rendering the templates: one registry of targets, one jinja environment.

Templates are found in the package data ``reducedmech.templates`` (the top-level
``templates/`` folder, mapped into the wheel) or, from a source checkout, in that
folder itself.
"""

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2

from .context import interface
from .printers import CMechPrinter, NumpyMechPrinter

__all__ = ["Target", "TARGETS", "environment", "render"]


@dataclass(frozen=True)
class Target:
    """A code-generation target: its printer, its templates (template -> file name
    pattern) and whether the interface is written beside the code as JSON."""

    name: str
    printer: type
    templates: tuple
    interface_file: str | None = None


TARGETS = {
    "numpy": Target("numpy", NumpyMechPrinter, (("numpy/MECHANISM.py.jinja", "{name}.py"),)),
    "c": Target("c", CMechPrinter, (("c/MECHANISM.h.jinja", "{name}.h"), ("c/MECHANISM.c.jinja", "{name}.c")),
                interface_file="{name}.json"),
}


def _template_root():
    try:
        root = resources.files("reducedmech.templates")
        if root.joinpath("numpy").is_dir():
            return root
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "templates"


class _Loader(jinja2.BaseLoader):
    def get_source(self, environment, template):
        path = _template_root()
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


def render(target, context):
    """Render every file of ``target``: returns ``{file name: text}``."""
    env = environment()
    spec = TARGETS[target]
    files = {pattern.format(name=context["name"]): env.get_template(tpl).render(**context)
             for tpl, pattern in spec.templates}
    if spec.interface_file:
        files[spec.interface_file.format(name=context["name"])] = json.dumps(interface(context), indent=1) + "\n"
    return files
