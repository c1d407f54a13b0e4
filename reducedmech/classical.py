"""The classical method (paper section 8.1; docs/method.md section 7): Newton-Euler
equations of every body with the joint reactions as unknowns, together with the
acceleration constraints, as one coupled linear system solved numerically.

It is the independent route that checks the reduced method and the only source of the
joint reactions. It shares nothing with the reduced-mechanism derivation beyond the
spec and the position analysis: the velocities are solved here in absolute coordinates
from the joint velocity constraints.
"""

from dataclasses import dataclass

import numpy as np
import sympy as sp

from .errors import SingularPoseError
from .model import GROUND, Damper, Force, Gravity, Moment, Spring

__all__ = ["ClassicalResult", "ClassicalSolver"]


def _equilibrated(A, passes=8):
    """Ruiz's iterative row and column equilibration: the rows and columns of the
    classical systems mix kg, kg m^2, m and 1, so a raw condition number depends on the
    units; after scaling every row and column to unit max-norm it does not."""
    A = np.array(A, dtype=float)
    for _ in range(passes):
        r = np.sqrt(np.max(np.abs(A), axis=1))
        c = np.sqrt(np.max(np.abs(A), axis=0))
        A = A / np.where(r > 0, r, 1.0)[:, None] / np.where(c > 0, c, 1.0)[None, :]
    return A


def _perp(v):
    """k x v for a planar vector v."""
    return np.array([-v[1], v[0]])


@dataclass
class ClassicalResult:
    """Accelerations and joint reactions by the classical method, SI units.

    ``reactions[joint]`` is the force ``(Fx, Fy)`` the joint's second body exerts on its
    first body (for a prismatic pair also the moment: ``(Fx, Fy, Mz)``).
    """

    accelerations: dict
    omega: dict
    eps: dict
    reactions: dict
    kinetic_energy: float
    cond: float


