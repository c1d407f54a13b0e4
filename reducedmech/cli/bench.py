"""``reducedmech bench [--quick] --out DIR``: time every route against the peers; write
results JSON, charts and a summary."""

from __future__ import annotations

import sys

from ._outputs import Outputs, check_folder

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("bench", help="benchmarks against the peers: results JSON, charts, summary")
    p.add_argument("--quick", action="store_true", help="a small smoke run")
    p.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    p.set_defaults(run=run, writes="folder")
    return p


def run(args) -> int:
    from ..bench.run import run as bench_run

    check_folder(args.out)
    with Outputs(args.out) as out:
        bench_run(out.out, quick=args.quick, log=lambda m: print(m, file=sys.stderr, flush=True), progress=True)
    return 0
