"""The classical method (paper section 8.1; docs/method.md section 7): Newton-Euler
equations of every body with the joint reactions as unknowns, together with the
acceleration constraints, as one coupled linear system solved numerically.

It is the independent route that checks the reduced method and the only source of the
joint reactions. It shares nothing with the reduced-mechanism derivation beyond the spec
and the position analysis: the velocities are solved here in absolute coordinates from
the joint velocity constraints. Each joint kind writes its own constraint rows and
reaction columns (:mod:`reducedmech.joints`) on a :class:`Frame` of the pose.
"""

import copy
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

from .compiled import lambdified
from .errors import SingularPoseError
from .joints import perp
from .loads import BodyMoment, ProbeKinematics, lower
from .model import GROUND
from .tolerances import ACCURACY_BOUND, UNIT_ROUNDOFF

__all__ = ["ClassicalResult", "ClassicalSolver", "SOLVE_ERROR_FACTOR", "RATE_ERROR_WEIGHT"]

SOLVE_ERROR_FACTOR = 10.0
"""Each of the classical route's two LU solves (partial pivoting; the velocity system and
the Newton-Euler system both equilibrated by their physical units, a length scale and a
mass scale) is taken to lose up to ``SOLVE_ERROR_FACTOR * u * cond`` of the largest
equilibrated unknown in every equilibrated unknown (``cond`` the 2-norm condition number
of the matrix solved). Measured towards the dead centres of the paper five-bar and of the
four-bar driven by its rocker (several crank angles and rates), the answers' errors stay
below 0.05 of the estimate at rest and below 0.1 of it moving (tests/test_classical_bound.py
asserts that they stay below it)."""

RATE_ERROR_WEIGHT = 2.0
"""Moving, the velocities' own error feeds the accelerations: the estimate adds this
multiple of the change of the answer when the velocities are moved by
``u * cond * |w|`` (equilibrated) along the velocity system's worst direction (as the
augmented route does, :func:`reducedmech.partition.answer`). Measured moving, the answers'
errors stay below 0.2 of the estimate with weight 1; 2 leaves a margin of about ten."""


def _relative(err, values):
    """The largest absolute error (bound) over the largest value, normwise; 0 for no
    error, ``inf`` for an error on values that are all exactly zero."""
    e = float(np.max(err)) if len(err) else 0.0
    v = float(np.max(np.abs(values))) if len(values) else 0.0
    if e == 0:
        return 0.0
    return e / v if v > 0 else np.inf


class Frame:
    """The numeric pose of every body at one state and, once solved, its velocities and
    accelerations (of each body's reference point: its centre of mass, the frame origin
    if massless): what the joints' classical rows read (:mod:`reducedmech.joints`)."""

    def __init__(self, idx, pose, R, ref, ground, points):
        self.idx, self.pose, self.R, self.ref = idx, pose, R, ref
        self.ground, self.points = ground, points
        self.nb = len(idx)
        self.vel = None  # body -> (vx, vy, omega)
        self.acc = None  # body -> (ax, ay, alpha)

    def column(self, body):
        """The first of the body's three unknowns ``(x, y, theta)``; ``None`` for the ground."""
        return None if body == GROUND else 3 * self.idx[body]

    def world(self, pref):
        """World position of a point reference."""
        if pref.body == GROUND:
            return self.ground[pref.point]
        return self.pose[self.idx[pref.body], :2] + self.R[pref.body] @ self.points[pref.body][pref.point]

    def arm(self, body, pw):
        """From the body's reference point to the world point ``pw``."""
        return pw - self.ref[body] if body != GROUND else None

    def turn(self, body, v):
        """A vector of the body's frame in the world."""
        return self.R[body] @ v if body != GROUND else v

    def omega_of(self, body):
        return 0.0 if body == GROUND else self.vel[body][2]

    def eps_of(self, body):
        return 0.0 if body == GROUND else self.acc[body][2]

    def vpoint(self, body, pw):
        """Velocity of the body's material point at ``pw``."""
        if body == GROUND:
            return np.zeros(2)
        return self.vel[body][:2] + self.vel[body][2] * perp(self.arm(body, pw))

    def apoint(self, body, pw):
        """Acceleration of the body's material point at ``pw``."""
        if body == GROUND:
            return np.zeros(2)
        rr = self.arm(body, pw)
        return self.acc[body][:2] + self.acc[body][2] * perp(rr) - self.vel[body][2] ** 2 * rr

    def material_row(self, body, pw, direction):
        """Row vector c with c . v = direction . (velocity of body's material point at pw)."""
        row = np.zeros(3 * self.nb)
        i = self.column(body)
        if i is None:
            return row
        row[i:i + 2] = direction
        row[i + 2] = direction @ perp(self.arm(body, pw))
        return row

    def force_column(self, E, col, body, pw, F):
        """The unknown ``col`` times the force ``F`` at ``pw`` on ``body``, moved to the
        left-hand side of the body's Newton-Euler rows."""
        i = self.column(body)
        if i is None:
            return
        r = self.arm(body, pw)
        E[i, col] -= F[0]
        E[i + 1, col] -= F[1]
        E[i + 2, col] -= r[0] * F[1] - r[1] * F[0]

    def moment_column(self, E, col, body, M):
        """The unknown ``col`` times the moment ``M`` on ``body``, on the left-hand side."""
        i = self.column(body)
        if i is not None:
            E[i + 2, col] -= M


