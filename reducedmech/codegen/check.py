"""Keep ``generated/`` fresh: regenerate the bundled examples' modules and compare.

``python -m reducedmech.codegen.check [--update] [DIR]`` compares (or, with
``--update``, rewrites) ``DIR`` (default ``generated``). The regeneration test uses the
same :func:`bundled_files`. The golden text depends on SymPy's version (printing and
CSE order): regenerate with the SymPy pinned in ``pyproject.toml``'s ``regen`` extra.
"""

import sys

from ..mechanism import load
from ..spec import BUNDLED
from .generate import StaleError, compare_or_update, generate_files

__all__ = ["bundled_files", "main"]

#: (example, fold) pairs whose generated modules are checked in.
GENERATED = [(name, False) for name in BUNDLED] + [("paper_fivebar", True)]


def bundled_files():
    """``{relative path: text}`` of every checked-in generated file."""
    files = {}
    for name, fold in GENERATED:
        mech = load(name)
        folder = name + ("_folded" if fold else "")
        for fname, text in generate_files(mech, "all", fold=fold).items():
            files[f"{folder}/{fname}"] = text
    return files


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    update = "--update" in argv
    rest = [a for a in argv if a != "--update"]
    out = rest[0] if rest else "generated"
    try:
        paths = compare_or_update(bundled_files(), out, update)
    except StaleError as exc:
        print(f"reducedmech: {exc.format()}", file=sys.stderr)
        return 1
    print(("wrote " if update else "up to date: ") + f"{len(paths)} files in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
