"""The benchmark's 50-digit reference: a mechanism's state handed to the independent
absolute-coordinate solver :mod:`reducedmech.reference.absolute` (docs/method.md
section 11), which reads the spec file itself and shares no code with the derivation."""

from ..reference import absolute

__all__ = ["reference"]


def reference(mech, state, dps=30, drivers=None, max_iter=60):
    """Solve ``state`` of ``mech`` with the reference; the results as floats.

    The state's body poses are only the reference's starting guess (they pick the
    assembly branch); it closes the loops itself to ``dps`` digits.

    Parameters
    ----------
    mech : reducedmech.Mechanism
        Loaded from a spec file (``mech.model.source`` is the path the reference reads).
    state : reducedmech.State
    dps : int
        Decimal digits of the reference's arithmetic.
    drivers : dict, optional
        Exact driver values as strings of many digits (instead of the state's floats).
    max_iter : int
        The reference's Newton iterations for the position analysis.

    Returns
    -------
    dict
        ``theta``, ``omega``, ``alpha``, ``driver_acc``, ``reactions`` (dicts of floats or
        tuples of floats) and ``kinetic_energy`` [J].
    """
    model = mech.model
    drivers = drivers or {d.name: float(state.coords[i]) for i, d in enumerate(model.drivers)}
    rates = {d.name: float(state.rates[i]) for i, d in enumerate(model.drivers)}
    params = {p.name: float(state.params[i]) for i, p in enumerate(model.parameters)}
    poses = {b: tuple(float(v) for v in xy) for b, xy in mech.body_poses(state).items()}
    res = absolute.solve(model.source, poses, drivers, rates, params=params, dps=dps, max_iter=max_iter)

    def conv(d):
        return {k: (tuple(float(x) for x in v) if isinstance(v, tuple) else float(v)) for k, v in d.items()}

    out = {key: conv(res[key]) for key in ("theta", "omega", "alpha", "driver_acc", "reactions")}
    out["kinetic_energy"] = float(res["kinetic_energy"])
    return out
