"""The independent 50-digit reference for the benchmark: the absolute-coordinate
constrained-dynamics solver of the test suite (``tests/reference/absolute.py``, which
shares no code with reducedmech), found beside the package in a source checkout."""

import importlib.util
import os
from pathlib import Path

__all__ = ["load_reference", "reference"]

_MODULE = None


def load_reference():
    """The reference module, or None when no source checkout is found (set
    ``REDUCEDMECH_REFERENCE`` to the path of ``absolute.py`` to point at one)."""
    global _MODULE
    if _MODULE is not None:
        return _MODULE
    here = Path(__file__).resolve()
    candidates = [os.environ.get("REDUCEDMECH_REFERENCE"), here.parents[2] / "tests" / "reference" / "absolute.py",
                  Path.cwd() / "tests" / "reference" / "absolute.py"]
    for c in candidates:
        if c and Path(c).is_file():
            spec = importlib.util.spec_from_file_location("reducedmech_reference_absolute", c)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _MODULE = mod
            return mod
    return None


def reference(mech, state, dps=30, drivers=None, max_iter=60):
    """Solve a state with the reference (floats): theta, omega, alpha, driver_acc,
    reactions, kinetic_energy. ``drivers`` may give exact driver values as strings."""
    mod = load_reference()
    if mod is None:
        raise RuntimeError("the reference solver (tests/reference/absolute.py) is not available")
    model = mech.model
    drivers = drivers or {d.name: float(state.coords[i]) for i, d in enumerate(model.drivers)}
    rates = {d.name: float(state.rates[i]) for i, d in enumerate(model.drivers)}
    params = {p.name: float(state.params[i]) for i, p in enumerate(model.parameters)}
    poses = {b: tuple(float(v) for v in xy) for b, xy in mech.body_poses(state).items()}
    res = mod.solve(model.source, poses, drivers, rates, params=params, dps=dps, max_iter=max_iter)

    def conv(d):
        return {k: (tuple(float(x) for x in v) if isinstance(v, tuple) else float(v)) for k, v in d.items()}

    out = {key: conv(res[key]) for key in ("theta", "omega", "alpha", "driver_acc", "reactions")}
    out["kinetic_energy"] = float(res["kinetic_energy"])
    return out
