"""Signatures of the generated functions, as data.

Every generated function has a list of arguments, each a name and a *kind*; the kind
fixes its C type (:data:`C_TYPES`) and whether the NumPy module takes it (outputs are
returned there, not passed). This module holds:

- the kinds and their C types, used for the C header's prototypes (through the render
  context) and for the declarations a loader hands to cffi (:func:`cdef`, from the
  interface JSON): one mapping for both;
- the entry points that call the static runtime (:data:`RUNTIME_ENTRIES`): position
  analysis, forward dynamics, batches, RK4, with the arguments a folded build or a
  time-independent mechanism drops and what the runtime is passed instead;
- the kernels the runtime calls and the uniform arguments it calls them with
  (:data:`RUNTIME_KERNELS`), and the fields of the runtime's mechanism table in the
  order of the runtime's C struct (:data:`MECHANISM_FIELDS`).
"""

from dataclasses import dataclass

__all__ = ["C_TYPES", "RETURNED", "Arg", "Entry", "RUNTIME_ENTRIES", "RUNTIME_KERNELS", "MECHANISM_FIELDS",
           "RUNTIME_API", "c_type", "c_prototype", "c_struct", "cdef"]

#: The version of the runtime's interface (the runtime files carry the same number; a
#: generated module refuses a runtime of another one).
RUNTIME_API = 4

#: C type of each argument kind (``struct``: a pointer to the module's ``NAME_<struct>_t``).
C_TYPES = {
    "in": "const double *",      # an input array
    "out": "double *",           # an output array (NumPy: returned)
    "scalar": "double",          # a scalar input (t, t0, dt)
    "count": "size_t",           # a count (n, nsteps)
    "status": "int *",           # per-state status codes (NumPy: returned)
    "count_out": "size_t *",     # a count written back (NumPy: returned)
}

#: Kinds that the NumPy module returns instead of taking.
RETURNED = frozenset({"out", "status", "count_out", "struct"})


@dataclass(frozen=True)
class Arg:
    """One argument: ``name`` and ``kind``; ``default`` is the NumPy default expression;
    ``targets`` the targets that have it; ``shape`` (outputs of the entry points) its
    shape: sizes of the interface (``"coords"``, ...) or row counts (``"n"``)."""

    name: str
    kind: str
    default: str | None = None
    targets: tuple = ("numpy", "c")
    shape: tuple = ()


@dataclass(frozen=True)
class Entry:
    """An entry point of the generated module that calls the static runtime: the
    runtime's function of the same name takes the module's mechanism table, then these
    arguments (``p`` in a folded build and ``t`` for a time-independent mechanism are
    not the module's arguments: the runtime gets ``NULL``/``None`` and ``0.0``), then,
    when ``work``, scratch space. ``returns`` are the NumPy module's results, in order."""

    name: str
    c_returns: str
    args: tuple
    returns: tuple
    c_doc: str
    py_doc: str
    work: bool = False
    targets: tuple = ("numpy", "c")


_P = Arg("p", "in", "DEFAULTS")
_T = Arg("t", "scalar", "0.0")
#: A batch's parameter stride: 0, one parameter set ``p`` for every state; N_PARAMS, row
#: k of ``p`` (n x N_PARAMS) for state k (absent with ``p`` in a folded build).
_P_STRIDE = Arg("p_stride", "count", "0")

