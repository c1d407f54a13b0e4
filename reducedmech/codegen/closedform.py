"""The closed-form position analysis in generated code (docs/method.md section 14).

The kernel ``closed_form`` gives the runtime the dependent coordinates of every loop
group that is a dyad (:mod:`reducedmech.dyads`), on the assembly branch of the guess,
from all coordinates ``x`` (the dependent ones are the guess) and the parameters. Its
status: OK; ASSEMBLY_FAILED where a dyad's links cannot reach, beyond rounding; SINGULAR
where a group is near its dead centre or a value is not finite, and the runtime's Newton
method answers from the guess as before. The coordinates of groups without a closed
form are passed through from the guess (the runtime then runs Newton from there).

The kernel ``forward_closed_form`` is the closed form followed by the driver chart's
accelerations at the pose it found, in one straight-line function: the sines and cosines
of the drivers are computed once, those of the dependent angles come from the closed
form's own vectors (no call of sin or cos). The C runtime's ``forward`` takes it where
every group has a closed form; any status but OK and ASSEMBLY_FAILED sends it back to
the position analysis and the accelerations as before.
"""

import sympy as sp

from ..dyads import closed_form
from ..names import IdentifierTable
from ..program import Program
from ..quantities import GUARDS
from .functions import Field, FunctionSpec, function_specs

__all__ = ["closed_form_of", "closed_form_specs", "forward_specs", "identifier_table", "closed_form_functions",
           "forward_functions"]


def closed_form_of(d):
    """The :class:`~reducedmech.dyads.ClosedForm` of the derived mechanism ``d`` (cached on ``d``)."""
    cache = d.__dict__.setdefault("_closed_form_cache", {})
    if "closed" not in cache:
        cache["closed"] = closed_form(d.chain, list(d.params), taken=[sym.name for sym, _ in d.program.assignments])
    return cache["closed"]


def closed_form_specs(d):
    """``(program, specs, closed)``: the program and the kernel of the closed form of ``d``."""
    cf = closed_form_of(d)
    forms = ", ".join(f"{g.form} ({', '.join(d.dependent_names[c] for c in g.cols)})" for g in cf.groups)
    doc = ("Closed-form position analysis of the loop groups that are dyads, on the assembly branch of the guess "
           f"(the dependent coordinates of x): {forms or 'none'}; "
           + ("every group." if cf.complete else "the other groups keep the guess, for Newton's method.")
           + " Status ASSEMBLY_FAILED: a dyad cannot close; SINGULAR: a group near its dead centre (Newton answers).")
    spec = FunctionSpec("closed_form", doc, ("x", "p"),
                        [Field("solved", (len(d.dependent_names),), list(cf.solved),
                               "the dependent coordinates (closed form, or the guess where a group has none)")])
    return cf.program, [spec], cf


def program_at_closed_form(d, cf, outs):
    """``(program, moved)``: the closed form ``cf``'s program, then the intermediates of
    ``d`` that ``outs`` and every guard need, moved to the closed-form pose (its dependent
    coordinates, and their sines and cosines, from the closed form); ``moved`` moves any
    expression of ``d`` there."""
    trig, at_pose = {}, dict(zip(d.chain.dependent, cf.solved))
    for q, (c, s) in cf.trig.items():
        trig[sp.cos(q)], trig[sp.sin(q)] = c, s

    def moved(e):
        return sp.sympify(e).xreplace(trig).xreplace(at_pose)

    guards = [sym for sym, rec in d.program.records.items() if rec.kind in GUARDS.values()]
    program = Program()
    for sym, e in cf.program.assignments:
        program.assign_as(sym, cf.program.record(sym), e)
    for sym, e in d.program.needed(list(outs) + guards):
        program.assign_as(sym, d.program.record(sym), moved(e))
    return program, moved