class ClassicalSolver:
    """Assembles and solves the classical Newton-Euler system of a model."""

    def __init__(self, chain):
        self.chain = chain
        model = chain.model
        self.model = model
        self.bodies = list(model.bodies)
        args = (chain.coords, model.parameters)
        pose = []
        for b in self.bodies:
            pose += [chain.origin[b][0], chain.origin[b][1], chain.theta[b]]
        self._pose = sp.lambdify(args, pose, dummify=True, modules="math")
        self._params = sp.lambdify((model.parameters,), self._param_exprs(), dummify=True, modules="math")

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
        for j in model.joints:
            if j.kind == "prismatic":
                exprs += list(j.axis) + [j.offset]
        for ld in model.loads:
            if isinstance(ld, (Moment, Force)):
                continue  # may depend on the state: see _load_exprs
            elif isinstance(ld, Gravity):
                exprs += [ld.gx, ld.gy]
            elif isinstance(ld, Spring):
                exprs += [ld.k, ld.length]
            elif isinstance(ld, Damper):
                exprs.append(ld.c)
        return exprs

    def _load_exprs(self):
        """Moments and forces: functions of t, the body angles and angular velocities,
        and the prismatic pairs' displacements and rates (spec names)."""
        model = self.model
        exprs = []
        for ld in model.loads:
            if isinstance(ld, Moment):
                exprs.append(ld.value)
            elif isinstance(ld, Force):
                exprs += [ld.fx, ld.fy]
        return exprs

    @property
    def _state_symbols(self):
        model = self.model
        sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731
        prism = [j.name for j in model.joints if j.kind == "prismatic"]
        return ([sym(f"phi_{b}") for b in self.bodies], [sym(f"dphi_{b}") for b in self.bodies],
                [sym(f"s_{j}") for j in prism], [sym(f"ds_{j}") for j in prism], sym("t"))

    def solve(self, x, rates, pvals, t=0.0, system_only=False):
        """Accelerations and reactions at the assembled pose ``x`` with driver ``rates``.

        With ``system_only`` it returns the assembled linear system ``(E, f)`` instead
        (unknowns: ``(ax, ay, alpha)`` of every body's centre, then the reactions), for
        batched solves."""
        model = self.model
        if not hasattr(self, "_loads_fn"):
            th, om, ss, ds, tt = self._state_symbols
            self._loads_fn = sp.lambdify((th, om, ss, ds, tt, model.parameters), self._load_exprs(), dummify=True,
                                         modules="math")
        vals = iter(self._params(pvals))
        nb = len(self.bodies)
        idx = {b: i for i, b in enumerate(self.bodies)}
        mass, inertia, com, points = {}, {}, {}, {}
        for b in self.bodies:
            mass[b], inertia[b] = next(vals), next(vals)
            com[b] = np.array([next(vals), next(vals)])
            points[b] = {p: np.array([next(vals), next(vals)]) for p in model.bodies[b].points}
        ground = {p: np.array([next(vals), next(vals)]) for p in model.ground}
        prism = {}
        for j in model.joints:
            if j.kind == "prismatic":
                prism[j.name] = (np.array([next(vals), next(vals)]), next(vals))
        pose = np.array(self._pose(x, pvals)).reshape(nb, 3)
        R = {b: np.array([[np.cos(pose[i, 2]), -np.sin(pose[i, 2])], [np.sin(pose[i, 2]), np.cos(pose[i, 2])]])
             for b, i in idx.items()}
        # Reference point of each body: its centre of mass (the frame origin if massless).
        ref = {b: pose[i, :2] + R[b] @ com[b] for b, i in idx.items()}

        def world(pref):
            if pref.body == GROUND:
                return ground[pref.point]
            return pose[idx[pref.body], :2] + R[pref.body] @ points[pref.body][pref.point]

        def arm(body, pw):
            return pw - ref[body] if body != GROUND else None

        # Joint velocity-constraint rows, in absolute velocities (vx, vy, omega) of ref points.
        def rel_rows(body, pw, sign, row_x, row_y, A):
            if body == GROUND:
                return
            i = 3 * idx[body]
            r = arm(body, pw)
            A[row_x, i] += sign
            A[row_y, i + 1] += sign
            A[row_x, i + 2] += sign * (-r[1])
            A[row_y, i + 2] += sign * r[0]

        njr = 2 * len(model.joints)
        nd = len(model.drivers)
        A = np.zeros((njr + nd, 3 * nb))
        for k, j in enumerate(model.joints):
            pw = world(j.first)
            if j.kind == "revolute":
                rel_rows(j.first.body, pw, 1.0, 2 * k, 2 * k + 1, A)
                rel_rows(j.second.body, world(j.second), -1.0, 2 * k, 2 * k + 1, A)
            else:
                A[2 * k:2 * k + 2] = self._prismatic_rows(j, pw, world, idx, arm, R, prism)
        for i, d in enumerate(model.drivers):
            row = njr + i
            if d.kind == "angle":
                A[row, 3 * idx[d.name] + 2] = 1.0
            else:
                j = next(jj for jj in model.joints if jj.name == d.name)
                u = self._axis_world(j, R, prism)
                # s = u.(P - Q): ds/dt = u.(v_P - v_Q) with the guide point Q (not the contact).
                row_vec = self._material_velocity_row(j.first.body, world(j.first), u, idx, arm, nb) \
                    - self._material_velocity_row(j.second.body, world(j.second), u, idx, arm, nb)
                A[row] = row_vec
        rhs = np.zeros(njr + nd)
        rhs[njr:] = [rates[i] for i in range(nd)]
        if not np.any(rhs):
            v = rhs[: 3 * nb] * 0.0  # at rest: no velocity solve, so a dead centre in driver coordinates is harmless
        else:
            vcond = np.linalg.cond(_equilibrated(A))
            if not vcond < 1e14:
                raise SingularPoseError(
                    f"the drivers' rates do not determine the velocities at this pose (condition number {vcond:.3g}): "
                    "a dead centre with the mechanism moving", source=model.source, where="instant", cond=vcond)
            v = np.linalg.solve(A, rhs)
        vel = {b: v[3 * i:3 * i + 3] for b, i in idx.items()}
        omega = {b: vel[b][2] for b in self.bodies}

        def vpoint(body, pw):
            if body == GROUND:
                return np.zeros(2)
            return vel[body][:2] + omega[body] * _perp(arm(body, pw))

        svals, dsvals = [], []
        for j in model.joints:
            if j.kind == "prismatic":
                u = self._axis_world(j, R, prism)
                pw, qw = world(j.first), world(j.second)
                svals.append(float(u @ (pw - qw)))
                dsvals.append(float(u @ (vpoint(j.first.body, pw) - vpoint(j.second.body, qw))))
        load_vals = iter(self._loads_fn([pose[idx[b], 2] for b in self.bodies], [omega[b] for b in self.bodies],
                                        svals, dsvals, t, pvals))

        # Unknowns: (ax, ay, alpha) of every body, then 2 reaction components per joint.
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
        for k, j in enumerate(model.joints):
            c0, c1 = base + 2 * k, base + 2 * k + 1
            pw = world(j.first)
            if j.kind == "revolute":
                add_force(j.first.body, pw, np.array([1.0, 0.0]), c0)
                add_force(j.first.body, pw, np.array([0.0, 1.0]), c1)
                add_force(j.second.body, pw, np.array([-1.0, 0.0]), c0)
                add_force(j.second.body, pw, np.array([0.0, -1.0]), c1)
            else:
                u = self._axis_world(j, R, prism)
                nrm = _perp(u)
                add_force(j.first.body, pw, nrm, c0)
                add_force(j.second.body, pw, -nrm, c0)
                add_moment(j.first.body, 1.0, c1)
                add_moment(j.second.body, -1.0, c1)
        for ld in model.loads:
            if isinstance(ld, Moment):
                M = next(load_vals)
                add_moment(ld.on, M)
                add_moment(ld.reacts, -M)
            elif isinstance(ld, Force):
                F = np.array([next(load_vals), next(load_vals)])
                if ld.frame == "body":
                    F = R[ld.at.body] @ F
                add_force(ld.at.body, world(ld.at), F)
            elif isinstance(ld, Gravity):
                g = np.array([next(vals), next(vals)])
                for b in self.bodies:
                    add_force(b, ref[b], mass[b] * g)
            elif isinstance(ld, (Spring, Damper)):
                pa, pb = world(ld.a), world(ld.b)
                d = pa - pb
                length = np.hypot(*d)
                e = d / length
                if isinstance(ld, Spring):
                    k_, l0 = next(vals), next(vals)
                    tension = k_ * (length - l0)
                else:
                    tension = next(vals) * (e @ (vpoint(ld.a.body, pa) - vpoint(ld.b.body, pb)))
                add_force(ld.a.body, pa, -tension * e)
                add_force(ld.b.body, pb, tension * e)
        # Acceleration-constraint rows (the NE rows need no centripetal terms: ref = centre).
        for k, j in enumerate(model.joints):
            r0, r1 = row + 2 * k, row + 2 * k + 1
            if j.kind == "revolute":
                for sign, pref in ((1.0, j.first), (-1.0, j.second)):
                    if pref.body == GROUND:
                        continue
                    i = 3 * idx[pref.body]
                    rr = arm(pref.body, world(pref))
                    E[r0, i] += sign
                    E[r1, i + 1] += sign
                    E[r0, i + 2] += sign * (-rr[1])
                    E[r1, i + 2] += sign * rr[0]
                    cen = -omega[pref.body] ** 2 * rr
                    f[r0] -= sign * cen[0]
                    f[r1] -= sign * cen[1]
            else:
                self._prismatic_acc_rows(j, world, idx, arm, R, prism, omega, vpoint, E, f, r0, r1)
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
        for k, j in enumerate(model.joints):
            r0 = 3 * nb + 2 * k
            dr[r0] = 1 / ell
            dc[r0] = mc * ell
            if j.kind == "revolute":
                dr[r0 + 1] = 1 / ell
                dc[r0 + 1] = mc * ell
            else:
                dc[r0 + 1] = mc * ell * ell  # the angle row [1/s^2], the couple [N m]
        Es = dr[:, None] * E * dc[None, :]
        try:
            cond = np.linalg.cond(Es)
            sol = dc * np.linalg.solve(Es, dr * f)
        except np.linalg.LinAlgError:
            raise SingularPoseError("the classical Newton-Euler system is singular at this pose",
                                    source=model.source) from None
        if not np.all(np.isfinite(sol)) or cond > 1e14:
            raise SingularPoseError(f"the classical Newton-Euler system is singular (cond {cond:.3g})",
                                    source=model.source, cond=cond)
        acc = {b: sol[3 * i:3 * i + 3] for b, i in idx.items()}
        eps = {b: acc[b][2] for b in self.bodies}
        reactions = {}
        for k, j in enumerate(model.joints):
            a, b_ = sol[base + 2 * k], sol[base + 2 * k + 1]
            if j.kind == "revolute":
                reactions[j.name] = (a, b_)
            else:
                nrm = _perp(self._axis_world(j, R, prism))
                reactions[j.name] = (a * nrm[0], a * nrm[1], b_)
        daccs = {}
        for d in model.drivers:
            if d.kind == "angle":
                daccs[d.name] = eps[d.name]
            else:
                j = next(jj for jj in model.joints if jj.name == d.name)
                daccs[d.name] = self._sdd(j, world, R, prism, omega, eps, acc, arm, vpoint)
        T = 0.5 * sum(mass[b] * vel[b][:2] @ vel[b][:2] + inertia[b] * omega[b] ** 2 for b in self.bodies)
        return ClassicalResult(daccs, omega, eps, reactions, float(T), float(cond))

    # -- prismatic pair helpers ---------------------------------------------------------
    def _axis_world(self, j, R, prism):
        u_local, _ = prism[j.name]
        return R[j.second.body] @ u_local if j.second.body != GROUND else u_local

    def _material_velocity_row(self, body, pw, direction, idx, arm, nb):
        """Row vector c with c . v = direction . (velocity of body's material point at pw)."""
        row = np.zeros(3 * nb)
        if body == GROUND:
            return row
        i = 3 * idx[body]
        r = arm(body, pw)
        row[i:i + 2] = direction
        row[i + 2] = direction @ _perp(r)
        return row

    def _prismatic_rows(self, j, pw, world, idx, arm, R, prism):
        nb = len(self.bodies)
        u = self._axis_world(j, R, prism)
        nrm = _perp(u)
        rows = np.zeros((2, 3 * nb))
        # n . (v_P(slider) - v_P(guide material point)) = 0
        rows[0] = self._material_velocity_row(j.first.body, pw, nrm, idx, arm, nb) \
            - self._material_velocity_row(j.second.body, pw, nrm, idx, arm, nb)
        # omega_slider - omega_guide = 0
        if j.first.body != GROUND:
            rows[1, 3 * idx[j.first.body] + 2] += 1.0
        if j.second.body != GROUND:
            rows[1, 3 * idx[j.second.body] + 2] -= 1.0
        return rows

    def _prismatic_acc_rows(self, j, world, idx, arm, R, prism, omega, vpoint, E, f, r0, r1):
        """Second time derivative of n . (r_P - r_Q) = 0 and of theta_s - theta_g = const."""
        slider, guide = j.first.body, j.second.body
        pw, qw = world(j.first), world(j.second)
        u = self._axis_world(j, R, prism)
        nrm = _perp(u)
        wg = omega[guide] if guide != GROUND else 0.0
        d = pw - qw
        vP, vQ = vpoint(slider, pw), vpoint(guide, qw)
        dd = vP - vQ
        # g = n . d; g' = n' . d + n . d'; g'' = n'' . d + 2 n' . d' + n . d''
        # n' = -wg u, n'' = -ag u - wg^2 n; d'' = a_P - a_Q (material points).
        for sign, body, point in ((1.0, slider, pw), (-1.0, guide, qw)):
            if body == GROUND:
                continue
            i = 3 * idx[body]
            rr = arm(body, point)
            E[r0, i:i + 2] += sign * nrm
            E[r0, i + 2] += sign * (nrm @ _perp(rr))
            f[r0] -= sign * (nrm @ (-omega[body] ** 2 * rr))
        if guide != GROUND:
            E[r0, 3 * idx[guide] + 2] += -(u @ d)
        f[r0] -= -wg ** 2 * (nrm @ d) + 2 * (-wg) * (u @ dd)
        if slider != GROUND:
            E[r1, 3 * idx[slider] + 2] += 1.0
        if guide != GROUND:
            E[r1, 3 * idx[guide] + 2] -= 1.0

    def _sdd(self, j, world, R, prism, omega, eps, acc, arm, vpoint):
        """s'' for s = u . (r_P - r_Q): u'' . d + 2 u' . d' + u . d''."""
        slider, guide = j.first.body, j.second.body
        pw, qw = world(j.first), world(j.second)
        u = self._axis_world(j, R, prism)
        nrm = _perp(u)
        wg = omega[guide] if guide != GROUND else 0.0
        ag = eps[guide] if guide != GROUND else 0.0
        d = pw - qw
        dd = vpoint(slider, pw) - vpoint(guide, qw)

        def apoint(body, point):
            if body == GROUND:
                return np.zeros(2)
            rr = arm(body, point)
            return acc[body][:2] + acc[body][2] * _perp(rr) - omega[body] ** 2 * rr

        ddd = apoint(slider, pw) - apoint(guide, qw)
        return float((ag * nrm - wg ** 2 * u) @ d + 2 * wg * (nrm @ dd) + u @ ddd)
