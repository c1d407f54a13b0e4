"""The public API: load a spec, derive its partial reduced mechanisms, solve an instant.

>>> import reducedmech
>>> mech = reducedmech.load()                # the bundled paper five-bar
>>> eqs = mech.derive()
>>> res = eqs.evaluate(mech.instant())       # reduced-mechanism route
>>> cla = mech.classical(mech.instant())     # classical Newton-Euler route
"""

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from os import PathLike
from typing import Any

import numpy as np

from .bundled import resolve
from .classical import ClassicalResult, ClassicalSolver
from .compiled import lambdified
from .derivations import derive
from .dynamics import DerivedMechanism
from .errors import MobilityError, SingularPoseError, SpecError
from .kinematics import SINGULAR_TOL, Chain
from .model import Instant, Model
from .numeric import compile_program
from .partition import AugmentedAnswer, AugmentedSystem, equilibrated_cond
from .partition import answer as partition_answer
from .progress import asked, step
from .quantities import Kind, Quantity
from .spec import load_spec
from .tolerances import ACCURACY_BOUND, MASS_ERROR_FACTOR, REDUCED_ERROR_FACTOR, UNIT_ROUNDOFF

__all__ = ["load", "Mechanism", "Equations", "ReducedResult", "State", "Solution"]


def _mass_condition(vals: Mapping[Quantity, float], drivers: tuple[str, ...], mu: tuple[float, ...]) -> float:
    """Condition number of the equilibrated generalized mass matrix, from J*_q and J*_{q,r}."""
    s = len(drivers)
    if s == 1:
        return 1.0
    M = np.empty((s, s))
    for q in range(s):
        M[q, q] = vals[Quantity(Kind.JSTAR, driver=drivers[q])] / mu[q] ** 2
        for r in range(q + 1, s):
            M[q, r] = M[r, q] = vals[Quantity(Kind.JMIX, driver=drivers[q], other=drivers[r])] / (mu[q] * mu[r])
    if not np.all(np.isfinite(M)):
        return float("inf")
    with np.errstate(all="ignore"):
        d = 1.0 / np.sqrt(np.abs(np.diag(M)))
        try:
            c = np.linalg.cond(M * d[:, None] * d[None, :])
        except np.linalg.LinAlgError:
            return float("inf")
    return float(c) if np.isfinite(c) else float("inf")


def load(path: str | PathLike[str] | None = None) -> "Mechanism":
    """Load a spec file (TOML or JSON), or a bundled example by name (``"fourbar"``);
    with no path, the bundled paper five-bar."""
    return Mechanism(load_spec(resolve(path)))


@dataclass(frozen=True)
class State:
    """An assembled state: all coordinates (drivers first), the drivers' rates, the
    parameter values (the spec's parameters, then the scales ``mu_q``) and the time
    (for loads that depend on it)."""

    coords: tuple[float, ...]
    rates: tuple[float, ...]
    params: tuple[float, ...]
    t: float = 0.0


@dataclass
class ReducedResult:
    """The reduced-mechanism route's results at one state (SI units, rad).

    ``accelerations`` are the exact driver accelerations; ``eps53`` the paper's
    decoupled eq. (53) for each driver. ``route`` says which solve answered: ``"reduced"``
    (the driver chart's partial reduced mechanisms) or ``"augmented"`` (all coordinates
    with the loop closure as constraints, near a dead centre of the driver chart);
    ``error_estimate`` bounds the relative error of ``accelerations`` and ``eps``
    (at most :data:`~reducedmech.tolerances.ACCURACY_BOUND`). ``reduced_valid`` is False
    where the driver chart's quantities (mu, J*, the reduced moments, K, H) do not meet
    that bound; they are NaN where they are not defined. ``mu[(body, driver)]`` are the reduction factors
    ``mu_{j,q}``; ``Jstar``, ``Mext``, ``Min`` are indexed by driver; ``Jmix`` and
    ``coupling`` by driver pairs.
    """

    accelerations: dict[str, float]
    eps53: dict[str, float]
    omega: dict[str, float]
    eps: dict[str, float]
    mu: dict[tuple[str, str], float]
    Jstar: dict[str, float]
    Jmix: dict[tuple[str, str], float]
    Mext: dict[str, float]
    Min: dict[str, float]
    coupling: dict[tuple[str, str], float]
    K: dict[tuple[str, str], float]
    H: dict[tuple[str, str, str], float]
    coords: dict[str, float]
    singularity: float
    cond: float  # of the reduced solve: max(cond of the equilibrated Phi_d, cond of the equilibrated M)
    route: str = "reduced"
    error_estimate: float = 0.0
    reduced_valid: bool = True

    def as_dict(self) -> dict[str, Any]:
        key = lambda k: "/".join(k) if isinstance(k, tuple) else k  # noqa: E731
        out: dict[str, Any] = {}
        for name, value in self.__dict__.items():
            if isinstance(value, dict):
                out[name] = {key(k): float(v) for k, v in value.items()}
            elif isinstance(value, (str, bool)):
                out[name] = value
            else:
                out[name] = float(value)
        return out