@dataclass
class ClassicalResult:
    """Accelerations and joint reactions by the classical method, SI units.

    ``reactions[joint]`` is what the joint's second body exerts on its first body, the
    components named by the joint's ``reaction_names`` (:mod:`reducedmech.joints`): the
    force ``(Fx, Fy)`` of a revolute pair, ``(Fx, Fy, Mz)`` of a prismatic pair (with the
    moment), ``(Fx, Fy, Fn)`` of a gear pair (the tooth force and its normal magnitude).
    """

    accelerations: dict
    omega: dict
    eps: dict
    reactions: dict
    kinetic_energy: float
    cond: float
    #: A bound on the relative (normwise) error of the driver accelerations and of the
    #: bodies' angular accelerations, whichever is larger (docs/method.md section 13); at
    #: most ACCURACY_BOUND, or the solve raises SingularPoseError instead (unless it was
    #: asked not to: ``strict=False``).
    error_estimate: float = 0.0
    #: Condition number of the equilibrated velocity system (1 at rest: no velocity solve).
    velocity_cond: float = 1.0
    #: What the frame receives from the mechanism: the force ``(Fx, Fy)`` [N] and the
    #: moment about the world origin [N m] of every joint with the ground and of every
    #: load that reacts on it (a motor's stator, a spring anchored to it). Balancing
    #: aims at both (they equal the frame-free loads less the rates of the momentum).
    shaking_force: tuple = (math.nan, math.nan)
    shaking_moment: float = math.nan


