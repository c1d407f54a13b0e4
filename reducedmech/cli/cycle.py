"""``reducedmech cycle [SPEC] --driver crank --points 360 --delta 0.02 --out DIR``: sweep
a driver over a turn: J*_q, mixed inertias, coupling, dead centres, torque for constant
speed, flywheel."""

from __future__ import annotations

from ..progress import asked
from ._common import load_mechanism, set_parent, spec_parent
from ._design import check_points, check_rate, design, require_plots
from ._numbers import check_range, integer, number
from ._outputs import Outputs, check_folder, check_trace
from ._overrides import overrides

__all__ = ["add_parser", "run"]

COMMAND = "cycle"


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="sweep a driver over a turn: J*, mixed inertias, coupling, singularity, "
                                   "dead centres, torque for constant speed, flywheel")
    p.add_argument("--driver", default=None, help="the swept driver (default: the first)")
    p.add_argument("--points", type=integer("a whole number of poses, e.g. --points 360"), default=360,
                   help="poses over the turn or range (default 360)")
    p.add_argument("--rate", type=number("a speed in rad/s or m/s, e.g. --rate 20"), default=None,
                   help="the constant speed [rad/s or m/s] (default: the instant's)")
    p.add_argument("--delta", type=number("a fraction of the mean speed, e.g. --delta 0.02"), default=None,
                   help="speed-fluctuation coefficient (w_max - w_min)/w_mean for a flywheel estimate, e.g. 0.02")
    p.add_argument("--trace", action="append", default=[], metavar="BODY.POINT",
                   help="also draw the path of a body point over the cycle in coupler_curve.png (repeatable), "
                        "e.g. --trace coupler.P")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--out", default="reducedmech-cycle", help="output folder (cycle.csv, cycle.json, cycle.png)")
    p.set_defaults(run=run, writes="folder")
    return p


def run(args) -> int:
    from .. import io

    check_points(COMMAND, args.points)
    check_rate(COMMAND, args.rate)
    check_range(COMMAND, "--delta", args.delta, low=0.0, high=1.0, low_open=True, high_open=True,
                hint="(w_max - w_min)/w_mean, e.g. --delta 0.02")
    require_plots(COMMAND, args.no_plots)
    check_folder(args.out)
    dm = design()
    mech = load_mechanism(args.spec)
    check_trace(COMMAND, mech, args.trace)
    params, instant = overrides(mech, args.set)
    with asked():  # the bars of the derivation, the code generation and the poses, on a terminal
        res = dm.cycle(mech, args.driver, args.points, rate=args.rate, delta=args.delta, params=params,
                       instant=instant, progress=True)
    with Outputs(args.out) as out:
        res.to_csv(out.path("cycle.csv"))
        io.write_json(out.path("cycle.json"), res.summary())
        if not args.no_plots:
            out.draw("cycle.png", dm.plot_cycle, res)
            if args.trace:
                from .. import plots

                out.draw("coupler_curve.png", plots.draw_coupler_curves, mech, res, trace=args.trace)
    print(res.report())
    print(out.describe())
    return 0
