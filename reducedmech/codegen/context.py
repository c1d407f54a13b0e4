"""Turn a :class:`~reducedmech.dynamics.DerivedMechanism` into plain render data.

The one-way flow is symbols -> plain data -> text: this module does all the symbolic
work (folding, common-subexpression elimination, printing) and hands the templates
strings, numbers and lists only.
"""

import re
from dataclasses import dataclass

import sympy as sp

from .. import __version__
from ..kinematics import MASS_RDET_TOL, SINGULAR_TOL
from ..program import Program

__all__ = ["Field", "FunctionSpec", "function_specs", "build_context", "fold_program"]

STATUS = {"OK": 0, "SINGULAR": 1, "NO_INERTIA": 2, "ASSEMBLY_FAILED": 3, "BAD_INPUT": 4, "BRANCH": 5}


@dataclass
class Field:
    """One output of a generated function: a name, a shape and its entries (row-major)."""

    name: str
    shape: tuple
    exprs: list
    doc: str


@dataclass
class FunctionSpec:
    name: str
    doc: str
    inputs: tuple  # subset of ("x", "qd", "p")
    fields: list
    struct: str | None = None  # C: outputs through one struct pointer


def function_specs(d):
    """The straight-line functions generated for every mechanism (method.md 1-6)."""
    s, nb, m = len(d.driver_names), len(d.body_names), len(d.dependent_names)
    drv, bodies, dep = d.driver_names, d.body_names, d.dependent_names
    ch = d.chain
    specs = []
    specs.append(FunctionSpec("residual", "Loop-closure residual Phi(x) [m, rad].", ("x", "p"),
                              [Field("phi", (ch.n_rows,), list(ch.Phi), "loop-closure residual, one row per chord-joint equation")]))
    specs.append(FunctionSpec("jacobian", "Loop-closure Jacobian Phi_d = dPhi/dx_dep (row-major).", ("x", "p"),
                              [Field("jac", (ch.n_rows, m), list(ch.Phi_d), "dPhi/dx_dep, row-major")]))
    newton = d.newton_step
    specs.append(FunctionSpec("newton_step", "One Newton step dx_dep = -Phi_d^-1 Phi (block-wise, pivot-free).",
                              ("x", "p"), [Field("step", (m,), list(newton), "Newton correction of the dependent coordinates"),
                                           Field("resid", (), [d.residual_norm], "sum of the squared loop-closure residuals [m^2]"),
                                           Field("scale", (), [d.length_scale], "length scale of the spec's geometry [m]")]))
    specs.append(FunctionSpec("pose_check", "The loop-closure Jacobian's blocks at a pose: determinants (a sign "
                              "change means another assembly branch), squared singularity indicators, and the "
                              "residual and length scale of the loop closure.", ("x", "p"),
                              [Field("dets", (len(d.block_dets),), list(d.block_dets), "determinants of the Jacobian's blocks"),
                               Field("sing", (len(d.singular),), list(d.singular),
                                     "squared singularity indicators det^2 / prod |column|^2 (0: dead centre)"),
                               Field("resid", (), [d.residual_norm], "sum of the squared loop-closure residuals [m^2]"),
                               Field("scale", (), [d.length_scale], "length scale of the spec's geometry [m]")]))
    specs.append(FunctionSpec("influence", "Influence coefficients K[j, q] = d(x_j)/d(phi_q), eq. (5)-(7).", ("x", "p"),
                              [Field("K", (m, s), [d.K[(j, q)] for j in dep for q in drv], "dependent x driver, row-major")]))
    Hfull = []
    for j in dep:
        for q in range(s):
            for r in range(s):
                a, b = min(q, r), max(q, r)
                Hfull.append(d.H[(j, drv[a], drv[b])])
    specs.append(FunctionSpec("second_partials", "Second partials H[j, q, r] = d2(x_j)/(dphi_q dphi_r), mixed ones included.",
                              ("x", "p"), [Field("H", (m, s, s), Hfull, "dependent x driver x driver")]))
    specs.append(FunctionSpec("velocities", "Velocity analysis: every coordinate's rate and every body's angular velocity.",
                              ("x", "qd", "p"), [Field("xd", (len(d.coords),), list(d.coord_rates), "coordinate rates"),
                                                 Field("omega", (nb,), [d.omega[b] for b in bodies], "body angular velocities [rad/s]")]))
    for q, name in enumerate(drv):
        specs.append(FunctionSpec(
            f"partial_{name}",
            f"Partial reduced mechanism {q + 1} (driver {name}; the other drivers blocked): "
            "reduction factors mu_{j,q} (eq. 3, 24), J*_q (eq. 48), M*_ext,q (eq. 33), M*_in,omega,q (eq. 34, 46), "
            "and eps_q by the paper's decoupled eq. (53).",
            ("x", "qd", "p"),
            [Field("mu", (nb,), [d.mu_body[(b, name)] for b in bodies], "reduction factors mu_{j,q} of every body"),
             Field("Jstar", (), [d.partials["Jstar"][q]], "reduced moment of inertia J*_q"),
             Field("Mext", (), [d.partials["Mext"][q]], "reduced moment of the external forces"),
             Field("Min", (), [d.partials["Min"][q]], "reduced moment of the primary inertial forces"),
             Field("eps53", (), [d.partials["eps53"][q]], "acceleration of the driver by eq. (53) alone")],
            struct="partial"))
    Jmix = []
    coup = []
    for q in range(s):
        for r in range(s):
            if q == r:
                Jmix.append(d.partials["Jstar"][q])
                coup.append(sp.Integer(1))
            else:
                key = (drv[min(q, r)], drv[max(q, r)])
                Jmix.append(d.partials["Jmix"][key])
                coup.append(d.partials["coupling"][key])
    specs.append(FunctionSpec(
        "reduced", "Every partial reduced mechanism, the mixed reduced inertias, the coupling ratios and the exact accelerations.",
        ("x", "qd", "p"),
        [Field("mu", (s, nb), [d.mu_body[(b, q)] for q in drv for b in bodies], "mu_{j,q}: driver x body"),
         Field("Jstar", (s,), list(d.partials["Jstar"]), "J*_q"),
         Field("Mext", (s,), list(d.partials["Mext"]), "M*_ext,q"),
         Field("Min", (s,), list(d.partials["Min"]), "M*_in,omega,q"),
         Field("eps53", (s,), list(d.partials["eps53"]), "eq. (53) accelerations"),
         Field("Jmix", (s, s), Jmix, "mixed reduced inertias J*_{q,r} (J*_q on the diagonal)"),
         Field("coupling", (s, s), coup, "coupling ratios |M_qr|/sqrt(M_qq M_rr) (1 on the diagonal)"),
         Field("acc", (s,), list(d.acc), "exact driver accelerations"),
         Field("omega", (nb,), [d.omega[b] for b in bodies], "body angular velocities"),
         Field("eps", (nb,), [d.eps[b] for b in bodies], "body angular accelerations (exact)")],
        struct="reduced"))
    specs.append(FunctionSpec(
        "inverse_dynamics", "Inverse dynamics: the driving moments (forces, for sliders) that the prescribed "
        "driver accelerations qdd need, beyond the spec's loads: tau = M qdd - Q - Q_in (eq. 41-46).",
        ("x", "qd", "qdd", "p"), [Field("tau", (s,), list(d.tau), "driving moments or forces [N m or N]")]))
    specs.append(FunctionSpec(
        "energy", "Kinetic energy T, potential energy V (gravity, springs) and the power of the "
        "non-conservative loads: dT/dt + dV/dt = power along the motion.", ("x", "qd", "p"),
        [Field("T", (), [d.kinetic], "kinetic energy [J]"), Field("V", (), [d.potential], "potential energy [J]"),
         Field("power", (), [d.power_nc], "power of the non-conservative loads [W]")]))
    specs.append(FunctionSpec(
        "accelerations", "Exact driver accelerations and every body's angular acceleration (the coupled "
        "Lagrange-d'Alembert equations, eq. 41-46 without eq. 49).", ("x", "qd", "p"),
        [Field("acc", (s,), list(d.acc), "driver accelerations [rad/s^2 or m/s^2]"),
         Field("eps", (nb,), [d.eps[b] for b in bodies], "body angular accelerations [rad/s^2]")]))
    return specs


