"""Where the package's templates are: the package data ``reducedmech.templates`` (the
top-level ``templates/`` folder, mapped into the wheel) or, from a source checkout, that
folder itself."""

from importlib import resources
from pathlib import Path

__all__ = ["template_root"]


def template_root():
    """The templates' folder (a :class:`~pathlib.Path` or an importlib resource): a source
    checkout's own, whatever is installed; else the installed package data."""
    checkout = Path(__file__).resolve().parents[1]
    if (checkout / "pyproject.toml").is_file() and (checkout / "templates" / "numpy").is_dir():
        return checkout / "templates"
    try:
        root = resources.files("reducedmech.templates")
        if root.joinpath("numpy").is_dir():
            return root
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[1] / "templates"
