"""Command line: ``reducedmech [demo|derive|solve|generate] [SPEC] ...``.

Every user mistake is one line on stderr and exit code 2; no traceback.
"""

import argparse
import json
import sys

import sympy as sp

from .errors import ReducedMechError, SingularPoseError, SpecError

__all__ = ["main"]


def _mechanism(spec):
    from .mechanism import load

    return load(spec)


def _overrides(mech, sets):
    """``--set`` pairs: parameters by name; ``rates.X``, ``angles.X``, ``displacements.X``, ``guess.X``."""
    import math

    params, drivers, rates, guess = {}, {}, {}, {}
    model = mech.model
    for item in sets or []:
        if "=" not in item:
            raise SpecError(f"--set {item!r}: expected name=value", where="--set")
        key, value = item.split("=", 1)
        try:
            v = float(value)
        except ValueError:
            raise SpecError(f"--set {item!r}: {value!r} is not a number", where="--set") from None
        if "." in key:
            group, name = key.split(".", 1)
            to_rad = math.radians if model.angle_unit == "deg" else float
            if group == "rates":
                rates[name] = v
            elif group in ("angles", "displacements"):
                drivers[name] = to_rad(v) if group == "angles" else v
            elif group == "guess":
                guess[name] = to_rad(v) if name in model.bodies else v
            else:
                raise SpecError(f"--set {item!r}: unknown group {group!r}", where="--set",
                                hint="use rates.NAME, angles.NAME, displacements.NAME, guess.NAME or a parameter")
            known = [d.name for d in model.drivers] if group != "guess" else list(mech.chain.dependent_names)
            if name not in known:
                raise SpecError(f"--set {item!r}: {name!r} is not one of {', '.join(known)}", where="--set")
        else:
            params[key] = v
    return params, mech.instant(drivers=drivers, rates=rates, guess=guess)


def _cmd_derive(args):
    mech = _mechanism(args.spec)
    eqs = mech.derive()
    d = eqs.derived
    show = sp.latex if args.latex else str
    out = [f"# {mech.model.name}: partial reduced mechanisms (derived in {eqs.derive_seconds:.3f} s)",
           f"# coordinates: {', '.join(map(str, d.coords))}; rates: {', '.join(map(str, d.rates))}"]
    shown = set()

    def block(title, exprs):
        out.append(f"\n## {title}")
        for sym, e in d.program.needed(exprs):
            if sym not in shown:
                shown.add(sym)
                out.append(f"{show(sym)} = {show(e)}")

    block("influence coefficients and loop-closure Jacobian", list(d.K.values()))
    for q, name in enumerate(d.driver_names):
        exprs = [d.mu_body[(b, name)] for b in d.body_names] + [
            d.partials[k][q] for k in ("Jstar", "Mext", "Min", "eps53")]
        block(f"partial reduced mechanism {q + 1}: driver {name} (eq. 3, 48, 33, 46, 53)", exprs)
    block("mixed reduced inertias, coupling ratios, exact accelerations",
          list(d.partials["Jmix"].values()) + list(d.partials["coupling"].values()) + list(d.acc))
    print("\n".join(out))
    return 0


def _solve_payload(mech, params, instant):
    eqs = mech.derive()
    sol = mech.solve(instant, params)
    red, cla = sol.reduced, sol.classical
    payload = {"spec": mech.model.name, "derive_seconds": eqs.derive_seconds,
               "coords": dict(zip(mech.chain.coord_names, sol.state.coords)),
               "accelerations": dict(sol.accelerations), "accelerations_from": sol.source}
    if sol.singular is not None:
        payload["singular"] = {"message": sol.singular.format(), "indicator": sol.singular.indicator,
                               "cond": sol.singular.cond}
    if red is not None:
        payload["reduced"] = red.as_dict()
    if cla is not None:
        payload["classical"] = {
            "accelerations": {k: float(v) for k, v in cla.accelerations.items()},
            "eps": {k: float(v) for k, v in cla.eps.items()},
            "omega": {k: float(v) for k, v in cla.omega.items()},
            "reactions": {k: [float(c) for c in v] for k, v in cla.reactions.items()},
            "cond": cla.cond,
        }
    if red is not None and cla is not None:
        payload["difference"] = {
            q: abs(red.accelerations[q] - float(cla.accelerations[q])) for q in red.accelerations}
    return payload, red, cla


