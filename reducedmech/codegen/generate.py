"""Generate, write and check the NumPy and C modules of a mechanism."""

from pathlib import Path

from ..errors import ReducedMechError
from ..io import write_atomic
from .context import build_context
from .render import TARGETS, render

__all__ = ["generate_files", "generate", "write_atomic", "compare_or_update", "demo", "StaleError"]

class StaleError(ReducedMechError):
    """Generated files differ from what the spec generates now."""


def generate_files(mechanism, target="all", fold=False):
    """Render the generated code in memory: ``{file name: text}``, deterministic."""
    derived = mechanism.derive().derived
    targets = tuple(TARGETS) if target == "all" else (target,)
    files = {}
    for t in targets:
        ctx = build_context(derived, t, TARGETS[t].printer(), fold=fold)
        files.update(render(t, ctx))
    return files


def compare_or_update(files, out, update):
    """Compare ``files`` with the folder ``out`` (update=False) or write them.

    Returns the list of paths written or, when comparing, raises :class:`StaleError`
    naming the first differing file.
    """
    out = Path(out)
    paths = []
    for name, text in sorted(files.items()):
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


def generate(mechanism, out, target="all", fold=False, check=False):
    """Generate the modules of ``mechanism`` into the folder ``out`` (or check them)."""
    files = generate_files(mechanism, target, fold)
    return compare_or_update(files, out, update=not check)


def demo(spec, out):
    """The main job: generate NumPy and C code for a spec (default: the bundled paper
    example), import the generated NumPy module and print the driving members'
    accelerations beside the symbolic and classical routes."""
    import importlib.util
    import time

    from ..mechanism import load

    t0 = time.perf_counter()
    mech = load(spec)
    eqs = mech.derive()
    written = generate(mech, out)
    gen_s = time.perf_counter() - t0
    py = next(p for p in written if p.endswith(".py"))
    modspec = importlib.util.spec_from_file_location(f"_generated_{mech.model.name}", py)
    module = importlib.util.module_from_spec(modspec)
    modspec.loader.exec_module(module)
    state = mech.assemble()
    acc, eps, status = module.accelerations(state.coords, state.rates, state.params)
    red = eqs.evaluate(state)
    cla = mech.classical(state)
    print(f"{mech.model.name}: derived in {eqs.derive_seconds:.3f} s, code generated in {gen_s:.2f} s:")
    for p in written:
        print(f"  {p}")
    print("accelerations of the driving members at the spec's instant [rad/s^2, m/s^2]:")
    print(f"  {'driver':<10} {'generated NumPy':>20} {'symbolic (exact)':>20} {'eq. (53) alone':>20} {'classical':>20}")
    for i, d in enumerate(mech.model.drivers):
        print(f"  {d.name:<10} {acc[i]:20.12f} {red.accelerations[d.name]:20.12f} {red.eps53[d.name]:20.12f} "
              f"{float(cla.accelerations[d.name]):20.12f}")
    for (a, b), v in red.coupling.items():
        print(f"  coupling ratio {a}-{b}: {v:.3g} (eq. 53 is exact where it is 0)")
    return 0
