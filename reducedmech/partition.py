"""The exact answer where the driver chart fails: the augmented equations of motion in
all relative coordinates, and coordinate partitioning (Wehage & Haug) for the law of
motion (docs/method.md section 13).

In all coordinates ``x`` (drivers and dependent alike) the mechanism is its spanning
tree with the loop-closure equations ``Phi(x) = 0`` as constraints. The tree's mass
matrix ``M(x)``, its generalized forces and primary inertial forces ``h(x, x', t)`` are
the partial reduced mechanism of the tree with every coordinate a driver (so the same
derivation gives them), and the accelerations follow from the augmented system

    [ M    Phi_x^T ] [ x'' ]   [ h              ]
    [ Phi_x   0    ] [ lam ] = [ -(Phi_x x')_x x' ]

which stays regular wherever the full Jacobian ``Phi_x`` has full row rank and ``M`` is
positive definite on its null space: at the dead centres of the driver chart too. The
driver chart's own solve (``T^T M T``) squares the condition of ``Phi_d`` there.

A chart is a choice of independent coordinates: the columns of ``Phi_x`` left out by a
pivoted factorisation, so that the dependent block is as well conditioned as it can be.
"""

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import sympy as sp

from .compiled import lambdified
from .model import Driver
from .numeric import compile_program
from .quantities import Kind, Quantity
from .tolerances import ACCURACY_BOUND, AUGMENTED_ERROR_FACTOR, UNIT_ROUNDOFF

__all__ = ["AugmentedSystem", "tree_model", "AugmentedAnswer", "Chart", "answer", "equilibrated_cond", "UNIT_ROUNDOFF"]



