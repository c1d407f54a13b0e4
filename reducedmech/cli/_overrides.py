"""``--set NAME=VALUE``: parameters by name; ``rates.X``, ``angles.X``,
``displacements.X``, ``guess.X`` for the instant.

A value is read by the spec's rules (:func:`reducedmech.spec.parse_value`): a finite
decimal number in ASCII (no ``inf``, ``nan``, ``0x``, ``_``). A parameter is put back
into the spec and the spec validated again (so ``--set m3=-4`` is refused at ``bodies.beam.mass.m``), and
parameters defined by expressions of it, and the instant, follow it.
"""

from __future__ import annotations

import difflib
import math

from ..errors import SpecError

__all__ = ["overrides"]

_GROUPS = ("rates", "angles", "displacements", "guess")


def overrides(mech, sets):
    """The ``--set`` strings as ``(params, Instant)``: the changed parameters (name ->
    value) and the instant with the changed rates, driver values and guesses."""
    from ..model import Instant
    from ..spec import load_spec, parse_value

    params, drivers, rates, guess = {}, {}, {}, {}
    model = mech.model
    src = model.source
    for item in sets or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SpecError(f"expected NAME=VALUE, got {item!r}", source=src, where="--set",
                            hint="e.g. --set L=0.12 or --set rates.crank=20")
        where = f"--set {key}"
        v = parse_value(value, where, source=src)
        if "." in key:
            group, name = key.split(".", 1)
            if group not in _GROUPS:
                raise SpecError(f"unknown group {group!r}", source=src, where=where,
                                hint="use rates.NAME, angles.NAME, displacements.NAME, guess.NAME or a parameter")
            if group == "guess":
                known = list(mech.chain.dependent_names)
            elif group == "rates":
                known = [d.name for d in model.drivers]
            else:
                kind = "angle" if group == "angles" else "displacement"
                known = [d.name for d in model.drivers if d.kind == kind]
            if name not in known:
                close = difflib.get_close_matches(name, known, n=1)
                whose = "the dependent coordinates" if group == "guess" else "drivers"
                raise SpecError(f"{name!r} is not one of {', '.join(known) or 'none'}", source=src, where=where,
                                hint=f"did you mean {group}.{close[0]}?" if close else f"{group} are given for {whose}")
            is_angle = group == "angles" or (group == "guess" and name in model.bodies)
            if is_angle and model.angle_unit == "rad" and abs(v) > 2 * math.pi + 1e-9:
                raise SpecError(f"{v:g} rad is more than a full turn: the angle looks like degrees", source=src,
                                where=where, hint="angles are in the spec's angle_unit, here rad")
            if is_angle:
                v = math.radians(v) if model.angle_unit == "deg" else v
            {"rates": rates, "angles": drivers, "displacements": drivers, "guess": guess}[group][name] = v
        else:
            if key not in model.defaults:
                close = difflib.get_close_matches(key, list(model.defaults), n=1)
                raise SpecError(f"unknown parameter {key!r}", source=src, where=where,
                                hint=f"did you mean {close[0]!r}?" if close else
                                f"parameters: {', '.join(model.defaults) or 'none'}")
            params[key] = v
    base = model.instant
    if params:
        try:
            checked = load_spec(src, overrides=params)
        except SpecError as exc:
            shown = " ".join(f"--set {k}={params[k]:g}" for k in params)
            hint = f"{exc.hint}; with {shown}" if exc.hint else f"with {shown}"
            raise SpecError(exc.message, source=exc.source, where=exc.where, hint=hint) from None
        params = {**{k: v for k, v in checked.defaults.items() if v != model.defaults.get(k)}, **params}
        base = checked.instant
    instant = Instant({**base.drivers, **drivers}, {**base.guess, **guess}, {**base.rates, **rates})
    return params, instant
