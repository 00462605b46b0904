"""Benchmarking controllers on FluidRoll: the same seeded episodes for every controller.

`evaluate` runs each controller (a spec of `fluidroll_env.control.make_controller`) on
the episodes ``env.reset(seed=seed + j)``, j = 0 … episodes − 1, computes named per-episode
metrics, and writes into ``out``:

* ``results.json``: everything below (schema `SCHEMA`);
* ``results.csv``: one row per controller (the table's figures, mean and std of every metric);
* ``episodes.csv``: one row per controller and episode (every metric);
* ``table.md``: the Markdown table that `markdown_table` prints;
* ``trajectories.png``: for one representative episode (default the first, seed ``seed``)
  x(t), θ̇(t), the core's absolute angle φ = θ + γ wrapped to [−π, π], and T_m(t), one line
  per controller (the paper's Fig. 4 panels);
* ``returns.png``: mean return ± std per controller;
* with ``videos``, ``videos/<controller>.mp4``, ``videos/race.mp4`` and ``videos/race.gif`` of the
  plotted episode (`fluidroll_env.studies.video`);
* with ``replay``, ``replay.html``, the plotted episode as an offline replay page
  (`fluidroll_env.studies.replay`).

Every file is written atomically (temporary file in the same folder, then ``os.replace``).

``results.json`` (``"schema": "fluidroll-evaluation/2"``)::

    {
      "schema": "fluidroll-evaluation/2",
      "env_id": "FluidRoll-v0", "env_kwargs": {...}, "task": "distance",
      "episodes": 20, "seed": 0, "seeds": [0, 1, ...],          # episode j: env.reset(seed=seeds[j])
      "plot_episode": 0,                                       # index of the plotted episode
      "metrics": {"return": {"label": ..., "unit": ..., "description": ...}, ...},
      "references": {                                          # what the ratios divide by
        "const:best": {"mean_return": ..., "torque_mNm": ..., "source": "evaluated" | "scan"} | null,
        "best-plan": {"mean_return": ..., "source": "evaluated", "controller": name} | null
      },
      "controllers": [
        {"name": ..., "spec": ...,
         "kind": "zero" | "const" | "const:best" | "paper-exp" | "pd" | "pd-estimator" | "pd-raw" | "pump"
                 | "best-plan" | "sb3" | <the class name of any other controller>,
         "details": {...},                                     # settings and findings (e.g. torque_mNm)
         "summary": {<metric>: {"mean", "std", "min", "max"}},  # std over episodes (ddof = 0)
         "ratio_to_const_best": float | null,                   # mean return / reference mean return (> 0)
         "ratio_to_best_plan": float | null,
         "normalized_score": float | null,                      # 0 = const:best, 1 = best-plan (mean returns)
         "seconds": {"prepare": ..., "episodes": ..., "per_episode": ...},
         "episodes": {<metric>: [one value per episode]}}
      ],
      "created": ISO time (UTC), "versions": {...}
    }

Metrics are named functions of an episode's `Trajectory`: `COMMON_METRICS` for every task
plus the task's own ``Task.metrics``, defined in the task's file (the distance task adds the
distance rolled, the passes of the core over the top and the largest |φ|), plus for an env
with the DC motor the electrical energy and the energy per metre rolled (`ENERGY_METRICS`; a
summary is over the episodes where a metric is defined). The tables and
figures are written by `fluidroll_env.studies.report`.
"""

from __future__ import annotations

import datetime
import inspect
import os
import platform
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control import (
    BestConstantTorque,
    ConstantTorque,
    Controller,
    PaperExponential,
    PDController,
    PolicyController,
    PumpController,
    SB3Agent,
    TrajectoryOptimizer,
    ZeroTorque,
    as_controller,
    best_constant_torque,
    make_controller,
    resolve_agent,
)
from ..control.rollout import Trajectory, run_episode
from ..envs.registry import fluidroll_ids
from ..envs.single import FluidRollEnv
from ..envs.tasks import COMMON_METRICS, ENERGY_METRICS, Metric
from ..physics.settings import EnvSettings
from ..util.progress import progress_bar
from ..util.seeds import outside_test_range
from .recording import Recording
from .replay import write_replay
from .report import finite, jsonable, markdown_table, write_outputs
from .video import check_video_support, write_videos

__all__ = [
    "SCHEMA", "Metric", "COMMON_METRICS", "metrics_for", "evaluate", "evaluate_controller",
    "markdown_table", "write_outputs", "benchmark_run", "parse_env_kwargs", "ControllerRun", "SeedRangeWarning",
    "normalized_score",
]

SCHEMA = "fluidroll-evaluation/2"


class SeedRangeWarning(UserWarning):
    """Episodes of a benchmark use seeds outside the test range 0–99 (`fluidroll_env.util.seeds`)."""


