"""The spec's parameters (expressions between them resolved, cycles refused) and the
time and state symbols a load may use."""

import sympy as sp

from ..expr import ExpressionError, exact_value, parse_expression, real_value, used_names
from ..joints import JOINT_KINDS
from .reader import describe

__all__ = ["parameters", "state_symbols", "RESERVED_PARAMETERS"]

RESERVED_PARAMETERS = ("pi", "t", "sqrt", "sin", "cos", "tan", "atan2", "abs")


def state_symbols(raw):
    """The time and state symbols a load expression may use (same names and assumptions
    as the derivation's coordinates and rates)."""
    names = ["t"]
    bodies = raw.get("bodies") if isinstance(raw.get("bodies"), dict) else {}
    for b in bodies:
        names += [f"phi_{b}", f"dphi_{b}"]
    joints = raw.get("joints") if isinstance(raw.get("joints"), list) else []
    for i, j in enumerate(joints):
        if isinstance(j, dict) and any(kind in j and cls.has_coordinate for kind, cls in JOINT_KINDS.items()):
            name = j.get("name", f"j{i + 1}")
            names += [f"s_{name}", f"ds_{name}"]
    return {n: sp.Symbol(n, real=True) for n in names}



def parameters(r, raw, overrides, state):
    """Parameter symbols, their default values (floats) and their exact values,
    resolving expressions between them. ``overrides`` (name -> number) replace the
    values of existing parameters."""
    table = r.table(raw, "parameters", "parameters", required=False)
    if overrides:
        table = {**table, **{k: v for k, v in overrides.items() if k in table}}
    symbols = {}
    for name in table:
        r.ident(name, f"parameters.{name}")
        if name in RESERVED_PARAMETERS:
            raise r.error(f"parameters.{name}", f"{name!r} is a reserved name", "rename the parameter")
        if name in state:
            raise r.error(f"parameters.{name}", f"{name!r} is the name of a coordinate or rate",
                          "rename the parameter")
        symbols[name] = sp.Symbol(name, real=True)
    exprs = {}
    for name, value in table.items():
        try:
            exprs[name] = parse_expression(value, symbols)
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc), exc.hint) from None
    defaults, exact = {}, {}
    visiting = []

    def resolve(name):
        if name in defaults:
            return defaults[name]
        if name in visiting:
            cycle = " -> ".join(visiting[visiting.index(name):] + [name])
            raise r.error(f"parameters.{name}", f"parameters defined in a cycle: {cycle}",
                          "give one of them a number")
        visiting.append(name)
        e = exprs[name]
        deps = [d for d in used_names(table[name]) if d in symbols]
        sub = {symbols[d]: resolve(d) for d in deps}
        visiting.pop()
        v, why = real_value(e, sub)
        if why:
            raise r.error(f"parameters.{name}", f"{describe(table[name])} {why}", "give a real, finite value")
        try:
            exact[name] = exact_value(table[name], {d: exact[d] for d in deps})
        except ExpressionError as exc:
            raise r.error(f"parameters.{name}", str(exc), exc.hint) from None
        defaults[name] = v
        return v

    for name in table:
        resolve(name)
    return symbols, defaults, exact

