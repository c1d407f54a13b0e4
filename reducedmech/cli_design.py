"""Design-analysis subcommands of the command line: ``torque``, ``cycle``, ``members``,
``prune`` (see docs/design.md).

:func:`register` adds them to the main parser (``reducedmech.cli``); :func:`main` runs
them alone (``python -m reducedmech.cli_design``), with the same error handling: a
user's mistake is one line on stderr and exit code 2.
"""

import argparse
import json
import math
import sys
from pathlib import Path

from .errors import ReducedMechError

__all__ = ["register", "main", "COMMANDS"]

#: The subcommands this module adds.
COMMANDS = ("torque", "cycle", "members", "prune")


class OutputError(ReducedMechError):
    """The output (``--out``) cannot be written."""


def _guard_output(fn):
    """Turn a failure to write the output into a one-line error naming ``--out``."""

    def run(args):
        try:
            return fn(args)
        except OSError as exc:
            if not exc.filename:
                raise
            raise OutputError(f"{exc.filename}: cannot write the output: {exc.strerror or exc}", where="--out",
                              hint="--out must name a place you can write to") from None

    return run


def _sets(args):
    return list(getattr(args, "set", None) or [])


def _cmd_torque(args, load_mechanism, overrides):
    from . import design

    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, _sets(args))
    res = design.torque(mech, args.motion, t_end=args.t_end, dt=args.dt, t0=args.t0, table=args.table,
                        params=params, instant=instant, reactions=not args.no_reactions)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.to_csv(out / "torque.csv")
    design._write_json(out / "torque.json", res.summary())
    written = ["torque.csv", "torque.json"]
    if not args.no_plots:
        design.plot_torque(res, out / "torque.png")
        written.append("torque.png")
    sm = res.summary()
    lines = [f"{mech.model.name}: inverse dynamics, {len(res.t)} instants from t = {res.t[0]:g} to {res.t[-1]:g} s"]
    for q in res.driver_names:
        d = sm["drivers"][q]
        unit = "N m" if mech.model.drivers[res.driver_names.index(q)].kind == "angle" else "N"
        lines.append(f"  {q}: {res.describe[q]}")
        lines.append(f"    tau min {d['tau_min']:.9g}, max {d['tau_max']:.9g}, rms {d['tau_rms']:.9g} [{unit}]; "
                     f"peak power {d['power_max']:.6g} W, work {d['work']:.6g} J")
    c = res.check
    lines.append(f"  check, forward dynamics with tau applied vs the prescribed accelerations (relative): "
                 f"reduced {c['reduced']:.1e}" + (f", classical {c['classical']:.1e}" if "classical" in c else ""))
    if not args.no_reactions:
        worst = ", ".join(f"{j} {v:.6g}" for j, v in sm["reactions_max"].items() if v is not None)
        lines.append(f"  largest joint reactions [N]: {worst}")
    lines.append("  wrote " + ", ".join(str(out / w) for w in written))
    print("\n".join(lines))
    return 0


def _cmd_cycle(args, load_mechanism, overrides):
    from . import design

    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, _sets(args))
    res = design.cycle(mech, args.driver, args.points, rate=args.rate, delta=args.delta, params=params,
                       instant=instant)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.to_csv(out / "cycle.csv")
    design._write_json(out / "cycle.json", res.summary())
    written = ["cycle.csv", "cycle.json"]
    if not args.no_plots:
        design.plot_cycle(res, out / "cycle.png")
        written.append("cycle.png")
    print(res.report())
    print("  wrote " + ", ".join(str(out / w) for w in written))
    return 0


def _cmd_members(args, load_mechanism, overrides):
    from . import design

    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, _sets(args))
    res = design.members(mech, args.driver, args.points, rate=args.rate, params=params, instant=instant)
    partials = [args.partial] if args.partial else list(res.driver_names)
    for q in partials:
        if q not in res.driver_names:
            from .errors import SpecError

            raise SpecError(f"{q!r} is not a driver", source=mech.model.source, where="--partial",
                            hint=f"drivers: {', '.join(res.driver_names)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.to_csv(out / "members.csv")
    design._write_json(out / "members.json", {q: res.shares(q) for q in res.driver_names})
    written = ["members.csv", "members.json"]
    print("\n".join(res.table(q) for q in partials))
    if not args.no_plots:
        for q in partials:
            design.plot_members(res, out / f"members_{q}.png", q)
            written.append(f"members_{q}.png")
    print("  wrote " + ", ".join(str(out / w) for w in written))
    return 0


def _cmd_prune(args, load_mechanism, overrides):
    from . import design

    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, _sets(args))
    out = args.out or f"{mech.model.name}_pruned.toml"
    res = design.prune(mech, args.tol, points=args.points, params=params, instant=instant, out=out,
                       timing=not args.no_timing, timing_states=args.timing_states)
    if args.json:
        print(json.dumps(res.summary(), indent=2))
    else:
        print(res.report())
    return 0


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} is not positive")
    return v


