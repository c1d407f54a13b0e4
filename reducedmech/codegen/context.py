"""Turn a :class:`~reducedmech.dynamics.DerivedMechanism` into plain render data.

The one-way flow is symbols -> plain data -> text: this module does all the symbolic
work (folding, common-subexpression elimination, printing) and hands the templates
strings, numbers and lists only.
"""

import itertools
from pathlib import Path

import sympy as sp

from .. import tolerances
from ..names import MATH_ALIASES, IdentifierTable
from ..progress import part, step
from ..quantities import GUARDS, Kind
from .closedform import closed_form_functions, closed_form_of, forward_functions
from .escape import ESCAPERS, c_string_literal
from .functions import Field, FunctionSpec, function_specs
from .globalcse import GlobalCSE
from .printers import MathMechPrinter
from .signatures import (
    MECHANISM_FIELDS,
    RETURNED,
    RUNTIME_API,
    RUNTIME_ENTRIES,
    RUNTIME_KERNELS,
    Arg,
    c_prototype,
    c_struct,
)
from .split import split_function

__all__ = ["Field", "FunctionSpec", "function_specs", "build_context", "fold_program", "interface", "STATUS",
           "TOLERANCES", "RUNTIME_PREFIXES"]

STATUS = {"OK": 0, "SINGULAR": 1, "NO_INERTIA": 2, "ASSEMBLY_FAILED": 3, "BRANCH": 5}

#: The tolerances a generated module carries (values from :mod:`reducedmech.tolerances`):
#: (name, comment, whether a C build may override the macro).
TOLERANCES = (
    ("SINGULAR_TOL", "The driver chart's accelerations and reduced quantities hand over (status SINGULAR) when a "
                     "Jacobian block's det^2 / prod |column|^2 < SINGULAR_TOL^2.", True),
    ("BLOCK_SINGULAR_TOL", "The other kernels (Newton step, influence coefficients, velocities, energy, inverse "
                           "dynamics) report a block singular only below this indicator.", True),
    ("MASS_RDET_TOL", "Near-singular also when the mass matrix in driver coordinates, equilibrated to a unit "
                      "diagonal, has a determinant below this.", True),
    ("RESIDUAL_TOL", "The loops close when every residual is at most RESIDUAL_TOL times the length scale "
                     "(the largest point coordinate): the acceptance test of reducedmech's own position analysis.",
     False),
    ("NEWTON_STOP_TOL", "Newton stops once the residual's norm is at most NEWTON_STOP_TOL times the length scale, "
                        "or once the error left by a quadratically converging step is below it.", False),
    ("STEP_TOL", "Newton stops once its step is at most STEP_TOL (1 + max |x|).", False),
    ("MAX_ANGLE_STEP", "Newton's angle steps are limited to this [rad]: Newton stays on the guesses' branch.", False),
    ("NEWTON_MAX_ITER", "At most this many Newton iterations.", False),
    ("ACCURACY_BOUND", "Status OK: the driver and body accelerations are within this relative error "
                       "(normwise) of the exact answer for the inputs as received.", False),
    ("UNIT_ROUNDOFF", "The relative rounding error of one double operation (2^-53).", False),
    ("AUGMENTED_ERROR_FACTOR", "The augmented route's solve loses up to AUGMENTED_ERROR_FACTOR u cond of its "
                               "equilibrated system (the error estimate behind its status OK).", False),
    ("RK4_SWITCH_COND", "simulate_rk4 leaves the drivers' chart for all coordinates once the condition number "
                        "of its (column-equilibrated) dependent block passes this.", False),
    ("RETURN_COND", "simulate_rk4 goes back to the drivers' chart once that condition number is below this.", False),
    ("DYAD_REACH_TOL", "The closed-form position analysis reports ASSEMBLY_FAILED where a dyad's 1 - (C/hypot(A, B))^2 "
                       "is below -DYAD_REACH_TOL: its links cannot reach, beyond rounding.", False),
    ("DYAD_MARGIN_TOL", "Newton's method, not the closed form, answers where a dyad's sqrt(1 - (C/hypot(A, B))^2) is "
                        "below this: near the dead centre of the group.", False),
)

#: The functions whose status OK states the accuracy bound: their block indicators are
#: tested against SINGULAR_TOL (the others against BLOCK_SINGULAR_TOL).
STRICT_FUNCTIONS = frozenset({"accelerations_driver_chart", "reduced", "forward_closed_form"})