RUNTIME_ENTRIES = (
    Entry("accelerations", "int",
          (Arg("x", "in"), Arg("qd", "in"), _P, _T, Arg("acc", "out", shape=("drivers",)),
           Arg("eps", "out", shape=("bodies",))),
          ("acc", "eps", "status"),
          "Exact driver accelerations and every body's angular acceleration at an assembled pose x[{n_coords}]\n"
          " * with driver rates qd[{n_drivers}]: the driver chart's closed form, and near its dead centres the\n"
          " * augmented equations in all coordinates (docs/method.md section 13). {PREFIX}_OK: both within\n"
          " * {PREFIX}_ACCURACY_BOUND (relative, normwise) of the exact answer for these inputs;\n"
          " * {PREFIX}_SINGULAR: the loops lose a constraint here, or the drivers' rates do not fix the motion\n"
          " * to that accuracy; {PREFIX}_NO_INERTIA: the mass matrix on the constraint manifold is singular.",
          "Exact driver accelerations and every body's angular acceleration.\n\n"
          "``x`` (..., {n_coords}) an assembled pose, ``qd`` (..., {n_drivers}) the drivers' rates. The driver\n"
          "chart's closed form answers where it meets ACCURACY_BOUND; near its dead centres the\n"
          "augmented equations in all coordinates do (docs/method.md section 13). Status OK:\n"
          "``acc`` and ``eps`` are within ACCURACY_BOUND (relative, normwise) of the exact answer for\n"
          "these inputs. Returns ``acc, eps, status``.",
          work=True),
    Entry("solve_position", "int",
          (Arg("drivers", "in"), Arg("guess", "in"), _P, Arg("max_iter", "count", "NEWTON_MAX_ITER", ("numpy",)),
           Arg("x", "out", shape=("coords",))),
          ("x", "status"),
          "Position analysis: Newton on the loop closure from guess[{n_dep}] ({dependent}); writes x[{n_coords}].",
          "Position analysis: Newton's method on the loop closure from ``guess``.\n\n"
          "``drivers`` (..., {n_drivers}) and ``guess`` (..., {n_dep}: {dependent}) give ``x`` (..., {n_coords})\n"
          "and ``status``. Angle steps are limited to MAX_ANGLE_STEP rad so that Newton stays on the\n"
          "guesses' assembly branch. The loops close when every residual is at most RESIDUAL_TOL\n"
          "times the length scale (the largest point coordinate of the spec): the acceptance test\n"
          "of reducedmech's own position analysis, with the same numbers.",
          work=True),
    Entry("forward", "int",
          (Arg("drivers", "in"), Arg("qd", "in"), Arg("guess", "in"), _P, _T,
           Arg("x", "out", shape=("coords",)), Arg("acc", "out", shape=("drivers",)),
           Arg("eps", "out", shape=("bodies",))),
          ("x", "acc", "eps", "status"),
          "Forward dynamics from the drivers alone: solve_position, then accelerations.",
          "Forward dynamics from the drivers alone: position analysis, then the exact\n"
          "accelerations. Returns ``x, acc, eps, status``.",
          work=True),
    Entry("accelerations_batch", "size_t",
          (Arg("n", "count"), Arg("x", "in"), Arg("qd", "in"), _P, _P_STRIDE, _T,
           Arg("acc", "out", shape=("n", "drivers")), Arg("eps", "out", shape=("n", "bodies")),
           Arg("status", "status", shape=("n",))),
          (),
          "accelerations over n states (x: n x {n_coords}, qd: n x {n_drivers}, row-major); state k reads the\n"
          " * parameters p + k * p_stride: p_stride 0, one set for all; {PREFIX}_N_PARAMS, p holds n rows\n"
          " * of {PREFIX}_N_PARAMS, one per state. status[i] per state; returns the number of states with a\n"
          " * nonzero status.",
          "", work=True, targets=("c",)),
    Entry("forward_batch", "size_t",
          (Arg("n", "count"), Arg("drivers", "in"), Arg("qd", "in"), Arg("guess", "in"), _P, _P_STRIDE, _T,
           Arg("x", "out", shape=("n", "coords")), Arg("acc", "out", shape=("n", "drivers")),
           Arg("eps", "out", shape=("n", "bodies")), Arg("status", "status", shape=("n",))),
          (),
          "forward over n states (drivers: n x {n_drivers}, qd: n x {n_drivers}, guess: n x {n_dep}; parameters\n"
          " * p + k * p_stride for state k, as accelerations_batch).",
          "", work=True, targets=("c",)),
    Entry("simulate_rk4", "int",
          (Arg("drivers0", "in"), Arg("qd0", "in"), Arg("guess", "in"), _P, Arg("t0", "scalar", "0.0"),
           Arg("dt", "scalar", "1e-3"), Arg("nsteps", "count", "1000"),
           Arg("traj_x", "out", shape=("nsteps + 1", "coords")), Arg("traj_xd", "out", shape=("nsteps + 1", "coords")),
           Arg("traj_acc", "out", shape=("nsteps + 1", "drivers")), Arg("traj_chart", "out", shape=("nsteps + 1",)),
           Arg("done", "count_out")),
          ("t", "x", "xd", "acc", "chart", "status", "done"),
          "Law of motion, fixed-step RK4 over nsteps steps of dt from t0. In the drivers' chart (the\n"
          " * drivers and their rates; every stage does the position analysis, warm-started, and the\n"
          " * exact accelerations) while its dependent block is well conditioned; through its dead\n"
          " * centres in all coordinates (the augmented accelerations, the state projected back onto\n"
          " * the loop closure after each step), back once the drivers' chart is good again. Writes\n"
          " * (nsteps + 1) rows of traj_x and traj_xd (x {n_coords}: all coordinates and their rates),\n"
          " * traj_acc (x {n_drivers}) and traj_chart (0: drivers' chart, 1: all coordinates); rows\n"
          " * after a failure hold NaN.\n"
          " * *done: the steps completed. Returns the status.",
          "Law of motion by the classical fixed-step Runge-Kutta method (order 4).\n\n"
          "In the drivers' chart (the drivers and their rates; every stage does the position\n"
          "analysis, Newton warm-started on the same branch, and the exact accelerations) while\n"
          "the condition number of its dependent block stays below RK4_SWITCH_COND; through its\n"
          "dead centres in all coordinates (the augmented accelerations at every stage, the state\n"
          "projected back onto the loop closure after each step), back in the drivers' chart\n"
          "once that condition is below RETURN_COND. ``drivers0``, ``qd0`` (..., {n_drivers}) and\n"
          "``guess`` (..., {n_dep}) may carry batch axes.\n\n"
          "Returns ``t`` (nsteps + 1,), ``x`` and ``xd`` (nsteps + 1, ..., {n_coords}: all coordinates\n"
          "and their rates), ``acc`` (nsteps + 1, ..., {n_drivers}) at the step points, ``chart``\n"
          "(nsteps + 1, ...: 0 the drivers' chart, 1 all coordinates), ``status`` (...) and ``done``\n"
          "(...), the number of completed steps. A state whose status turns nonzero (singular\n"
          "pose, failed assembly) stops there; its later rows are NaN.",
          work=True),
)

