"""The seed protocol: which episode seeds each tool draws from, in ranges that never overlap.

An episode of a FluidRoll env is fixed by the seed of its ``reset``: the start noise, the task's
targets (goals, speed targets) and, with domain randomisation, the physics are all drawn from the
generator that seed makes. Three uses must never share an episode:

===========================  ==========================  ==========================================
seeds                        use                         who
===========================  ==========================  ==========================================
0 – 99                       **test** episodes           ``evaluate.py`` (default ``--seed 0``), the
                                                         multi-seed benchmark, the shipped agents'
                                                         records
100 – 9,999                  tuning of baselines         gains of the classical laws, task ranges
10,000 – 19,999              **model selection**         the periodic evaluations during training
                                                         that pick ``best_model.zip``
20,000 – 29,999              tuning of hyper-parameters  the trial evaluations of the sweeps
30,000 – 999,999             other tuning                free for any further tuning
≥ 1,000,000                  **training**                training envs: run seed s, sub-env i is
                                                         seeded 1,000,000 + 10,000 s + i
===========================  ==========================  ==========================================

Seeds 100–999,999 together are the selection and tuning range: nothing is tuned on, or chosen
after looking at, results on the test seeds 0–99. A training sub-env is seeded once and then
draws every later episode from its own generator, so its episodes never replay a test episode
(``tests/test_seeds.py`` checks the start states of every registered id). The references of the
benchmark (``const:best``, the best plan found) are computed on the episodes they are compared on:
they bound what a controller can do on exactly those episodes and are not controllers chosen by
their results.
"""

from __future__ import annotations

import numbers

__all__ = [
    "TEST_SEEDS", "BASELINE_TUNING_SEEDS", "SELECTION_SEEDS", "SWEEP_SEEDS", "TUNING_SEEDS", "TRAINING_SEED_START",
    "TRAINING_STRIDE", "benchmark_seeds", "selection_seeds", "sweep_seeds", "training_seed", "seed_use",
    "outside_test_range", "SEED_TABLE",
]

TEST_SEEDS = range(0, 100)
"""Seeds of the benchmark's test episodes."""
BASELINE_TUNING_SEEDS = range(100, 10_000)
"""Seeds on which the classical baselines' gains and the task ranges are tuned."""
SELECTION_SEEDS = range(10_000, 20_000)
"""Seeds of the periodic evaluations during training (they choose ``best_model.zip``)."""
SWEEP_SEEDS = range(20_000, 30_000)
"""Seeds of the evaluations that score a hyper-parameter sweep's trials."""
TUNING_SEEDS = range(100, 1_000_000)
"""The whole selection and tuning range (the four ranges above and the rest up to 999,999)."""
TRAINING_SEED_START = 1_000_000
"""The first seed of the training envs."""
TRAINING_STRIDE = 10_000
"""Seeds set aside for each run seed's training sub-envs (at most this many sub-envs)."""


def _first(seeds: range, n: int, what: str) -> list[int]:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 0 <= n <= len(seeds):
        raise ValueError(f"{what} must be an integer in [0, {len(seeds)}] (seeds {seeds.start:,}–{seeds.stop - 1:,}), "
                         f"got {n!r}")
    return list(seeds[:n])


def benchmark_seeds(n: int, first: int = 0) -> list[int]:
    """The seeds of ``n`` test episodes from ``first``: ``first`` … ``first + n − 1``, all within 0–99."""
    if first < 0 or first + n > len(TEST_SEEDS):
        raise ValueError(f"test episodes use seeds 0–99: {n} episodes from seed {first} would use seeds up to "
                         f"{first + n - 1}")
    return _first(TEST_SEEDS[first:], n, "the number of test episodes")


def selection_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` model-selection episodes of every training run: 10,000 … 10,000 + n − 1."""
    return _first(SELECTION_SEEDS, n, "the number of evaluation episodes")


def sweep_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` episodes that score each sweep trial: 20,000 … 20,000 + n − 1."""
    return _first(SWEEP_SEEDS, n, "the number of evaluation episodes")


def training_seed(run_seed: int, num_envs: int = 1) -> int:
    """The seed of training sub-env 0 of the run with seed ``run_seed`` (sub-env i gets this + i).

    ``1,000,000 + 10,000 · run_seed``: every run seed has its own block of `TRAINING_STRIDE`
    seeds, all at or above `TRAINING_SEED_START`. Raises ``ValueError`` for a negative seed or
    more sub-envs than the block holds.
    """
    if isinstance(run_seed, bool) or not isinstance(run_seed, numbers.Integral) or run_seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {run_seed!r} (training envs use seeds "
                         f"{TRAINING_SEED_START:,} + {TRAINING_STRIDE:,} × seed + i)")
    if not 1 <= num_envs <= TRAINING_STRIDE:
        raise ValueError(f"at most {TRAINING_STRIDE:,} training envs per run, got {num_envs}")
    return TRAINING_SEED_START + TRAINING_STRIDE * int(run_seed)


def seed_use(seed: int) -> str:
    """What an episode seed is for under the protocol: ``"test"``, ``"tuning"`` (100–999,999) or ``"training"``."""
    if seed in TEST_SEEDS:
        return "test"
    if seed in TUNING_SEEDS:
        return "tuning"
    if seed >= TRAINING_SEED_START:
        return "training"
    return "negative"


def outside_test_range(seeds) -> list[int]:
    """The seeds among ``seeds`` that are not test seeds (0–99)."""
    return [int(s) for s in seeds if int(s) not in TEST_SEEDS]


SEED_TABLE = """\
| seeds | use | who draws them |
| --- | --- | --- |
| 0–99 | **test** episodes | `evaluate.py` (default `--seed 0`), `python -m fluidroll_env.benchmark`, \
the shipped agents' records |
| 100–9,999 | tuning of the classical baselines and task ranges | the `pd` gains (episodes 100–119) |
| 10,000–19,999 | **model selection** | the evaluations during training that pick `best_model.zip` \
(episodes 10,000 + j) |
| 20,000–29,999 | tuning of hyper-parameters | the trial evaluations of `train.py --optimize` (episodes 20,000 + j) |
| 30,000–999,999 | any other tuning | – |
| ≥ 1,000,000 | **training** | training sub-env i of run seed s: 1,000,000 + 10,000 s + i, then its own generator |
"""
"""The protocol as a Markdown table (docs/benchmark.md)."""
