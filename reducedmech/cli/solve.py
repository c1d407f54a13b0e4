"""``reducedmech solve [SPEC] [--set NAME=VALUE ...] [--json]``: the instant's
accelerations by the reduced mechanisms and by the classical method."""

from __future__ import annotations

import json

from ..progress import asked, stage, step
from ._common import load_mechanism, set_parent, spec_parent
from ._overrides import overrides

__all__ = ["add_parser", "run", "payload"]


def add_parser(subparsers):
    p = subparsers.add_parser("solve", parents=[spec_parent(), set_parent()],
                              help="the instant's accelerations by both methods")
    p.add_argument("--json", action="store_true", help="everything as JSON")
    p.set_defaults(run=run)
    return p


def payload(mech, params, instant):
    """``(payload dict, reduced result or None, classical result or None)`` of an instant."""
    eqs = mech.derive()
    with stage("solving", 3):  # drawn when the command line asks (progress.asked), on a terminal
        step("position analysis")
        sol = mech.solve(mech.assemble(instant, params))
    red, cla = sol.reduced, sol.classical
    out = {"spec": mech.model.name, "derive_seconds": eqs.derive_seconds,
           "coords": dict(zip(mech.chain.coord_names, sol.state.coords)),
           "accelerations": dict(sol.accelerations), "accelerations_from": sol.source}
    if sol.singular is not None:
        out["singular"] = {"message": sol.singular.format(), "indicator": sol.singular.indicator,
                           "cond": sol.singular.cond}
    if red is not None:
        out["reduced"] = red.as_dict()
    if cla is not None:
        out["classical"] = {
            "accelerations": {k: float(v) for k, v in cla.accelerations.items()},
            "eps": {k: float(v) for k, v in cla.eps.items()},
            "omega": {k: float(v) for k, v in cla.omega.items()},
            "reactions": {k: [float(c) for c in v] for k, v in cla.reactions.items()},
            "cond": cla.cond,
        }
    if red is not None and cla is not None:
        out["difference"] = {q: abs(red.accelerations[q] - float(cla.accelerations[q])) for q in red.accelerations}
    return out, red, cla


def run(args) -> int:
    mech = load_mechanism(args.spec)
    params, instant = overrides(mech, args.set)
    with asked():  # the derivation's bars, on a terminal
        data, red, cla = payload(mech, params, instant)
    if args.json:
        print(json.dumps(data, indent=2, sort_keys=False))
        return 0
    lines = [f"{mech.model.name}: accelerations of the driving members"]
    if red is None:
        lines.append("  SINGULAR POSE: " + data["singular"]["message"])
        lines.append("  the classical method in absolute coordinates is still regular here; its answer, flagged:")
    if cla is None:
        lines.append("  (the classical method is singular at this pose)")
    if red is not None and red.route == "augmented":
        lines.append("  near a dead centre of the driver coordinates: answered by the augmented equations in all "
                     f"coordinates (estimated relative error {red.error_estimate:.1g})")
    head = "exact (augmented)" if red is not None and red.route == "augmented" else "exact (reduced)"
    lines.append(f"  {'driver':<12} {head:>22} {'eq. (53) alone':>22} {'classical':>22} {'|diff|':>10}")
    for q in mech.model.drivers:
        c = float(cla.accelerations[q.name]) if cla is not None else float("nan")
        if red is not None:
            lines.append(f"  {q.name:<12} {red.accelerations[q.name]:22.15g} {red.eps53[q.name]:22.15g} {c:22.15g} "
                         f"{abs(red.accelerations[q.name] - c):10.2e}")
        else:
            lines.append(f"  {q.name:<12} {'-':>22} {'-':>22} {c:22.15g}")
    if red is not None:
        lines.append("partial reduced mechanisms (mu_q = 1):" if red.reduced_valid else
                     "partial reduced mechanisms (mu_q = 1), NOT to the accuracy bound here (the driver "
                     "coordinates are near a dead centre; NaN where undefined):")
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
