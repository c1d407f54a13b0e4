"""Random feasible states of a mechanism, near its spec's instant and on its branch."""

from ..errors import AssemblyError

__all__ = ["random_states"]


def random_states(mech, n, rng, spread=0.35, rate_scale=10.0, params=None, max_cond=1e4):
    """``n`` assembled states with drivers moved by up to ``spread`` (rad, or that
    fraction of a tenth of the length scale for sliders) and random rates; states that do
    not assemble or whose loop-closure Jacobian has a condition number above ``max_cond``
    are skipped."""
    base = mech.assemble(params=params)
    npar = len(mech.model.parameters)
    scale = mech.chain.length_scale(base.params[:npar])
    guess = dict(zip(mech.chain.dependent_names, base.coords[len(mech.model.drivers):]))
    out = []
    tries = 0
    while len(out) < n and tries < 20 * n:
        tries += 1
        drivers = {}
        for i, d in enumerate(mech.model.drivers):
            step = spread if d.kind == "angle" else spread * 0.1 * scale
            drivers[d.name] = base.coords[i] + rng.uniform(-step, step)
        rates = {d.name: rng.uniform(-rate_scale, rate_scale) * (1 if d.kind == "angle" else 0.1 * scale)
                 for d in mech.model.drivers}
        inst = mech.instant(drivers=drivers, rates=rates, guess=guess)
        try:
            st = mech.assemble(inst, params=params)
        except AssemblyError:
            continue
        if mech.condition(st) > max_cond:
            continue
        out.append(st)
    if len(out) < n:
        raise RuntimeError(f"only {len(out)} feasible states of {n}")
    return out