#: The kernels the runtime calls, with the uniform arguments it passes (in this order):
#: ``p`` is NULL/None in a folded build, ``t`` is 0.0 for a mechanism without time.
RUNTIME_KERNELS = {
    "residual": (Arg("x", "in"), _P, Arg("phi", "out")),
    "newton_step": (Arg("x", "in"), _P, Arg("step", "out"), Arg("resid", "out"), Arg("scale", "out")),
    "pose_check": (Arg("x", "in"), _P, Arg("dets", "out"), Arg("sing", "out"), Arg("resid", "out"),
                   Arg("scale", "out")),
    "accelerations_driver_chart": (Arg("x", "in"), Arg("qd", "in"), _P, _T, Arg("acc", "out"), Arg("eps", "out")),
    "constraint_jacobian": (Arg("x", "in"), _P, Arg("jac_x", "out")),
    "augmented": (Arg("x", "in"), Arg("xd", "in"), _P, _T, Arg("mass", "out"), Arg("force", "out"),
                  Arg("gamma", "out"), Arg("grad", "out")),
    "closed_form": (Arg("x", "in"), _P, Arg("solved", "out")),
    "forward_closed_form": (Arg("x", "in"), Arg("qd", "in"), _P, _T, Arg("solved", "out"), Arg("acc", "out"),
                            Arg("eps", "out")),
}

#: The runtime's mechanism table, in the order of the C struct ``reducedmech_mechanism``
#: (a C++-compatible initializer is positional): (field, what fills it).
MECHANISM_FIELDS = (
    ("residual", "kernel"), ("newton_step", "kernel"), ("pose_check", "kernel"),
    ("accelerations_driver_chart", "kernel"), ("constraint_jacobian", "kernel"), ("augmented", "kernel"),
    ("closed_form", "kernel"), ("forward_closed_form", "kernel"),
    ("dep_is_angle", "dep_is_angle"),
    ("n_drivers", "size:drivers"), ("n_dep", "size:dependent"), ("n_bodies", "size:bodies"),
    ("n_rows", "size:residual"), ("n_blocks", "size:blocks"), ("n_closed", "size:closed_groups"),
    ("closed_complete", "size:closed_complete"),
    ("residual_tol", "tol:RESIDUAL_TOL"), ("newton_stop_tol", "tol:NEWTON_STOP_TOL"), ("step_tol", "tol:STEP_TOL"),
    ("max_angle_step", "tol:MAX_ANGLE_STEP"), ("newton_max_iter", "tol:NEWTON_MAX_ITER"),
    ("accuracy_bound", "tol:ACCURACY_BOUND"), ("unit_roundoff", "tol:UNIT_ROUNDOFF"),
    ("augmented_error_factor", "tol:AUGMENTED_ERROR_FACTOR"), ("chart_switch_cond", "tol:RK4_SWITCH_COND"),
    ("return_cond", "tol:RETURN_COND"),
    ("ok", "status:OK"), ("singular", "status:SINGULAR"), ("no_inertia", "status:NO_INERTIA"),
    ("assembly_failed", "status:ASSEMBLY_FAILED"),
    ("branch", "status:BRANCH"),
)


def c_type(arg, prefix):
    """The C type of an argument (a dict or :class:`Arg`) of the module ``prefix``."""
    kind = arg["kind"] if isinstance(arg, dict) else arg.kind
    if kind == "struct":
        return f"{prefix}_{arg['struct']}_t *"
    return C_TYPES[kind]


def c_prototype(prefix, name, returns, args, restrict=""):
    """``returns prefix_name(args)``; pointers get ``restrict`` (a macro name or '')."""
    params = []
    for a in args:
        ctype = c_type(a, prefix)
        if not ctype.endswith("*"):
            ctype += " "
        elif restrict:
            ctype += restrict + " "
        params.append(ctype + a["name"])
    return f"{returns} {prefix}_{name}({', '.join(params)})"


def c_struct(prefix, name, fields):
    """The typedef of ``prefix_name_t`` whose members are ``fields`` (name, shape)."""
    lines = ["typedef struct {"]
    lines += [f"    double {f['name']}" + "".join(f"[{n}]" for n in f["shape"]) + ";" for f in fields]
    lines.append(f"}} {prefix}_{name}_t;")
    return "\n".join(lines)


def cdef(interface):
    """The declarations of a generated C module for cffi, from its interface (the
    module's NAME.json): the output structs, the parameter defaults and every function."""
    prefix = interface["name"]
    out = [c_struct(prefix, name, fields) for name, fields in interface["structs"].items()]
    if not interface["folded"]:
        out.append(f"extern const double {prefix}_defaults[{interface['sizes']['params']}];")
    out += [c_prototype(prefix, name, f["returns"], f["args"]) + ";" for name, f in interface["functions"].items()]
    return "\n".join(out) + "\n"
