"""``reducedmech simulate [SPEC] --t-end T [--dt DT | --rtol R] [--method M]
[--backend c|numpy] [--stop-when CONDITION ...] [--reactions] --out DIR``: the law of
motion, written as CSV, NPZ, plots and an animated GIF.

Every number is checked before any work; a run that stops early (a dead centre) keeps
and writes what it computed, then exits with code 2.
"""

from __future__ import annotations

import math
import sys

from ._common import PROG, load_mechanism, set_parent, spec_parent
from ._numbers import check_range, checked, integer, number, numbers
from ._outputs import Outputs, check_folder, check_trace
from ._overrides import overrides

__all__ = ["add_parser", "run", "MAX_FRAMES", "MAX_DRAWINGS"]

COMMAND = "simulate"
#: The most frames of the animated GIF and instants of the drawing.
MAX_FRAMES = 1000
MAX_DRAWINGS = 50


def add_parser(subparsers):
    p = subparsers.add_parser(COMMAND, parents=[spec_parent(), set_parent()],
                              help="the law of motion: integrate the drivers in time, write CSV, NPZ, plots, GIF")
    p.add_argument("--t-end", type=number("the end time in seconds, e.g. --t-end 0.5"), required=True,
                   help="end time [s]")
    p.add_argument("--dt", type=number("the step in seconds, e.g. --dt 1e-3"), default=None,
                   help="fixed step of rk4 [s] (default 1e-3)")
    p.add_argument("--rtol", type=number("a relative tolerance, e.g. --rtol 1e-9"), default=None,
                   help="tolerance of an adaptive method (default dop853), in [2.2e-14, 1)")
    p.add_argument("--method", choices=("rk4", "dop853", "radau", "rk45"), default=None)
    p.add_argument("--backend", choices=("c", "numpy"), default=None,
                   help="generated module that evaluates the steps (default c when cffi is installed)")
    p.add_argument("--out", default="reducedmech-sim", help="output folder (default reducedmech-sim)")
    p.add_argument("--frames", type=integer("a whole number of frames, e.g. --frames 60"), default=None,
                   help=f"frames of the animated GIF (1 to {MAX_FRAMES}; default: about 15 deg of the fastest body "
                        "per frame, 24 to 120)")
    p.add_argument("--draw-at", type=numbers("instants in seconds, e.g. --draw-at 0,0.1,0.2"), default=None,
                   metavar="T1,T2,...", help="instants [s] of the mechanism drawing (default: five across the run)")
    p.add_argument("--stop-when", action="append", default=[], metavar="CONDITION",
                   help='stop where a condition becomes true, e.g. "phi_crank >= 2*pi" (trajectory columns, '
                        'parameters, the spec\'s expressions; repeatable: the first to fire)')
    p.add_argument("--reactions", action="store_true",
                   help="also every joint's reaction and the shaking force and moment at every step "
                        "(classical method, about 0.5 ms a step): columns R_<joint>_x/y/M, F_shake_x/y, M_shake "
                        "and reactions.png")
    p.add_argument("--trace", action="append", default=[], metavar="BODY.POINT",
                   help="draw the path of a body point in poses.png and the GIF (repeatable), e.g. --trace coupler.P")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-gif", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run, writes="folder")
    return p


def _settings(args):
    """Check every option before any work; returns ``(method, backend)``."""
    from ..errors import ReducedMechError
    from ..extras import available, require
    from ..simulate import check_settings

    if args.dt is not None and args.rtol is not None:
        raise ReducedMechError("give --dt (fixed step, rk4) or --rtol (adaptive), not both", source=COMMAND,
                               where="--dt/--rtol", hint="--dt for rk4, --rtol for dop853 or radau")
    method = args.method or ("rk4" if args.rtol is None else "dop853")
    checked(COMMAND, check_settings, args.t_end, dt=args.dt, rtol=args.rtol, method=method)
    if args.frames is not None:
        check_range(COMMAND, "--frames", args.frames, low=1, high=MAX_FRAMES, hint="e.g. --frames 60")
    if args.draw_at is not None:
        if len(args.draw_at) > MAX_DRAWINGS:
            raise ReducedMechError(f"{len(args.draw_at)} instants are too many", source=COMMAND, where="--draw-at",
                                   hint=f"give at most {MAX_DRAWINGS}")
        for t in args.draw_at:
            check_range(COMMAND, "--draw-at", t, low=0.0, high=args.t_end,
                        hint=f"instants within the run, 0 to {args.t_end:g} s")
    check_folder(args.out)
    backend = args.backend or ("c" if available("cffi") else "numpy")
    if backend == "c":
        require("cffi", "c", "simulate --backend c")
    if method != "rk4":
        require("scipy.integrate", "sim", f"simulate --method {method}")
    if not args.no_plots:
        require("matplotlib", "plot", "simulate (its plots; --no-plots skips them)")
        if not args.no_gif:
            require("PIL", "plot", "simulate (its animation; --no-gif skips it)")
    return method, backend