class ClassicalSolver:
    """Assembles and solves the classical Newton-Euler system of a model."""

    def __init__(self, chain):
        self.chain = chain
        model = chain.model
        self.model = model
        self.bodies = list(model.bodies)
        self._pose = chain.pose_function
        self._params = lambdified(model, "ClassicalSolver.parameters", lambda: ((model.parameters,),
                                                                               self._param_exprs()))
        self._joint_params = lambdified(model, "ClassicalSolver.joint_parameters", lambda: (
            (model.parameters,), [e for j in model.joints for e in j.classical_parameters()]))

    def _param_exprs(self):
        """Every numeric spec quantity the method needs, as one flat list."""
        model = self.model
        exprs = []
        for b in self.bodies:
            body = model.bodies[b]
            exprs += [body.mass if body.mass is not None else 0, body.inertia if body.inertia is not None else 0]
            exprs += list(body.com) if body.com is not None else [0, 0]
            for p in body.points.values():
                exprs += list(p)
        for p in model.ground.values():
            exprs += list(p)
        for pt in self._load_points.values():
            exprs += list(pt.local)  # the loads' points: see _load_exprs
        return exprs

    @cached_property
    def _probe(self):
        """The loads lowered once to primitives (:mod:`reducedmech.loads`), their points'
        positions and velocities as placeholders that :meth:`solve` fills."""
        probe = ProbeKinematics(self.bodies)
        return probe, lower(self.model, probe)

    @cached_property
    def _load_points(self):
        """Every point the loads act at or ask about, by key (the probe's first)."""
        probe, lowering = self._probe
        pts = {key: pt for key, (pt, _, _) in probe.points.items()}
        for prim in lowering.primitives:
            if not isinstance(prim, BodyMoment):
                pts.setdefault(prim.point.key, prim.point)
        return pts

    def _load_exprs(self):
        """The primitives' values: a moment's value, a force's two components (world or
        body frame), functions of t, the body angles and angular velocities, the prismatic
        pairs' displacements and rates (spec names) and the probed points' positions and
        velocities."""
        exprs = []
        for prim in self._probe[1].primitives:
            exprs += [prim.value] if isinstance(prim, BodyMoment) else [prim.fx, prim.fy]
        return exprs

    @property
    def _state_symbols(self):
        model = self.model
        sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731
        prism = [j.coordinate.name for j in model.joints if j.coordinate is not None]
        return ([sym(f"phi_{b}") for b in self.bodies], [sym(f"dphi_{b}") for b in self.bodies],
                [sym(f"s_{j}") for j in prism], [sym(f"ds_{j}") for j in prism], sym("t"))

    def solve(self, x, rates, pvals, t=0.0, system_only=False, velocities=None, strict=True):
        """Accelerations and reactions at the assembled pose ``x`` with driver ``rates``.

        The answer carries an estimate of its own error (:attr:`ClassicalResult.error_estimate`)
        from the conditioning of the two solves performed; where it exceeds ACCURACY_BOUND
        a :class:`SingularPoseError` is raised instead of an answer. With ``strict=False``
        the answer is returned all the same and the caller judges its estimate: for the
        reactions under a prescribed motion of constant speed, say, where the accelerations
        vanish and no relative bound on them can hold. A system that is singular, or
        velocities the rates do not determine at all, raise in either case.

        With ``system_only`` it returns the assembled linear system ``(E, f)`` instead
        (unknowns: ``(ax, ay, alpha)`` of every body's centre, then the reactions), for
        batched solves; ``velocities`` (every body's ``(vx, vy, omega)`` of its reference
        point, in body order) then replaces the velocity solve."""
        model = self.model
        if not hasattr(self, "_loads_fn"):
            def loads():
                th, om, ss, ds, tt = self._state_symbols
                return (th, om, ss, ds, tt, model.parameters, self._probe[0].symbols()), self._load_exprs()

            self._loads_fn = lambdified(model, "ClassicalSolver.loads", loads)
        vals = iter(self._params(pvals))
        nb = len(self.bodies)
        idx = {b: i for i, b in enumerate(self.bodies)}
        mass, inertia, com, points = {}, {}, {}, {}
        for b in self.bodies:
            mass[b], inertia[b] = next(vals), next(vals)
            com[b] = np.array([next(vals), next(vals)])
            points[b] = {p: np.array([next(vals), next(vals)]) for p in model.bodies[b].points}
        ground = {p: np.array([next(vals), next(vals)]) for p in model.ground}
        jvals = iter(self._joint_params(pvals))
        jparams = [tuple(next(jvals) for _ in j.classical_parameters()) for j in model.joints]
        pose = np.array(self._pose(x, pvals)).reshape(nb, 3)
        R = {b: np.array([[np.cos(pose[i, 2]), -np.sin(pose[i, 2])], [np.sin(pose[i, 2]), np.cos(pose[i, 2])]])
             for b, i in idx.items()}
        # Reference point of each body: its centre of mass (the frame origin if massless).
        ref = {b: pose[i, :2] + R[b] @ com[b] for b, i in idx.items()}
        fr = Frame(idx, pose, R, ref, ground, points)
        arm = fr.arm
        joints = {j.name: (j, jp) for j, jp in zip(model.joints, jparams)}
        # Each joint's constraint rows and reaction unknowns start at its offset.
        offsets = np.cumsum([0] + [j.n_reactions for j in model.joints]).tolist()
        njr = offsets[-1]

        # Joint velocity-constraint rows, in absolute velocities (vx, vy, omega) of ref points.
        nd = len(model.drivers)
        A = np.zeros((njr + nd, 3 * nb))
        for j, o, jp in zip(model.joints, offsets, jparams):
            j.velocity_rows(fr, jp, A, o)
        for i, d in enumerate(model.drivers):
            row = njr + i
            if d.kind == "angle":
                A[row, 3 * idx[d.name] + 2] = 1.0
            else:
                A[row] = joints[d.name][0].driver_velocity_row(fr, joints[d.name][1])
        rhs = np.zeros(njr + nd)
        rhs[njr:] = [rates[i] for i in range(nd)]
        vsolve = None
        if velocities is not None:
            v = np.asarray(velocities, dtype=float)
        elif not np.any(rhs):
            v = np.zeros(3 * nb)  # at rest: no velocity solve, so a dead centre in driver coordinates is harmless
        else:
            # Equilibrated by the rows' and the unknowns' units (as the Newton-Euler system
            # below): the unknowns (v / ell, omega) are then of one size. (Ruiz's iterative
            # scaling is not unique here and can leave them apart by the ratio of the units.)
            ell = self.chain.length_scale(pvals)
            rv = np.ones(njr + nd)
            for j, o in zip(model.joints, offsets):
                rv[o:o + j.n_reactions] = j.classical_scales(ell, 1.0)[0]
            rv[njr:] = [1.0 if d.kind == "angle" else 1 / ell for d in model.drivers]
            cv = np.tile([ell, ell, 1.0], nb)
            vsolve = _velocity_solve(rv[:, None] * A * cv[None, :], rv * rhs, cv, model.source)
            v = vsolve.v
        vel = {b: v[3 * i:3 * i + 3] for b, i in idx.items()}
        omega = {b: vel[b][2] for b in self.bodies}
        fr.vel = vel
        vpoint = fr.vpoint

        svals, dsvals = [], []
        for j, jp in zip(model.joints, jparams):
            if j.coordinate is not None:
                s_, ds_ = j.coordinate_state(fr, jp)
                svals.append(s_)
                dsvals.append(ds_)
        load_local = {key: np.array([next(vals), next(vals)]) for key in self._load_points}

        def load_point(pt):
            """World position of a loads' point."""
            if pt.body == GROUND:
                return load_local[pt.key]
            return pose[idx[pt.body], :2] + R[pt.body] @ load_local[pt.key]

        probed = []
        for pt, _, _ in self._probe[0].points.values():
            pw = load_point(pt)
            probed += [*pw, *vpoint(pt.body, pw)]
        load_vals = iter(self._loads_fn([pose[idx[b], 2] for b in self.bodies], [omega[b] for b in self.bodies],
                                        svals, dsvals, t, pvals, probed))

        # Unknowns: (ax, ay, alpha) of every body, then each joint's reaction unknowns.
        n = 3 * nb + njr
        E = np.zeros((n, n))
        f = np.zeros(n)
        # Newton-Euler rows 0..3nb-1: m a - sum F = 0, J alpha - sum M_C = 0.
        for b, i in idx.items():
            E[3 * i, 3 * i] = mass[b]
            E[3 * i + 1, 3 * i + 1] = mass[b]
            E[3 * i + 2, 3 * i + 2] = inertia[b]

        def add_force(body, pw, F, col=None):
            """Apply force F at world point pw on body: to f (known) or E (unknown, column col)."""
            if body == GROUND:
                return
            i = 3 * idx[body]
            r = arm(body, pw)
            mz = r[0] * F[1] - r[1] * F[0]
            if col is None:
                f[i] += F[0]
                f[i + 1] += F[1]
                f[i + 2] += mz
            else:
                E[i, col] -= F[0]
                E[i + 1, col] -= F[1]
                E[i + 2, col] -= mz

        def add_moment(body, M, col=None):
            if body == GROUND:
                return
            if col is None:
                f[3 * idx[body] + 2] += M
            else:
                E[3 * idx[body] + 2, col] -= M

        row = 3 * nb
        base = 3 * nb
        variant = [0] * len(model.joints)
        for j, o, jp in zip(model.joints, offsets, jparams):
            j.apply_reactions(fr, jp, E, base + o)
        frame_F, frame_M = np.zeros(2), 0.0  # what the loads apply to the ground
        for prim in self._probe[1].primitives:
            if isinstance(prim, BodyMoment):
                M = next(load_vals)
                add_moment(prim.on, M)
                add_moment(prim.reacts, -M)
                frame_M += M * ((prim.on == GROUND) - (prim.reacts == GROUND))
            else:
                F = np.array([next(load_vals), next(load_vals)])
                if prim.point.body == GROUND:
                    pw = load_point(prim.point)
                    frame_F += F
                    frame_M += pw[0] * F[1] - pw[1] * F[0]
                    continue  # a force on the ground does no work
                if prim.frame == "body":
                    F = R[prim.point.body] @ F
                add_force(prim.point.body, load_point(prim.point), F)
        # Acceleration-constraint rows (the NE rows need no centripetal terms: ref = centre).
        for j, o, jp in zip(model.joints, offsets, jparams):
            j.acceleration_rows(fr, jp, E, f, row + o)
        if system_only:
            return E, f
        # Scale rows and columns by their physical units (a mass scale mc, the length scale
        # ell): the condition number and the solve are then the same in any unit system.
        ell = self.chain.length_scale(pvals)
        mc = max([mass[b] for b in self.bodies if mass[b] > 0]
                 + [inertia[b] / ell**2 for b in self.bodies if inertia[b] > 0] or [1.0])
        dr, dc = np.ones(n), np.ones(n)
        for i in range(nb):
            dr[3 * i:3 * i + 2] = 1 / (mc * ell)
            dr[3 * i + 2] = 1 / (mc * ell * ell)
            dc[3 * i:3 * i + 2] = ell
        for j, o in zip(model.joints, offsets):
            rows_, cols_ = j.classical_scales(ell, mc)
            dr[base + o:base + o + j.n_reactions] = rows_
            dc[base + o:base + o + j.n_reactions] = cols_

        def solve_scaled():
            Es = dr[:, None] * E * dc[None, :]
            with np.errstate(all="ignore"):
                cond = float(np.linalg.cond(Es))
            try:
                ys = np.linalg.solve(Es, dr * f)
            except np.linalg.LinAlgError:
                ys = np.full(n, np.nan)
            # The estimate below exceeds the bound whenever this does: report the system itself.
            if not (np.all(np.isfinite(ys)) and SOLVE_ERROR_FACTOR * UNIT_ROUNDOFF * cond <= ACCURACY_BOUND):
                raise SingularPoseError(f"the classical Newton-Euler system is singular at this pose (condition "
                                        f"number {cond:.3g})", source=model.source, where="instant", cond=cond)
            return Es, ys, cond

        Es, ys, cond = solve_scaled()
        sol = dc * ys
        # A reaction that is not physical as applied (a gear's teeth pulling) is applied
        # its other way (the other flank) and the system solved again; the accelerations
        # do not depend on it.
        redo = [k for k, (j, o) in enumerate(zip(model.joints, offsets))
                if j.variants > 1 and not j.accepts(sol[base + o:base + o + j.n_reactions])]
        for k in redo:
            j, o = model.joints[k], offsets[k]
            variant[k] = 1
            E[:, base + o:base + o + j.n_reactions] = 0.0
            j.apply_reactions(fr, jparams[k], E, base + o, variant[k])
        if redo:
            Es, ys, cond = solve_scaled()
            sol = dc * ys
        acc = {b: sol[3 * i:3 * i + 3] for b, i in idx.items()}
        eps = {b: acc[b][2] for b in self.bodies}
        fr.acc = acc
        reactions = {}
        for k, (j, o, jp) in enumerate(zip(model.joints, offsets, jparams)):
            reactions[j.name] = j.reaction(fr, jp, sol[base + o:base + o + j.n_reactions], variant[k])
        daccs = _driver_accelerations(model, joints, fr)
        # The ground joints' share: the opposite of what each applies to its moving body
        # (its reaction columns of the Newton-Euler rows, times the reactions).
        for j, o in zip(model.joints, offsets):
            if GROUND not in (j.first.body, j.second.body):
                continue
            body = j.second.body if j.first.body == GROUND else j.first.body
            i, cols = idx[body], slice(base + o, base + o + j.n_reactions)
            Fb = -E[3 * i:3 * i + 2, cols] @ sol[cols]
            Mb = -E[3 * i + 2, cols] @ sol[cols] + ref[body][0] * Fb[1] - ref[body][1] * Fb[0]
            frame_F -= Fb
            frame_M -= Mb
        T = 0.5 * sum(mass[b] * vel[b][:2] @ vel[b][:2] + inertia[b] * omega[b] ** 2 for b in self.bodies)

        # The error estimate: the acceleration solve's bound per unknown, on the drivers
        # (their velocity rows are their accelerations' coefficients) and the bodies.
        err = SOLVE_ERROR_FACTOR * UNIT_ROUNDOFF * cond * float(np.max(np.abs(ys))) * dc[:3 * nb]
        groups = ((np.abs(A[njr:]) @ err, np.array(list(daccs.values()))), (err[2::3], np.array(list(eps.values()))))
        est = max(_relative(e, values) for e, values in groups)
        est_rates = 0.0
        if vsolve is not None:
            # Moving: the velocities' own error, along the velocity system's worst direction.
            v2 = v + vsolve.worst
            _, f2 = self.solve(x, rates, pvals, t, system_only=True, velocities=v2)
            sol2 = dc * np.linalg.solve(Es, dr * f2)
            fr2 = copy.copy(fr)
            fr2.vel = {b: v2[3 * i:3 * i + 3] for b, i in idx.items()}
            fr2.acc = {b: sol2[3 * i:3 * i + 3] for b, i in idx.items()}
            daccs2 = _driver_accelerations(model, joints, fr2)
            est_rates = RATE_ERROR_WEIGHT * max(
                _relative([abs(daccs2[q] - daccs[q]) for q in daccs], list(daccs.values())),
                _relative([abs(sol2[3 * i + 2] - eps[b]) for b, i in idx.items()], list(eps.values())))
        if strict and not est + est_rates <= ACCURACY_BOUND:
            if est_rates > est:
                why = (f"the drivers' rates determine the velocities only to about {est + est_rates:.1g} here "
                       f"(condition number {vsolve.cond:.3g} of the velocity system): a dead centre with the "
                       "mechanism moving")
            elif any(np.max(np.abs(values)) <= np.max(e) for e, values in groups):
                why = (f"the accelerations are zero to within the classical method's error bound here (condition "
                       f"number {cond:.3g} of its Newton-Euler system): no relative bound holds for them (a motion "
                       "at constant speed, say)")
            else:
                why = (f"the classical method's accelerations are known only to about {est:.1g} relative here: "
                       f"they nearly vanish against its other unknowns (condition number {cond:.3g} of its "
                       "Newton-Euler system)")
            raise SingularPoseError(why, source=model.source, where="instant", cond=cond)
        return ClassicalResult(daccs, omega, eps, reactions, float(T), float(cond), float(est + est_rates),
                               vsolve.cond if vsolve is not None else 1.0,
                               (float(frame_F[0]), float(frame_F[1])), float(frame_M))


