"""Joint reactions and the shaking force and moment along a run (``simulate --reactions``).

At every step point of a trajectory the classical Newton-Euler method
(:class:`reducedmech.classical.ClassicalSolver`, section 8.1 of the paper) solves the
accelerations and the reactions together from the pose, the drivers' rates and the
loads; its accelerations are those of the run to the accuracy bound, its reactions are
exact for that state. The frame's share (:attr:`ClassicalResult.shaking_force`,
``shaking_moment``) is what the ground joints and the loads reacting on the ground apply
to it: the balance of the mechanism's momentum makes it equal to the loads that do not
act through the frame (gravity, forces from outside) less the rates of the linear and
angular momentum (about the world origin).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .errors import SingularPoseError

__all__ = ["RunReactions", "along", "COMPONENT_SUFFIX", "reaction_columns"]

#: CSV column suffixes of the reaction components (``R_<joint>_<suffix>``).
COMPONENT_SUFFIX = {"Fx": "x", "Fy": "y", "Mz": "M"}


def reaction_columns(reactions, names) -> dict:
    """``R_<joint>_<suffix>`` per component and ``R_<joint>_abs`` (the force's magnitude)
    of ``reactions`` (joint -> array (n, k)) with component ``names`` (joint -> names)."""
    cols = {}
    for j, r in reactions.items():
        for k, name in enumerate(names.get(j, ("Fx", "Fy", "Mz")[: r.shape[1]])):
            cols[f"R_{j}_{COMPONENT_SUFFIX.get(name, name)}"] = r[:, k]
        cols[f"R_{j}_abs"] = np.hypot(r[:, 0], r[:, 1])
    return cols


@dataclass
class RunReactions:
    """Per step point: every joint's reaction (the force of its second body on its first,
    components ``names[joint]``: ``Fx, Fy`` [N] of a revolute pair, ``Fx, Fy, Mz`` of a
    prismatic pair, ``Fx, Fy, Fn`` of a gear pair), the shaking force ``(Fx, Fy)`` [N] and
    the shaking moment [N m] about the world origin on the frame. NaN where the classical
    system is singular (a true singularity)."""

    names: dict
    values: dict
    shaking_force: np.ndarray
    shaking_moment: np.ndarray
    cpu_seconds: float = 0.0

    def columns(self) -> dict:
        cols = reaction_columns(self.values, self.names)
        cols.update(F_shake_x=self.shaking_force[:, 0], F_shake_y=self.shaking_force[:, 1],
                    F_shake_abs=np.hypot(self.shaking_force[:, 0], self.shaking_force[:, 1]),
                    M_shake=self.shaking_moment)
        return cols

    def peaks(self) -> dict:
        """The largest magnitude of every joint's force and of the shaking force and moment."""
        def peak(v):
            return float(np.nanmax(v)) if np.any(np.isfinite(v)) else float("nan")

        out = {j: peak(np.hypot(r[:, 0], r[:, 1])) for j, r in self.values.items()}
        out["shaking force"] = peak(np.hypot(self.shaking_force[:, 0], self.shaking_force[:, 1]))
        out["shaking moment"] = peak(np.abs(self.shaking_moment))
        return out


def along(mech, traj, progress=None) -> RunReactions:
    """The reactions and the frame's loads at every step point of ``traj`` (a
    :class:`reducedmech.simulate.Trajectory` of ``mech``). ``progress`` (optional) is
    called with the fraction done."""
    model = mech.model
    classical = mech._classical
    npar = len(model.parameters)
    s = len(model.drivers)
    pvals = tuple(traj.params[:npar])
    n = len(traj.t)
    values = {j.name: np.full((n, len(j.reaction_names)), np.nan) for j in model.joints}
    force, moment = np.full((n, 2), np.nan), np.full(n, np.nan)
    c0 = time.process_time()
    for k in range(n):
        try:
            res = classical.solve(np.array(traj.coords[k]), tuple(traj.rates[k, :s]), pvals, float(traj.t[k]),
                                  strict=False)
        except SingularPoseError:
            continue
        for j, v in res.reactions.items():
            values[j][k] = v
        force[k], moment[k] = res.shaking_force, res.shaking_moment
        if progress is not None:
            progress((k + 1) / n)
    return RunReactions({j.name: tuple(j.reaction_names) for j in model.joints}, values, force, moment,
                        time.process_time() - c0)
