"""Running a sweep: the chunks not yet on disk evaluated in this process, on a
``dask.distributed.LocalCluster`` of worker processes, or on a running scheduler; every
chunk written as it arrives; the final table assembled from the chunks in order.

A worker process builds the mechanism's generated modules once
(:func:`evaluate_chunk` keeps one :class:`~reducedmech.grid.evaluate.Evaluator` per
sweep key in the process) and then only evaluates chunks.
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass

import numpy as np

from .evaluate import Evaluator, SweepSetup, summary_columns
from .store import read_chunk, sweep_key, write_chunk

__all__ = ["SweepRun", "evaluate_chunk", "run_sweep", "table_names"]

#: How long connecting to ``--scheduler`` may take.
CONNECT_TIMEOUT = "10s"

#: Evaluators of this process, by sweep key (a worker loads the modules once).
_EVALUATORS: dict[str, Evaluator] = {}


@dataclass
class SweepRun:
    """A finished sweep: its ``columns`` (name -> array, one row per design, in grid
    order), the chunks ``computed`` by this run and those ``reused`` from disk."""

    columns: dict
    computed: int
    reused: int
    key: str


def table_names(setup: SweepSetup) -> list[str]:
    """The table's columns: the swept parameters, ``status``, the summaries."""
    return [a.name for a in setup.grid.axes] + ["status"] + summary_columns(setup.delta)


def _evaluator(setup: SweepSetup, key: str) -> Evaluator:
    ev = _EVALUATORS.get(key)
    if ev is None:
        from ..mechanism import load

        ev = _EVALUATORS[key] = Evaluator(load(setup.spec), setup)
    return ev


def evaluate_chunk(setup: SweepSetup, index: int) -> dict:
    """The columns of chunk ``index`` (the task a worker runs)."""
    key = sweep_key(setup)
    start, stop = setup.bounds(index)
    cols = dict(setup.grid.values(start, stop))
    cols.update(_evaluator(setup, key).chunk(setup.grid.params(start, stop)))
    return {n: np.asarray(cols[n]) for n in table_names(setup)}


def _progress(total, initial, enabled):
    """tqdm's bar on stderr, on a terminal only (a log or a pipe gets none of its lines)."""
    try:
        terminal = sys.stderr.isatty()
    except (AttributeError, ValueError):
        terminal = False
    if not (enabled and terminal):
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, unit="chunk", desc="sweep", file=sys.stderr, leave=False,
                dynamic_ncols=True)


def _client(workers, scheduler):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as exc:
            from ..errors import ReducedMechError

            raise ReducedMechError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}",
                                   where="--scheduler", hint="start one (dask scheduler) or give its address, "
                                   "e.g. tcp://127.0.0.1:8786") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_sweep(setup: SweepSetup, out, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, client=None) -> SweepRun:
    """Evaluate every chunk of ``setup`` not already complete in ``out`` (see
    :mod:`reducedmech.grid.store`) and return the whole table. ``workers``: that many
    local worker processes (one thread each); ``scheduler``: the address of a running
    Dask scheduler; ``client``: a connected ``dask.distributed.Client`` (kept open);
    none of them: this process."""
    key = sweep_key(setup)
    names = table_names(setup)
    chunks: dict[int, dict] = {}
    for i in range(setup.n_chunks):
        start, stop = setup.bounds(i)
        got = read_chunk(out, i, key, stop - start, names)
        if got is not None:
            chunks[i] = got
    pending = [i for i in range(setup.n_chunks) if i not in chunks]
    reused = len(chunks)
    bar = _progress(setup.n_chunks, reused, progress and bool(pending))

    def done(i, cols):
        write_chunk(out, i, key, cols)
        chunks[i] = cols
        if bar is not None:
            bar.update(1)

    try:
        if pending and (workers or scheduler or client is not None):
            from dask.distributed import as_completed

            own, cluster = (None, None) if client is not None else _client(workers, scheduler)
            cl = own if client is None else client
            assert cl is not None
            try:
                futures = {cl.submit(evaluate_chunk, setup, i, pure=False): i for i in pending}
                for fut, cols in as_completed(futures, with_results=True):
                    done(futures[fut], cols)
            finally:
                if own is not None:
                    own.close()
                if cluster is not None:
                    cluster.close()
        else:
            for i in pending:
                done(i, evaluate_chunk(setup, i))
    finally:
        if bar is not None:
            bar.close()
    columns = {n: np.concatenate([chunks[i][n] for i in range(setup.n_chunks)]) for n in names}
    return SweepRun(columns, len(pending), reused, key)