def _strict(name):
    return name in STRICT_FUNCTIONS or name.startswith("partial_")


#: Identifier beginnings of the static runtime (its functions, types and macros) and of
#: the generated module's private names (``_MECHANISM``, ``_rt_<kernel>``, the one-state
#: bodies ``_<function>_1``): no quantity of a generated module takes one.
RUNTIME_PREFIXES = ("reducedmech_", "REDUCEDMECH_", "_")


def fold_program(program, values):
    """A copy of ``program`` with the parameters replaced by numbers.

    Intermediates that become numbers (a term of a massless link, of absent gravity, a
    scale ``mu_q = 1``) are substituted forward, so folded code carries no term that is
    zero for the scene. The symbols that remain keep their records.
    """
    subs = dict(values)
    out = program.copy_empty()
    for sym, expr in program.assignments:
        e = expr.xreplace(subs)
        if e.is_number:
            subs[sym] = e
        else:
            out.assign_as(sym, program.record(sym), e)
    return out, subs


def _number(v):
    v = float(v)
    return sp.Integer(int(v)) if v == int(v) and abs(v) < 2**53 else sp.Float(repr(v), 17)


#: How a guard quantity is tested in the generated code, and the status it gives.
_CHECKS = {
    Kind.BLOCK_INDICATOR: ("sing", "SINGULAR"),
    Kind.MASS_RDET: ("rdet", "SINGULAR"),
    Kind.MASS_DET: ("positive", "NO_INERTIA"),
    Kind.JSTAR: ("positive", "NO_INERTIA"),
    Kind.DYAD_REACH: ("reach", "ASSEMBLY_FAILED"),
    Kind.DYAD_MARGIN: ("margin", "SINGULAR"),
    Kind.DYAD_BRANCH: ("finite", "SINGULAR"),
    Kind.CLOSED_COORD: ("finite", "SINGULAR"),
}


def _guards(cse, needed):
    """The guard symbols that the quantities in ``needed`` call for (by record kind)."""
    out, asked = [], set()
    for sym in needed:
        rec = cse.program.record(sym)
        if rec is None or rec.kind not in GUARDS or (GUARDS[rec.kind], rec.driver) in asked:
            continue
        asked.add((GUARDS[rec.kind], rec.driver))  # the same guards again add nothing
        out += [g for g, grec in cse.guards.get(GUARDS[rec.kind], ())
                if grec.kind is not Kind.JSTAR or grec.driver == rec.driver]
    return list(dict.fromkeys(out))


def _lower(cse, out_index, printer, table):
    """Print one function from the global CSE: returns (statements, outputs, op count,
    used symbols, the identifiers each output reads). Each statement lists the
    identifiers it reads (``uses``), for splitting a long function
    (:mod:`~reducedmech.codegen.split`)."""
    outs = [cse.outputs[k] for k in out_index]
    needed = cse.needed(outs)
    guards = _guards(cse, needed)
    if guards:
        needed = cse.needed(outs + guards)
    temps = {}
    for sym in needed:
        if cse.is_temp(sym):
            temps[sym] = f"t{len(temps)}"
    ident = {**table.mapping(), **temps}
    printer.identifiers = ident
    statements = []
    used = set()
    for sym in needed:
        reads = cse.reads(sym)
        used |= reads
        name = temps[sym] if cse.is_temp(sym) else table[sym]
        statements.append({"kind": "tmp" if cse.is_temp(sym) else "named", "name": name,
                           "code": cse.printed(printer, sym, temps),
                           "uses": [] if cse.defs[sym].is_Number else sorted(ident[x] for x in reads if x in ident)})
        rec = cse.program.record(sym)
        if rec is not None and rec.kind in _CHECKS:
            test, status = _CHECKS[rec.kind]
            statements.append({"kind": "check", "name": name, "status": status, "test": test, "uses": [name]})
    for e in outs:
        used |= e.free_symbols
    out_codes = [cse.printed_output(printer, e) for e in outs]
    ops = sum(cse.ops(sym) for sym in needed) + sum(cse.output_ops(e) for e in outs)
    return statements, out_codes, int(ops), used, [_reads(e, ident) for e in outs]