def fold_program(program, values):
    """A copy of ``program`` with the parameters replaced by numbers.

    Intermediates that become numbers (a term of a massless link, of absent gravity, a
    scale ``mu_q = 1``) are substituted forward, so folded code carries no term that is
    zero for the scene.
    """
    subs = dict(values)
    out = Program()
    for sym, expr in program.assignments:
        e = expr.xreplace(subs)
        if e.is_number:
            subs[sym] = e
        else:
            new = out.assign(sym.name, e)
            if new != sym:
                subs[sym] = new
    return out, subs


def _number(v):
    v = float(v)
    return sp.Integer(int(v)) if v == int(v) and abs(v) < 2**53 else sp.Float(repr(v), 17)


class _GlobalCSE:
    """Common-subexpression elimination once per mechanism over all outputs stacked: the
    program's intermediates and every generated function's outputs. Each function then
    takes the statements it needs, in one global order (temporaries just before their
    first use, after what they use)."""

    def __init__(self, program, outputs):
        names = [sym for sym, _ in program.assignments]
        exprs = [e for _, e in program.assignments] + list(outputs)
        taken = {str(x) for e in exprs for x in e.free_symbols} | {str(x) for x in names}
        repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t_", real=True), order="canonical")
        for t, _ in repl:
            if str(t) in taken:
                raise ValueError(f"temporary name {t} collides with a spec name")
        self.defs = dict(repl)
        self.defs.update(zip(names, reduced[: len(names)]))
        self.temps = {t for t, _ in repl}
        self.outputs = reduced[len(names):]
        self.order = []
        placed = set()

        def emit(sym):
            if sym in placed:
                return
            placed.add(sym)
            for dep in sorted(self._deps(self.defs[sym]), key=self._key):
                emit(dep)
            self.order.append(sym)

        for sym in names:
            emit(sym)
        for t, _ in repl:
            emit(t)
        self.position = {sym: k for k, sym in enumerate(self.order)}
        self._ops = {}
        self._printed = {}

    def _key(self, sym):
        name = str(sym)
        return (0, int(name[2:])) if sym in self.temps else (1, name)

    def _deps(self, expr):
        return {x for x in expr.free_symbols if x in self.defs}

    def needed(self, exprs):
        need, stack = set(), [x for e in exprs for x in self._deps(e)]
        while stack:
            x = stack.pop()
            if x not in need:
                need.add(x)
                stack.extend(self._deps(self.defs[x]))
        return sorted(need, key=self.position.__getitem__)

    def ops(self, sym):
        if sym not in self._ops:
            self._ops[sym] = int(sp.count_ops(self.defs[sym]))
        return self._ops[sym]

    def printed(self, printer, sym):
        key = (type(printer), sym)
        if key not in self._printed:
            self._printed[key] = printer.doprint(self.defs[sym])
        return self._printed[key]


