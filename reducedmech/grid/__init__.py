"""Design sweeps: a grid of parameter values (:mod:`~reducedmech.grid.axes`), every
design turned through a cycle of its driver in one batch per chunk
(:mod:`~reducedmech.grid.evaluate`), the chunks on disk for resuming
(:mod:`~reducedmech.grid.store`), run in this process or on Dask
(:mod:`~reducedmech.grid.run`). ``reducedmech sweep`` is the command line
(docs/design.md, section "Design sweeps")."""

from .axes import Axis, Grid, build_grid, parse_axis
from .evaluate import COLUMNS, STATUSES, Evaluator, SweepSetup, summary_columns
from .run import SweepRun, evaluate_chunk, run_sweep, table_names
from .setup import make_setup

__all__ = ["Axis", "Grid", "build_grid", "parse_axis", "COLUMNS", "STATUSES", "Evaluator", "SweepSetup",
           "summary_columns", "SweepRun", "evaluate_chunk", "run_sweep", "table_names", "make_setup"]
