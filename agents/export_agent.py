"""Ship a trained agent: copy a train.py run's model into agents/pretrained with a record of what it is.

    python agents/export_agent.py logs/ppo/FluidRoll-v0_1 agents/pretrained/ppo-FluidRoll-v0
    python agents/export_agent.py benchmark/FluidRoll-v0/runs/ppo/seed_3 agents/pretrained/ppo-FluidRoll-v0
    python agents/export_agent.py --model best logs/ppo/FluidRoll-v0_1 agents/pretrained/ppo-FluidRoll-v0
    python agents/export_agent.py runs/student-0 agents/pretrained/student-FluidRollPrototype-v0  # a DAgger student
    python agents/export_agent.py --refresh agents/pretrained/ppo-FluidRoll-v0     # re-measure a shipped agent

The run folder is any train.py run, a multi-seed benchmark's seed folder included, or the output
folder of ``python -m fluidroll_env.train.distill`` (a student distilled from a teacher). It writes
``<name>.zip`` (the run's final model ``<env>.zip`` by default, or ``--model best``, the best
checkpoint of the evaluations during training; with observation normalisation its statistics go
beside it as ``<name>_vecnormalize.pkl``) and ``<name>.json``:

* ``command``: the exact train.py command of the run; ``run``: its final step count and seconds;
  for a distilled student the distill command, with ``teacher`` (the teacher's train.py command,
  its step count and seconds) and ``distill`` (the env steps of DAgger, its seconds, the settings
  and each iteration's loss); the student's model counts no PPO steps (0) of its own;
* ``checkpoint``: the file shipped, ``kind`` ("final" or "best"), its own ``num_timesteps`` (read
  from the model), and for the best checkpoint the model-selection episodes it was chosen on
  (``selected_on``: seeds, mean return, never the test episodes);
* ``runtime``: what the agent needs beside the model file (stacked observations, a residual
  policy's classical controller and whether it runs the particle filter; a privileged critic,
  trained but unused at run time), all read from the model file by evaluate.py's agent;
* ``evaluation``: the agent and the baselines on the test episodes (seeds 0-19 by default),
  every episode's value of every metric, and ``evaluate_command``, the evaluate.py command that
  prints the same digits.

``--refresh <name>`` re-measures an agent already in agents/pretrained whose run folder is gone:
the checkpoint's step count is read from the model; its training record is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import sys
import zipfile

import numpy as np

import fluidroll_env  # noqa: F401
from fluidroll_env.control import resolve_agent
from fluidroll_env.studies.evaluation import evaluate
from fluidroll_env.util.atomic import atomic_save, write_json
from fluidroll_env.util.seeds import SELECTION_SEEDS, benchmark_seeds

BASELINES = ("pd", "const:best")
"""Controllers every record compares with (the best plan and the statistics over seeds are the
multi-seed benchmark's: python -m fluidroll_env.benchmark)."""


def model_steps(path: str) -> int:
    """The step count a Stable-Baselines3 model file was saved at (its ``data`` entry)."""
    with zipfile.ZipFile(path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


def selection_record(run_dir: str, args: dict) -> dict | None:
    """The evaluations during training that chose ``best_model.zip``: their seeds and the best mean return."""
    path = os.path.join(run_dir, "evaluations.npz")
    if not os.path.isfile(path):
        return None
    data = np.load(path)
    means = data["results"].mean(axis=1)
    n = int(data["results"].shape[1])
    if "seconds" in data:  # the seed protocol: model-selection episodes 10,000 + j for every run
        seeds = list(range(SELECTION_SEEDS.start, SELECTION_SEEDS.start + n))
    else:  # runs before it seeded the evaluations from the run's seed + 10,000
        seeds = [int(args.get("seed", 0)) + 10_000 + j for j in range(n)]
    best = int(np.argmax(means))
    return {"seeds": seeds, "episodes": n, "evaluations": int(len(means)), "mean_return": float(means[best]),
            "num_timesteps": int(data["timesteps"][best]),
            "rule": "the highest mean return of the evaluations during training (the first, on ties)"}


def run_command_and_summary(params_dir: str) -> tuple[str, dict]:
    """The train.py command a run folder's ``<env id>`` folder recorded, and its summary ({} if none)."""
    with open(os.path.join(params_dir, "command.txt"), encoding="utf-8") as f:
        command = f.read().strip()
    summary = {}
    if os.path.isfile(os.path.join(params_dir, "summary.json")):
        with open(os.path.join(params_dir, "summary.json"), encoding="utf-8") as f:
            summary = json.load(f)
    return command, summary


def distill_record(run_dir: str, args: dict) -> tuple[dict, dict] | None:
    """A distilled student's teacher and distillation: ``(teacher, distill)`` from ``distill.json``, or None.

    The teacher's path in it is relative to the folder the distillation ran in, which is the run folder
    with the ``--out`` it was given taken off its end (the run folder may have moved with that folder)."""
    path = os.path.join(run_dir, "distill.json")
    if not os.path.isfile(path):
        return None
    with open(path, encoding="utf-8") as f:
        run = json.load(f)
    settings = dict(args.get("distill") or {})
    teacher = run["teacher"]
    if not os.path.isabs(teacher):
        here, out = os.path.abspath(run_dir), os.path.normpath(settings.get("out", ""))
        base = here[:-len(out)] if out not in ("", ".") and here.endswith(os.sep + out) else os.getcwd()
        teacher = os.path.join(base, teacher)
    source = resolve_agent(teacher)
    if source["run_dir"] is None:
        raise ValueError(f"{run_dir}: its teacher {run['teacher']} is not in a train.py run folder")
    params_dir = os.path.join(source["run_dir"], source["env_id"])
    command, summary = run_command_and_summary(params_dir)
    from fluidroll_env.control.agents import read_zoo_yaml

    config = read_zoo_yaml(os.path.join(params_dir, "config.yml")) or {}
    teacher_record = {"command": command, "model": os.path.basename(source["model"]), "policy": config.get("policy"),
                      "num_timesteps": model_steps(source["model"]), "train_seconds": summary.get("seconds")}
    for key in ("teacher", "out", "progress"):
        settings.pop(key, None)
    distill = {"env_steps": run["env_steps"], "seconds": run["seconds"], "settings": settings,
               "iterations": run["iterations"]}
    return teacher_record, distill


def evaluation_record(env_id: str, env_kwargs: dict, agent: str, episodes: int, baselines: list[str]) -> dict:
    seeds = benchmark_seeds(episodes)
    results = evaluate(env_id, [agent, *baselines], episodes=episodes, seed=seeds[0], env_kwargs=env_kwargs, out=None,
                       progress=True, plots=False)
    mine = results["controllers"][0]
    command = ["python", "evaluate.py", "--env", env_id, "--controllers", agent, *baselines, "--episodes",
               str(episodes)]
    if env_kwargs:
        command += ["--env-kwargs", *(f"{k}:{v}" for k, v in env_kwargs.items())]
    return {
        "episodes": episodes, "seeds": results["seeds"], "evaluate_command": shlex.join(command),
        "summary": mine["summary"], "episode_values": mine["episodes"],
        "ratio_to_const_best": mine["ratio_to_const_best"], "ratio_to_best_plan": mine["ratio_to_best_plan"],
        "normalized_score": mine["normalized_score"],
        "baselines": {c["name"]: c["summary"] for c in results["controllers"][1:]},
    }


def export(run_dir: str, name: str, model: str, episodes: int, baselines: list[str] | None) -> dict:
    source = resolve_agent(run_dir)
    env_id = source["env_id"] or "FluidRoll-v0"
    params_dir = os.path.join(source["run_dir"], env_id)
    command, summary = run_command_and_summary(params_dir)
    args = {}
    if os.path.isfile(os.path.join(params_dir, "args.yml")):
        from fluidroll_env.control.agents import read_zoo_yaml

        args = read_zoo_yaml(os.path.join(params_dir, "args.yml")) or {}
    file = "best_model.zip" if model == "best" else f"{env_id}.zip"
    path = os.path.join(source["run_dir"], file)
    if not os.path.isfile(path):
        raise ValueError(f"{source['run_dir']} holds no {file}")
    shipped = resolve_agent(path)
    atomic_save(lambda tmp: shutil.copyfile(path, tmp), name + ".zip")
    if shipped["normalization"]:
        atomic_save(lambda tmp: shutil.copyfile(shipped["normalization"], tmp), name + "_vecnormalize.pkl")
    record = {
        "env_id": env_id, "env_kwargs": source["env_kwargs"] or {}, "algo": source["algo"], "command": command,
        "num_timesteps": model_steps(path), "model": file,
        "checkpoint": {"file": file, "kind": model, "num_timesteps": model_steps(path),
                       "selected_on": selection_record(source["run_dir"], args) if model == "best" else None,
                       "normalization": os.path.basename(name) + "_vecnormalize.pkl" if shipped["normalization"]
                       else None},
        "run": {"num_timesteps": summary.get("num_timesteps"), "train_seconds": summary.get("seconds")},
        "seed_protocol": {"training_seeds": f"sub-env i seeded 1,000,000 + 10,000 × {args.get('seed', 0)} + i",
                          "selection_seeds": "10,000 + j", "test_seeds": "0-99"},
    }
    distilled = distill_record(source["run_dir"], args)
    if distilled is not None:
        record["teacher"], record["distill"] = distilled
        record["seed_protocol"]["selection_seeds"] = "10,000 + j (the teacher's evaluations during training)"
    record["runtime"] = runtime_record(env_id, record["env_kwargs"], name + ".zip")
    record["evaluation"] = evaluation_record(env_id, record["env_kwargs"], name + ".zip", episodes,
                                             baselines or list(BASELINES))
    write_json(name + ".json", record)
    return record


def runtime_record(env_id: str, env_kwargs: dict, path: str) -> dict:
    """What the agent needs at run time beside the model file, as evaluate.py's agent reads it from the file:
    the observations it stacks, a residual policy's classical controller (and whether that runs the particle
    filter), and whether it was trained with a privileged critic (which is not used at run time)."""
    import gymnasium as gym

    from fluidroll_env.control import SB3Agent

    agent = SB3Agent(path)
    env = gym.make(env_id, **env_kwargs)
    agent.reset(env)
    env.close()
    d = agent.details()
    return {"policy": type(agent.model.policy).__name__, "frame_stack": d["frame_stack"], "recurrent": d["recurrent"],
            "privileged_critic": d["privileged_critic"], "residual": d["residual"],
            "residual_scale": d["residual_scale"], "needs_estimator": d["needs_estimator"]}


def old_protocol(old: dict, seed: int, flag: dict) -> dict:
    """What the seeds of a run trained before the seed protocol were: its first training episodes were tests."""
    if old.get("seed_protocol"):
        return old["seed_protocol"]
    from fluidroll_env.train.hyperparams import load_hyperparams

    here = os.path.dirname(os.path.abspath(__file__))
    n_envs = int(flag.get("--n-envs", load_hyperparams(os.path.join(here, "hyperparams", f"{old['algo']}.yml"),
                                                       old["env_id"]).get("n_envs", 1)))
    return {"training_seeds": f"sub-env i seeded {seed} + i ({seed}–{seed + n_envs - 1})",
            "note": f"trained before the seed protocol: the first episode of each training sub-env was a test "
                    f"episode ({seed}–{min(seed + n_envs, 100) - 1} of the 0–99 range); agents trained with "
                    "python -m fluidroll_env.benchmark or train.py now never see test episodes"}


def refresh(name: str, episodes: int, baselines: list[str] | None) -> dict:
    """Re-measure a shipped agent: the checkpoint's step count from the model, the evaluation anew."""
    with open(name + ".json", encoding="utf-8") as f:
        old = json.load(f)
    steps = model_steps(name + ".zip")
    argv = shlex.split(old["command"])
    flag = {argv[i]: argv[i + 1] for i in range(len(argv) - 1) if argv[i].startswith("-")}
    seed, n = int(flag.get("--seed", 0)), int(flag.get("--eval-episodes", 10))
    kind = "best" if old.get("model") == "best_model.zip" else "final"
    run = old.get("run") or {"num_timesteps": old.get("num_timesteps"), "train_seconds": old.get("train_seconds")}
    record = {
        "env_id": old["env_id"], "env_kwargs": old["env_kwargs"], "algo": old["algo"], "command": old["command"],
        "num_timesteps": steps, "model": old.get("model"),
        "checkpoint": {"file": old.get("model"), "kind": kind, "num_timesteps": steps,
                       "selected_on": {"seeds": [seed + 10_000 + j for j in range(n)], "episodes": n,
                                       "rule": "the highest mean return of the evaluations during training (seeds "
                                               "seed + 10,000 + j, the protocol the run was trained under)"}
                       if kind == "best" else None, "normalization": None},
        "run": run,
        "seed_protocol": old_protocol(old, seed, flag),
    }
    record["evaluation"] = evaluation_record(old["env_id"], old["env_kwargs"], name + ".zip", episodes,
                                             baselines or list(BASELINES))
    write_json(name + ".json", record)
    return record


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", nargs="?", help="a train.py run folder (a benchmark's runs/<algo>/seed_<s> too)")
    p.add_argument("name", nargs="?", help="output path without extension, e.g. agents/pretrained/ppo-FluidRoll-v0")
    p.add_argument("--model", choices=("final", "best"), default="final",
                   help="ship the final model or the best checkpoint of the evaluations during training")
    p.add_argument("--episodes", type=int, default=20, help="test episodes (seeds 0 … episodes − 1)")
    p.add_argument("--baselines", nargs="*", default=None,
                   help="controllers to compare with (default: pd const:best; add best-plan for score and ratio)")
    p.add_argument("--refresh", metavar="NAME", help="re-measure the shipped agent NAME(.zip/.json)")
    args = p.parse_args(argv)
    try:
        if args.refresh:
            record = refresh(args.refresh, args.episodes, args.baselines)
        elif args.run_dir and args.name:
            record = export(args.run_dir, args.name, args.model, args.episodes, args.baselines)
        else:
            p.error("give a run folder and a name, or --refresh NAME")
    except (ValueError, FileNotFoundError) as exc:
        print(f"export_agent.py: error: {exc}", file=sys.stderr)
        return 2
    shown = {k: v for k, v in record["evaluation"].items() if k != "episode_values"}
    print(json.dumps({"checkpoint": record["checkpoint"], "evaluation": shown}, indent=2)[:3000])
    return 0


if __name__ == "__main__":
    sys.exit(main())
