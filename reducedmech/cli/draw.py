"""``reducedmech draw [SPEC] [--set NAME=VALUE ...] [--out drawing.png]``: the mechanism at
its instant, to scale, before any derivation: bodies, joints labelled, the ground
hatched, guides and slider blocks, gear pitch circles, springs, dampers, points and
centres of mass."""

from __future__ import annotations

from ._common import load_mechanism, set_parent, spec_parent
from ._design import require_plots
from ._outputs import check_file
from ._overrides import overrides

__all__ = ["add_parser", "run"]

COMMAND = "draw"


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="draw the mechanism at its instant (no derivation)")
    p.add_argument("--out", default=None, help="the picture to write (default NAME.png)")
    p.set_defaults(run=run, writes="file")
    return p


def run(args) -> int:
    from .. import io, plots

    require_plots(COMMAND, False)
    mech = load_mechanism(args.spec)
    out = check_file(args.out or f"{mech.model.name}.png")
    params, instant = overrides(mech, args.set)
    state = mech.assemble(instant, params)
    fig = plots.draw_instant(mech, state)
    io.save_figure(fig, out, dpi=120)
    print(f"{mech.model.name}: drawn at its instant; wrote {out}")
    return 0
