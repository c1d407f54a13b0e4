"""``reducedmech generate [SPEC] --target numpy|c|all|fmu --out DIR [--fold] [--check] [--fmi 2|3|both]``:
write the generated NumPy and C modules (each file atomically), or compare with them; or
build the mechanism's FMU (``--target fmu``: FMI 2.0 and/or 3.0, docs/fmu.md)."""

from __future__ import annotations

from ..io import write_atomic
from ..progress import asked
from ._common import load_mechanism, spec_parent
from ._outputs import Outputs, check_folder

__all__ = ["add_parser", "run", "TARGET_NAMES"]

#: The code-generation targets (the keys of :data:`reducedmech.codegen.render.TARGETS`,
#: written out so that building the parser imports no code generation).
TARGET_NAMES = ("numpy", "c")
#: FMI versions of ``--fmi``.
FMI_CHOICES = {"2": (2,), "3": (3,), "both": (2, 3)}


def add_parser(subparsers):
    p = subparsers.add_parser("generate", parents=[spec_parent()], help="generate NumPy and C modules")
    p.add_argument("--target", choices=(*TARGET_NAMES, "all", "fmu"), default="all",
                   help="numpy, c, all (both), or fmu (an FMU of the C module; not part of all)")
    p.add_argument("--out", default="generated", help="output folder (default generated)")
    p.add_argument("--fold", action="store_true", help="bake the parameter values in as constants")
    p.add_argument("--check", action="store_true", help="compare with the files in --out instead of writing")
    p.add_argument("--fmi", choices=tuple(FMI_CHOICES), default=None,
                   help="with --target fmu: the FMI version (default both: NAME_fmi2.fmu and NAME_fmi3.fmu; "
                        "one version writes NAME.fmu)")
    p.set_defaults(run=run, writes="folder")
    return p


def _refuse(option, why, hint):
    from ._common import UsageError

    raise UsageError(why, source="generate", where=option, hint=hint)


def run_fmu(args) -> int:
    """``--target fmu``: build the FMU(s) in memory, then write each atomically."""
    from ..fmu import build_fmu, fmu_file_name
    from ..fmu.build import check_platform, find_compiler

    if args.check:
        _refuse("--check", "--check compares generated source files; it does not apply to --target fmu",
                "leave out --check")
    if args.fold:
        _refuse("--fold", "the FMU's parameters are variables; --fold does not apply to --target fmu",
                "leave out --fold")
    check_folder(args.out)
    check_platform(source="generate")  # refused in one line, before the derivation
    find_compiler(source="generate")
    mech = load_mechanism(args.spec)
    mech.assemble()
    names = fmu_file_name(mech.model.name, FMI_CHOICES[args.fmi or "both"])
    with asked():  # the derivation's and the generation's bars, on a terminal
        archives = {names[v]: build_fmu(mech, v) for v in names}
    with Outputs(args.out) as out:
        for fname, data in archives.items():
            write_atomic(out.path(fname), data)
            print(out.out / fname)
    return 0


def run(args) -> int:
    from ..codegen import generate

    if args.target == "fmu":
        return run_fmu(args)
    if args.fmi is not None:
        _refuse("--fmi", "--fmi goes with --target fmu", "add --target fmu, or leave out --fmi")
    check_folder(args.out)
    mech = load_mechanism(args.spec)
    mech.assemble()  # a spec whose instant cannot assemble is refused before any file is written
    if args.check:
        written = generate(mech, args.out, target=args.target, fold=args.fold, check=True, progress=True)
    else:
        with Outputs(args.out) as out:
            written = generate(mech, out.out, target=args.target, fold=args.fold, progress=True)
    for path in written:
        print(path)
    return 0