def _reads(expr, ident):
    """The identifiers ``expr`` reads, sorted."""
    if expr.is_Number:
        return []
    return sorted(ident[x] for x in expr.free_symbols if x in ident)


def _lvalues(field, struct):
    """C lvalues of a field's entries: ``out->mu[1][2]`` in a struct, ``acc[3]`` in an array."""
    if struct:
        if field.shape == ():
            return [f"out->{field.name}"]
        return [f"out->{field.name}" + "".join(f"[{i}]" for i in idx)
                for idx in itertools.product(*[range(n) for n in field.shape])]
    return [f"{field.name}[{i}]" for i in range(len(field.exprs))]


def identifier_table(derived, params, prefix):
    """The identifiers of one generated module: parameters first (they keep their spec
    names where they can), then the scales, coordinates, rates, inputs and every
    intermediate in program order."""
    d = derived
    table = IdentifierTable(prefixes=(prefix + "_", prefix.upper() + "_", *RUNTIME_PREFIXES))
    table.pin(d.time, "t")  # the functions' time argument
    for sym in list(params) + list(d.coords) + list(d.rates) + list(d.qdd):
        table.add(sym)
    for sym, _ in d.program.assignments:
        table.add(sym)
    return table


def _is_bundled(model):
    from ..spec import BUNDLED, bundled_spec

    return model.name in BUNDLED and Path(model.source).resolve() == Path(bundled_spec(model.name)).resolve()


def interface(context):
    """The generated module's interface as plain data (written beside the C code as
    JSON): sizes, parameters, the output structs and every function's arguments (name
    and kind, :mod:`~reducedmech.codegen.signatures`) and outputs. Loaders read this,
    never the header text."""
    c = context
    functions = {}
    for f in c["functions"] + c["entries"]:
        functions[f["name"]] = {
            "returns": f["returns"], "args": f["args"], "runtime": f["runtime"],
            "inputs": [a["name"] for a in f["args"] if a["kind"] == "in"],
            "scalars": [a["name"] for a in f["args"] if a["kind"] == "scalar"],
            "struct": f.get("struct"),
            "outputs": [{"name": o["name"], "shape": o["shape"]} for o in f["output_shapes"]],
            "unused": f["unused"], "ops": f.get("ops")}
    return {
        "name": c["name"], "mechanism": c["mechanism"], "spec_hash": c["spec_hash"], "folded": c["fold"],
        "time_dependent": c["time_dependent"], "runtime_api": c["runtime_api"], "runtime_file": c["runtime_file"],
        "sizes": c["sizes"],
        "coordinates": c["coords"], "drivers": c["drivers"], "dependent": c["dependent"], "bodies": c["bodies"],
        "parameters": [{"name": p["name"], "identifier": p["ident"], "default": float(p["default"])}
                       for p in c["params"]] if not c["fold"] else [],
        "status": c["status"],
        "structs": c["structs"],
        "functions": functions,
    }


def _arg(a, **extra):
    """An argument as plain data (its NumPy default, if any, under ``default``)."""
    out = {"name": a.name, "kind": a.kind}
    if a.default is not None:
        out["default"] = a.default
    out.update(extra)
    return out


def _py_params(args):
    """A NumPy function's parameter list: its inputs (outputs are returned), with defaults."""
    return ", ".join(a["name"] + (f"={a['default']}" if a.get("default") else "") for a in args
                     if a["kind"] not in RETURNED)


#: What the runtime is passed for an argument the module does not have.
_ABSENT = {"c": {"p": "NULL", "p_stride": "0", "t": "0.0"}, "numpy": {"p": "None", "p_stride": "0", "t": "0.0"}}


def _entries(target, prefix, fold, time_dependent, sizes, fmt):
    """The entry points that call the runtime (:data:`RUNTIME_ENTRIES`) for one target."""
    restrict = prefix.upper() + "_RESTRICT"
    mech = f"&{prefix}_mechanism" if target == "c" else "_MECHANISM"
    out = []
    for e in RUNTIME_ENTRIES:
        if target not in e.targets:
            continue
        args, call = [], [mech]
        for a in e.args:
            if target not in a.targets:
                continue
            if (a.name in ("p", "p_stride") and fold) or (a.name == "t" and not time_dependent):
                call.append(_ABSENT[target][a.name])
                continue
            args.append(_arg(a))
            if target == "c" or a.kind not in RETURNED:
                call.append(a.name)
        if e.work and target == "c":
            call.append("work")
        shapes = [{"name": a.name, "shape": [sizes.get(n, n) for n in a.shape]} for a in e.args
                  if a.kind in RETURNED and target in a.targets]
        out.append({
            "name": e.name, "returns": e.c_returns if target == "c" else "tuple", "args": args, "runtime": True,
            "doc": (e.c_doc if target == "c" else e.py_doc).format(**fmt), "call": call, "work": e.work,
            "py_returns": list(e.returns), "output_shapes": shapes, "unused": [],
            "c_prototype": c_prototype(prefix, e.name, e.c_returns, args, restrict),
            "py_params": _py_params(args)})
    return out


