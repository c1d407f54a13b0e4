"""Command line: ``reducedmech [demo|derive|solve|generate] [SPEC] ...``.

Every user mistake is one line on stderr and exit code 2; no traceback.
"""

import argparse
import json
import os
import sys

import numpy as np
import sympy as sp

from .errors import ReducedMechError, SpecError

__all__ = ["main"]


def _mechanism(spec):
    from .mechanism import load

    return load(spec)


def _overrides(mech, sets):
    """``--set`` pairs: parameters by name; ``rates.X``, ``angles.X``, ``displacements.X``, ``guess.X``.

    Values are checked as the spec's own are: a parameter is put back into the spec and
    the spec validated again (so ``--set m3=-4`` is refused at ``bodies.beam.mass.m``),
    and parameters defined by expressions of it, and the instant, follow it.
    """
    import difflib
    import math

    from .model import Instant
    from .spec import load_spec

    params, drivers, rates, guess = {}, {}, {}, {}
    model = mech.model
    src = model.source
    for item in sets or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SpecError(f"expected NAME=VALUE, got {item!r}", source=src, where="--set",
                            hint="e.g. --set L=0.12 or --set rates.crank=20")
        where = f"--set {key}"
        try:
            v = float(value)
        except ValueError:
            raise SpecError(f"{value!r} is not a number", source=src, where=where,
                            hint=f"give a number, e.g. --set {key}=0.5") from None
        if not math.isfinite(v):
            raise SpecError(f"{value!r} is not a finite number", source=src, where=where,
                            hint=f"give a finite number, e.g. --set {key}=0.5")
        if "." in key:
            group, name = key.split(".", 1)
            groups = ("rates", "angles", "displacements", "guess")
            if group not in groups:
                raise SpecError(f"unknown group {group!r}", source=src, where=where,
                                hint="use rates.NAME, angles.NAME, displacements.NAME, guess.NAME or a parameter")
            if group == "guess":
                known = list(mech.chain.dependent_names)
            elif group == "rates":
                known = [d.name for d in model.drivers]
            else:
                kind = "angle" if group == "angles" else "displacement"
                known = [d.name for d in model.drivers if d.kind == kind]
            if name not in known:
                close = difflib.get_close_matches(name, known, n=1)
                whose = "the dependent coordinates" if group == "guess" else "drivers"
                raise SpecError(f"{name!r} is not one of {', '.join(known) or 'none'}", source=src, where=where,
                                hint=f"did you mean {group}.{close[0]}?" if close else f"{group} are given for {whose}")
            is_angle = group == "angles" or (group == "guess" and name in model.bodies)
            if is_angle and model.angle_unit == "rad" and abs(v) > 2 * math.pi + 1e-9:
                raise SpecError(f"{v:g} rad is more than a full turn: the angle looks like degrees", source=src,
                                where=where, hint="angles are in the spec's angle_unit, here rad")
            if is_angle:
                v = math.radians(v) if model.angle_unit == "deg" else v
            {"rates": rates, "angles": drivers, "displacements": drivers, "guess": guess}[group][name] = v
        else:
            if key not in model.defaults:
                close = difflib.get_close_matches(key, list(model.defaults), n=1)
                raise SpecError(f"unknown parameter {key!r}", source=src, where=where,
                                hint=f"did you mean {close[0]!r}?" if close else
                                f"parameters: {', '.join(model.defaults) or 'none'}")
            params[key] = v
    base = model.instant
    if params:
        try:
            checked = load_spec(src, overrides=params)
        except SpecError as exc:
            shown = " ".join(f"--set {k}={params[k]:g}" for k in params)
            exc.hint = f"{exc.hint}; with {shown}" if exc.hint else f"with {shown}"
            raise SpecError(exc.message, source=exc.source, where=exc.where, hint=exc.hint) from None
        params = {**{k: v for k, v in checked.defaults.items() if v != model.defaults.get(k)}, **params}
        base = checked.instant
    instant = Instant({**base.drivers, **drivers}, {**base.guess, **guess}, {**base.rates, **rates})
    return params, instant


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
    mech.assemble()  # a spec whose instant cannot assemble is refused before any file is written
    written = generate(mech, args.out, target=args.target, fold=args.fold, check=args.check)
    for path in written:
        print(path)
    return 0


def _cmd_demo(args):
    from .codegen import demo

    return demo(args.spec, args.out)


def _cmd_bench(args):
    from .bench.run import main as bench_main

    return bench_main((["--quick"] if args.quick else []) + ["--out", args.out])