@dataclass
class Solution:
    """Both methods at one instant.

    ``accelerations`` is the answer, within :data:`~reducedmech.tolerances.ACCURACY_BOUND`:
    the reduced mechanisms' (``source`` "reduced"), near a dead centre of the driver chart
    the augmented route's ("augmented"), or, where neither meets the bound
    (``singular`` holds the report) and the mechanism is at rest, the classical
    method's ("classical").
    """

    accelerations: dict[str, float]
    source: str
    state: State
    reduced: ReducedResult | None
    classical: ClassicalResult | None
    singular: SingularPoseError | None = None


class Mechanism:
    """A loaded mechanism spec."""

    def __init__(self, model: Model) -> None:
        self.model = model

    @cached_property
    def chain(self) -> Chain:
        return Chain(self.model)

    def derive(self, progress: bool = False) -> "Equations":
        """Derive (once) and return the :class:`Equations`; ``progress``: a bar over the
        derivation's phases on a terminal when it takes long (:mod:`reducedmech.progress`)."""
        if not progress:  # the common call (once derived, every evaluation asks again): no context
            return self._equations
        with asked():
            return self._equations

    @cached_property
    def _equations(self) -> "Equations":
        return Equations(self, derive(self.model))

    @cached_property
    def augmented(self) -> AugmentedSystem:
        """The augmented equations in all coordinates (:mod:`reducedmech.partition`)."""
        return AugmentedSystem(self)

    @cached_property
    def _angle_gradients_fn(self) -> Callable[..., list[list[float]]]:
        def build() -> tuple[Any, Any]:
            import sympy as sp

            chain = self.chain
            return ((self.model.parameters,),
                    [[sp.diff(chain.theta[b], c) for c in chain.coords] for b in self.model.bodies])

        return lambdified(self.model, "Mechanism.angle_gradients", build)

    def angle_gradients(self, params: tuple[float, ...]) -> np.ndarray:
        """``d(theta_body)/dx`` (bodies x coordinates): every body's angle is linear in the
        coordinates, so its angular velocity and acceleration are these rows times the
        coordinates' rates and accelerations. ``params``: the spec's parameters first."""
        npar = len(self.model.parameters)
        return np.asarray(self._angle_gradients_fn(list(params[:npar])), dtype=float)

    def augmented_answer(self, state: State) -> AugmentedAnswer:
        """The augmented route at an assembled state in the driver chart (used near its
        dead centres): all accelerations, the bodies' and an error estimate."""
        return partition_answer(self.augmented, state, self.angle_gradients(state.params), list(self.model.bodies))

    @cached_property
    def _classical(self) -> ClassicalSolver:
        return ClassicalSolver(self.chain)

    def instant(self, *, drivers: Mapping[str, float] | None = None, rates: Mapping[str, float] | None = None,
                guess: Mapping[str, float] | None = None) -> Instant:
        """The spec's instant, with any of its fields replaced (dicts by name, SI/rad)."""
        inst = self.model.instant
        return Instant({**inst.drivers, **(drivers or {})}, {**inst.guess, **(guess or {})},
                       {**inst.rates, **(rates or {})})

    def parameter_vector(self, params: Mapping[str, float] | None = None,
                         mu: Mapping[str, float] | None = None) -> tuple[float, ...]:
        """Parameter values in the derived order (spec parameters, then ``mu_q``)."""
        params = dict(params or {})
        unknown = [k for k in params if k not in self.model.defaults]
        if unknown:
            raise SpecError(f"unknown parameter {unknown[0]!r}", source=self.model.source,
                            where="--set", hint=f"parameters: {', '.join(self.model.defaults) or 'none'}")
        vals = [params.get(p.name, self.model.defaults[p.name]) for p in self.model.parameters]
        mu = mu or {}
        return tuple(float(v) for v in vals) + tuple(float(mu.get(d.name, 1.0)) for d in self.model.drivers)

    def assemble(self, instant: Instant | None = None, params: Mapping[str, float] | None = None,
                 mu: Mapping[str, float] | None = None) -> State:
        """Position analysis: the :class:`State` of an instant (Newton, branch of the guesses)."""
        instant = instant or self.model.instant
        chain = self.chain
        pvec = self.parameter_vector(params, mu)
        npar = len(self.model.parameters)
        missing = [n for n in chain.dependent_names if n not in instant.guess]
        if missing:
            raise SpecError("required: a guess for every dependent coordinate (it picks the assembly branch)",
                            source=self.model.source, where=f"instant.guess.{missing[0]}",
                            hint=f"add {missing[0]} = ... under [instant] guess")
        x = chain.assemble([instant.drivers[d.name] for d in self.model.drivers],
                           [instant.guess[n] for n in chain.dependent_names], pvec[:npar])
        mobility = chain.check_mobility(x, pvec[:npar])
        if mobility > len(self.model.drivers):
            raise MobilityError(f"the mechanism has mobility {mobility} at this pose (rank of the constraint "
                                f"Jacobian) but the spec names {len(self.model.drivers)} driver(s)",
                                source=self.model.source, where="drivers.list")
        return State(tuple(float(v) for v in x), tuple(float(instant.rates[d.name]) for d in self.model.drivers), pvec)

    @property
    def _pose_fn(self) -> Callable[..., list[float]]:
        return self.chain.pose_function

    def body_poses(self, state: State) -> dict[str, tuple[float, float, float]]:
        """Every body's frame origin and angle at an assembled state: ``{body: (x, y, theta)}``."""
        npar = len(self.model.parameters)
        vals = self._pose_fn(state.coords, state.params[:npar])
        return {b: (float(vals[3 * i]), float(vals[3 * i + 1]), float(vals[3 * i + 2]))
                for i, b in enumerate(self.model.bodies)}

    def classical(self, instant: Instant | State | None = None,
                  params: Mapping[str, float] | None = None, *, strict: bool = True) -> ClassicalResult:
        """The classical Newton-Euler method at an instant: a :class:`ClassicalResult`.

        Raises :class:`SingularPoseError` where its error estimate passes the accuracy
        bound; ``strict=False`` returns the answer with its ``error_estimate`` instead
        (e.g. for a state of equilibrium, whose accelerations vanish: no relative bound
        holds for them)."""
        st = instant if isinstance(instant, State) else self.assemble(instant, params)
        npar = len(self.model.parameters)
        return self._classical.solve(np.array(st.coords), st.rates, st.params[:npar], st.t, strict=strict)

    def solve(self, instant: Instant | State | None = None, params: Mapping[str, float] | None = None,
              mu: Mapping[str, float] | None = None) -> Solution:
        """Solve an instant by both methods: a :class:`Solution`.

        A singular pose is reported (``Solution.singular``), never answered with
        silently wrong numbers; where the classical method in absolute coordinates is
        still regular its answer is offered, flagged by ``source = "classical"``.
        Raises :class:`SingularPoseError` when neither method can answer.
        """
        st = instant if isinstance(instant, State) else self.assemble(instant, params, mu)
        step("the reduced mechanisms")  # the phases of an enclosing progress stage (the CLI's)
        try:
            red = self.derive().evaluate(st)
        except SingularPoseError as exc:
            if any(st.rates):
                raise  # moving through a dead centre: the true accelerations are unbounded
            step("the classical method")
            cla = self.classical(st)  # at rest; raises in turn where the classical route is singular too
            return Solution({k: float(v) for k, v in cla.accelerations.items()}, "classical", st, None, cla, exc)
        step("the classical method")
        try:
            return Solution(dict(red.accelerations), red.route, st, red, self.classical(st))
        except SingularPoseError:
            return Solution(dict(red.accelerations), red.route, st, red, None)

    def condition(self, state: State) -> float:
        """Condition number of the column-equilibrated loop-closure Jacobian ``Phi_d``."""
        chain = self.chain
        npar = len(self.model.parameters)
        if not chain.dependent:
            return 1.0
        return equilibrated_cond(chain.jacobian(np.array(state.coords), state.params[:npar])[:, len(chain.drivers):])


