"""``reducedmech demo [SPEC] --out DIR`` (also plain ``reducedmech``): the main job.

Generate the NumPy and C modules of a spec (default: the bundled paper five-bar), import
the generated NumPy module and print the driving members' accelerations beside the
symbolic and classical routes.
"""

from __future__ import annotations

from ._common import load_mechanism, spec_parent
from ._outputs import Outputs

__all__ = ["add_parser", "run", "demo"]


def add_parser(subparsers):
    p = subparsers.add_parser("demo", parents=[spec_parent()],
                              help="generate code for a spec and print its accelerations (the default)")
    p.add_argument("--out", default="reducedmech-demo", help="output folder (default reducedmech-demo)")
    p.set_defaults(run=run, writes="folder")
    return p


def run(args) -> int:
    return demo(args.spec, args.out)


def demo(spec, out) -> int:
    """Generate the modules of ``spec`` into the folder ``out``, import the NumPy one and
    print its accelerations at the spec's instant beside the symbolic (exact), eq. (53)
    and classical ones. Returns the exit code."""
    import importlib.util
    import time

    from ..codegen import generate

    t0 = time.perf_counter()
    mech = load_mechanism(spec)
    eqs = mech.derive()
    state = mech.assemble()  # an instant that cannot assemble is refused before any file is written
    with Outputs(out) as folder:
        written = generate(mech, folder.out)
    gen_s = time.perf_counter() - t0
    py = next(p for p in written if p.endswith(".py"))
    modspec = importlib.util.spec_from_file_location(f"_generated_{mech.model.name}", py)
    module = importlib.util.module_from_spec(modspec)
    modspec.loader.exec_module(module)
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
