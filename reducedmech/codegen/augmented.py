"""The kernels of the augmented route in generated code (docs/method.md section 13).

Near a dead centre of the driver coordinates the generated runtime answers from the
augmented equations of motion in all coordinates ``x``:

    [ M    Phi_x^T ] [ x'' ]   [ h                ]
    [ Phi_x   0    ] [ lam ] = [ -(Phi_x x')_x x' ]

Two kernels give it what it needs: ``constraint_jacobian`` (``Phi_x``, all columns) and
``augmented`` (``M``, ``h``, ``gamma = (Phi_x x')_x x'`` and the bodies' angle gradients
``d(theta_b)/dx`` at all coordinates and all rates ``xd``). ``M`` and ``h`` are the
partial reduced mechanism of the spanning tree with every tree coordinate a driver
(:func:`reducedmech.partition.tree_model`), derived by the same code as the driver
chart's, with the scales ``mu_q`` at 1. A chord's displacement has no inertia: its row
and column of ``M`` are zero.
"""

import sympy as sp

from ..names import IdentifierTable
from ..sparse import gradient
from .functions import Field, FunctionSpec

__all__ = ["tree_derivation", "augmented_specs"]


def tree_derivation(d):
    """The tree's derivation for the derived mechanism ``d`` and the tree coordinates'
    indices among ``d.coords`` (cached on ``d``)."""
    cache = d.__dict__.setdefault("_tree_cache", {})
    if "tree" not in cache:
        from ..derivations import derive
        from ..partition import tree_model

        model, index = tree_model(d.model, d.chain)
        cache["tree"] = (derive(model, reduce=False), index)
    return cache["tree"]


def augmented_specs(d):
    """The augmented route's kernels of ``d``: ``(program, specs, inputs, scales, tree)``.

    ``program`` is the tree's, ``inputs`` the symbols behind each argument group
    (``x``: all coordinates, ``xd``: all rates, a chord displacement's as a Dummy that
    no spec name can equal; ``p``: the spec's parameters), ``scales`` the tree's ``mu_q``
    (to be set to 1) and ``tree`` the tree's derivation."""
    dm, index = tree_derivation(d)
    chain = d.chain
    x = list(d.coords)
    n, m = len(x), chain.n_rows
    position = {i: a for a, i in enumerate(index)}
    xd = [dm.rates[position[i]] if i in position else sp.Dummy(f"d{x[i].name}", real=True) for i in range(n)]
    zero = sp.Integer(0)
    mass = [dm.M[position[i], position[j]] if i in position and j in position else zero
            for i in range(n) for j in range(n)]
    force = [dm.Q[position[i]] + dm.Qin[position[i]] if i in position else zero for i in range(n)]
    if m:
        gamma = chain.velocity_product(xd)
        jac = list(chain.Phi_x)
    else:
        gamma, jac = [], []
    grads = [gradient(chain.theta[b], x) for b in d.body_names]
    grad = [g.get(a, zero) for g in grads for a in range(n)]
    nb = len(d.body_names)
    specs = [
        FunctionSpec(
            "constraint_jacobian", "The loop-closure Jacobian in all coordinates Phi_x = dPhi/dx (row-major).",
            ("x", "p"), [Field("jac_x", (m, n), jac, "dPhi/dx, row-major")]),
        FunctionSpec(
            "augmented", "The augmented equations of motion in all coordinates (docs/method.md section 13): the "
            "tree's mass matrix M (zero rows for a chord's displacement), its forces h (loads and primary "
            "inertial forces), gamma = (Phi_x xd)_x xd and the bodies' angle gradients d(theta)/dx, at all "
            "coordinates x and all rates xd.", ("x", "xd", "p"),
            [Field("mass", (n, n), mass, "the tree's mass matrix in all coordinates, row-major"),
             Field("force", (n,), force, "the tree's generalized forces and primary inertial forces"),
             Field("gamma", (m,), gamma, "(Phi_x xd)_x xd: the loop closure's velocity-product term"),
             Field("grad", (nb, n), grad, "d(theta_body)/dx: body x coordinate, row-major")]),
    ]
    params = list(d.params[:len(d.params) - len(d.mu)])
    inputs = {"x": x, "xd": xd, "p": params}
    return dm.program, specs, inputs, tuple(dm.mu), dm


def identifier_table(d, dm, params, xd, prefix, base):
    """The identifiers of the augmented kernels: the same as the module's for the
    parameters and coordinates (``base``), then the rates and the tree's intermediates."""
    table = IdentifierTable(prefixes=base.prefixes)
    table.pin(d.time, "t")
    for sym in list(params) + list(d.coords):
        table.add(sym, base[sym])
    for sym in xd:
        table.add(sym)
    for sym in list(dm.mu):
        table.add(sym)
    for sym, _ in dm.program.assignments:
        table.add(sym)
    return table
