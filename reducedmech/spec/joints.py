"""The ``[[joints]]`` list: revolute and prismatic pairs."""

import math

import sympy as sp

from ..expr import is_zero
from ..model import Joint
from .reader import type_name

__all__ = ["read_joints", "JOINT_KINDS"]

JOINT_KINDS = ("revolute", "prismatic")


def read_joints(f, raw):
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
            r.known_keys(jt, ("name", "revolute", "prismatic", "axis", "angle"), where)
            raise r.error(where, "a joint needs exactly one of 'revolute' or 'prismatic'",
                          "write revolute = [\"a.P\", \"b.Q\"] or prismatic = [\"slider.P\", \"guide.Q\"]")
        kind = kinds[0]
        r.known_keys(jt, ("name", kind) + (("axis", "angle") if kind == "prismatic" else ()), where)
        jname = r.ident(jt.get("name", f"j{i + 1}"), f"{where}.name")
        if jname in names or jname in f.bodies:
            other = f"the body {jname!r}" if jname in f.bodies else f"joints[{[j.name for j in joints].index(jname)}]"
            raise r.error(f"{where}.name", f"duplicate name {jname!r}: {other} has it too",
                          "rename the joint: joint names must differ from each other and from body names")
        names.add(jname)
        pair = jt[kind]
        if not isinstance(pair, list) or len(pair) != 2:
            raise r.error(f"{where}.{kind}", "must be a list of two point references",
                          "write [\"a.P\", \"b.Q\"]")
        first = f.pointref(pair[0], f"{where}.{kind}[0]")
        second = f.pointref(pair[1], f"{where}.{kind}[1]")
        if first.body == second.body:
            raise r.error(f"{where}.{kind}", f"joins body {first.body!r} to itself",
                          "a joint connects points of two different bodies, or of a body and the ground")
        axis = None
        offset = sp.Integer(0)
        if kind == "prismatic":
            axis, offset = _prismatic(f, jt, where)
        joints.append(Joint(jname, kind, first, second, axis, offset))
    return joints


def _prismatic(f, jt, where):
    """A prismatic pair's unit axis (guide frame) and fixed angle of the slider [rad]."""
    r = f.r
    if "axis" not in jt:
        raise r.error(f"{where}.axis", "required field is missing",
                      "the sliding direction in the guide's frame, e.g. [1, 0]")
    ax = f.vector(jt["axis"], f"{where}.axis", "axis")
    if is_zero(ax[0].exact) and is_zero(ax[1].exact):
        raise r.error(f"{where}.axis", "the prismatic axis has zero length",
                      "give the sliding direction in the guide's frame, e.g. [1, 0]")
    if not math.hypot(ax[0].value, ax[1].value) > 0:
        raise r.error(f"{where}.axis", "the prismatic axis is too short: its length underflows to 0 in floats",
                      "give the sliding direction with components of ordinary size, e.g. [1, 0]")
    norm = sp.sqrt(ax[0].expr ** 2 + ax[1].expr ** 2)
    axis = tuple(sp.simplify(a.expr / norm) for a in ax)
    return axis, f.fixed_angle(jt.get("angle", 0), f"{where}.angle")
