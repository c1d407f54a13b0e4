"""One chunk of a design sweep: every design of the chunk turned through a full turn of
its driver at constant speed, all poses of all designs in one batch.

The poses, the reduced quantities and their reductions over each design's turn come
from one call of the cycle kernel (:mod:`~reducedmech.grid.kernel`: position analysis
warm-started pose to pose, the swept driver's partial reduced mechanism, the block
determinants and the transmission angles, with a parameter row per design); NumPy turns
its per-design row into the columns (the means, the status, the feasible arc and the
flywheel's energy fluctuation, which needs every pose's torque).

:meth:`Evaluator.chunk` gives one row per design: ``status`` (:data:`STATUSES`) and the
columns of :data:`COLUMNS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..design.flywheel import energy_curves
from .axes import Grid

__all__ = ["SweepSetup", "Evaluator", "COLUMNS", "STATUSES", "summary_columns"]

#: A design's status: every pose assembled and regular; the driver cannot turn fully (dead
#: centres bound its range; the summaries are over the feasible poses); no pose assembles;
#: a pose of the turn is singular, or the assembly changes branch (a dead centre crossed).
STATUSES = ("ok", "no_full_turn", "cannot_assemble", "singular")

#: The summary columns, their units and whether a designer wants them small (False) or large.
COLUMNS = {
    "feasible_fraction": ("1", True), "full_turn": ("1", True), "dead_centres": ("1", False),
    "feasible_from": ("deg", False), "feasible_to": ("deg", False),
    "Jstar_min": ("kg m^2", False), "Jstar_max": ("kg m^2", False), "Jstar_mean": ("kg m^2", False),
    "tau_peak": ("N m", False), "tau_rms": ("N m", False), "tau_mean": ("N m", False),
    "transmission_min": ("deg", True), "min_indicator": ("1", True),
    "dE": ("J", False), "J_required": ("kg m^2", False), "J_fly": ("kg m^2", False),
}


def summary_columns(delta) -> list[str]:
    """The summary columns of a sweep (the flywheel's only with ``delta``)."""
    return [c for c in COLUMNS if delta is not None or c not in ("dE", "J_required", "J_fly")]


@dataclass(frozen=True)
class SweepSetup:
    """Everything a worker needs to evaluate a chunk (picklable): the ``spec`` (a file
    path or a bundled name), the :class:`Grid`, the swept ``driver`` (its index), the
    ``points`` per turn, the constant speed ``omega`` [rad/s], the flywheel's ``delta``
    (or None), the instant's driver values ``drivers0`` and dependent ``guess`` (the
    assembly branch), and ``chunk`` designs per chunk."""

    spec: str
    spec_hash: str
    grid: Grid
    driver: int
    points: int
    omega: float
    delta: float | None
    drivers0: tuple[float, ...]
    guess: tuple[float, ...]
    chunk: int

    @property
    def n_chunks(self) -> int:
        return -(-self.grid.size // self.chunk)

    def bounds(self, index: int) -> tuple[int, int]:
        """The designs ``start..stop-1`` of chunk ``index``."""
        start = index * self.chunk
        return start, min(start + self.chunk, self.grid.size)

    def angles(self) -> np.ndarray:
        """The driver's values over the turn [rad]: N equal steps from the instant's."""
        return self.drivers0[self.driver] + 2.0 * math.pi * np.arange(self.points) / self.points

    def describe(self) -> dict:
        """The setup as JSON-able data (what makes two sweeps the same)."""
        return {"spec": self.spec_hash, "axes": self.grid.describe(), "base": list(self.grid.base),
                "driver": self.driver, "points": self.points, "omega": self.omega, "delta": self.delta,
                "drivers0": list(self.drivers0), "guess": list(self.guess), "chunk": self.chunk}


class Evaluator:
    """The compiled cycle kernel of a mechanism (:class:`~reducedmech.grid.kernel.CycleKernel`)
    and the chunk evaluation (:meth:`chunk`)."""

    def __init__(self, mech, setup: SweepSetup):
        from .kernel import CycleKernel

        self.setup = setup
        self.kernel = CycleKernel(mech, setup.driver)
        self.s = len(mech.model.drivers)

    def chunk(self, P: np.ndarray) -> dict[str, np.ndarray]:
        """The summary columns (:data:`COLUMNS`, and ``status``) of the designs ``P`` (m, n_params)."""
        su = self.setup
        qd = np.zeros(self.s)
        qd[su.driver] = su.omega
        tau, S, summary = self.kernel(P, su.angles(), su.drivers0, qd, su.guess)
        return _summaries(su, S, self.kernel.interface["status"]["ASSEMBLY_FAILED"], tau, summary)


def _summaries(su, S, failed, tau, summary):
    """The columns from the kernel's per-design reductions ``summary``
    (:data:`reducedmech.grid.kernel.SUMMARY`), its statuses ``S`` (m, N; ``failed``: the
    status of a pose that does not assemble) and torques ``tau`` (for the flywheel)."""
    from .kernel import SUMMARY

    m, N = S.shape
    col = dict(zip(SUMMARY, summary.T))
    n_ok, n_asm = col["n_ok"], col["n_assembled"]
    with np.errstate(all="ignore"):
        mean = np.where(n_ok > 0, 1.0 / n_ok, np.nan)
    full, some = n_asm == N, n_asm > 0
    status = np.where(~some, "cannot_assemble",
                      np.where(~full, "no_full_turn", np.where((n_ok < N) | (col["crossed"] > 0), "singular", "ok")))
    cols = {
        "status": status.astype("<U16"),
        "feasible_fraction": n_asm / N,
        "full_turn": full.astype(float),
        "dead_centres": (~full & some).astype(float),
        **_feasible_arc(S, failed, full, su.angles()),
        "Jstar_min": col["Jstar_min"],
        "Jstar_max": col["Jstar_max"],
        "Jstar_mean": col["Jstar_sum"] * mean,
        "tau_peak": col["tau_peak"],
        "tau_rms": np.sqrt(col["tau2_sum"] * mean),
        "tau_mean": col["tau_sum"] * mean,
        "transmission_min": np.degrees(np.arcsin(np.minimum(col["quality_min"], 1.0))),
        "min_indicator": col["indicator_min"],
    }
    if su.delta is not None:
        ok = status == "ok"
        dE = np.full(m, np.nan)
        if ok.any():
            dE[ok] = energy_fluctuation_rows(tau[ok])
        Jreq = dE / (su.delta * su.omega ** 2)
        cols["dE"] = dE
        cols["J_required"] = Jreq
        cols["J_fly"] = np.where(ok, np.maximum(Jreq - cols["Jstar_mean"], 0.0), np.nan)
    return cols


def _feasible_arc(S, failed, full, angles):
    """``feasible_from``, ``feasible_to`` [deg]: the ends of each row's longest run of
    assembled poses (status not ``failed``) around the turn, from a start in [-180, 180)
    (the whole turn from the instant's driver value for a full turn, NaN where no pose
    assembles)."""
    m = S.shape[0]
    lo, hi = np.full(m, np.degrees(angles[0])), np.full(m, np.degrees(angles[0]) + 360.0)
    part = ~full
    if part.any():
        lo[part], hi[part] = _longest_arc(S[part] != failed, angles)
    return {"feasible_from": lo, "feasible_to": hi}


def _longest_arc(assembled, angles):
    """:func:`_feasible_arc` for rows with a pose that does not assemble."""
    m, N = assembled.shape
    step = 360.0 / N
    first_gap = np.argmin(assembled, axis=1)  # a pose that does not assemble
    idx = (first_gap[:, None] + np.arange(N)) % N  # rolled: no run wraps around
    a = np.take_along_axis(assembled, idx, axis=1)
    c = np.cumsum(a, axis=1)
    run = c - np.maximum.accumulate(np.where(a, 0, c), axis=1)  # the run ending at each pose
    end = np.argmax(run, axis=1)
    length = run[np.arange(m), end]
    start = np.take_along_axis(idx, (end - length + 1)[:, None] % N, axis=1)[:, 0]
    lo = (np.degrees(angles[start]) + 180.0) % 360.0 - 180.0  # in [-180, 180)
    hi = lo + (length - 1) * step
    none = length == 0
    return np.where(none, np.nan, lo), np.where(none, np.nan, hi)


def energy_fluctuation_rows(tau, refine=16):
    """:func:`reducedmech.design.flywheel.energy_fluctuation`'s ``dE`` of every row of
    ``tau`` (rows of N equal steps of a full turn), the rows at once."""
    E = energy_curves(tau, refine)
    return E.max(axis=1) - E.min(axis=1)
