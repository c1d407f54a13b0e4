"""Rendering the templates: one jinja environment, templates found through
``importlib.resources`` so that a non-editable install generates code too."""

from importlib import resources

import jinja2

__all__ = ["environment", "render", "TEMPLATES"]

#: target -> list of (template name, output file pattern)
TEMPLATES = {
    "numpy": [("numpy/MECHANISM.py.jinja", "{name}.py")],
    "c": [("c/MECHANISM.h.jinja", "{name}.h"), ("c/MECHANISM.c.jinja", "{name}.c")],
}


class _ResourceLoader(jinja2.BaseLoader):
    """Loads templates from the package data ``reducedmech.templates`` (the top-level
    ``templates/`` folder, mapped into the wheel)."""

    def get_source(self, environment, template):
        path = resources.files("reducedmech.templates")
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
            loader=_ResourceLoader(),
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
    return {pattern.format(name=context["name"]): env.get_template(tpl).render(**context)
            for tpl, pattern in TEMPLATES[target]}