def _cmd_solve(args):
    mech = _mechanism(args.spec)
    params, instant = _overrides(mech, args.set)
    payload, red, cla = _solve_payload(mech, params, instant)
    if args.json:
        print(json.dumps(payload, indent=2, sort_keys=False))
        return 0
    lines = [f"{mech.model.name}: accelerations of the driving members"]
    if red is None:
        lines.append("  SINGULAR POSE: " + payload["singular"]["message"])
        lines.append("  the classical method in absolute coordinates is still regular here; its answer, flagged:")
    if cla is None:
        lines.append("  (the classical method is singular at this pose)")
    lines.append(f"  {'driver':<12} {'exact (reduced)':>22} {'eq. (53) alone':>22} {'classical':>22} {'|diff|':>10}")
    for q in mech.model.drivers:
        c = float(cla.accelerations[q.name]) if cla is not None else float("nan")
        if red is not None:
            lines.append(f"  {q.name:<12} {red.accelerations[q.name]:22.15g} {red.eps53[q.name]:22.15g} {c:22.15g} "
                         f"{abs(red.accelerations[q.name] - c):10.2e}")
        else:
            lines.append(f"  {q.name:<12} {'-':>22} {'-':>22} {c:22.15g}")
    if red is not None:
        lines.append("partial reduced mechanisms (mu_q = 1):")
        for q in mech.model.drivers:
            n = q.name
            mus = ", ".join(f"{b}={red.mu[(b, n)]:.6g}" for b in mech.model.bodies)
            lines.append(f"  {n}: J* = {red.Jstar[n]:.12g}, M*ext = {red.Mext[n]:.12g}, "
                         f"M*in = {red.Min[n]:.12g}; mu: {mus}")
        for (a, b), v in red.coupling.items():
            lines.append(f"  coupling {a}-{b}: {v:.3g} (J*mix = {red.Jmix[(a, b)]:.6g}); eq. (53) is exact only at 0")
    if cla is not None:
        lines.append("joint reactions (force of the second body on the first) [N]:")
        for j, v in cla.reactions.items():
            lines.append(f"  {j}: " + ", ".join(f"{c:.12g}" for c in v))
    print("\n".join(lines))
    return 0


def _cmd_generate(args):
    from .codegen import generate

    mech = _mechanism(args.spec)
    written = generate(mech, args.out, target=args.target, fold=args.fold, check=args.check)
    for path in written:
        print(path)
    return 0


def _cmd_demo(args):
    from .codegen import demo

    return demo(args.spec, args.out)


def build_parser():
    p = argparse.ArgumentParser(prog="reducedmech", description="Partial reduced mechanisms of planar linkages")
    sub = p.add_subparsers(dest="command")

    def spec_arg(sp_):
        sp_.add_argument("spec", nargs="?", default=None, help="spec file (default: the bundled paper five-bar)")

    d = sub.add_parser("derive", help="print the symbolic equations of every partial reduced mechanism")
    spec_arg(d)
    d.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    d.set_defaults(func=_cmd_derive)
    s = sub.add_parser("solve", help="the instant's accelerations by both methods")
    spec_arg(s)
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter or rates.X, angles.X")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_solve)
    g = sub.add_parser("generate", help="generate NumPy and C modules")
    spec_arg(g)
    g.add_argument("--target", choices=("numpy", "c", "all"), default="all")
    g.add_argument("--out", default="generated")
    g.add_argument("--fold", action="store_true", help="bake the parameter values in as constants")
    g.add_argument("--check", action="store_true", help="compare with the files in --out instead of writing")
    g.set_defaults(func=_cmd_generate)
    m = sub.add_parser("demo", help="generate code for a spec and print its accelerations (the default)")
    spec_arg(m)
    m.add_argument("--out", default="reducedmech-demo")
    m.set_defaults(func=_cmd_demo)
    return p


def main(argv=None):
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = ("derive", "solve", "generate", "demo")
    if not argv or (argv[0] not in commands and argv[0] not in ("-h", "--help")):
        argv = ["demo"] + argv
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ReducedMechError as exc:
        print(f"reducedmech: error: {exc.format()}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
