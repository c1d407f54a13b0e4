"""``reducedmech prune [SPEC] --tol 1e-3 --out reduced.toml``: which members may be
massless within a tolerance on the accelerations; writes the reduced spec."""

from __future__ import annotations

import json
from pathlib import Path

from ._common import load_mechanism, set_parent, spec_parent
from ._design import check_points, design
from ._numbers import check_range, integer, number
from ._outputs import check_file
from ._overrides import overrides

__all__ = ["add_parser", "run", "MAX_TIMING_STATES"]

COMMAND = "prune"
#: The most states of the C timing.
MAX_TIMING_STATES = 10_000_000


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="members that can be massless within a tolerance on the accelerations; "
                                   "writes the reduced spec")
    p.add_argument("--tol", type=number("a relative tolerance, e.g. --tol 1e-3"), default=1e-3,
                   help="relative tolerance on the driver accelerations over the cycle (default 1e-3)")
    p.add_argument("--out", default=None, help="the reduced spec to write (default NAME_pruned.toml)")
    p.add_argument("--points", type=integer("a whole number of poses, e.g. --points 180"), default=180,
                   help="poses per driver's cycle (default 180)")
    p.add_argument("--no-timing", action="store_true", help="skip timing the generated C code")
    p.add_argument("--timing-states", type=integer("a whole number of states, e.g. --timing-states 100000"),
                   default=100_000, help="states of the C timing (1e5)")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.set_defaults(run=run, writes="file")
    return p


def run(args) -> int:
    from .. import io

    check_range(COMMAND, "--tol", args.tol, low=0.0, high=1.0, low_open=True, high_open=True,
                hint="a relative tolerance, e.g. --tol 1e-3")
    check_points(COMMAND, args.points)
    check_range(COMMAND, "--timing-states", args.timing_states, low=1, high=MAX_TIMING_STATES,
                hint="e.g. --timing-states 100000")
    if args.out is not None:
        check_file(args.out)
    dm = design()
    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, args.set)
    out = check_file(args.out or f"{mech.model.name}_pruned.toml")
    io.sweep_stale(out.parent if str(out.parent) else Path("."), target=out.name)
    res = dm.prune(mech, args.tol, points=args.points, params=params, instant=instant, out=out,
                   timing=not args.no_timing, timing_states=args.timing_states)
    if args.json:
        print(json.dumps(res.summary(), indent=2))
    else:
        print(res.report())
    return 0
