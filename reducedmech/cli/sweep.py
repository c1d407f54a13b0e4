"""``reducedmech sweep [SPEC] --param a=0.04:0.07:20 --param m3=2,4,8 --out DIR``: a grid
of designs, each turned through a cycle of its driver; one row per design (sweep.csv,
sweep.parquet), the best designs, a heat map; in this process or on Dask; a rerun with
the same output folder resumes (docs/design.md, section "Design sweeps")."""

from __future__ import annotations

from ._common import load_mechanism, set_parent, spec_parent
from ._design import check_points, check_rate
from ._numbers import ArgumentError, check_range, integer, number
from ._outputs import check_folder
from ._overrides import overrides

__all__ = ["add_parser", "run"]

COMMAND = "sweep"
FORMATS = ("csv", "parquet")


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="a grid of designs over parameters, each over a cycle of its driver: J*, torque, "
                                   "dead centres, transmission, flywheel; resumable, on Dask")
    p.add_argument("--param", action="append", default=[], metavar="NAME=START:STOP:COUNT|V1,V2,...",
                   help="a swept parameter (repeatable; the grid is the Cartesian product), e.g. "
                        "--param a=0.04:0.07:20 or --param m3=0.3,0.6,1.2")
    p.add_argument("--driver", default=None, help="the driver turned through the cycle (default: the first)")
    p.add_argument("--points", type=integer("a whole number of poses, e.g. --points 360"), default=360,
                   help="poses per turn (default 360)")
    p.add_argument("--rate", type=number("a speed in rad/s, e.g. --rate 20"), default=None,
                   help="the constant speed [rad/s] (default: the instant's)")
    p.add_argument("--delta", type=number("a fraction of the mean speed, e.g. --delta 0.02"), default=None,
                   help="speed-fluctuation coefficient for the flywheel columns dE, J_required, J_fly")
    p.add_argument("--chunk", type=integer("designs per chunk, e.g. --chunk 200"), default=None,
                   help="designs per chunk: one task and one file (default 72000 poses' worth: 200 designs of 360)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=integer("a number of processes, e.g. --workers 2"), default=None,
                       help="run on a local Dask cluster of this many worker processes (one thread each)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--format", choices=FORMATS, default="csv",
                   help="the table: csv (sweep.csv), or parquet (sweep.parquet too; needs pyarrow)")
    p.add_argument("--best", default=None, metavar="COLUMN", help="print the best designs by this column")
    p.add_argument("--top", type=integer("a number of rows, e.g. --top 5"), default=5,
                   help="how many best designs --best prints (default 5)")
    p.add_argument("--plot", default=None, metavar="COLUMN",
                   help="a heat map COLUMN.png of this column over the first two swept parameters")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--out", default="reducedmech-sweep",
                   help="output folder (sweep.csv, sweep.json, chunks/; rerun to resume)")
    p.set_defaults(run=run, writes="folder")
    return p


def _check_column(flag, column, names):
    if column is not None and column not in names:
        import difflib

        close = difflib.get_close_matches(column, names, n=1)
        raise ArgumentError(f"{column!r} is not a column of the sweep", source=COMMAND, where=flag,
                            hint=f"did you mean {close[0]!r}?" if close else f"columns: {', '.join(names)}")


def _check_options(args):
    check_points(COMMAND, args.points, low=8)
    check_rate(COMMAND, args.rate)
    check_range(COMMAND, "--delta", args.delta, low=0.0, high=1.0, low_open=True, high_open=True,
                hint="(w_max - w_min)/w_mean, e.g. --delta 0.02")
    check_range(COMMAND, "--chunk", args.chunk, low=1, high=1_000_000, hint="e.g. --chunk 200")
    check_range(COMMAND, "--workers", args.workers, low=1, high=1024, hint="e.g. --workers 2")
    check_range(COMMAND, "--top", args.top, low=1, high=100_000, hint="e.g. --top 5")
    from ..extras import require

    require("cffi", "c", f"{COMMAND} (the cycle kernel is C)")
    if args.format == "parquet":
        require("pyarrow", "sweep", f"{COMMAND} --format parquet")
    if args.workers or args.scheduler:
        require("distributed", "sweep", f"{COMMAND} --workers/--scheduler")
    if args.plot:
        require("matplotlib", "plot", f"{COMMAND} --plot")


def run(args) -> int:
    from .. import io
    from ..grid import make_setup, run_sweep, table_names
    from ..grid.report import best_rows, format_best, heat_map, parameter_unit
    from ..grid.store import write_csv, write_parquet

    _check_options(args)
    out = check_folder(args.out)
    mech = load_mechanism(args.spec)
    set_params, instant = overrides(mech, args.set)
    setup = make_setup(mech, args.spec, args.param, set_params=set_params, instant=instant, driver=args.driver,
                       points=args.points, rate=args.rate, delta=args.delta, chunk=args.chunk)
    names = table_names(setup)
    summaries = names[len(setup.grid.axes) + 1:]
    _check_column("--best", args.best, summaries)
    _check_column("--plot", args.plot, summaries)
    if args.plot and sum(len(a.values) > 1 for a in setup.grid.axes) < 2:
        raise ArgumentError("a heat map needs two swept parameters with more than one value", source=COMMAND,
                            where="--plot", hint="sweep two parameters, e.g. --param a=0.04:0.07:20 --param c=...")
    io.sweep_stale(out)
    out.mkdir(parents=True, exist_ok=True)
    io.sweep_stale(out / "chunks")
    res = run_sweep(setup, out, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    cols = res.columns
    written = [write_csv(out / "sweep.csv", cols)]
    if args.format == "parquet":
        written.append(write_parquet(out / "sweep.parquet", cols, {"reducedmech.sweep": res.key}))
    units = {a.name: parameter_unit(mech.model, a.name) for a in setup.grid.axes}
    status = {s: int((cols["status"] == s).sum()) for s in sorted(set(cols["status"].tolist()))}
    summary = {"spec": mech.model.name, "key": res.key, "designs": setup.grid.size, "chunks": setup.n_chunks,
               "computed": res.computed, "reused": res.reused, "status": status, "units": units,
               "setup": setup.describe()}
    if args.plot:
        note = heat_map(cols, args.plot, setup.grid.axes, units, out / f"{args.plot}.png",
                        title=f"{mech.model.name}: {args.plot}")
        summary["plot"] = {"column": args.plot, "note": note}
        written.append(out / f"{args.plot}.png")
    written.append(io.write_json(out / "sweep.json", summary))
    driver = mech.model.drivers[setup.driver].name
    print(f"{mech.model.name}: sweep of {setup.grid.size} designs over {len(setup.grid.axes)} parameters, "
          f"{setup.points} poses of {driver} each at {setup.omega:g} rad/s; {res.computed} chunks computed, "
          f"{res.reused} reused")
    print("  status: " + ", ".join(f"{k} {v}" for k, v in status.items()))
    if args.best:
        rows = best_rows(cols, args.best, args.top)
        print(f"  best by {args.best} (status ok):")
        print(format_best(cols, args.best, rows, [a.name for a in setup.grid.axes]) if len(rows) else
              "  (no design with status ok)")
    print("  wrote " + ", ".join(str(p) for p in written))
    return 0