def forward_specs(d):
    """``(program, specs)``: the program and the kernel ``forward_closed_form`` of ``d``:
    the closed form's program, then the driver chart's intermediates that the
    accelerations and their guards need, at the closed-form pose."""
    cf = closed_form_of(d)
    chart = next(spec for spec in function_specs(d) if spec.name == "accelerations_driver_chart")
    program, moved = program_at_closed_form(d, cf, [e for f in chart.fields for e in f.exprs])
    doc = ("Forward dynamics from the drivers in one function: the closed-form position analysis (as closed_form, "
           "from the guess in x) and the exact accelerations of the driver chart at that pose (as "
           "accelerations_driver_chart), its dependent angles' sines and cosines from the closed form.")
    spec = FunctionSpec("forward_closed_form", doc, ("x", "qd", "p"),
                        [Field("solved", (len(d.dependent_names),), list(cf.solved), "the dependent coordinates"),
                         *[Field(f.name, f.shape, [moved(e) for e in f.exprs], f.doc) for f in chart.fields]])
    return program, [spec]


def identifier_table(d, program, params, base):
    """The identifiers of the closed-form kernel: the module's for the parameters and the
    coordinates (``base``), then the program's intermediates."""
    table = IdentifierTable(prefixes=base.prefixes)
    table.pin(d.time, "t")
    for sym in list(params) + list(d.coords) + list(d.rates):
        table.add(sym, base[sym])
    own = []
    for sym, _ in program.assignments:
        if sym in base:  # an intermediate of the module's derivation keeps its identifier
            table.add(sym, base[sym])
        else:
            own.append(sym)
    for sym in own:
        table.add(sym)
    return table


def closed_form_functions(d, fold, printer, base, prefix, scalar_printer=None):
    """The closed-form position analysis's kernel (:mod:`~reducedmech.codegen.closedform`),
    from its own program and CSE; its checks are the dyads' (reach, dead centre, finite)."""
    from .context import _lower_specs, _number, fold_program
    from .globalcse import GlobalCSE as _GlobalCSE

    cache = d.__dict__.setdefault("_cse_cache", {})
    key = ("closed_form", fold)
    program, specs, _ = closed_form_specs(d)
    params = list(d.params[:len(d.params) - len(d.mu)])
    if key not in cache:
        values = {p: _number(d.param_defaults[p.name]) for p in params} if fold else {}
        folded, subs = fold_program(program, values)
        outputs = [sp.sympify(e).xreplace(subs) for spec in specs for f in spec.fields for e in f.exprs]
        cache[key] = _GlobalCSE(folded, outputs)
    table = identifier_table(d, program, params, base)
    inputs = {"x": list(d.coords), "p": [] if fold else params}
    return _lower_specs(specs, cache[key], printer, table, inputs, fold, None, prefix, scalar_printer=scalar_printer)


def forward_functions(d, fold, printer, base, prefix, scalar_printer=None):
    """The kernel ``forward_closed_form`` (:func:`~reducedmech.codegen.closedform.forward_specs`):
    the closed form and the driver chart's accelerations in one function, with the
    guards of both."""
    from .context import _lower_specs, _number, fold_program
    from .globalcse import GlobalCSE as _GlobalCSE

    cache = d.__dict__.setdefault("_cse_cache", {})
    key = ("forward_closed_form", fold)
    program, specs = forward_specs(d)
    if key not in cache:
        values = {}
        if fold:
            values = {p: _number(d.param_defaults[p.name]) for p in d.params}
            values.update({m: sp.Integer(1) for m in d.mu})
        folded, subs = fold_program(program, values)
        outputs = [sp.sympify(e).xreplace(subs) for spec in specs for f in spec.fields for e in f.exprs]
        cache[key] = (_GlobalCSE(folded, outputs), any(d.time in e.free_symbols for _, e in folded.assignments)
                      or any(d.time in sp.sympify(e).free_symbols for e in outputs))
    cse, time_dependent = cache[key]
    table = identifier_table(d, program, list(d.params), base)
    inputs = {"x": list(d.coords), "qd": list(d.rates), "p": [] if fold else list(d.params)}
    return _lower_specs(specs, cse, printer, table, inputs, fold, d.time if time_dependent else None, prefix,
                        scalar_printer=scalar_printer)