def _cmd_simulate(args):
    from pathlib import Path

    from . import plots
    from .simulate import SimulationStopped, simulate

    mech = _mechanism(args.spec)
    params, instant = _overrides(mech, args.set)
    if args.dt is not None and args.rtol is not None:
        raise SpecError("give --dt (fixed step, rk4) or --rtol (adaptive), not both", where="--dt/--rtol")
    method = args.method or ("rk4" if args.rtol is None else "dop853")
    if method == "rk4" and args.rtol is not None:
        raise SpecError("--rtol goes with an adaptive method", where="--rtol", hint="use --method dop853 or radau")
    if method != "rk4" and args.dt is not None:
        raise SpecError("--dt goes with --method rk4", where="--dt")
    traj = simulate(mech, args.t_end, dt=args.dt, rtol=args.rtol, method=method, backend=args.backend,
                    instant=instant, params=params, progress=not args.quiet)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if len(traj.t):
        traj.to_csv(out / "trajectory.csv")
        traj.to_npz(out / "trajectory.npz")
        written += ["trajectory.csv", "trajectory.npz"]
        if not args.no_plots and len(traj.t) > 1:
            plots.plot_motion(traj, out / "motion.png")
            plots.plot_energy(traj, out / "energy.png")
            plots.draw_poses(mech, traj, out / "poses.png", instants=args.draw_at)
            written += ["motion.png", "energy.png", "poses.png"]
            if not args.no_gif:
                plots.animate(mech, traj, out / "animation.gif", frames=args.frames)
                written.append("animation.gif")
    print(f"{mech.model.name}: {traj.method} ({traj.backend}), {traj.n_steps} steps to t = {traj.t[-1]:.6g} s "
          f"in {traj.cpu_seconds:.3g} s CPU")
    for i, q in enumerate(traj.driver_names):
        print(f"  {q}: phi = {traj.coords[-1, i]:.12g}, omega = {traj.rates[-1, i]:.12g}, eps = {traj.accs[-1, i]:.12g}")
    print(f"  max loop-closure residual {np.max(traj.residual):.2e}; max |energy balance error| "
          f"{np.max(np.abs(traj.energy_error)):.2e} (relative)")
    print("  wrote " + ", ".join(str(out / w) for w in written))
    if traj.status != 0:
        raise SimulationStopped(traj.message, traj, source=mech.model.source)
    return 0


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
    r = sub.add_parser("simulate", help="the law of motion: integrate the drivers in time, write CSV, NPZ, plots, GIF")
    spec_arg(r)
    r.add_argument("--t-end", type=float, required=True, help="end time [s]")
    r.add_argument("--dt", type=float, default=None, help="fixed step of rk4 [s] (default 1e-3)")
    r.add_argument("--rtol", type=float, default=None, help="tolerance of an adaptive method (default dop853)")
    r.add_argument("--method", choices=("rk4", "dop853", "radau", "rk45"), default=None)
    r.add_argument("--backend", choices=("c", "numpy"), default="c", help="generated module that evaluates the steps")
    r.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter or rates.X, angles.X")
    r.add_argument("--out", default="reducedmech-sim")
    r.add_argument("--frames", type=int, default=60, help="frames of the animated GIF")
    r.add_argument("--draw-at", type=lambda v: [float(x) for x in v.split(",")], default=None, metavar="T1,T2,...",
                   help="instants [s] of the mechanism drawing (default: five across the run)")
    r.add_argument("--no-plots", action="store_true")
    r.add_argument("--no-gif", action="store_true")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_simulate)
    b = sub.add_parser("bench", help="benchmarks against the peers: results JSON, charts, summary")
    b.add_argument("--quick", action="store_true", help="a small smoke run")
    b.add_argument("--out", default="bench-out")
    b.set_defaults(func=_cmd_bench)
    from .cli_design import register

    register(sub, spec_arg, _mechanism, _overrides)
    m = sub.add_parser("demo", help="generate code for a spec and print its accelerations (the default)")
    spec_arg(m)
    m.add_argument("--out", default="reducedmech-demo")
    m.set_defaults(func=_cmd_demo)
    return p


def main(argv=None):
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    from .cli_design import COMMANDS as design_commands

    commands = ("derive", "solve", "generate", "simulate", "bench", "demo") + tuple(design_commands)
    if not argv or (argv[0] not in commands and argv[0] not in ("-h", "--help")):
        argv = ["demo"] + argv
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ReducedMechError as exc:
        print(f"reducedmech: error: {_one_line(exc.format())}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of stdout went away (``reducedmech solve | head``): no traceback, and
        # none at exit when Python flushes stdout (the recipe of the ``signal`` docs).
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 1
    except OSError as exc:
        if args.command not in ("generate", "demo", "simulate") or not exc.filename:
            raise
        # Writing the output (``--out``) failed: a user's problem, one line.
        print(f"reducedmech: error: {exc.filename}: cannot write the output: {exc.strerror or exc} "
              f"(--out must name a folder you can write to)", file=sys.stderr)
        return 2


def _one_line(text):
    """The error message on one line (a value in it may hold a newline)."""
    return " ".join(str(text).split("\n"))


if __name__ == "__main__":
    sys.exit(main())