def _lower(cse, out_index, printer):
    """Print one function from the global CSE: returns (statements, outputs, op count)."""
    outs = [cse.outputs[k] for k in out_index]
    needed = cse.needed(outs)
    guards = []
    if any(str(sym).startswith("Jd_inv") for sym in needed):
        # Every use of the Jacobian's inverse is guarded by the blocks' singularity checks.
        guards += [sym for sym in cse.order if re.match(r"Jd_sing\d+$", str(sym))]
    if any(str(sym) == "acc_inv" for sym in needed):
        guards += [sym for sym in cse.order if str(sym) == "acc_rdet"]
    for sym in list(needed):
        if str(sym).startswith("eps53_"):
            # eq. (53) divides by J*_q: guarded by J*_q > 0
            guards += [j for j in cse.order if str(j) == "Jstar_" + str(sym)[len("eps53_"):]]
    if guards:
        needed = cse.needed(outs + guards)
    statements = []
    for sym in needed:
        kind = "tmp" if sym in cse.temps else "named"
        statements.append({"kind": kind, "name": str(sym), "code": cse.printed(printer, sym)})
        if re.match(r"Jd_sing\d+$", str(sym)):
            statements.append({"kind": "check", "name": str(sym), "status": "SINGULAR", "test": "sing"})
        if str(sym) == "acc_det":
            statements.append({"kind": "check", "name": str(sym), "status": "NO_INERTIA", "test": "positive"})
        if str(sym) == "acc_rdet":
            statements.append({"kind": "check", "name": str(sym), "status": "SINGULAR", "test": "rdet"})
        if str(sym).startswith("Jstar_"):
            statements.append({"kind": "check", "name": str(sym), "status": "NO_INERTIA", "test": "positive"})
    out_codes = [printer.doprint(e) for e in outs]
    ops = sum(cse.ops(sym) for sym in needed) + sum(int(sp.count_ops(e)) for e in outs)
    # Number the temporaries in the order they are written, so the code reads top-down.
    order = {st["name"]: f"t{i}" for i, st in enumerate(x for x in statements if x["kind"] == "tmp")}
    rename = lambda text: re.sub(r"\bt_\d+\b", lambda mt: order[mt.group(0)], text)  # noqa: E731
    for st in statements:
        if st["kind"] == "tmp":
            st["name"] = order[st["name"]]
        if "code" in st:
            st["code"] = rename(st["code"])
    return statements, [rename(c) for c in out_codes], int(ops)