def _adapters(target, prefix, functions):
    """The kernels as the runtime calls them (:data:`RUNTIME_KERNELS`): the uniform
    arguments, those the kernel does not take (marked unused) and the kernel's call."""
    by_name = {f["name"]: f for f in functions}
    out = []
    for name, uniform in RUNTIME_KERNELS.items():
        kernel = [a["name"] for a in by_name[name]["args"] if target == "c" or a["kind"] not in RETURNED]
        names = [a.name for a in uniform if target == "c" or a.kind not in RETURNED]
        if not set(kernel) <= set(names):
            raise AssertionError(f"{name} takes {kernel}: the runtime passes {names}")
        args = [_arg(a) for a in uniform]
        out.append({"name": name, "args": args, "call": kernel, "unused": [n for n in names if n not in kernel],
                    "c_prototype": c_prototype(prefix, "rt_" + name, "int", args),
                    "py_params": ", ".join(names)})
    return out


def _mechanism_fields(target, prefix, sizes):
    """The runtime's mechanism table: (field, the module's expression for it)."""
    up = prefix.upper()
    out = []
    for field, source in MECHANISM_FIELDS:
        kind, _, what = source.partition(":")
        if kind == "kernel":
            value = f"{prefix}_rt_{field}" if target == "c" else f"_rt_{field}"
        elif kind == "dep_is_angle":
            value = f"{prefix}_dep_is_angle" if target == "c" else "_DEP_IS_ANGLE"
        elif kind == "size":
            value = f"{up}_N_{what.upper()}" if target == "c" else str(sizes[what])
        elif kind == "tol":
            value = f"{up}_{what}" if target == "c" else what
        else:
            value = f"{up}_{what}" if target == "c" else f"STATUS_{what}"
        out.append({"field": field, "value": value})
    return out


def _lower_specs(specs, cse, printer, table, inputs_all, fold, time, prefix, checks=True, scalar_printer=None):
    """The render data of the functions ``specs``, lowered from one global CSE
    (``time``: the time symbol when the program reads it, else None; ``checks``: keep
    the guards' status checks)."""
    functions = []
    k0 = 0
    for spec in specs:
        part(len(functions), len(specs), spec.name)
        n_out = sum(len(f.exprs) for f in spec.fields)
        statements, codes, ops, used, reads = _lower(cse, range(k0, k0 + n_out), printer, table)
        scalar = None
        if scalar_printer is not None:  # the NumPy module's one-state path: the same program on floats
            st1, codes1, _, _, _ = _lower(cse, range(k0, k0 + n_out), scalar_printer, table)
            scalar = {"statements": st1 if checks else [st for st in st1 if st["kind"] != "check"], "codes": codes1}
        if not checks:
            statements = [st for st in statements if st["kind"] != "check"]
        elif not _strict(spec.name):  # no accuracy bound stated: singular blocks only
            statements = [{**st, "test": "sing_block"} if st["kind"] == "check" and st["test"] == "sing" else st
                          for st in statements]
            if scalar is not None:
                scalar["statements"] = [{**st, "test": "sing_block"} if st["kind"] == "check" and st["test"] == "sing"
                                        else st for st in scalar["statements"]]
        k0 += n_out
        uses_time = time is not None and time in used
        fields, k = [], 0
        for f in spec.fields:
            n = len(f.exprs)
            fields.append({"name": f.name, "shape": list(f.shape), "size": n, "doc": f.doc,
                           "codes": codes[k:k + n], "scalar": f.shape == (),
                           "lvalues": _lvalues(f, spec.struct is not None)})
            k += n
        inputs = [g for g in spec.inputs if not (g == "p" and fold)]
        unpack = {g: [{"name": table[sym], "index": i, "used": sym in used} for i, sym in enumerate(inputs_all[g])]
                  for g in inputs}
        # Every function of a kind keeps one signature; what it does not read is marked unused.
        unused = [g for g in inputs if not any(it["used"] for it in unpack[g])]
        if spec.struct is None:
            unused += [f["name"] for f in fields if f["size"] == 0]
        scalars = ["t"] if uses_time else []
        args = ([_arg(Arg(g, "in", "DEFAULTS" if g == "p" else None)) for g in inputs]
                + [_arg(Arg(sc, "scalar", "0.0")) for sc in scalars]
                + ([_arg(Arg("out", "struct"), struct=spec.struct)] if spec.struct
                   else [_arg(Arg(f.name, "out")) for f in spec.fields]))
        functions.append({
            "name": spec.name, "doc": spec.doc, "inputs": inputs, "scalars": scalars,
            "args": args, "returns": "int", "runtime": False,
            "c_prototype": c_prototype(prefix, spec.name, "int", args, prefix.upper() + "_RESTRICT"),
            "py_params": _py_params(args),
            "unpack": unpack, "statements": statements, "fields": fields, "ops": ops, "struct": spec.struct,
            "scalar": scalar,
            "checks": [st for st in statements if st["kind"] == "check"],
            "unused": unused,
            "outputs": [f.name for f in spec.fields],
            "output_shapes": [{"name": f.name, "shape": list(f.shape)} for f in spec.fields],
            "split": split_function(prefix, spec.name, statements, fields, unpack, inputs, scalars, spec.struct,
                                    reads),
        })
    return functions


