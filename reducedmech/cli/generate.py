"""``reducedmech generate [SPEC] --target numpy|c|all --out DIR [--fold] [--check]``:
write the generated NumPy and C modules (each file atomically), or compare with them."""

from __future__ import annotations

from ._common import load_mechanism, spec_parent
from ._outputs import Outputs, check_folder

__all__ = ["add_parser", "run", "TARGET_NAMES"]

#: The code-generation targets (the keys of :data:`reducedmech.codegen.render.TARGETS`,
#: written out so that building the parser imports no code generation).
TARGET_NAMES = ("numpy", "c")


def add_parser(subparsers):
    p = subparsers.add_parser("generate", parents=[spec_parent()], help="generate NumPy and C modules")
    p.add_argument("--target", choices=(*TARGET_NAMES, "all"), default="all")
    p.add_argument("--out", default="generated", help="output folder (default generated)")
    p.add_argument("--fold", action="store_true", help="bake the parameter values in as constants")
    p.add_argument("--check", action="store_true", help="compare with the files in --out instead of writing")
    p.set_defaults(run=run, writes="folder")
    return p


def run(args) -> int:
    from ..codegen import generate

    check_folder(args.out)
    mech = load_mechanism(args.spec)
    mech.assemble()  # a spec whose instant cannot assemble is refused before any file is written
    if args.check:
        written = generate(mech, args.out, target=args.target, fold=args.fold, check=True)
    else:
        with Outputs(args.out) as out:
            written = generate(mech, out.out, target=args.target, fold=args.fold)
    for path in written:
        print(path)
    return 0