def _uses(program, spec, symbol, subs):
    """Whether a function's outputs depend on ``symbol`` (through the program)."""
    outs = [sp.sympify(e).xreplace(subs) for f in spec.fields for e in f.exprs]
    return any(symbol in e.free_symbols for e in outs) or any(
        symbol in e.free_symbols for _, e in program.needed(outs))


def _lvalues(field, struct):
    """C lvalues of a field's entries: ``out->mu[1][2]`` in a struct, ``acc[3]`` in an array."""
    import itertools

    if struct:
        if field.shape == ():
            return [f"out->{field.name}"]
        return [f"out->{field.name}" + "".join(f"[{i}]" for i in idx)
                for idx in itertools.product(*[range(n) for n in field.shape])]
    return [f"{field.name}[{i}]" for i in range(len(field.exprs))]


def build_context(derived, target, printer, fold=False):
    """The render context of one target ("numpy" or "c")."""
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
    inputs_all = {"x": list(d.coords), "qd": list(d.rates), "qdd": list(d.qdd), "p": params}
    time_dependent = any(d.time in e.free_symbols for _, e in program.assignments)
    functions = []
    specs = function_specs(d)
    cache = d.__dict__.setdefault("_cse_cache", {})
    if fold not in cache:
        outputs = [sp.sympify(e).xreplace(subs) for spec in specs for f in spec.fields for e in f.exprs]
        cache[fold] = _GlobalCSE(program, outputs)
    cse = cache[fold]
    k0 = 0
    for spec in specs:
        groups = [inputs_all[g] for g in spec.inputs if not (g == "p" and fold)]
        scalars = ["t"] if time_dependent and _uses(program, spec, d.time, subs) else []
        groups += [[d.time]] if scalars else []
        n_out = sum(len(f.exprs) for f in spec.fields)
        statements, codes, ops = _lower(cse, range(k0, k0 + n_out), printer)
        k0 += n_out
        fields, k = [], 0
        for f in spec.fields:
            n = len(f.exprs)
            fields.append({"name": f.name, "shape": list(f.shape), "size": n, "doc": f.doc,
                           "codes": codes[k:k + n], "scalar": f.shape == (),
                           "lvalues": _lvalues(f, spec.struct is not None)})
            k += n
        used = set()
        for st in statements:
            used.update(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", st.get("code", "")))
        for c in codes:
            used.update(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", c))
        unpack = {}
        for g in spec.inputs:
            if g == "p" and fold:
                continue
            unpack[g] = [{"name": str(sym), "index": i, "used": str(sym) in used} for i, sym in enumerate(inputs_all[g])]
        functions.append({
            "name": spec.name, "doc": spec.doc, "inputs": [g for g in spec.inputs if not (g == "p" and fold)],
            "scalars": scalars,
            "unpack": unpack, "statements": statements, "fields": fields, "ops": ops, "struct": spec.struct,
            "checks": [st for st in statements if st["kind"] == "check"],
        })
    prefix = model.name + ("_folded" if fold else "")
    dep_angle = [1 if n in model.bodies else 0 for n in d.dependent_names]
    return {
        "version": __version__,
        "target": target,
        "name": prefix,
        "mechanism": model.name,
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "description": model.description,
        "spec_file": model.source.replace("\\", "/").split("/")[-1],
        "spec_hash": model.spec_hash,
        "fold": fold,
        "command": f"reducedmech generate {model.source.replace(chr(92), '/').split('/')[-1]} --target {target}"
                   + (" --fold" if fold else "") + " --out DIR",
        "coords": [str(c) for c in d.coords],
        "coord_names": list(d.chain.coord_names),
        "rates": [str(r) for r in d.rates],
        "drivers": list(d.driver_names),
        "dependent": list(d.dependent_names),
        "dep_is_angle": dep_angle,
        "bodies": list(d.body_names),
        "params": [{"name": str(p), "default": repr(float(d.param_defaults[p.name])),
                    "unit": model.units.get(str(p), "")} for p in d.params],
        "n_coords": len(d.coords), "n_drivers": len(d.driver_names), "n_dep": len(d.dependent_names),
        "n_bodies": len(d.body_names), "n_params": len(d.params), "n_rows": d.chain.n_rows,
        "n_params_runtime": 0 if fold else len(d.params),
        "time_dependent": time_dependent,
        "n_blocks": len(d.block_dets),
        "status": STATUS,
        "singular_tol": repr(SINGULAR_TOL),
        "mass_rdet_tol": repr(MASS_RDET_TOL),
        "functions": functions,
        "ops": {f["name"]: f["ops"] for f in functions},
    }
