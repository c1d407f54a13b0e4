"""Position analysis: solving the loop closure ``Phi(x, p) = 0`` for the dependent
coordinates, at one set of driver values or along a path of them.

The solver knows nothing of mechanisms. It works on a :class:`LoopClosure` (anything
with ``residual(x, p) -> (m,)`` and ``jacobian(x, p) -> (m, n)``, such as
:class:`~reducedmech.kinematics.Chain`), the parameter values ``p``, the number of
drivers (the first coordinates of ``x``), which coordinates are angles and the length
scale of the geometry. Its pieces:

- :meth:`PositionSolver.newton`: Newton's method on the dependent coordinates with an
  angle-step limit that keeps it on the assembly branch of its start;
- :meth:`PositionSolver.closes`: the one acceptance test (:data:`~reducedmech.tolerances.RESIDUAL_TOL`);
- :meth:`PositionSolver.advance`: continuation along a straight path of driver values,
  warm-started and extrapolated with the influence coefficients, halving a step that does
  not converge, jumps, or changes the sign of ``det Phi_d`` (another assembly branch);
- :meth:`PositionSolver.fold`: the limit position (dead centre) nearest a pose, by Newton's
  method on the loop closure extended by ``det Phi_d / prod |columns| = 0``.

Every tolerance is in :mod:`reducedmech.tolerances`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import tolerances as tol

__all__ = ["LoopClosure", "NewtonResult", "PositionSolver"]


class LoopClosure(Protocol):
    """The loop-closure equations: ``residual(x, p)`` (m,) and ``jacobian(x, p)`` (m, n),
    ``x`` all coordinates (drivers first), ``p`` the parameter values."""

    def residual(self, x: np.ndarray, p: Sequence[float]) -> np.ndarray: ...

    def jacobian(self, x: np.ndarray, p: Sequence[float]) -> np.ndarray: ...


@dataclass(frozen=True)
class NewtonResult:
    """What Newton's method reached: the pose ``x`` (all coordinates), its ``residual``
    and whether the loops close there (:meth:`PositionSolver.closes`)."""

    x: np.ndarray
    residual: np.ndarray
    converged: bool


class PositionSolver:
    """The position analysis of one loop closure at fixed parameter values.

    Parameters
    ----------
    closure : LoopClosure
        ``residual(x, p)`` and ``jacobian(x, p)``.
    p : sequence of float
        The parameter values passed to them.
    n_drivers : int
        The number ``s`` of driver coordinates, the first ones of ``x``.
    angles : sequence of bool
        Per coordinate of ``x`` (drivers first): whether it is an angle [rad] (else a
        displacement [m]).
    scale : float
        The length scale of the geometry [m]: residuals and displacements are measured
        against it.
    """

    def __init__(self, closure: LoopClosure, p: Sequence[float], n_drivers: int, angles: Sequence[bool],
                 scale: float):
        self.closure = closure
        self.p = tuple(p)
        self.s = int(n_drivers)
        self.angles = np.array(angles, bool)
        self.n = len(self.angles)
        self.dep_angle = self.angles[self.s:]
        self.scale = float(scale)

    @classmethod
    def for_chain(cls, chain, p) -> PositionSolver:
        """The solver of a :class:`~reducedmech.kinematics.Chain` at the parameter values
        ``p`` (the spec's parameters first; anything after them is ignored)."""
        pv = tuple(p)[:len(chain.model.parameters)]
        return cls(chain, pv, len(chain.drivers), chain.coord_is_angle, chain.length_scale(pv))

    # -- the equations -------------------------------------------------------------------
    def residual(self, x) -> np.ndarray:
        return np.asarray(self.closure.residual(x, self.p), float).reshape(-1)

    def jacobian(self, x) -> np.ndarray:
        return np.asarray(self.closure.jacobian(x, self.p), float).reshape(-1, self.n)

    def closes(self, r) -> bool:
        """The acceptance test: every residual finite and ``max |r| <= RESIDUAL_TOL * scale``."""
        r = np.asarray(r, float)
        return bool(np.all(np.isfinite(r)) and np.max(np.abs(r), initial=0.0) <= tol.RESIDUAL_TOL * self.scale)

    def indicator(self, x) -> float:
        """Signed singularity indicator ``det Phi_d / prod |columns|`` (0 at a dead centre,
        1 without dependent coordinates); its sign tells the assembly branches apart."""
        if self.n == self.s:
            return 1.0
        Jd = self.jacobian(x)[:, self.s:]
        return float(np.linalg.det(Jd) / np.prod(np.maximum(np.linalg.norm(Jd, axis=0), 1e-300)))

    def influence(self, x) -> np.ndarray:
        """The influence coefficients ``K = -Phi_d^-1 Phi_i`` (n - s, s); zeros where
        ``Phi_d`` is exactly singular."""
        if self.n == self.s:
            return np.zeros((0, self.s))
        J = self.jacobian(x)
        try:
            return -np.linalg.solve(J[:, self.s:], J[:, :self.s])
        except np.linalg.LinAlgError:
            return np.zeros((self.n - self.s, self.s))

    # -- one pose ------------------------------------------------------------------------
    def step(self, x, r) -> np.ndarray:
        """One Newton step of the dependent coordinates at ``x`` with residual ``r``,
        shortened so that no dependent angle moves more than ``MAX_ANGLE_STEP``. An exactly
        singular ``Phi_d`` gives the least-squares (minimum-norm) step."""
        Jd = self.jacobian(x)[:, self.s:]
        try:
            dx = np.linalg.solve(Jd, -r)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(Jd, -r, rcond=None)[0]
        big = np.max(np.abs(dx[self.dep_angle])) if self.dep_angle.any() else 0.0
        if big > tol.MAX_ANGLE_STEP:
            dx = dx * (tol.MAX_ANGLE_STEP / big)
        return dx

    def newton(self, q, guess, max_iter: int = tol.NEWTON_MAX_ITER) -> NewtonResult:
        """Newton's method on ``Phi(x_dep; q) = 0`` from ``guess`` (the dependent
        coordinates, in order), the drivers held at ``q``. Stops when the residual is below
        ``NEWTON_STOP_TOL``, the step below ``STEP_TOL`` or after ``max_iter`` steps, then
        applies :meth:`closes`."""
        s = self.s
        x = np.concatenate([np.asarray(q, float), np.asarray(guess, float)])
        if self.n == s:
            return NewtonResult(x, np.zeros(0), True)
        stop = tol.NEWTON_STOP_TOL * self.scale
        r = None
        for _ in range(max_iter):
            r = self.residual(x)
            if not np.all(np.isfinite(r)) or np.max(np.abs(r)) <= stop:
                break
            dx = self.step(x, r)
            x[s:] += dx
            r = None  # the residual of the moved pose is not known yet
            if np.max(np.abs(dx)) <= tol.STEP_TOL * (1.0 + np.max(np.abs(x))):
                break
        if r is None:
            r = self.residual(x)
        return NewtonResult(x, r, self.closes(r))

    # -- along a path --------------------------------------------------------------------
    def advance(self, x, q_to, min_step: float = tol.MIN_CONTINUATION_STEP):
        """Track the pose ``x`` along the straight path of driver values to ``q_to``,
        staying on its assembly branch. Returns ``(x_new, ok)``: the target's pose when
        ``ok``, else the last pose reached (the step fell below ``min_step``: a dead
        centre, or the end of the feasible range)."""
        s = self.s
        q_to = np.asarray(q_to, float)
        q0 = x[:s].copy()
        dist = float(np.max(np.abs(q_to - q0)))
        if dist == 0.0:
            return x.copy(), True
        cur, frac, h = x.copy(), 0.0, 1.0
        sign = np.sign(self.indicator(cur))
        while frac < 1.0:
            h = min(h, 1.0 - frac)
            q = q0 + (frac + h) * (q_to - q0) if frac + h < 1.0 else q_to
            ext = self.influence(cur) @ (q - cur[:s])
            guess = cur[s:] + (ext if np.max(np.abs(ext), initial=0.0) < tol.EXTRAPOLATION_CAP else 0.0)
            res = self.newton(q, guess, max_iter=tol.TRACK_MAX_ITER)
            ok = res.converged and np.sign(self.indicator(res.x)) == sign
            if ok and self.dep_angle.any():
                ok = np.max(np.abs(res.x[s:] - cur[s:])[self.dep_angle]) < tol.MAX_ANGLE_JUMP
            if ok:
                cur, frac, h = res.x, frac + h, min(2.0 * h, 1.0)
                if h >= 1.0 - frac:
                    h = 1.0 - frac
            else:
                h *= 0.5
                if h * dist < min_step:
                    return cur, False
        return cur, True

    def fold(self, x_start, i: int, max_iter: int = tol.FOLD_MAX_ITER):
        """The limit position nearest ``x_start`` with driver ``i`` free: Newton on
        ``[Phi(x) = 0, g(x) = 0]`` (``g`` the signed :meth:`indicator`) in the dependent
        coordinates and driver ``i``, the other drivers held. The extended system is
        regular at a simple fold, so this converges quadratically to full precision,
        where the dependent coordinates have a square-root behaviour in the driver and
        bisection on "does it still assemble" would stall near 1e-8. Returns
        ``(x, converged)``."""
        s, n = self.s, self.n
        free = [i] + list(range(s, n))
        z = np.asarray(x_start, float).copy()
        hs = np.array([tol.FOLD_FD_STEP if self.angles[k] else tol.FOLD_FD_STEP * self.scale for k in free])
        converged = False
        for _ in range(max_iter):
            r = self.residual(z)
            gz = self.indicator(z)
            J = self.jacobian(z)
            A = np.empty((len(free), len(free)))
            A[:-1, :] = J[:, free]
            for k, idx in enumerate(free):
                zp, zm = z.copy(), z.copy()
                zp[idx] += hs[k]
                zm[idx] -= hs[k]
                A[-1, k] = (self.indicator(zp) - self.indicator(zm)) / (2 * hs[k])
            try:
                dz = np.linalg.solve(A, -np.concatenate([r, [gz]]))
            except np.linalg.LinAlgError:
                return z, False
            big = np.max(np.abs(dz))
            if big > tol.FOLD_MAX_STEP:
                dz *= tol.FOLD_MAX_STEP / big
            z[free] += dz
            if np.max(np.abs(dz)) <= tol.STEP_TOL * (1.0 + np.max(np.abs(z[free]))):
                converged = True
                break
        r = self.residual(z)
        g = abs(self.indicator(z))
        converged = converged or (np.max(np.abs(r)) <= tol.NEWTON_STOP_TOL * self.scale
                                  and g <= tol.FOLD_STOP_INDICATOR)
        return z, bool(converged and self.closes(r) and g <= tol.FOLD_INDICATOR_TOL)
