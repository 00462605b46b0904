"""Ship a trained agent: copy a train.py run's model into agents/pretrained with its evaluation.

    python agents/export_agent.py logs/ppo/FluidRoll-v0_1 agents/pretrained/ppo-FluidRoll-v0

writes ``<name>.zip`` (the run's best model, as evaluate.py picks it) and ``<name>.json``: the
exact train.py command, the training's step count and wall-clock time, and the evaluation on
the benchmark episodes (seeds 0-19) against const:best and optimal (and, for other tasks,
the task's own metrics and baselines).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys

import fluidroll_env  # noqa: F401
from fluidroll_env.control import resolve_agent
from fluidroll_env.studies.evaluation import evaluate
from fluidroll_env.util.atomic import atomic_save, write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", help="a train.py run folder")
    p.add_argument("name", help="output path without extension, e.g. agents/pretrained/ppo-FluidRoll-v0")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--baselines", nargs="*", default=None, help="controllers to compare with (default by task)")
    args = p.parse_args(argv)

    source = resolve_agent(args.run_dir)
    env_id = source["env_id"] or "FluidRoll-v0"
    params_dir = os.path.join(args.run_dir, env_id)
    with open(os.path.join(params_dir, "command.txt"), encoding="utf-8") as f:
        command = f.read().strip()
    summary_path = os.path.join(params_dir, "summary.json")
    summary = {}
    if os.path.isfile(summary_path):
        with open(summary_path, encoding="utf-8") as f:
            summary = json.load(f)

    atomic_save(lambda tmp: shutil.copyfile(source["model"], tmp), args.name + ".zip")
    baselines = args.baselines
    if baselines is None:
        baselines = (
            ["const:best", "optimal"] if env_id in ("FluidRoll-v0", "FluidRollRandom-v0") else ["const:best", "pd"]
        )
    results = evaluate(
        env_id,
        [args.name + ".zip", *baselines],
        episodes=args.episodes,
        seed=args.seed,
        env_kwargs=source["env_kwargs"] or {},
        out=None,
        progress=True,
        plots=False,
    )
    agent = results["controllers"][0]
    record = {
        "env_id": env_id,
        "env_kwargs": source["env_kwargs"] or {},
        "algo": source["algo"],
        "command": command,
        "num_timesteps": summary.get("num_timesteps"),
        "train_seconds": summary.get("seconds"),
        "model": os.path.basename(source["model"]),
        "evaluation": {
            "episodes": args.episodes,
            "seeds": results["seeds"],
            "summary": agent["summary"],
            "ratio_to_const_best": agent["ratio_to_const_best"],
            "ratio_to_optimal": agent["ratio_to_optimal"],
            "baselines": {c["name"]: c["summary"] for c in results["controllers"][1:]},
        },
    }
    write_json(args.name + ".json", record)
    print(json.dumps(record["evaluation"], indent=2)[:2000])
    return 0


if __name__ == "__main__":
    sys.exit(main())
