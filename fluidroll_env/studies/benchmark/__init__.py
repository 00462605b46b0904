"""The multi-seed benchmark: ``python -m fluidroll_env.benchmark --env FluidRoll-v0 --algos ppo sac``.

For an env id and a list of algorithms it trains K seeds of each (default 10) with the shipped
hyper-parameters, tests the **final** model of every seed, and its best checkpoint apart, on
held-out test episodes (seeds 0 … episodes − 1), runs the classical controllers and the best
plan found by trajectory optimisation (restarted from several warm starts) on the same episodes,
and reports per algorithm, over the training seeds, the interquartile mean of the normalised
score (0 = ``const:best``, 1 = the best plan found) with a 95 % bootstrap interval, mean ± std,
median, the probability of improvement over ``pd`` and ``const:best``, performance profiles,
sample-efficiency curves and the wall-clock time to reach scores of 0.9 and 0.99.

The work is a grid of cells (`config.Cell`: one training seed, or one restart of the reference)
in an Optuna study (`grid`): worker processes, one per core by default, take cells until none is
left; a killed grid, run again, continues; the same command on several machines with one
PostgreSQL ``--storage`` shares the grid, and every cell is done exactly once. Seeds follow the
protocol of `fluidroll_env.util.seeds`. Files (``<out>``, default ``benchmark/<env>``):
``grid.db`` (the SQLite grid), ``runs/<algo>/seed_<s>/`` (each a ``train.py`` run folder, with
``benchmark.json``), and the report: ``benchmark.json`` (schema `analysis.SCHEMA`), ``benchmark.md``,
``summary.csv``, ``runs.csv``, ``episodes.csv`` and the figures. docs/benchmark.md documents it all.
"""

from .analysis import SCHEMA, analyse, run_baselines
from .cli import main, run_benchmark, write_benchmark_report
from .config import BenchmarkConfig, Cell, cells, validate
from .grid import GRACE_PERIOD, HEARTBEAT_INTERVAL, GridError, grid_state, open_grid, run_workers, work
from .report import FILES, markdown_report, write_report

__all__ = [
    "BenchmarkConfig", "Cell", "cells", "validate", "run_benchmark", "write_benchmark_report", "main", "SCHEMA",
    "analyse", "run_baselines", "open_grid", "grid_state", "run_workers", "work", "GridError", "HEARTBEAT_INTERVAL",
    "GRACE_PERIOD", "FILES", "markdown_report", "write_report",
]