def equilibrated_cond(A):
    """2-norm condition number of ``A`` with its columns scaled to unit length (the
    condition that bounds the relative error of a solve with it, whatever the units of
    the unknowns); ``inf`` when singular."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return 1.0
    B = A / np.maximum(np.linalg.norm(A, axis=0), 1e-300)[None, :]
    with np.errstate(all="ignore"):
        k = np.linalg.cond(B)
    return float(k) if np.isfinite(k) else float("inf")


@dataclass(frozen=True)
class Chart:
    """Independent coordinates (indices into the chain's coordinates) and the dependent
    ones, with the condition number of the dependent block at the pose it was chosen."""

    independent: tuple
    dependent: tuple
    cond: float

    def label(self, names):
        return "+".join(names[i] for i in self.independent)


def tree_model(model, chain):
    """The spanning tree of ``model`` with every tree coordinate a driver (its partial
    reduced mechanism is the tree's mass matrix and forces in all coordinates), and the
    indices of those coordinates among ``chain``'s. A chord's displacement is left out:
    massless, it enters only the loop-closure rows."""
    tree_names = {j.name for j in chain.tree}
    drivers, index = [], []
    for i, (is_angle, name) in enumerate(zip(chain.coord_is_angle, chain.coord_names)):
        if is_angle:
            drivers.append(Driver(name, "angle"))
        elif name in tree_names:
            drivers.append(Driver(name, "displacement"))
        else:
            continue
        index.append(i)
    return replace(model, joints=tuple(chain.tree), drivers=tuple(drivers)), tuple(index)


class AugmentedSystem:
    """The augmented equations of motion of a :class:`~reducedmech.mechanism.Mechanism`
    in all its relative coordinates (numeric, from the symbolic derivation)."""

    def __init__(self, mech):
        self.mech = mech
        self.chain = mech.chain
        self.n = len(self.chain.coords)
        self.m = self.chain.n_rows
        self.npar = len(mech.model.parameters)

    @cached_property
    def tree(self):
        """The derivation of the spanning tree with every tree coordinate a driver."""
        from .derivations import derive

        model, index = tree_model(self.mech.model, self.chain)
        return derive(model, reduce=False), index

    @cached_property
    def _dynamics_fn(self):
        dm, _ = self.tree
        k = len(dm.driver_names)
        outs = [dm.M[q, r] for q in range(k) for r in range(k)]
        outs += [dm.Q[q] + dm.Qin[q] for q in range(k)]
        outs += [dm.program.value(Quantity(Kind.POTENTIAL)), dm.program.value(Quantity(Kind.POWER_NC))]
        return compile_program(dm.program, [dm.coords, dm.rates, dm.params, (dm.time,)], outs,
                               cache_as=(dm.model, "AugmentedSystem.dynamics"))

    @cached_property
    def _gamma_fn(self):
        if not self.m:
            return None

        def build():
            chain = self.chain
            x = list(chain.coords)
            xd = [sp.Dummy(f"d{c.name}") for c in x]
            gamma = (chain.Phi.jacobian(x) * sp.Matrix(xd)).jacobian(x) * sp.Matrix(xd)
            return (x, xd, self.mech.model.parameters), list(gamma)

        return lambdified(self.mech.model, "AugmentedSystem.gamma", build, cse=True)

    def dynamics(self, x, xd, params, t=0.0):
        """``M`` (n x n), ``h`` (n), the potential energy and the power of the
        non-conservative loads at all coordinates ``x`` and all rates ``xd``."""
        dm, index = self.tree
        k = len(index)
        idx = list(index)
        xt = [float(x[i]) for i in idx]
        vt = [float(xd[i]) for i in idx]
        pt = list(params[:self.npar]) + [1.0] * k
        vals = self._dynamics_fn(xt, vt, pt, (t,))
        M = np.zeros((self.n, self.n))
        h = np.zeros(self.n)
        M[np.ix_(idx, idx)] = np.asarray(vals[:k * k], dtype=float).reshape(k, k)
        h[idx] = np.asarray(vals[k * k:k * k + k], dtype=float)
        return M, h, float(vals[-2]), float(vals[-1])

    def jacobian(self, x, params):
        return self.chain.jacobian(np.asarray(x, float), params[:self.npar])

    def gamma(self, x, xd, params):
        if not self.m:
            return np.zeros(0)
        return np.asarray(self._gamma_fn(list(map(float, x)), list(map(float, xd)), list(params[:self.npar])),
                          dtype=float)

    def accelerations(self, x, xd, params, t=0.0, *, with_error=False, dynamics=None):
        """All coordinates' accelerations from the augmented system, the multipliers and
        the system's equilibrated condition number; ``with_error`` adds a bound on each
        acceleration's absolute error: ``AUGMENTED_ERROR_FACTOR * u * cond * |y_s|``
        in the equilibrated unknowns ``y_s``, scaled back to each coordinate.
        ``dynamics`` is :meth:`dynamics` at the same state when the caller has it."""
        M, h, _, _ = dynamics if dynamics is not None else self.dynamics(x, xd, params, t)
        n, m = self.n, self.m
        J = self.jacobian(x, params)
        A = np.zeros((n + m, n + m))
        A[:n, :n] = M
        A[:n, n:] = J.T
        A[n:, :n] = J
        b = np.concatenate([h, -self.gamma(x, xd, params)])
        d = _symmetric_scaling(A, n)
        As = A * d[:, None] * d[None, :]
        cond = equilibrated_cond(As)
        if not np.isfinite(cond):
            out = (np.full(n, np.nan), np.full(m, np.nan), cond)
            return out + (np.full(n, np.inf),) if with_error else out
        with np.errstate(all="ignore"):
            ys = np.linalg.solve(As, b * d)
        y = ys * d
        if not with_error:
            return y[:n], y[n:], cond
        err = AUGMENTED_ERROR_FACTOR * UNIT_ROUNDOFF * cond * float(np.max(np.abs(ys))) * d[:n]
        return y[:n], y[n:], cond, err

    def rates(self, x, chart, xd_independent, params):
        """All coordinates' rates from the independent ones: ``Phi_D x'_D = -Phi_I x'_I``."""
        J = self.jacobian(x, params)
        xd = np.zeros(self.n)
        ind, dep = list(chart.independent), list(chart.dependent)
        xd[ind] = xd_independent
        if dep:
            with np.errstate(all="ignore"):
                xd[dep] = np.linalg.solve(J[:, dep], -J[:, ind] @ np.asarray(xd_independent, float))
        return xd

    def choose_chart(self, x, params):
        """The chart whose dependent block is best conditioned: the pivot columns of a
        QR factorisation with column pivoting of the column-equilibrated ``Phi_x``."""
        n, m = self.n, self.m
        if not m:
            return Chart(tuple(range(n)), (), 1.0)
        J = self.jacobian(x, params)
        Js = J / np.maximum(np.linalg.norm(J, axis=0), 1e-300)
        dep = _pivot_columns(Js, m)
        ind = tuple(i for i in range(n) if i not in dep)
        return Chart(ind, tuple(sorted(dep)), equilibrated_cond(J[:, sorted(dep)]))

    def driver_chart(self, x, params):
        s = len(self.chain.drivers)
        dep = tuple(range(s, self.n))
        J = self.jacobian(x, params)
        return Chart(tuple(range(s)), dep, equilibrated_cond(J[:, list(dep)]) if dep else 1.0)

    def chart_cond(self, x, chart, params):
        if not chart.dependent:
            return 1.0
        return equilibrated_cond(self.jacobian(x, params)[:, list(chart.dependent)])

    def rank_deficiency(self, x, params):
        """Smallest singular value of the row- and column-equilibrated full Jacobian
        (relative to its largest): near 0 where the loops lose a constraint (a branch
        point), which no choice of chart cures."""
        if not self.m:
            return 1.0
        J = self.jacobian(x, params)
        return 1.0 / equilibrated_cond(J)



def _symmetric_scaling(A, n):
    """A diagonal ``d`` for the augmented matrix ``A`` (``n`` coordinates, then the rows
    of the loop closure) that brings both blocks to unit size whatever the units: each
    coordinate by its mass matrix row (``d_c = 1 / sqrt(max_j |M_cj|)``; a coordinate
    without inertia, such as a chord's displacement, takes the median of the others), each
    constraint row by its largest scaled Jacobian entry (``d_r = 1 / max_c |J_rc| d_c``)."""
    M, J = np.abs(A[:n, :n]), np.abs(A[n:, :n])
    mrow = np.max(M, axis=1) if n else np.zeros(0)
    d = np.ones(A.shape[0])
    good = mrow > 0
    if np.any(good):
        dc = 1.0 / np.sqrt(mrow[good])
        d[:n][good] = dc
        d[:n][~good] = float(np.median(dc))
    if A.shape[0] > n:
        jr = np.max(J * d[None, :n], axis=1)
        d[n:] = np.where(jr > 0, 1.0 / np.where(jr > 0, jr, 1.0), 1.0)
    return d


def _pivot_columns(J, m):
    """The ``m`` columns a QR factorisation with column pivoting picks first (SciPy, the
    ``[sim]`` extra: charts are chosen only while integrating)."""
    from scipy.linalg import qr

    _, perm = qr(np.asarray(J, dtype=float), mode="r", pivoting=True)
    return tuple(int(i) for i in perm[:m])


@dataclass(frozen=True)
class AugmentedAnswer:
    """The augmented route's answer at a state given in the driver chart.

    ``error_estimate`` bounds the relative (normwise) error of the driver and body
    accelerations: ``AUGMENTED_ERROR_FACTOR * u * cond`` for the solve, plus twice the
    change the accelerations show when the completed rates are moved by their own
    uncertainty (``u`` times the driver chart's condition, along its worst direction),
    plus twice the change when the positions move by one unit of rounding
    (:func:`position_rounding`). ``why`` says what fails where the estimate passes the
    bound."""

    accelerations: np.ndarray  # all coordinates
    eps: dict
    rates: np.ndarray  # all coordinates
    cond: float
    driver_cond: float
    error_estimate: float
    why: str = ""


def answer(aug, state, grads, bodies):
    """The augmented answer at an assembled :class:`~reducedmech.mechanism.State`;
    ``grads`` (bodies x coordinates) maps coordinate accelerations to the bodies'."""
    x = np.asarray(state.coords, float)
    p = state.params
    s = len(aug.chain.drivers)
    chart = aug.driver_chart(x, p)
    moving = any(v != 0 for v in state.rates)

    def eps_of(xdd):
        return dict(zip(bodies, (float(v) for v in grads @ xdd)))

    if moving and not np.isfinite(chart.cond):
        nan = np.full(aug.n, np.nan)
        return AugmentedAnswer(nan, {}, nan, math.inf, chart.cond, math.inf,
                               "the drivers' rates do not determine the motion at this pose: it is a dead centre "
                               "of the driver coordinates (their dependent block is singular)")
    xd = aug.rates(x, chart, state.rates, p) if moving else np.zeros(aug.n)
    xdd, _, cond, err = aug.accelerations(x, xd, p, state.t, with_error=True)
    if not np.all(np.isfinite(xdd)) or not AUGMENTED_ERROR_FACTOR * UNIT_ROUNDOFF * cond <= ACCURACY_BOUND:
        why = ("the loop-closure Jacobian loses rank here (the loops lose a constraint: a branch point)"
               if aug.rank_deficiency(x, p) < 1e3 * UNIT_ROUNDOFF else
               "the mass matrix on the constraint manifold is singular here (a part moves without inertia)")
        return AugmentedAnswer(xdd, {}, xd, cond, chart.cond, math.inf, why)
    eps = eps_of(xdd)
    est = max(_relative_bound(err[:s], xdd[:s]), _relative_bound(np.abs(grads) @ err, grads @ xdd))
    why = ""
    if not est <= ACCURACY_BOUND:
        why = (f"the accelerations are known only to about {est:.1g} here: they nearly vanish against the "
               f"motion of the other coordinates (near a dead centre of the driver coordinates)")
    def change(x2, xd2):
        """Twice the relative change of the drivers' and the bodies' accelerations when
        the state moves to ``(x2, xd2)``."""
        xdd2, _, _ = aug.accelerations(x2, xd2, p, state.t)
        eps2 = np.array(list(eps_of(xdd2).values()))
        e = np.array(list(eps.values()))
        return 2 * max(_relative_bound(np.abs(xdd2[:s] - xdd[:s]), xdd[:s]), _relative_bound(np.abs(eps2 - e), e))

    if moving and chart.dependent:
        dep = list(chart.dependent)
        J = aug.jacobian(x, p)[:, dep]
        norms = np.maximum(np.linalg.norm(J, axis=0), 1e-300)
        _, _, vt = np.linalg.svd(J / norms[None, :])
        worst = np.zeros(aug.n)
        worst[dep] = vt[-1] / norms
        worst *= UNIT_ROUNDOFF * chart.cond * np.linalg.norm(xd[dep]) / max(np.linalg.norm(worst[dep]), 1e-300)
        est += change(x, xd + worst)
        if not est <= ACCURACY_BOUND:
            why = (f"the drivers' rates determine the dependent rates only to about {est:.1g} here (condition "
                   f"number {chart.cond:.3g} of the driver coordinates' dependent block): a dead centre of the "
                   f"driver coordinates, with the mechanism moving")
    # The rounding of the positions (as received, and in every sine and length computed
    # from them): every coordinate moved by one unit of rounding (alternating signs);
    # where the forces nearly cancel (a spring near its free length at an equilibrium)
    # the answer moves with them.
    if est <= ACCURACY_BOUND:
        est += change(x + position_rounding(x), xd)
        if not est <= ACCURACY_BOUND:
            why = (f"the accelerations are known only to about {est:.1g} here: the forces nearly cancel, so the "
                   f"rounding of the positions moves the answer (near an equilibrium at a dead centre of the "
                   f"driver coordinates)")
    return AugmentedAnswer(xdd, eps, xd, cond, chart.cond, est, why)


def position_rounding(x):
    """One unit of rounding of each coordinate, with alternating signs (a direction no
    geometry is orthogonal to by accident): ``u max(|x_i|, 1) (-1)^i``."""
    x = np.asarray(x, dtype=float)
    return UNIT_ROUNDOFF * np.maximum(np.abs(x), 1.0) * np.where(np.arange(len(x)) % 2 == 0, 1.0, -1.0)


def _relative_bound(err, values):
    """The largest absolute error (bound) over the largest value (0 for no error; ``inf``
    for an error on values that all vanish: no relative bound holds there)."""
    e = float(np.max(err)) if len(err) else 0.0
    v = float(np.max(np.abs(values))) if len(values) else 0.0
    if e == 0:
        return 0.0
    return e / v if v > 0 else math.inf