def _augmented_functions(d, fold, printer, base, prefix, scalar_printer=None):
    """The augmented route's kernels (:mod:`~reducedmech.codegen.augmented`), from the
    tree's own program and CSE. Massless links are fine there: no guard is checked."""
    from .augmented import augmented_specs
    from .augmented import identifier_table as augmented_table

    cache = d.__dict__.setdefault("_cse_cache", {})
    key = ("augmented", fold)
    program, specs, inputs, scales, dm = augmented_specs(d)
    if key not in cache:
        values = {mu: sp.Integer(1) for mu in scales}
        if fold:
            values.update({p: _number(d.param_defaults[p.name]) for p in inputs["p"]})
        folded, subs = fold_program(program, values)
        outputs = [sp.sympify(e).xreplace(subs) for spec in specs for f in spec.fields for e in f.exprs]
        cache[key] = (GlobalCSE(folded, outputs), any(d.time in e.free_symbols for _, e in folded.assignments)
                      or any(d.time in sp.sympify(e).free_symbols for e in outputs))
    cse, time_dependent = cache[key]
    table = augmented_table(d, dm, inputs["p"], inputs["xd"], prefix, base)
    inputs = {**inputs, "p": [] if fold else inputs["p"]}
    return _lower_specs(specs, cse, printer, table, inputs, fold, d.time if time_dependent else None, prefix,
                        checks=False, scalar_printer=scalar_printer)


