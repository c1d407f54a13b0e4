"""Generate, write and check the NumPy and C modules of a mechanism."""

import json
from pathlib import Path

from .. import cache
from ..errors import ReducedMechError
from ..gcscope import fewer_collections
from ..io import write_atomic
from ..progress import asked, stage, step

__all__ = ["generate_files", "generate", "write_atomic", "compare_or_update", "StaleError"]

#: The phases of one target's generation that its bar counts: build_context's six, the rendering.
PHASES = 7


class StaleError(ReducedMechError):
    """Generated files differ from what the spec generates now."""


def generate_files(mechanism, target="all", fold=False, progress=False):
    """Render the generated code in memory: ``{file name: text}``, deterministic; the
    module's own files first, then the static runtime of each target. Stored in the
    cache (:mod:`reducedmech.cache`) by the mechanism's content, the target and ``fold``.
    ``progress``: bars over the derivation's and the generation's phases on a terminal
    when they take long (:mod:`reducedmech.progress`)."""
    k = cache.key("code", cache.model_content(mechanism.model), target, bool(fold))
    with asked(progress):
        return cache.memo("code", k, lambda: _render_files(mechanism, target, fold),
                          lambda files: json.dumps(list(files.items())).encode(),
                          lambda payload: dict(json.loads(payload)))


def _render_files(mechanism, target, fold):
    with fewer_collections():
        return _render_files_now(mechanism, target, fold)


def _render_files_now(mechanism, target, fold):
    from .context import build_context  # the printers and Jinja2: only when not cached
    from .render import TARGETS, render

    derived = mechanism.derive().derived
    targets = tuple(TARGETS) if target == "all" else (target,)
    files, runtimes = {}, {}
    with stage(f"generating {' and '.join(targets)}", PHASES * len(targets)):
        for t in targets:
            ctx = build_context(derived, t, TARGETS[t].printer(), fold=fold)
            step(f"{t}: rendering")
            for name, text in render(t, ctx).items():
                (runtimes if name == TARGETS[t].runtime[1] else files)[name] = text
    files.update(runtimes)
    return files


def compare_or_update(files, out, update):
    """Compare ``files`` with the folder ``out`` (update=False) or write them.

    Returns the list of paths written (in the order of ``files``) or, when comparing,
    raises :class:`StaleError` naming the first differing file.
    """
    out = Path(out)
    paths = []
    for name, text in files.items():
        path = out / name
        if update:
            write_atomic(path, text)
        else:
            if not path.is_file():
                raise StaleError(f"{path} is missing", hint="regenerate it")
            if path.read_text(encoding="utf-8") != text:
                raise StaleError(f"{path} differs from what the spec generates now", hint="regenerate it")
        paths.append(str(path))
    return paths


def generate(mechanism, out, target="all", fold=False, check=False, progress=False):
    """Generate the modules of ``mechanism`` into the folder ``out`` (or check them);
    ``progress`` as in :func:`generate_files`."""
    files = generate_files(mechanism, target, fold, progress=progress)
    return compare_or_update(files, out, update=not check)