def metrics_for(env) -> tuple[Metric, ...]:
    """The metrics of ``env``'s task: `COMMON_METRICS`, the task's own (``Task.metrics``), and with the DC
    motor `ENERGY_METRICS` (the electrical energy and the energy per metre rolled)."""
    task = getattr(env.unwrapped, "task", None)
    settings = getattr(env.unwrapped, "settings", None)
    energy = ENERGY_METRICS if getattr(settings, "motor", None) == "dc" else ()
    return COMMON_METRICS + tuple(getattr(task, "metrics", ())) + energy


def parse_env_kwargs(pairs: Sequence[str] | None) -> dict:
    """``["k:v", ...]`` → dict, values as Python literals (bare words as strings), as ``train.py`` reads them."""
    from ..train.hyperparams import parse_key_values

    return parse_key_values(list(pairs or []), "--env-kwargs")


def _kind(controller: Controller) -> str:
    pd_law = isinstance(controller, PDController) and not isinstance(controller, PumpController)
    if pd_law and controller.source != "state":
        return f"pd-{controller.source}"
    for cls, kind in ((BestConstantTorque, "const:best"), (ConstantTorque, "const"), (ZeroTorque, "zero"),
                      (PaperExponential, "paper-exp"), (PumpController, "pump"), (PDController, "pd"),
                      (TrajectoryOptimizer, "best-plan"), (SB3Agent, "sb3"), (PolicyController, "policy")):
        if isinstance(controller, cls):
            return kind
    return type(controller).__name__


@dataclass
class ControllerRun:
    """One controller's evaluation: per-episode metric values, timings, and the plotted episode's trajectory."""

    spec: str
    controller: Controller
    episodes: dict[str, list[float]]
    trajectory: Trajectory | None
    prepare_seconds: float
    episode_seconds: list[float]


def evaluate_controller(env, controller: Controller, seeds: Sequence[int], metrics: Sequence[Metric], *,
                        spec: str | None = None, plot_episode: int = 0, progress: bool = False,
                        prepared: bool = False, prepare_seconds: float = 0.0) -> ControllerRun:
    """Run ``controller`` on the episodes ``env.reset(seed=s)``, ``s`` in ``seeds``.

    ``prepare(env, seeds)`` is called first unless ``prepared``. Returns the metric values of
    every episode and the trajectory of episode ``plot_episode``. An episode that the env cut
    short on a numerical error (extreme parameters) is kept, with a warning naming it.
    """
    if not prepared:
        t0 = time.perf_counter()
        controller.prepare(env, list(seeds))
        prepare_seconds = time.perf_counter() - t0
    values = {m.key: [] for m in metrics}
    seconds = []
    kept = None
    bar = progress_bar(len(seeds), controller.name, progress, unit="episode", leave=True)
    try:
        for j, s in enumerate(seeds):
            t0 = time.perf_counter()
            traj = run_episode(env, controller, seed=int(s))
            seconds.append(time.perf_counter() - t0)
            if traj.traces.get("numerical_error", np.zeros(1)).any():
                warnings.warn(f"{controller.name}: episode {j} (seed {s}) ended on a numerical error after "
                              f"{traj['time'][-1]:g} s; its metrics cover only that part", stacklevel=2)
            for m in metrics:
                values[m.key].append(float(m.compute(traj)))
            if j == plot_episode:
                kept = traj
            bar.update(1)
            bar.set_postfix_str(f"return {values['return'][-1]:.4f}")
    finally:
        bar.close()
    return ControllerRun(spec or controller.name, controller, values, kept, prepare_seconds, seconds)


def _summary(values: Sequence[float]) -> dict:
    """Mean, std (ddof 0), min and max over the episodes where the metric is defined (NaN elsewhere)."""
    a = np.asarray(values, dtype=float)
    a = a[~np.isnan(a)]
    if a.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None}
    return {"mean": finite(a.mean()), "std": finite(a.std()), "min": finite(a.min()), "max": finite(a.max())}


def _unique_names(controllers: list[Controller]) -> None:
    seen: dict[str, int] = {}
    for c in controllers:
        n = seen.get(c.name, 0) + 1
        seen[c.name] = n
        if n > 1:
            c.name = f"{c.name} #{n}"