def build_context(derived, target, printer, fold=False):
    """The render context of one target ("numpy" or "c"): plain data only."""
    d = derived
    model = d.model
    program = d.program
    subs = {}
    params = list(d.params)
    if fold:
        values = {p: _number(d.param_defaults[p.name]) for p in d.params}
        values.update({m: sp.Integer(1) for m in d.mu})
        program, subs = fold_program(program, values)
        params = []
    prefix = model.name + ("_folded" if fold else "")
    escape = ESCAPERS[target]
    table = identifier_table(d, list(d.params), prefix)
    inputs_all = {"x": list(d.coords), "qd": list(d.rates), "qdd": list(d.qdd), "p": params}
    time_dependent = any(d.time in e.free_symbols for _, e in program.assignments)
    step(f"{target}: function specs")
    specs = function_specs(d)
    cache = d.__dict__.setdefault("_cse_cache", {})
    step(f"{target}: common subexpressions")
    if fold not in cache:
        outputs = [sp.sympify(e).xreplace(subs) for spec in specs for f in spec.fields for e in f.exprs]
        cache[fold] = GlobalCSE(program, outputs)
    scalar_printer = MathMechPrinter() if target == "numpy" else None
    step(f"{target}: functions")
    functions = _lower_specs(specs, cache[fold], printer, table, inputs_all, fold,
                             d.time if time_dependent else None, prefix, scalar_printer=scalar_printer)
    step(f"{target}: augmented route")
    functions += _augmented_functions(d, fold, printer, table, prefix, scalar_printer)
    step(f"{target}: closed forms")
    functions += closed_form_functions(d, fold, printer, table, prefix, scalar_printer)
    step(f"{target}: forward")
    functions += forward_functions(d, fold, printer, table, prefix, scalar_printer)
    # The runtime (forward, batches, RK4) takes t when the accelerations read it.
    time_dependent = any(f["name"] in ("accelerations_driver_chart", "augmented") and f["scalars"] for f in functions)
    dep_angle = [1 if n in model.bodies else 0 for n in d.dependent_names]
    spec_file = model.source.replace("\\", "/").split("/")[-1]
    spec_arg = model.name if _is_bundled(model) else spec_file
    command = (f"reducedmech generate {spec_arg} --target {target}" + (" --fold" if fold else "") + " --out .")
    renamed = [(p.name, table[p]) for p in d.params if table[p] != p.name]
    closed = closed_form_of(d)
    sizes = {"coords": len(d.coords), "drivers": len(d.driver_names), "dependent": len(d.dependent_names),
             "bodies": len(d.body_names), "params": 0 if fold else len(d.params), "residual": d.chain.n_rows,
             "blocks": len(d.block_dets), "closed_groups": len(closed.groups),
             "closed_complete": int(closed.complete)}
    structs = {}
    for f in functions:
        if f["struct"] and f["struct"] not in structs:
            structs[f["struct"]] = f["output_shapes"]
    fmt = {"n_coords": sizes["coords"], "n_drivers": sizes["drivers"], "n_dep": sizes["dependent"],
           "dependent": ", ".join(d.dependent_names), "PREFIX": prefix.upper()}
    from .render import TARGETS

    return {
        "target": target,
        "name": prefix,
        "mechanism": model.name,
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "description": escape(model.description) if model.description else "",
        "description_lines": escape(model.description).split("\n") if model.description else [],
        "spec_file": escape(spec_file),
        "spec_hash": model.spec_hash,
        "fold": fold,
        "command": escape(command),
        "coords": [table[c] for c in d.coords],
        "coord_names": list(d.chain.coord_names),
        "rates": [table[r] for r in d.rates],
        "drivers": list(d.driver_names),
        "dependent": list(d.dependent_names),
        "dep_is_angle": dep_angle,
        "bodies": list(d.body_names),
        "params": [{"name": p.name, "ident": table[p], "default": repr(float(d.param_defaults[p.name])),
                    "unit": ""} for p in d.params],
        "renamed": renamed,
        "sizes": sizes,
        "n_coords": sizes["coords"], "n_drivers": sizes["drivers"], "n_dep": sizes["dependent"],
        "n_bodies": sizes["bodies"], "n_params": len(d.params), "n_rows": sizes["residual"],
        "n_blocks": sizes["blocks"],
        "time_dependent": time_dependent,
        "status": STATUS,
        "tolerances": [{"name": name, "value": repr(getattr(tolerances, name)), "doc": doc, "override": override}
                       for name, doc, override in TOLERANCES],
        "functions": functions,
        "structs": structs,
        "c_structs": [c_struct(prefix, name, fields) for name, fields in structs.items()],
        "entries": _entries(target, prefix, fold, time_dependent, sizes, fmt),
        "adapters": _adapters(target, prefix, functions),
        "mechanism_fields": _mechanism_fields(target, prefix, sizes),
        "runtime_api": RUNTIME_API,
        "math_aliases": list(MATH_ALIASES),
        # the CPython extension's call signatures and its name strings (C literals)
        "p_arg": "" if fold else ", p=None", "t_arg": ", t=0.0" if time_dependent else "",
        "p_pos": "" if fold else "p, ", "t_pos": "t, " if time_dependent else "",
        "c_literals": {"coords": [c_string_literal(str(n)) for n in d.chain.coord_names],
                       "drivers": [c_string_literal(n) for n in d.driver_names],
                       "bodies": [c_string_literal(n) for n in d.body_names]},
        "runtime_file": TARGETS[target].runtime[1],
        "ops": {f["name"]: f["ops"] for f in functions},
    }
