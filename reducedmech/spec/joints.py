"""The ``[[joints]]`` list: each table is read by the class of its kind
(:data:`reducedmech.joints.JOINT_KINDS`, through the field helpers of :mod:`.fields`)."""

from ..joints import JOINT_KINDS
from .reader import type_name

__all__ = ["read_joints", "JOINT_KINDS", "JOINT_KEYS"]

#: Every key a ``[[joints]]`` table may hold, whatever its kind.
JOINT_KEYS = tuple(dict.fromkeys(("name", *(k for cls in JOINT_KINDS.values() for k in (cls.kind, *cls.spec_keys)))))


def _one_of(names):
    quoted = [f"'{n}'" for n in names]
    return " or ".join(quoted) if len(quoted) < 3 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def read_joints(f, raw):
    """The joints, in the spec's order; names are unique among joints and bodies, and each
    kind's checks that need every joint run after all are read."""
    r = f.r
    joints = []
    joints_l = raw.get("joints")
    if not isinstance(joints_l, list) or not joints_l:
        raise r.error("joints", "required: a list of [[joints]]",
                      "add [[joints]] tables, e.g. revolute = [\"ground.A\", \"crank.A\"]")
    names = set()
    for i, jt in enumerate(joints_l):
        where = f"joints[{i}]"
        if not isinstance(jt, dict):
            raise r.error(where, f"must be a table, got {type_name(jt)}", "write [[joints]] tables")
        kinds = [k for k in JOINT_KINDS if k in jt]
        if len(kinds) != 1:
            r.known_keys(jt, JOINT_KEYS, where)
            raise r.error(where, f"a joint needs exactly one of {_one_of(JOINT_KINDS)}",
                          "write revolute = [\"a.P\", \"b.Q\"] or prismatic = [\"slider.P\", \"guide.Q\"]")
        cls = JOINT_KINDS[kinds[0]]
        r.known_keys(jt, ("name", cls.kind, *cls.spec_keys), where)
        jname = r.ident(jt.get("name", f"j{i + 1}"), f"{where}.name")
        if jname in names or jname in f.bodies:
            other = f"the body {jname!r}" if jname in f.bodies else f"joints[{[j.name for j in joints].index(jname)}]"
            raise r.error(f"{where}.name", f"duplicate name {jname!r}: {other} has it too",
                          "rename the joint: joint names must differ from each other and from body names")
        names.add(jname)
        joints.append(cls.read(f, jt, where, jname))
    for i, j in enumerate(joints):
        j.check(f, joints, f"joints[{i}]")
    return joints
