"""``reducedmech torque [SPEC] --motion "crank=40*t" --t-end T --out DIR``: inverse
dynamics along a prescribed motion, the driving moments and the joint reactions."""

from __future__ import annotations

from ._common import load_mechanism, set_parent, spec_parent
from ._design import design, require_plots
from ._numbers import check_range, number
from ._outputs import Outputs, check_folder
from ._overrides import overrides

__all__ = ["add_parser", "run", "MAX_STEPS"]

COMMAND = "torque"
#: The most time steps.
MAX_STEPS = 2_000_000


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="inverse dynamics: the driving moments a prescribed motion needs, "
                                   "and the joint reactions")
    p.add_argument("--motion", action="append", metavar="DRIVER=EXPR",
                   help="phi_q(t) of a driver [rad or m], an expression of t [s] and the parameters, e.g. "
                        "\"crank=40*t\"; drivers without one keep the instant's constant rate")
    p.add_argument("--table", default=None, help="CSV of the motion: columns t and driver names (cubic spline)")
    p.add_argument("--t-end", type=number("the end time in seconds, e.g. --t-end 0.2"), default=None,
                   help="end time [s] (default: the table's last time)")
    p.add_argument("--dt", type=number("the step in seconds, e.g. --dt 1e-3"), default=None,
                   help="time step [s] (default: 200 steps)")
    p.add_argument("--t0", type=number("the start time in seconds, e.g. --t0 0"), default=0.0,
                   help="start time [s] (default 0)")
    p.add_argument("--no-reactions", action="store_true", help="skip the classical joint reactions")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--out", default="reducedmech-torque", help="output folder (torque.csv, torque.json, torque.png)")
    p.set_defaults(run=run, writes="folder")
    return p


def _check(args):
    check_range(COMMAND, "--dt", args.dt, low=0.0, low_open=True, hint="e.g. --dt 1e-3")
    if args.t_end is not None:
        check_range(COMMAND, "--t-end", args.t_end, low=args.t0, low_open=True,
                    hint=f"an end time after the start {args.t0:g} s")
        span = args.t_end - args.t0
        if args.dt is not None:
            check_range(COMMAND, "--dt", args.dt, high=span, hint=f"at most the run's {span:g} s")
            check_range(COMMAND, "--dt", span / args.dt, high=MAX_STEPS,
                        hint=f"the number of steps (t_end - t0)/dt must be at most {MAX_STEPS:g}: a larger --dt")
    if args.table is not None:
        from ..extras import require

        require("scipy.interpolate", "sim", "torque --table")
    require_plots(COMMAND, args.no_plots)
    check_folder(args.out)


def run(args) -> int:
    from .. import io

    _check(args)
    dm = design()
    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, args.set)
    res = dm.torque(mech, args.motion, t_end=args.t_end, dt=args.dt, t0=args.t0, table=args.table,
                    params=params, instant=instant, reactions=not args.no_reactions)
    sm = res.summary()
    with Outputs(args.out) as out:
        res.to_csv(out.path("torque.csv"))
        io.write_json(out.path("torque.json"), sm)
        if not args.no_plots:
            out.draw("torque.png", dm.plot_torque, res)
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
    lines.append(out.describe())
    print("\n".join(lines))
    return 0
