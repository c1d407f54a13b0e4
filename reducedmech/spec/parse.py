"""Validating a parsed spec document into a :class:`~reducedmech.model.Model`, section by
section in the order later sections refer to earlier ones."""

from ..model import Model
from .bodies import read_bodies, read_ground
from .drivers import read_drivers, read_instant
from .fields import Fields
from .joints import read_joints
from .limits import MAX_DESCRIPTION_LENGTH
from .loads import read_loads
from .parameters import parameters, state_symbols
from .reader import Reader, canonical_hash, check_mechanism_name, type_name
from .source import check_depth

__all__ = ["parse_spec", "TOP_KEYS"]

TOP_KEYS = ("name", "description", "angle_unit", "parameters", "ground", "bodies", "joints", "loads", "drivers",
            "instant")


def parse_spec(raw, source="<spec>", overrides=None):
    """Validate a spec given as a dict (the parsed TOML/JSON) and build the :class:`Model`.

    ``overrides`` (parameter name -> number) replace parameters' values first.
    """
    r = Reader(source)
    if not isinstance(raw, dict):
        raise r.error("top level", f"the spec must be a table at the top level, got {type_name(raw)}",
                      "see docs/spec.md for the format")
    check_depth(raw, source)
    r.known_keys(raw, TOP_KEYS, "")
    if "name" not in raw:
        raise r.error("name", "required field is missing", "add name = \"my_mechanism\"")
    name = check_mechanism_name(raw["name"], source=source)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise r.error("description", f"must be a string, got {type_name(description)}",
                      "write description = \"free text\" in quotes")
    if len(description) > MAX_DESCRIPTION_LENGTH:
        raise r.error("description", f"is {len(description)} characters long (at most {MAX_DESCRIPTION_LENGTH})",
                      "shorten it; longer notes belong in a comment")
    angle_unit = raw.get("angle_unit", "deg")
    if angle_unit not in ("deg", "rad"):
        raise r.error("angle_unit", f"{angle_unit!r} is not an angle unit", "use \"deg\" or \"rad\"")

    state = state_symbols(raw)
    symbols, defaults, exact_params = parameters(r, raw, overrides, state)
    f = Fields(r, symbols, defaults, exact_params, state, angle_unit)
    ground = read_ground(f, raw)
    bodies = read_bodies(f, raw)
    joints = read_joints(f, raw)
    loads = read_loads(f, raw, joints)
    drivers = read_drivers(f, raw, joints)
    instant = read_instant(f, raw, joints, drivers)
    return Model(
        name=name,
        source=source,
        description=description,
        parameters=tuple(symbols[k] for k in symbols),
        defaults=dict(defaults),
        ground=ground,
        bodies=bodies,
        joints=tuple(joints),
        loads=tuple(loads),
        drivers=tuple(drivers),
        instant=instant,
        spec_hash=canonical_hash(raw),
        angle_unit=angle_unit,
    )
