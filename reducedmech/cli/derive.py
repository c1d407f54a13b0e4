"""``reducedmech derive [SPEC] [--latex]``: the symbolic equations of every partial
reduced mechanism."""

from __future__ import annotations

from ._common import load_mechanism, spec_parent

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("derive", parents=[spec_parent()],
                              help="print the symbolic equations of every partial reduced mechanism")
    p.add_argument("--latex", action="store_true", help="LaTeX instead of plain text")
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    import sympy as sp

    mech = load_mechanism(args.spec)
    eqs = mech.derive(progress=True)  # a bar on a terminal, when it takes long
    d = eqs.derived
    show = sp.latex if args.latex else str
    out = [f"# {mech.model.name}: partial reduced mechanisms (derived in {eqs.derive_seconds:.3f} s)",
           f"# coordinates: {', '.join(map(str, d.coords))}; rates: {', '.join(map(str, d.rates))}"]
    shown = set()

    def block(title, exprs):
        out.append(f"\n## {title}")
        for sym, e in d.program.needed(exprs):
            if sym not in shown:
                shown.add(sym)
                out.append(f"{show(sym)} = {show(e)}")

    block("influence coefficients and loop-closure Jacobian", list(d.K.values()))
    for q, name in enumerate(d.driver_names):
        exprs = [d.mu_body[(b, name)] for b in d.body_names] + [
            d.partials[k][q] for k in ("Jstar", "Mext", "Min", "eps53")]
        block(f"partial reduced mechanism {q + 1}: driver {name} (eq. 3, 48, 33, 46, 53)", exprs)
    block("mixed reduced inertias, coupling ratios, exact accelerations",
          list(d.partials["Jmix"].values()) + list(d.partials["coupling"].values()) + list(d.acc))
    print("\n".join(out))
    return 0
