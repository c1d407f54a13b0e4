"""The cycle kernel's pose function: one straight-line C function per pose, generated
from the derivation like the module's ``forward_closed_form``
(:mod:`reducedmech.codegen.closedform`).

``NAME_cycle_pose(x, qd, p, solved, out)`` is the closed-form position analysis (the
guess in ``x``), then at the pose it found exactly what a sweep's summaries read: the
swept driver's ``J*_q`` and driving torque at constant speed ``-(M*_ext,q + M*_in,q)``,
the loop-closure Jacobian's block determinants and squared singularity indicators, and
the transmission joints' line directions. The sines and cosines of the drivers are
computed once, those of the dependent angles come from the closed form's vectors, and
one global CSE runs over all outputs; loads that depend on time are taken at ``t = 0``
(as the kernel's calls of the module take them). ``out`` holds ``J*``, the torque, the ``nblk``
determinants, the ``nblk`` indicators and four direction components per transmission
joint, in that order.

Its guards are those of the closed form (ASSEMBLY_FAILED: a dyad cannot reach, final)
and of the partial reduced mechanism (SINGULAR near a dead centre of the drivers); the
kernel takes its answer only on OK and sends every other status, and a ``J*`` not
positive, to the module's own three calls (position analysis, partial, pose check), so
the columns are theirs to rounding.
"""

from __future__ import annotations

import sympy as sp

__all__ = ["pose_function"]

_TESTS = {"sing": ">= {P}_SING_TOL2", "sing_block": ">= {P}_BLOCK_SING_TOL2", "rdet": ">= {P}_MASS_RDET_TOL",
          "positive": "> 0.0", "reach": ">= -{P}_DYAD_REACH_TOL", "margin": ">= {P}_DYAD_MARGIN_TOL",
          "finite": "* 0.0 == 0.0"}


def _pose_spec(d, driver: int, directions):
    """``(program, spec)`` of the pose function of the derived mechanism ``d``."""
    from ..codegen.closedform import closed_form_of, program_at_closed_form
    from ..codegen.functions import Field, FunctionSpec

    cf = closed_form_of(d)
    jstar = d.partials["Jstar"][driver]
    torque = -(d.partials["Mext"][driver] + d.partials["Min"][driver])
    outs = [jstar, torque, *d.block_dets, *d.singular]
    program, moved = program_at_closed_form(d, cf, outs)
    name = f"partial_{d.driver_names[driver]}_pose"  # a partial's name: its strict guards
    spec = FunctionSpec(name, "", ("x", "qd", "p"),
                        [Field("solved", (len(d.dependent_names),), list(cf.solved), ""),
                         Field("out", (len(outs) + len(directions),), [moved(e) for e in outs]
                               + [moved(e) for e in directions], "")])
    return program, spec


def pose_function(mech, driver: int, directions) -> str:
    """The C source of ``NAME_cycle_pose`` for the swept driver's index ``driver``, with
    the transmission joints' ``directions`` (:func:`reducedmech.design.transmission.direction_exprs`)
    among its outputs; an empty string when not every loop group has a closed form."""
    from ..codegen.closedform import closed_form_of, identifier_table
    from ..codegen.context import _lower_specs
    from ..codegen.context import identifier_table as module_table
    from ..codegen.globalcse import GlobalCSE
    from ..codegen.printers import CMechPrinter

    d = mech.derive().derived
    cf = closed_form_of(d)
    if not cf.groups or not cf.complete:
        return ""
    prefix = d.model.name
    P = prefix.upper()
    program, spec = _pose_spec(d, driver, directions)
    outputs = [sp.sympify(e) for f in spec.fields for e in f.exprs]
    cse = GlobalCSE(program, outputs)
    table = identifier_table(d, program, list(d.params), module_table(d, list(d.params), prefix))
    inputs = {"x": list(d.coords), "qd": list(d.rates), "p": list(d.params)}
    (fn,) = _lower_specs([spec], cse, CMechPrinter(), table, inputs, False, d.time, prefix)
    lines = [f"static int {prefix}_cycle_pose(const double *x, const double *qd, const double *p, double *solved, "
             "double *out)", "{"]
    lines += [f"    (void){g};" for g in fn["unused"]]
    if fn["scalars"]:  # loads that depend on time: the sweep's poses are at t = 0, as the module's calls
        lines += ["    const double t = 0.0;"]
    for g in fn["inputs"]:
        lines += [f"    const double {it['name']} = {g}[{it['index']}];" for it in fn["unpack"][g] if it["used"]]
    for st in fn["statements"]:
        if st["kind"] == "check":
            lines += [f"    if (!({st['name']} {_TESTS[st['test']].format(P=P)})) return {P}_{st['status']};"]
        else:
            lines += [f"    const double {st['name']} = {st['code']};"]
    for f in fn["fields"]:
        lines += [f"    {lv} = {code};" for lv, code in zip(f["lvalues"], f["codes"])]
    lines += [f"    return {P}_OK;", "}"]
    return "\n".join(lines)
