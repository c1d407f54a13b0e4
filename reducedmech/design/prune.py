"""Pruning with an error bound: which members can be treated as massless (or as point
masses) so that the driver accelerations over the cycles change by less than a tolerance;
the reduced spec, its measured error and the speed of its generated code."""

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from .. import io
from ..errors import SpecError
from .common import DesignError, c_module, numpy_module, reduced, solver, time_kw
from .members import MemberTerms
from .sweep import sweep

__all__ = ["PruneCandidate", "PruneResult", "prune", "dump_toml", "DEAD_CENTRE_MARGIN"]

#: Poses whose singularity indicator ``|det Phi_d| / prod |columns|`` is below this are
#: left out of the error measure: near a dead centre the accelerations blow up and any
#: change of the masses changes them without bound.
DEAD_CENTRE_MARGIN = 1e-3


def dump_toml(data, header=None):
    """A TOML text of a spec's dict (what :mod:`tomllib` reads back equal), after the
    ``header`` lines written as comments (a line already starting with ``#`` as it is,
    an empty one as ``#``)."""
    lines = [f"# {h}" if h and not h.startswith("#") else (h or "#") for h in (header or [])]
    body = tomli_w.dumps(data)
    return ("\n".join(lines) + "\n\n" + body) if lines else body


@dataclass
class PruneCandidate:
    """A simplification of one member: ``action`` ``"massless"`` (drop its mass and
    inertia) or ``"point mass"`` (drop its rotational inertia ``J_C``); ``error`` the
    relative change of the driver accelerations over the cycle that it alone causes;
    ``share`` its largest mean share of a ``J*_q``."""

    body: str
    action: str
    error: float
    share: float


@dataclass
class PruneResult:
    """What :func:`prune` found.

    ``pruned`` maps body -> action; ``predicted`` is the error of that set from the member
    terms (exact linear algebra on the mass matrix, without re-deriving); ``measured`` the
    error of the re-derived pruned spec's generated code at the same states: the largest
    change of a driver acceleration relative to that driver's largest acceleration over
    the states (``states_x`` (N, n), ``states_qd`` (N, s): the sweeps of every driver, the
    others held, at the instant's rates). ``spec_text`` is the reduced spec (TOML);
    ``ops`` the operation counts of ``accelerations`` of the generated modules
    (``numpy``, and ``numpy_folded``); ``timings`` the seconds per state of the C
    ``accelerations_batch`` (``c``, ``c_folded``), for ``original`` and ``pruned``.
    """

    name: str
    source: str
    tol: float
    candidates: list
    pruned: dict
    predicted: float
    measured: float
    per_driver: dict
    states_x: np.ndarray
    states_qd: np.ndarray
    acc_original: np.ndarray
    acc_pruned: np.ndarray
    spec_text: str
    mechanism: object
    ops: dict
    timings: dict
    out: str | None = None
    consistency: float = 0.0

    def speedup(self, kind="c"):
        t = self.timings.get(kind)
        if not t or not t.get("pruned"):
            return None
        return t["original"] / t["pruned"]

    def report(self):
        lines = [f"{self.name}: pruning with tolerance {self.tol:g} (relative change of the driver accelerations over "
                 f"{len(self.states_x)} cycle states)"]
        lines.append(f"  {'member':<12} {'action':<11} {'error alone':>12} {'J* share':>9}")
        for c in self.candidates:
            mark = "  <- pruned" if self.pruned.get(c.body) == c.action else ""
            lines.append(f"  {c.body:<12} {c.action:<11} {c.error:12.3e} {100 * c.share:8.2f}%{mark}")
        if not self.candidates:
            lines.append("  (no member has a mass or an inertia to drop)")
        if self.pruned:
            lines.append("  pruned: " + ", ".join(f"{b} ({a})" for b, a in self.pruned.items()))
        else:
            lines.append("  nothing can be pruned within the tolerance")
        lines.append(f"  error: predicted {self.predicted:.6e}, measured with the pruned spec {self.measured:.6e} "
                     f"(bound {self.tol:g}: {'holds' if self.measured < self.tol else 'VIOLATED'})")
        for q, e in self.per_driver.items():
            lines.append(f"    {q}: {e:.6e}")
        o = self.ops
        lines.append(f"  operations of accelerations: {o['numpy']['original']} -> {o['numpy']['pruned']}"
                     + (f" (folded: {o['numpy_folded']['original']} -> {o['numpy_folded']['pruned']})"
                        if o.get("numpy_folded") else ""))
        for kind, label in (("c", "C accelerations_batch"), ("c_folded", "C folded")):
            t = self.timings.get(kind)
            if t:
                lines.append(f"  {label}: {1e9 * t['original']:.1f} ns -> {1e9 * t['pruned']:.1f} ns a state "
                             f"({t['states']} states): speed-up {t['original'] / t['pruned']:.3f}x")
        if self.timings.get("note"):
            lines.append(f"  timing: {self.timings['note']}")
        if self.out:
            lines.append(f"  wrote {self.out}")
        return "\n".join(lines)

    def summary(self):
        return {"spec": self.name, "source": self.source, "tol": self.tol, "pruned": dict(self.pruned),
                "predicted": self.predicted, "measured": self.measured, "per_driver": dict(self.per_driver),
                "candidates": [c.__dict__ for c in self.candidates], "ops": self.ops, "timings": self.timings,
                "states": int(len(self.states_x)), "out": self.out}


