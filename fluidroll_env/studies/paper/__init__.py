"""Reproduce Section V of the paper: its two simulation cases, Figs. 4–7, the critical torque and its claims.

Run ``python -m fluidroll_env.studies.paper --out paper-figures/`` (or the ``fluidroll-paper`` console
script). Every run goes through ``gym.make("FluidRoll-v0")`` with no start noise and a zero-order
hold of the motor torque at the environment's control step:

* case 1: constant motor torques T_m (mN·m) from the rest state, 4 s (the paper's Figs. 4 and 5);
* case 2: T_m = 0.3 e^(−t/4) mN·m, t the time at the start of each control step, from the rest
  state but with an initial carrier rate θ̇(0) (rad/s) (Figs. 6 and 7);
* a scan of the distance rolled in 4 s against constant torque, and the critical torque (the
  largest constant torque whose run from rest never takes the core over the top of the pipe
  within 4 s) found by bisection.

It writes ``fig4.png``, ``fig5.png``, ``fig6.png``, ``fig7.png``, ``critical.png``,
``results.json`` (every run's figures, the critical torque and each of the paper's claims,
measured from the runs, with whether this model reproduces it) and ``claims.md`` (the claims
as a Markdown table). Every file is written atomically.

The same study is a design tool: ``--params core_mass=0.3`` (any `FluidRollParams` field) shows
how the critical torque and the distance move with the design; the Python API is
`run_study`, `find_critical_torque`, `run_constant_torque` and `run_exponential_torque`.
"""

from .cases import (
    FIGURE_FILES,
    PAPER_INITIAL_RATES,
    PAPER_TORQUES_MNM,
    CriticalTorque,
    Run,
    StudyRuns,
    find_critical_torque,
    first_top_pass_time,
    run_constant_torque,
    run_exponential_torque,
    simulate_study,
    summarize,
)
from .claims import claims_markdown, study_results
from .cli import main, parse_params, run_study
from .figures import write_outputs

__all__ = [
    "FIGURE_FILES", "PAPER_TORQUES_MNM", "PAPER_INITIAL_RATES", "CriticalTorque", "Run", "StudyRuns", "run_study",
    "simulate_study", "study_results", "write_outputs", "find_critical_torque", "run_constant_torque",
    "run_exponential_torque", "first_top_pass_time", "summarize", "claims_markdown", "parse_params", "main",
]
