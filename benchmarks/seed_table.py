"""The benchmark's statistics for agents trained outside its grid (the DAgger students): prints a Markdown row.

    python benchmarks/seed_table.py --grid runs/benchmark/prototype-residual-raw \\
        --runs runs/student-eval runs/student-eval-1 runs/student-eval-2

Each ``--runs`` folder is an ``evaluate.py --out`` folder holding one training seed's agent, first
controller, on the grid's test episodes; ``--grid`` is a benchmark output folder of the same env
whose ``benchmark.json`` gives the baselines' returns and the references of the normalised score.
The IQM, its interval and P(> each baseline) come from the benchmark's own functions
(`fluidroll_env.studies.benchmark.statistics`), with its resample count and seeds.
"""

from __future__ import annotations

import argparse
import json
import os

import fluidroll_env  # noqa: F401
from fluidroll_env.studies.benchmark.statistics import probability_of_improvement, score_summary

REPS = 50_000


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grid", required=True, help="a benchmark output folder (its benchmark.json)")
    p.add_argument("--runs", nargs="+", required=True, help="evaluate.py output folders, one per training seed")
    p.add_argument("--name", default="student", help="the row's name")
    args = p.parse_args(argv)
    with open(os.path.join(args.grid, "benchmark.json"), encoding="utf-8") as f:
        grid = json.load(f)
    low = grid["references"]["const:best"]["test_mean_return"]
    high = grid["references"]["best-plan"]["test_mean_return"]
    seeds = grid["protocol"]["test_seeds"]
    returns = []
    for folder in args.runs:
        with open(os.path.join(folder, "results.json"), encoding="utf-8") as f:
            run = json.load(f)
        if run["env_id"] != grid["env_id"] or run["seeds"] != seeds:
            raise SystemExit(f"{folder}: not {grid['env_id']} on the grid's test episodes {seeds[0]}–{seeds[-1]}")
        returns.append(run["controllers"][0]["summary"]["return"]["mean"])
    scores = [(r - low) / (high - low) for r in returns]
    s = score_summary(scores, REPS, seed=1)
    cells = [args.name, str(len(returns)), f"{s['iqm']:.3f} [{s['iqm_ci'][0]:.3f}, {s['iqm_ci'][1]:.3f}]",
             "returns " + ", ".join(f"{r:.4f}" for r in returns)]
    for c in grid["controllers"]:
        if c["name"] in ("pd", "pd-raw"):
            imp = probability_of_improvement(returns, [c["summary"]["return"]["mean"]], REPS, seed=2)
            cells.append(f"P(> {c['name']}) = {imp['probability']:.2f} [{imp['ci'][0]:.2f}, {imp['ci'][1]:.2f}] "
                         f"({imp['verdict']})")
    print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