def evaluate(env_id: str = "FluidRoll-v0", controllers: Sequence = ("const:0.27", "const:best", "pd"), *,
             episodes: int = 20, seed: int = 0, env_kwargs: dict | None = None, out: str | None = None,
             progress: bool = True, plots: bool = True, plot_episode: int = 0, device: str = "cpu",
             reference_scan: bool = True, videos: bool = False, replay: bool = False) -> dict:
    """Evaluate every controller spec on the same seeded episodes; returns the results (schema `SCHEMA`).

    Args:
        env_id: a registered env id (``gym.make(env_id, **env_kwargs)``).
        controllers: controller specs (`make_controller`) or objects: `Controller` instances or
            subclasses, factories, or callables ``policy(obs) -> action`` (`as_controller`); all
            are built before anything runs.
        episodes: number of episodes; episode j starts from ``env.reset(seed=seed + j)``.
        seed: seed of the first episode (and of the controllers that draw random numbers).
        env_kwargs: keyword arguments of the env.
        out: folder for the files (see the module docstring); None writes nothing.
        progress: show progress bars.
        plots: write the figures (with ``out``).
        plot_episode: index of the episode whose trajectories are plotted.
        device: torch device of SB3 agents.
        reference_scan: if ``const:best`` is not among the controllers, still find it by the
            (cheap, batched) scan so that every controller gets a ratio to it.
        videos: write the plotted episode's videos into ``out/videos`` (needs pygame and imageio).
        replay: write the plotted episode's replay page ``out/replay.html``.

    Raises:
        ValueError: a bad spec, episode count or env keyword, or videos or a replay page
            without ``out`` or without the packages they need (before any episode runs).
    """
    import gymnasium as gym

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if not 0 <= plot_episode < episodes:
        raise ValueError(f"plot_episode must lie in [0, {episodes - 1}], got {plot_episode}")
    if not controllers:
        raise ValueError("no controllers to evaluate")
    if (videos or replay) and out is None:
        raise ValueError("videos and the replay page are written into out: give an output folder")
    if videos:
        check_video_support()
    env_kwargs = dict(env_kwargs or {})
    built = [make_controller(c, seed=seed, progress=progress, device=device) if isinstance(c, str) else as_controller(c)
             for c in controllers]
    specs = [c if isinstance(c, str) else b.name for c, b in zip(controllers, built)]
    _unique_names(built)
    try:
        env = gym.make(env_id, **env_kwargs)
    except gym.error.Error as exc:
        raise ValueError(f"cannot make env {env_id!r}: {exc} "
                         f"Registered FluidRoll ids: {', '.join(fluidroll_ids())}") from None
    except TypeError as exc:
        valid = [*(n for n in inspect.signature(FluidRollEnv).parameters if n != "setting_kwargs"),
                 *EnvSettings.field_names()]
        raise ValueError(f"env {env_id!r} rejects the keyword arguments {env_kwargs}: {exc}; "
                         f"FluidRoll envs take {', '.join(valid)}") from None
    seeds = [int(seed) + j for j in range(episodes)]
    outside = outside_test_range(seeds)
    if outside:
        which = f"seed {outside[0]}" if len(outside) == 1 else f"seeds {outside[0]}–{outside[-1]}"
        warnings.warn(f"{len(outside)} of the {episodes} episodes ({which}) lie outside "
                      f"the test range 0–99; seeds 100–999,999 are for model selection and tuning, seeds from "
                      f"1,000,000 for training (docs/benchmark.md, seed protocol)", SeedRangeWarning, stacklevel=2)
    metrics = metrics_for(env)
    try:
        # Cheap preparations (and their checks) first, so that a bad spec fails before long planning.
        order = sorted(range(len(built)), key=lambda i: isinstance(built[i], TrajectoryOptimizer))
        prepare_seconds = {}
        for i in order:
            t0 = time.perf_counter()
            built[i].prepare(env, seeds)
            prepare_seconds[i] = time.perf_counter() - t0
        runs = [
            evaluate_controller(env, c, seeds, metrics, spec=spec, plot_episode=plot_episode, progress=progress,
                                prepared=True, prepare_seconds=prepare_seconds[i])
            for i, (spec, c) in enumerate(zip(specs, built))
        ]
        references = _references(env, runs, seeds, reference_scan)
        env.reset(seed=seeds[plot_episode])
        plotted_terrain = env.unwrapped.core.sim.row_terrains[0]  # drawn per episode on some tasks
    finally:
        env.close()
    results = _results(env_id, env_kwargs, env, seeds, seed, plot_episode, metrics, runs, references)
    if out is not None:
        write_outputs(results, runs, out, plots=plots)
        if videos or replay:
            recording = Recording(env_id, seeds[plot_episode], [r.controller.name for r in runs],
                                  [r.trajectory for r in runs], env.unwrapped.core.sim.params,
                                  env.unwrapped.max_torque, env.unwrapped.dt, plotted_terrain)
            if videos:
                write_videos(recording, os.path.join(out, "videos"), progress=progress)
            if replay:
                write_replay(recording, os.path.join(out, "replay.html"))
    return results