def _read_raw(source):
    """The spec's document and text, read again with the spec reader's bounds."""
    from ..spec import read_raw

    return read_raw(source)


def _cycle_states(mech, points, params, instant):
    """Poses of the sweeps of every driver (others held), away from dead centres, with
    the instant's rates."""
    model = mech.model
    inst = instant or model.instant
    xs = []
    for d in model.drivers:
        sw = sweep(mech, d.name, points, params=params, instant=inst)
        tr = solver(mech, sw.params)
        keep = [k for k in range(len(sw.values)) if abs(tr.indicator(sw.coords[k])) > DEAD_CENTRE_MARGIN]
        xs.append(sw.coords[keep])
        pvec = sw.params
    X = np.concatenate(xs)
    QD = np.broadcast_to(np.array([float(inst.rates[d.name]) for d in model.drivers]), (len(X), len(model.drivers)))
    return X, np.ascontiguousarray(QD), np.array(pvec)


def _acc_error(acc, ref):
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    with np.errstate(invalid="ignore"):
        per = np.max(np.abs(acc - ref), axis=0) / scale
    per = np.where(np.isfinite(per), per, np.inf)
    return float(np.max(per)), per


def prune(mech, tol=1e-3, *, points=180, params=None, instant=None, out=None, timing=True, timing_states=100_000,
          actions=("massless", "point mass")):
    """Propose members to treat as massless (or as point masses) within ``tol``.

    The error measure: the driver accelerations at the poses of every driver's cycle
    (:func:`~reducedmech.design.sweep.sweep`, the other drivers held; poses within
    ``DEAD_CENTRE_MARGIN`` of a dead centre left out)
    with the instant's rates, original against pruned, the largest difference relative
    to each driver's largest acceleration over those states. Greedy: the candidates
    (every member with a mass or an inertia: ``"massless"``; with both: ``"point mass"``)
    in order of their own error, each kept if the set's error stays below ``tol``. The
    set's error is predicted from the member terms (:class:`~reducedmech.design.members.MemberTerms`), then measured by
    re-deriving the pruned spec (the original file re-read, the pruned bodies' ``mass``
    and ``inertia`` keys removed) and running its generated code at the same states.

    Parameters
    ----------
    tol : float
        Relative tolerance on the driver accelerations.
    out : path, optional
        Where to write the reduced spec (TOML; JSON if the name ends in ``.json``).
    timing : bool
        Time the generated C ``accelerations_batch`` of both mechanisms (and their folded
        builds) over ``timing_states`` states (needs a C compiler and cffi).

    Returns
    -------
    PruneResult
    """
    from ..mechanism import Mechanism
    from ..spec import parse_spec

    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise SpecError(f"the tolerance must be a positive number, got {tol!r}", where="--tol", hint="e.g. --tol 1e-3")
    model = mech.model
    for a in actions:
        if a not in ("massless", "point mass"):
            raise SpecError(f"unknown pruning action {a!r}", where="--actions", hint="massless, point mass")
    raw, text = _read_raw(model.source)
    X, QD, p = _cycle_states(mech, points, params, instant)
    mod = numpy_module(mech)
    s = len(model.drivers)
    N = len(X)
    red = reduced(mod, X, QD, p, **time_kw(mod, 0.0))
    if np.any(np.atleast_1d(red["status"]) != 0):
        raise DesignError("a cycle state is singular", source=model.source)
    mu = p[len(model.parameters):]
    M = np.asarray(red["Jmix"]).reshape(N, s, s) / (mu[:, None] * mu[None, :])
    F = (np.asarray(red["Mext"]).reshape(N, s) + np.asarray(red["Min"]).reshape(N, s)) / mu
    acc = np.asarray(red["acc"]).reshape(N, s)
    terms = MemberTerms(mech).terms(X, QD, p)

    def predict(pruned):
        Mp, Fp = M.copy(), F.copy()
        for b, a in pruned.items():
            if a == "massless":
                Mp -= terms[b]["M"]
                Fp -= terms[b]["Qg"] + terms[b]["Qin"]
            else:
                Mp -= terms[b]["MJ"]
                Fp -= terms[b]["QinJ"]
        with np.errstate(all="ignore"):
            try:
                sol = np.linalg.solve(Mp, Fp[..., None])[..., 0]
            except np.linalg.LinAlgError:
                return np.full_like(acc, np.nan)
            cond = np.linalg.cond(Mp)
        sol[~(cond < 1e12)] = np.nan
        return sol

    consistency = _acc_error(predict({}), acc)[0]
    Jtot = np.mean(np.einsum("nqq->nq", M), axis=0)
    cands = []
    for b, body in model.bodies.items():
        if body.massless:
            continue
        share = float(np.max(np.mean(np.einsum("nqq->nq", terms[b]["M"]), axis=0) / np.maximum(Jtot, 1e-300)))
        if "massless" in actions:
            cands.append(PruneCandidate(b, "massless", _acc_error(predict({b: "massless"}), acc)[0], share))
        if "point mass" in actions and body.mass is not None and body.inertia is not None:
            shareJ = float(np.max(np.mean(np.einsum("nqq->nq", terms[b]["MJ"]), axis=0) / np.maximum(Jtot, 1e-300)))
            cands.append(PruneCandidate(b, "point mass", _acc_error(predict({b: "point mass"}), acc)[0], shareJ))
    cands.sort(key=lambda c: (c.error, c.action != "massless"))
    chosen, predicted = {}, 0.0
    for c in cands:
        if chosen.get(c.body) == "massless" or chosen.get(c.body) == c.action:
            continue
        trial = {**chosen, c.body: c.action}
        e = _acc_error(predict(trial), acc)[0]
        if e < tol:
            chosen, predicted = trial, e
    # The reduced spec: the original's dict with the pruned bodies' keys removed.
    new = json.loads(json.dumps(raw))
    for b, a in chosen.items():
        new["bodies"][b].pop("inertia", None)
        if a == "massless":
            new["bodies"][b].pop("mass", None)
    new["name"] = f"{raw.get('name', model.name)}_pruned"
    what = ", ".join(f"{b} {a}" for b, a in chosen.items()) or "nothing"
    pmech = Mechanism(parse_spec(new, source=str(out) if out else f"{model.source} (pruned)"))
    pmod = numpy_module(pmech)
    pp = np.array(pmech.parameter_vector(params))
    acc_p, _, st = pmod.accelerations(X, QD, pp, **time_kw(pmod, 0.0))
    measured, per = _acc_error(np.asarray(acc_p).reshape(N, s), acc)
    comments = []
    if Path(str(model.source)).suffix.lower() != ".json":
        for ln in text.splitlines():
            if ln.startswith("#"):
                comments.append(ln)
            elif ln.strip():
                break
    header = [f"Reduced by `reducedmech prune` from {Path(str(model.source)).name} with --tol {tol:g}: {what}.",
              f"Measured change of the driver accelerations over {N} cycle states: {measured:.3e} (relative).", ""]
    if comments:
        header += ["The original's header:"] + comments
    if out is not None and Path(str(out)).suffix.lower() == ".json":
        spec_text = json.dumps(new, indent=2) + "\n"
    else:
        spec_text = dump_toml(new, header)
    if out is not None:
        io.write_atomic(out, spec_text)
    ops = {"numpy": {"original": int(mod.OPERATION_COUNTS["accelerations_driver_chart"]),
                     "pruned": int(pmod.OPERATION_COUNTS["accelerations_driver_chart"])}}
    timings = {}
    if timing:
        kernel = "accelerations_driver_chart"
        ops["numpy_folded"] = {"original": int(numpy_module(mech, fold=True).OPERATION_COUNTS[kernel]),
                               "pruned": int(numpy_module(pmech, fold=True).OPERATION_COUNTS[kernel])}
        if getattr(mod, "TIME_DEPENDENT", False):
            timings["note"] = "loads depend on time: the C batch timing is skipped"
        else:
            try:
                from ..bench.ctiming import time_accelerations_batch

                for kind, fold in (("c", False), ("c_folded", True)):
                    cmods = [c_module(mech, fold=fold), c_module(pmech, fold=fold)]
                    t_o, t_p = time_accelerations_batch(cmods, X, QD, [None, None] if fold else [p, pp],
                                                        timing_states)
                    timings[kind] = {"original": t_o, "pruned": t_p, "states": int(timing_states)}
            except (ImportError, RuntimeError, OSError) as exc:
                timings["note"] = f"C timing unavailable ({str(exc).splitlines()[0][:120]})"
    return PruneResult(model.name, str(model.source), float(tol), cands, chosen, float(predicted), float(measured),
                       {d.name: float(per[i]) for i, d in enumerate(model.drivers)}, X, QD, acc,
                       np.asarray(acc_p).reshape(N, s), spec_text, pmech, ops, timings,
                       str(out) if out is not None else None, consistency)
