"""Paper-style figures for terrain: ``python -m fluidroll_env.studies.terrain --out DIR``.

For each terrain task (``pit``: `FluidRollPit-v0`, ``hill``: `FluidRollHill-v0`) every
controller plays the same episode (``env.reset(seed=seed)``); the study writes into ``--out``
(atomically):

* ``pit-episode.png``, ``hill-episode.png``: X(t), the centre's height h(t), the core's angle
  φ(t) wrapped with the upper hemisphere shaded, and T_m(t), one line per controller;
* ``pit-phase.png``: the pit's phase portrait, X against Ẋ = R θ̇ cos α, where pumping shows as
  a widening spiral;
* ``terrain.json``: per task and controller, the episode's outcome (success, time, passes over
  the top, lost contact, return) and the settings.

Controllers are `fluidroll_env.control.make_controller` specs, trained agents included
(``ppo:agent.zip``). The default list is the classical set: ``const:0.24`` (the largest constant
torque at which the core still swings on flat ground), ``pd``, ``pump`` and ``optimal`` with a
small budget warm-started from ``pump``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence

__all__ = ["run_terrain_study", "main", "DEFAULT_CONTROLLERS", "TASK_IDS"]

TASK_IDS = {"pit": "FluidRollPit-v0", "hill": "FluidRollHill-v0"}
"""The terrain tasks the study runs, by name."""
DEFAULT_CONTROLLERS = ("const:0.24", "pd", "pump", "best-plan:warm_starts=pump,population=64,iterations=8")
"""The controllers of the figures unless told otherwise."""


def run_terrain_study(out: str | None = None, *, controllers: Sequence[str] = DEFAULT_CONTROLLERS, seed: int = 0,
                      tasks: Sequence[str] = tuple(TASK_IDS), env_kwargs: dict | None = None, figures: bool = True,
                      progress: bool = False) -> dict:
    """Run every controller on one episode of each task; write the figures and ``terrain.json`` into ``out``.

    Returns the results (the content of ``terrain.json``). Raises ``ValueError`` for an unknown
    task, a bad controller spec or env keyword argument, or an ``out`` that cannot be written.
    """
    import gymnasium as gym

    from ...control import make_controller, run_episode
    from ...util.atomic import check_output_folder, write_json
    from ...util.progress import progress_bar
    from ..report import jsonable

    unknown = sorted(set(tasks) - set(TASK_IDS))
    if unknown:
        raise ValueError(f"unknown task(s) {unknown}; terrain tasks: {', '.join(TASK_IDS)}")
    if out is not None:
        check_output_folder(out)
    made = [(spec, make_controller(spec, seed=seed)) for spec in controllers]
    results = {"schema": "fluidroll-terrain-study/1", "seed": seed, "env_kwargs": dict(env_kwargs or {}),
               "controllers": list(controllers), "tasks": {}}
    runs: dict[str, dict] = {}
    bar = progress_bar(len(tasks) * len(made), "terrain episodes", progress)
    try:
        for task in tasks:
            env = gym.make(TASK_IDS[task], **(env_kwargs or {}))
            env.reset(seed=seed)
            base = env.unwrapped
            info_task = {"env_id": TASK_IDS[task], "seed": seed, "radius": base.params.body_radius,
                         "terrain": repr(base.terrain), "episodes": {}}
            if task == "pit":
                info_task["rim"] = base.task.rim
            runs[task] = {}
            for spec, controller in made:
                bar.set_postfix_str(f"{task}: {spec}")
                start = time.perf_counter()
                controller.prepare(env, [seed])
                trajectory = run_episode(env, controller, seed=seed)
                runs[task][controller.name] = trajectory
                if task == "hill":
                    info_task["goal"] = float(trajectory["goal"][0])
                    info_task["hill"] = {k: float(trajectory[k][0]) for k in ("hill_height", "hill_slope_deg", "runup")}
                info_task["episodes"][controller.name] = {
                    "spec": spec, "success": bool(trajectory["success"][-1]), "time_s": float(trajectory["time"][-1]),
                    "lost_contact": bool(trajectory["lost_contact"][-1]),
                    "circulations": int(trajectory["circulations"][-1]), "return": trajectory.episode_return,
                    "max_abs_position_m": float(abs(trajectory["horizontal_position"]).max()),
                    "seconds": time.perf_counter() - start,
                }
                bar.update(1)
            env.close()
            results["tasks"][task] = info_task
    finally:
        bar.close()
    results = jsonable(results)
    if out is not None:
        written = []
        if figures:
            from .figures import write_figures

            written = write_figures(results, runs, out)
        write_json(os.path.join(out, "terrain.json"), results)
        results["files"] = [os.path.basename(p) for p in written] + ["terrain.json"]
    return results


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m fluidroll_env.studies.terrain",
        description="Terrain figures: one episode of the pit and hill tasks per controller (X, height, φ with the "
                    "upper hemisphere shaded, T_m) and the pit's phase portrait.",
    )
    p.add_argument("--out", default="terrain-figures", metavar="DIR", help="output folder (default: terrain-figures)")
    p.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS), metavar="SPEC",
                   help="controller specs of evaluate.py, e.g. pd pump ppo:agent.zip (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="the episode: env.reset(seed=SEED) (default 0)")
    p.add_argument("--tasks", nargs="+", default=list(TASK_IDS), choices=list(TASK_IDS), help="terrain tasks")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="K:V",
                   help="env keyword arguments as Python literals, e.g. randomize:standard max_torque:0.3e-3")
    p.add_argument("--no-figures", action="store_true", help="write only terrain.json")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (2 for bad arguments)."""
    from ..evaluation import parse_env_kwargs

    parser = _parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        results = run_terrain_study(args.out, controllers=args.controllers, seed=args.seed, tasks=args.tasks,
                                    env_kwargs=parse_env_kwargs(args.env_kwargs), figures=not args.no_figures,
                                    progress=not args.no_progress)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    for info in results["tasks"].values():
        print(f"{info['env_id']} (seed {info['seed']}):")
        for name, ep in info["episodes"].items():
            outcome = "success" if ep["success"] else ("lost contact" if ep["lost_contact"] else "failure")
            print(f"  {name:<40s} {outcome:<12s} at {ep['time_s']:5.2f} s, {ep['circulations']} passes over the top")
    print(f"wrote {', '.join(results['files'])} to {args.out} in {time.perf_counter() - start:.1f} s")
    return 0