def run(args) -> int:
    import numpy as np

    from ..progress import asked
    from ..simulate import SimulationStopped, simulate

    method, backend = _settings(args)
    mech = load_mechanism(args.spec)
    check_trace(COMMAND, mech, args.trace)
    params, instant = overrides(mech, args.set)
    with asked(not args.quiet):  # the derivation's and the generation's bars too
        traj = simulate(mech, args.t_end, dt=args.dt, rtol=args.rtol, method=method, backend=backend,
                        instant=instant, params=params, progress=not args.quiet, stop_when=args.stop_when,
                        reactions=args.reactions)
    with Outputs(args.out) as out:
        if len(traj.t):
            _write(mech, traj, out, args)
    print(f"{mech.model.name}: {traj.method} ({traj.backend}), {traj.n_steps} steps to t = {traj.t[-1]:.6g} s "
          f"in {traj.cpu_seconds:.3g} s CPU")
    kinds = {d.name: d.kind for d in mech.model.drivers}
    for i, q in enumerate(traj.driver_names):
        x, v, a = traj.coords[-1, i], traj.rates[-1, i], traj.accs[-1, i]
        if kinds[q] == "angle":
            print(f"  {q}: phi = {x:.12g} rad ({math.degrees(x):.9g} deg), omega = {v:.12g} rad/s, "
                  f"eps = {a:.12g} rad/s^2")
        else:
            print(f"  {q}: s = {x:.12g} m, v = {v:.12g} m/s, a = {a:.12g} m/s^2")
    print(f"  max loop-closure residual {np.max(traj.residual):.2e}; max |energy balance error| "
          f"{np.max(np.abs(traj.energy_error)):.2e} (relative)")
    for t_switch, before, after in traj.switches:
        print(f"  chart switch at t = {t_switch:.9g} s: independent coordinates {before} -> {after}")
    if traj.stop_event:
        print(f"  {traj.message}")
    if traj.reactions is not None:
        peaks = traj.reactions.peaks()
        joints = ", ".join(f"{j} {v:.4g} N" for j, v in peaks.items() if j not in ("shaking force", "shaking moment"))
        print(f"  peak joint forces: {joints}; peak shaking force {peaks['shaking force']:.4g} N, "
              f"moment {peaks['shaking moment']:.4g} N m")
    print(out.describe())
    warning = traj.accuracy_warning()
    if traj.status != 0:  # one message: the stop, and what the steps before it were worth
        raise SimulationStopped(traj.message + (f"; before it, {warning}" if warning else ""), traj,
                                source=mech.model.source)
    if warning:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    return 0


def _write(mech, traj, out, args):
    """The trajectory (CSV, NPZ), then the plots and the GIF: each file appears when complete."""
    traj.to_csv(out.path("trajectory.csv"))
    traj.to_npz(out.path("trajectory.npz"))
    if args.no_plots or len(traj.t) < 2:
        return
    from .. import plots

    out.draw("motion.png", plots.plot_motion, traj)
    out.draw("energy.png", plots.plot_energy, traj)
    if traj.reactions is not None:
        out.draw("reactions.png", plots.plot_reactions, traj)
    out.draw("poses.png", plots.draw_poses, mech, traj, instants=args.draw_at, trace=args.trace)
    if not args.no_gif:
        out.draw("animation.gif", plots.animate, mech, traj, frames=args.frames, trace=args.trace,
                 progress=not args.quiet)