def _references(env, runs: list[ControllerRun], seeds, scan: bool) -> dict:
    refs: dict = {"const:best": None, "best-plan": None}
    for run in runs:
        mean = float(np.mean(run.episodes["return"]))
        if refs["const:best"] is None and isinstance(run.controller, BestConstantTorque):
            refs["const:best"] = {"mean_return": mean, "torque_mNm": run.controller.torque * 1e3,
                                  "source": "evaluated", "controller": run.controller.name}
        if refs["best-plan"] is None and isinstance(run.controller, TrajectoryOptimizer):
            refs["best-plan"] = {"mean_return": mean, "source": "evaluated", "controller": run.controller.name}
    if refs["const:best"] is None and scan and hasattr(env.unwrapped, "core"):
        result = best_constant_torque(env, seeds)
        refs["const:best"] = {"mean_return": result.mean_return, "torque_mNm": result.torque * 1e3, "source": "scan"}
    return refs


def _ratio(mean: float, ref: dict | None):
    """``mean`` over the reference's mean return; None without a reference or if that is not positive."""
    if ref is None or not ref["mean_return"] > 0:
        return None
    return finite(mean / ref["mean_return"])


def normalized_score(mean_return: float, references: dict):
    """(mean return − const:best's) / (best-plan's − const:best's): 0 at ``const:best``, 1 at the best plan found.

    None unless both references are there and the best plan beats ``const:best``.
    """
    low, high = references.get("const:best"), references.get("best-plan")
    if low is None or high is None or not high["mean_return"] > low["mean_return"]:
        return None
    return finite((mean_return - low["mean_return"]) / (high["mean_return"] - low["mean_return"]))


def library_versions() -> dict:
    """The versions of Python and the libraries a result depends on, for reports."""
    import importlib.metadata

    import gymnasium

    try:
        version = importlib.metadata.version("fluidroll_env")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree that was never installed
        version = None
    out = {"python": platform.python_version(), "numpy": np.__version__, "gymnasium": gymnasium.__version__,
           "fluidroll_env": version}
    if "stable_baselines3" in sys.modules:
        out["stable_baselines3"] = sys.modules["stable_baselines3"].__version__
    return out


def _results(env_id, env_kwargs, env, seeds, seed, plot_episode, metrics, runs, references) -> dict:
    task = getattr(env.unwrapped, "task", None)
    entries = []
    for run in runs:
        mean_return = float(np.mean(run.episodes["return"]))
        total = run.prepare_seconds + float(np.sum(run.episode_seconds))
        entries.append({
            "name": run.controller.name,
            "spec": run.spec,
            "kind": _kind(run.controller),
            "details": run.controller.details(),
            "summary": {m.key: _summary(run.episodes[m.key]) for m in metrics},
            "ratio_to_const_best": _ratio(mean_return, references["const:best"]),
            "ratio_to_best_plan": _ratio(mean_return, references["best-plan"]),
            "normalized_score": normalized_score(mean_return, references),
            "seconds": {"prepare": run.prepare_seconds, "episodes": float(np.sum(run.episode_seconds)),
                        "per_episode": total / max(len(run.episode_seconds), 1)},
            "episodes": run.episodes,
        })
    return jsonable({
        "schema": SCHEMA,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "task": getattr(task, "name", None),
        "episodes": len(seeds),
        "seed": seed,
        "seeds": seeds,
        "plot_episode": plot_episode,
        "metrics": {m.key: m.info() for m in metrics},
        "references": references,
        "controllers": entries,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": library_versions(),
    })


# -- after training ---------------------------------------------------------------------------------


def benchmark_run(run_dir: str, episodes: int = 20, seed: int = 0, controllers: Sequence[str] | None = None,
                  out: str | None = None, progress: bool = True, plots: bool = True) -> dict:
    """Benchmark a ``train.py`` run folder's agent against the paper's constant torque, const:best and pd.

    The env id and env kwargs are the run's (``<env>/args.yml``); results go to
    ``<run_dir>/benchmark/`` unless ``out`` is given, and the table is printed. By default the
    agent meets ``const:0.27``, ``const:best`` and ``pd``, or for an env that observes its
    sensors ``pd-estimator`` and ``pd-raw`` in place of ``pd``.
    """
    import gymnasium as gym

    source = resolve_agent(run_dir)
    env_id = source["env_id"] or "FluidRoll-v0"
    if controllers is None:
        kwargs = {**gym.spec(env_id).kwargs, **(source["env_kwargs"] or {})}
        sensors = kwargs.get("observation") == "sensors"
        controllers = ("const:0.27", "const:best", *(("pd-estimator", "pd-raw") if sensors else ("pd",)))
    results = evaluate(env_id, [run_dir, *controllers], episodes=episodes, seed=seed,
                       env_kwargs=source["env_kwargs"] or {}, out=out or os.path.join(run_dir, "benchmark"),
                       progress=progress, plots=plots)
    print(markdown_table(results), flush=True)
    return results
