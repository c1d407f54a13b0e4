"""The C wrapper of an FMU: FMI 2 or FMI 3 entry points over the generated C module,
rendered from ``templates/fmu/fmi2.c.jinja`` / ``fmi3.c.jinja`` (both include
``model_common.c.jinja``)."""

from __future__ import annotations

from ..codegen.escape import c_comment_text
from ..codegen.render import environment

__all__ = ["render_wrapper", "wrapper_name", "FMI3_OTHER_TYPES"]

#: The FMI 3 variable types besides Float64 whose getters and setters take no variable.
FMI3_OTHER_TYPES = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
                    "String")

#: The C expression of each argument of the generated functions the wrapper calls
#: (names as in the module's interface).
_ARGS = {
    "drivers": "drivers", "guess": "guess", "p": "p", "t": "m->r[VR_TIME]", "x": "m->x", "qd": "qd", "qdd": "m->acc",
    "acc": "m->acc", "eps": "m->eps", "T": "&T", "V": "&V", "power": "&power", "point_pos": "m->point_pos",
    "point_vel": "m->point_vel", "point_acc": "m->point_acc", "dets": "m->dets", "sing": "m->sing",
    "resid": "&resid", "scale": "&m->scale",
}
_CALLED = ("solve_position", "accelerations", "energy", "points", "pose_check")

_INSTANCE_FIELDS = {
    2: "    const fmi2CallbackFunctions *functions;",
    3: "    fmi3InstanceEnvironment env;\n    fmi3LogMessageCallback log_message;\n    int early_return_allowed;",
}


def wrapper_name(name: str, version: int) -> str:
    """The wrapper's file name in ``sources/``."""
    return f"fmi{version}_{name}.c"


def _call(interface, fn, **given) -> str:
    args = [given[a["name"]] if a["name"] in given else _ARGS[a["name"]] for a in interface["functions"][fn]["args"]]
    return f"{interface['name']}_{fn}({', '.join(args)})"


def _c_double(value) -> str:
    return repr(float(value))


def _runs(vrs):
    """Consecutive runs of value references as half-open ranges."""
    out: list[list[int]] = []
    for vr in vrs:
        if out and out[-1][1] == vr:
            out[-1][1] = vr + 1
        else:
            out.append([vr, vr + 1])
    return [tuple(r) for r in out]


def render_wrapper(layout, interface, drivers, version: int, token: str, tool_version: str, spec_file: str) -> str:
    """The wrapper's C text (deterministic) for FMI ``version`` (2 or 3); ``drivers``: the
    model's drivers (their kind: angle or displacement)."""
    name = interface["name"]
    sizes = interface["sizes"]
    ctx = {
        "version": version, "name": name, "NAME": name.upper(), "token": token, "tool_version": tool_version,
        "spec_file": c_comment_text(spec_file), "spec_hash": interface["spec_hash"],
        "nq": sizes["drivers"], "nd": sizes["dependent"], "nb": sizes["bodies"], "npts": layout.n_points,
        "nblk": sizes["blocks"], "nz": 1 if layout.has_indicator else 0, "nvr": layout.size,
        "offsets": sorted(layout.offsets.items(), key=lambda kv: (kv[1], list(layout.offsets).index(kv[0]))),
        "starts": [(_c_double(0.0 if v.start is None else v.start), v.vr, c_comment_text(v.name))
                   for v in layout.variables],
        "tunable": _runs([v.vr for v in layout.variables if v.causality == "parameter" and v.variability == "tunable"]),
        "calls": {**{fn: _call(interface, fn) for fn in _CALLED},
                  "solve_position_start": _call(interface, "solve_position", drivers="q", guess="m->r + VR_GUESS"),
                  "inverse_dynamics": _call(interface, "inverse_dynamics", qdd="qdd", tau="out")},
        "instance_fields": _INSTANCE_FIELDS[version], "other_types": FMI3_OTHER_TYPES,
        "driver_is_angle": ["1" if d.kind == "angle" else "0" for d in drivers],
    }
    return environment().get_template(f"fmu/fmi{version}.c.jinja").render(**ctx)