@dataclass(frozen=True)
class _VelocitySolve:
    """The equilibrated velocity solve: the velocities ``v``, the condition number of the
    equilibrated system, and ``worst``: the velocities' uncertainty ``u * cond * |w|``
    (``w`` the equilibrated solution) along the system's worst direction."""

    v: np.ndarray
    cond: float
    worst: np.ndarray


def _velocity_solve(As, bs, c, source):
    """Solve the equilibrated velocity system ``As w = bs`` (joint rows, then the driver
    rows) for the velocities ``v = c w``; raises where it does not determine them at all."""
    with np.errstate(all="ignore"):
        _, sv, vt = np.linalg.svd(As)
    vcond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if not SOLVE_ERROR_FACTOR * UNIT_ROUNDOFF * vcond < 1.0:
        raise SingularPoseError(f"the drivers' rates do not determine the velocities at this pose (condition "
                                f"number {vcond:.3g}): a dead centre with the mechanism moving",
                                source=source, where="instant", cond=vcond)
    w = np.linalg.solve(As, bs)
    return _VelocitySolve(c * w, vcond, c * vt[-1] * (UNIT_ROUNDOFF * vcond * float(np.linalg.norm(w))))


def _driver_accelerations(model, joints, fr):
    """Every driver's acceleration from the frame's accelerations (and velocities)."""
    out = {}
    for d in model.drivers:
        if d.kind == "angle":
            out[d.name] = float(fr.acc[d.name][2])
        else:
            out[d.name] = joints[d.name][0].driver_acceleration(fr, joints[d.name][1])
    return out