class Equations:
    """The derived partial reduced mechanisms of a :class:`Mechanism`."""

    def __init__(self, mechanism: Mechanism, derived: DerivedMechanism) -> None:
        self.mechanism = mechanism
        self.derived = derived

    @property
    def derive_seconds(self) -> float:
        return self.derived.derive_seconds

    @cached_property
    def _outputs(self) -> dict[Quantity, Any]:
        return self.derived.outputs()

    @cached_property
    def _indicator_fn(self) -> Callable[..., list[float]]:
        d = self.derived
        return compile_program(d.program, [d.coords, d.rates, d.params, (d.time,)], d.singular + [d.mass_det],
                               cache_as=(d.model, "Equations.indicator"))

    @cached_property
    def _evaluate_fn(self) -> Callable[..., list[float]]:
        d = self.derived
        return compile_program(d.program, [d.coords, d.rates, d.params, (d.time,)], list(self._outputs.values()),
                               cache_as=(d.model, "Equations.evaluate"))

    @cached_property
    def _inverse_fn(self) -> Callable[..., list[float]]:
        d = self.derived
        return compile_program(d.program, [d.coords, d.rates, d.params, (d.time,), d.qdd], list(d.tau),
                               cache_as=(d.model, "Equations.inverse_dynamics"))

    def inverse_dynamics(self, state: State, accelerations: Mapping[str, float]) -> dict[str, float]:
        """The driving moments (forces for sliders) that prescribed driver ``accelerations``
        (driver -> value) need at an assembled :class:`State`, beyond the spec's loads:
        ``tau = M qdd - Q - Q_in``. Returns driver -> value."""
        d = self.derived
        qdd = [float(accelerations[q]) for q in d.driver_names]
        vals = self._inverse_fn(state.coords, state.rates, state.params, (state.t,), qdd)
        return dict(zip(d.driver_names, vals))

    def driver_chart_accelerations(self, state: State) -> dict[str, float]:
        """The driver chart's accelerations with no guard (NaN where a block is exactly
        singular): what the reduced route alone gives, for studies of its failure."""
        d = self.derived
        try:
            with np.errstate(all="ignore"):
                vals = dict(zip(self._outputs, self._evaluate_fn(state.coords, state.rates, state.params, (state.t,))))
        except (ArithmeticError, ValueError):
            return dict.fromkeys(d.driver_names, math.nan)
        return {q: float(vals[Quantity(Kind.ACC, driver=q, coordinate=q)]) for q in d.driver_names}

    def mpmath_function(self) -> Callable[..., dict[Quantity, Any]]:
        """The whole program as an mpmath function ``f(coords, rates, params, (t,)) -> dict``
        keyed by :class:`~reducedmech.quantities.Quantity` (e.g. ``Quantity(Kind.ACC,
        driver="crank", coordinate="crank")``)."""
        d = self.derived
        f = compile_program(d.program, [d.coords, d.rates, d.params, (d.time,)], list(self._outputs.values()), "mpmath")
        names = list(self._outputs)
        return lambda *args: dict(zip(names, f(*args)))

    def evaluate(self, instant: Instant | State | None = None, params: Mapping[str, float] | None = None,
                 mu: Mapping[str, float] | None = None, *, tol: float = SINGULAR_TOL,
                 overrides: Mapping[str, float] | None = None) -> ReducedResult:
        """Evaluate every derived quantity at an instant (or an assembled :class:`State`).

        Raises :class:`SingularPoseError` where a block of the loop-closure Jacobian has
        a singularity indicator below ``tol`` (see :data:`kinematics.SINGULAR_TOL`).

        ``overrides`` (name -> value) forces intermediates, named as ``reducedmech
        derive`` prints them, to given values: a what-if, e.g. to replay the paper's
        inconsistent inputs (the primary acceleration ``acc0_beam = 5200``).
        """
        mech = self.mechanism
        if isinstance(instant, State) and (params or mu):
            raise ValueError("params and mu are part of an assembled State: pass them to Mechanism.assemble")
        st = instant if isinstance(instant, State) else mech.assemble(instant, params, mu)
        d = self.derived
        ind = self._indicator_fn(st.coords, st.rates, st.params, (st.t,))
        sing = min([math.sqrt(abs(v)) for v in ind[:-1]] or [1.0])
        if overrides:
            names = tuple(sorted(overrides))
            unknown = [n for n in names if n not in {sym.name for sym, _ in d.program.assignments}]
            if unknown:
                raise SpecError(f"no intermediate called {unknown[0]!r}", hint="see `reducedmech derive`")
            fn = compile_program(d.program, [d.coords, d.rates, d.params, (d.time,)], list(self._outputs.values()),
                                 overrides=names)
            vals = dict(zip(self._outputs, fn(st.coords, st.rates, st.params, (st.t,), dict(overrides))))
        else:
            try:
                with np.errstate(all="ignore"):  # an exactly singular block or mass matrix: guarded below
                    vals = dict(zip(self._outputs, self._evaluate_fn(st.coords, st.rates, st.params, (st.t,))))
            except (ArithmeticError, ValueError):  # a division by an exactly singular block
                vals = dict.fromkeys(self._outputs, math.nan)
        drv, bodies = d.driver_names, d.body_names
        cond_phi = mech.condition(st)
        cond_m = _mass_condition(vals, drv, st.params[len(mech.model.parameters):])
        cond = max(cond_phi, cond_m)
        estimate = UNIT_ROUNDOFF * (REDUCED_ERROR_FACTOR * cond_phi ** 2 + MASS_ERROR_FACTOR * cond_m)
        valid = sing >= tol and estimate <= ACCURACY_BOUND
        if valid and not ind[-1] > 0:
            raise SingularPoseError("the drivers carry no inertia: the generalized mass matrix is singular",
                                    source=mech.model.source, where="bodies",
                                    hint="give a mass or an inertia to a body that moves with each driver")
        valid = valid and bool(ind[-1] > 0)
        route = "reduced"
        if overrides and not valid:
            raise SingularPoseError(
                f"near-singular pose: the driver chart's solve would lose more than the bound here (estimated "
                f"error {estimate:.2g}, condition numbers {cond_phi:.3g} of Phi_d, {cond_m:.3g} of M)",
                source=mech.model.source, where="instant", indicator=sing, cond=cond)
        if not valid:
            aug = mech.augmented_answer(st)
            if not aug.error_estimate <= ACCURACY_BOUND:
                raise SingularPoseError(f"singular pose: {aug.why}", source=mech.model.source, where="instant",
                                        indicator=sing, cond=max(cond_phi, aug.cond),
                                        hint="move the drivers away from this pose" if "rank" in aug.why or
                                        "inertia" in aug.why else "give the instant at rest, or a pose a little "
                                        "away from the dead centre")
            route, estimate = "augmented", aug.error_estimate
            for q, name in enumerate(drv):
                vals[Quantity(Kind.ACC, driver=name, coordinate=name)] = float(aug.accelerations[q])
            for b in bodies:
                vals[Quantity(Kind.EPS, body=b)] = float(aug.eps[b])

        def by(kind: Kind, **keys: Any) -> float:
            return vals[Quantity(kind, **keys)]

        return ReducedResult(
            accelerations={q: by(Kind.ACC, driver=q, coordinate=q) for q in drv},
            eps53={q: by(Kind.EPS53, driver=q) for q in drv},
            omega={b: by(Kind.OMEGA, body=b) for b in bodies},
            eps={b: by(Kind.EPS, body=b) for b in bodies},
            mu={(b, q): by(Kind.REDUCTION_FACTOR, body=b, driver=q) for b in bodies for q in drv},
            Jstar={q: by(Kind.JSTAR, driver=q) for q in drv},
            Jmix={k: by(Kind.JMIX, driver=k[0], other=k[1]) for k in d.partials["Jmix"]},
            Mext={q: by(Kind.MEXT, driver=q) for q in drv},
            Min={q: by(Kind.MIN, driver=q) for q in drv},
            coupling={k: by(Kind.COUPLING, driver=k[0], other=k[1]) for k in d.partials["coupling"]},
            K={k: by(Kind.INFLUENCE, driver=k[1], coordinate=k[0]) for k in d.K},
            H={k: by(Kind.SECOND_PARTIAL, driver=k[1], other=k[2], coordinate=k[0]) for k in d.H},
            coords=dict(zip(d.chain.coord_names, st.coords)),
            singularity=sing,
            cond=cond,
            route=route,
            error_estimate=float(estimate),
            reduced_valid=bool(valid),
        )