def _finite(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def register(subparsers, spec_arg, load_mechanism, overrides):
    """Add the design subcommands to ``subparsers`` (of the main ``reducedmech`` parser).

    ``spec_arg(parser)`` adds the optional SPEC positional; ``load_mechanism(spec)``
    returns a :class:`~reducedmech.mechanism.Mechanism`; ``overrides(mech, sets)`` turns the
    ``--set name=value`` strings into ``(params, Instant)``. Each subcommand sets
    ``func(args) -> int``.
    """
    setp = dict(action="append", metavar="NAME=VALUE",
                help="override a parameter or rates.X, angles.X, displacements.X, guess.X")

    t = subparsers.add_parser("torque", help="inverse dynamics: the driving moments a prescribed motion needs, "
                                             "and the joint reactions")
    spec_arg(t)
    t.add_argument("--motion", action="append", metavar="DRIVER=EXPR",
                   help="phi_q(t) of a driver [rad or m], an expression of t [s] and the parameters, e.g. "
                        "\"crank=40*t\"; drivers without one keep the instant's constant rate")
    t.add_argument("--table", default=None, help="CSV of the motion: columns t and driver names (cubic spline)")
    t.add_argument("--t-end", type=_finite, default=None, help="end time [s] (default: the table's last time)")
    t.add_argument("--dt", type=_finite, default=None, help="time step [s] (default: 200 steps)")
    t.add_argument("--t0", type=_finite, default=0.0, help="start time [s] (default 0)")
    t.add_argument("--set", **setp)
    t.add_argument("--no-reactions", action="store_true", help="skip the classical joint reactions")
    t.add_argument("--no-plots", action="store_true")
    t.add_argument("--out", default="reducedmech-torque", help="output folder (torque.csv, torque.json, torque.png)")
    t.set_defaults(func=_guard_output(lambda a: _cmd_torque(a, load_mechanism, overrides)))

    c = subparsers.add_parser("cycle", help="sweep a driver over a turn: J*, mixed inertias, coupling, "
                                            "singularity, dead centres, torque for constant speed, flywheel")
    spec_arg(c)
    c.add_argument("--driver", default=None, help="the swept driver (default: the first)")
    c.add_argument("--points", type=_positive_int, default=360, help="poses over the turn or range (default 360)")
    c.add_argument("--rate", type=_finite, default=None, help="the constant speed [rad/s or m/s] (default: instant's)")
    c.add_argument("--delta", type=_finite, default=None,
                   help="speed-fluctuation coefficient (w_max - w_min)/w_mean for a flywheel estimate, e.g. 0.02")
    c.add_argument("--set", **setp)
    c.add_argument("--no-plots", action="store_true")
    c.add_argument("--out", default="reducedmech-cycle", help="output folder (cycle.csv, cycle.json, cycle.png)")
    c.set_defaults(func=_guard_output(lambda a: _cmd_cycle(a, load_mechanism, overrides)))

    m = subparsers.add_parser("members", help="each member's share of J*_q and of the reduced moments over the cycle")
    spec_arg(m)
    m.add_argument("--driver", default=None, help="the swept driver (default: the first)")
    m.add_argument("--partial", default=None, help="the partial mechanism to tabulate (default: all)")
    m.add_argument("--points", type=_positive_int, default=360)
    m.add_argument("--rate", type=_finite, default=None, help="the constant speed (default: the instant's)")
    m.add_argument("--set", **setp)
    m.add_argument("--no-plots", action="store_true")
    m.add_argument("--out", default="reducedmech-members", help="output folder (members.csv, .json, .png)")
    m.set_defaults(func=_guard_output(lambda a: _cmd_members(a, load_mechanism, overrides)))

    p = subparsers.add_parser("prune", help="members that can be massless within a tolerance on the accelerations; "
                                            "writes the reduced spec")
    spec_arg(p)
    p.add_argument("--tol", type=_finite, default=1e-3,
                   help="relative tolerance on the driver accelerations over the cycle (default 1e-3)")
    p.add_argument("--out", default=None, help="the reduced spec to write (default NAME_pruned.toml)")
    p.add_argument("--points", type=_positive_int, default=180, help="poses per driver's cycle (default 180)")
    p.add_argument("--set", **setp)
    p.add_argument("--no-timing", action="store_true", help="skip timing the generated C code")
    p.add_argument("--timing-states", type=_positive_int, default=100_000, help="states of the C timing (1e5)")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.set_defaults(func=_guard_output(lambda a: _cmd_prune(a, load_mechanism, overrides)))
    return subparsers


def _parser():
    from .cli import _mechanism, _overrides

    parser = argparse.ArgumentParser(prog="reducedmech", description="Design analysis of planar linkages")
    sub = parser.add_subparsers(dest="command", required=True)

    def spec_arg(sp_):
        sp_.add_argument("spec", nargs="?", default=None, help="spec file (default: the bundled paper five-bar)")

    register(sub, spec_arg, _mechanism, _overrides)
    return parser


def main(argv=None):
    """Run one design subcommand: ``main(["cycle", "fourbar", "--out", "DIR"])`` -> exit code."""
    parser = _parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        return args.func(args)
    except ReducedMechError as exc:
        print(f"reducedmech: error: {' '.join(str(exc.format()).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
