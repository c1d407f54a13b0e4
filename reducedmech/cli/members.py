"""``reducedmech members [SPEC] --out DIR``: each member's share of J*_q and of the
reduced moments over the cycle."""

from __future__ import annotations

from ._common import load_mechanism, set_parent, spec_parent
from ._design import check_points, check_rate, design, require_plots
from ._numbers import integer, number
from ._outputs import Outputs, check_folder
from ._overrides import overrides

__all__ = ["add_parser", "run"]

COMMAND = "members"


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="each member's share of J*_q and of the reduced moments over the cycle")
    p.add_argument("--driver", default=None, help="the swept driver (default: the first)")
    p.add_argument("--partial", default=None, help="the partial mechanism to tabulate (default: all)")
    p.add_argument("--points", type=integer("a whole number of poses, e.g. --points 360"), default=360,
                   help="poses over the cycle (default 360)")
    p.add_argument("--rate", type=number("a speed in rad/s or m/s, e.g. --rate 20"), default=None,
                   help="the constant speed (default: the instant's)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--out", default="reducedmech-members", help="output folder (members.csv, .json, .png)")
    p.set_defaults(run=run, writes="folder")
    return p


def run(args) -> int:
    from .. import io
    from ..errors import SpecError

    check_points(COMMAND, args.points)
    check_rate(COMMAND, args.rate)
    require_plots(COMMAND, args.no_plots)
    check_folder(args.out)
    dm = design()
    mech = load_mechanism(args.spec)
    drivers = [d.name for d in mech.model.drivers]
    if args.partial is not None and args.partial not in drivers:
        raise SpecError(f"{args.partial!r} is not a driver", source=mech.model.source, where="--partial",
                        hint=f"drivers: {', '.join(drivers)}")
    params, instant = overrides(mech, args.set)
    res = dm.members(mech, args.driver, args.points, rate=args.rate, params=params, instant=instant)
    partials = [args.partial] if args.partial else list(res.driver_names)
    with Outputs(args.out) as out:
        res.to_csv(out.path("members.csv"))
        io.write_json(out.path("members.json"), {q: res.shares(q) for q in res.driver_names})
        print("\n".join(res.table(q) for q in partials))
        if not args.no_plots:
            for q in partials:
                out.draw(f"members_{q}.png", dm.plot_members, res, q=q)
    print(out.describe())
    return 0
