"""The ``[drivers]`` list and the analysed ``[instant]``: driver values, rates, guesses."""

import difflib

from ..model import Driver, Instant

__all__ = ["read_drivers", "read_instant"]


def read_drivers(f, raw, joints):
    r, bodies = f.r, f.bodies
    drivers_t = r.table(raw, "drivers", "drivers",
                        hint="add [drivers] list = [...], the driving bodies or prismatic joints")
    r.known_keys(drivers_t, ("list",), "drivers")
    dlist = drivers_t.get("list")
    if not isinstance(dlist, list) or not dlist:
        raise r.error("drivers.list", "required: the list of driver names",
                      "a body's name (its angle) or a prismatic joint's name")
    jointmap = {j.name: j for j in joints}
    drivers = []
    for i, d in enumerate(dlist):
        where = f"drivers.list[{i}]"
        r.name_ref(d, where, "a body or prismatic joint", 'list = ["crank"]')
        if d in bodies:
            drivers.append(Driver(d, "angle"))
        elif d in jointmap and jointmap[d].driver_kind is not None:
            drivers.append(Driver(d, jointmap[d].driver_kind))
        elif d in jointmap:
            message, hint = jointmap[d].not_drivable
            raise r.error(where, f"{d!r} {message}", hint)
        else:
            close = difflib.get_close_matches(d, list(bodies) + list(jointmap), n=1)
            raise r.error(where, f"unknown driver {d!r}",
                          f"did you mean {close[0]!r}?" if close else "a body or prismatic joint name")
        if d in [x.name for x in drivers[:-1]]:
            raise r.error(where, f"driver {d!r} is listed twice", "list each driver once")
    return drivers


def read_instant(f, raw, joints, drivers):
    r, bodies = f.r, f.bodies
    jointmap = {j.name: j for j in joints}
    inst_t = r.table(raw, "instant", "instant",
                     hint="add [instant] with the drivers' angles (or displacements) and guesses")
    r.known_keys(inst_t, ("angles", "displacements", "guess", "rates"), "instant")
    angles_t = r.table(inst_t, "angles", "instant.angles", required=False)
    disp_t = r.table(inst_t, "displacements", "instant.displacements", required=False)
    guess_t = r.table(inst_t, "guess", "instant.guess", required=False)
    rates_t = r.table(inst_t, "rates", "instant.rates", required=False)
    dvals, rates = {}, {}
    for d in drivers:
        table, tname = (angles_t, "angles") if d.kind == "angle" else (disp_t, "displacements")
        if d.name not in table:
            raise r.error(f"instant.{tname}.{d.name}", "required: the driver's value at the instant",
                          f"add {d.name} = ... to {tname} under [instant]")
        if d.kind == "angle":
            dvals[d.name] = f.angle(table[d.name], f"instant.{tname}.{d.name}")
        else:
            dvals[d.name] = f.field(table[d.name], f"instant.{tname}.{d.name}", "length").value
        rates[d.name] = f.field(rates_t.get(d.name, 0), f"instant.rates.{d.name}", "rate").value
    for key, tname in [(k, "angles") for k in angles_t] + [(k, "displacements") for k in disp_t]:
        if key not in dvals:
            raise r.error(f"instant.{tname}.{key}", f"{key!r} is not a driver",
                          "give dependent coordinates under instant.guess")
    for key in rates_t:
        if key not in dvals:
            raise r.error(f"instant.rates.{key}", f"{key!r} is not a driver", "rates are given for the drivers only")
    guess = {}
    for key, value in guess_t.items():
        if key in bodies:
            guess[key] = f.angle(value, f"instant.guess.{key}")
        elif key in jointmap and jointmap[key].has_coordinate:
            guess[key] = f.field(value, f"instant.guess.{key}", "length").value
        else:
            coords = list(bodies) + [j for j in jointmap if jointmap[j].has_coordinate]
            close = difflib.get_close_matches(str(key), coords, n=1)
            raise r.error(f"instant.guess.{key}", f"unknown coordinate {key!r}",
                          f"did you mean {close[0]!r}?" if close else
                          "a body (its angle) or a prismatic joint (its displacement)")
        if key in dvals:
            raise r.error(f"instant.guess.{key}", f"{key!r} is a driver",
                          "give its value under instant.angles or instant.displacements")
    return Instant(dvals, guess, rates)
