"""From the grid's cells to the benchmark's results: references, baselines, per-seed scores and statistics.

The normalised score of a mean return R over a set of episodes is (R − R_cb) / (R_bp − R_cb), with
R_cb the mean return of ``const:best`` and R_bp that of the best plan found (per episode, the best
of the best-plan restarts) on the same episodes: 0 is the best constant torque, 1 the best plan
found. A score above 1 means a controller beat the trajectory search, which only bounds the
optimum from below. Test scores use the test episodes; the learning curves, measured on the
model-selection episodes during training, use the references of those episodes.
"""

from __future__ import annotations

import datetime

import numpy as np

from ...control import make_controller
from ..evaluation import library_versions, metrics_for
from .cells import controller_episodes, make_env
from .config import BenchmarkConfig, Cell, benchmark_command, cells
from .statistics import (
    CONFIDENCE,
    CURVE_REPS,
    THRESHOLDS,
    mean_difference,
    performance_profiles,
    probability_of_improvement,
    sample_efficiency,
    score_summary,
    time_to_threshold,
)

__all__ = ["SCHEMA", "run_baselines", "analyse", "BASELINES"]

SCHEMA = "fluidroll-benchmark/1"
BASELINES = ("pd", "const:best")
"""Controllers always run: the probabilities of improvement are over these."""


def run_baselines(config: BenchmarkConfig) -> dict:
    """The classical controllers on the test episodes (``pd`` and ``const:best`` also on the selection ones)."""
    specs = list(dict.fromkeys([*BASELINES, *config.controllers]))
    env = make_env(config)
    out = {"test": {}, "selection": {}, "details": {}, "kinds": {}}
    try:
        for spec in specs:
            controller = make_controller(spec, seed=0, device=config.device)
            out["test"][spec] = controller_episodes(env, controller, config.test_seeds())
            out["details"][spec] = controller.details()
            out["kinds"][spec] = type(controller).__name__
        for spec in BASELINES:
            out["selection"][spec] = controller_episodes(env, make_controller(spec), config.selection_seeds())
        out["metrics"] = {m.key: m.info() for m in metrics_for(env)}
        out["task"] = getattr(getattr(env.unwrapped, "task", None), "name", None)
    finally:
        env.close()
    return out


def _mean_return(run: dict) -> float:
    return float(np.mean(run["episodes"]["return"]))


def _best_plan(references: dict, part: str) -> dict:
    """Per episode, the best restart's metrics: ``{"episodes": {metric: [...]}, "winner": [restart, ...]}``."""
    names = list(references)
    returns = np.array([references[n][part]["episodes"]["return"] for n in names])
    winner = returns.argmax(axis=0)
    metrics = references[names[0]][part]["episodes"].keys()
    episodes = {m: [references[names[w]][part]["episodes"][m][j] for j, w in enumerate(winner)] for m in metrics}
    return {"episodes": episodes, "winner": [names[w] for w in winner]}


def _score(mean_return: float, low: float, high: float) -> float:
    return (mean_return - low) / (high - low)


def _summary(values) -> dict:
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else None,
            "median": float(np.median(a))}


def _references(refs: dict, baselines: dict) -> dict:
    out = {}
    for part in ("test", "selection"):
        plan = _best_plan(refs, part)
        out[part] = {"const:best": _mean_return(baselines[part]["const:best"]),
                     "best-plan": float(np.mean(plan["episodes"]["return"])), "plan": plan}
    return out


def analyse(config: BenchmarkConfig, algorithms: dict, done: dict, baselines: dict) -> dict:
    """The benchmark's results (schema `SCHEMA`, documented in docs/benchmark.md) from the finished cells.

    ``done`` maps every cell's key to its result; ``baselines`` is `run_baselines`' output.
    """
    reps = config.bootstrap_reps
    refs = {c.warm_start: done[c.key] for c in cells(config) if c.kind == "reference"}
    ref = _references(refs, baselines)
    low, high = ref["test"]["const:best"], ref["test"]["best-plan"]
    sel_low, sel_high = ref["selection"]["const:best"], ref["selection"]["best-plan"]
    if not (high > low and sel_high > sel_low):
        raise ValueError(f"the best plan found ({high:.6g}, selection {sel_high:.6g}) does not beat const:best "
                         f"({low:.6g}, selection {sel_low:.6g}): the normalised score is undefined; give --reference "
                         "a larger search budget")
    returns = {name: np.array(r["test"]["episodes"]["return"]) for name, r in refs.items()}
    spread = np.max(list(returns.values()), axis=0) - np.min(list(returns.values()), axis=0)
    references = {
        "const:best": {"test_mean_return": low, "selection_mean_return": sel_low,
                       "torque_mNm": baselines["details"]["const:best"].get("torque_mNm")},
        "best-plan": {
            "test_mean_return": high, "selection_mean_return": sel_high,
            "bound": "the best plan found: a lower bound on the best return of any controller",
            "restarts": {name: {"test_mean_return": float(returns[name].mean()),
                                "selection_mean_return": _mean_return(r["selection"]),
                                "test_wins": ref["test"]["plan"]["winner"].count(name),
                                "test_warm_start_mean_return": float(np.mean(r["test"]["warm_start_returns"])),
                                "seconds": r["test"]["seconds"] + r["selection"]["seconds"], "host": r.get("host")}
                         for name, r in refs.items()},
            "spread": {"test_mean": float(spread.mean()), "test_max": float(spread.max())},
            "planner": next(iter(refs.values()))["planner"],
        },
    }
    controllers = []
    for spec, run in baselines["test"].items():
        controllers.append({"name": spec, "spec": spec, "kind": baselines["kinds"][spec],
                            "score": _score(_mean_return(run), low, high), "details": baselines["details"][spec],
                            "summary": {m: _summary(v) for m, v in run["episodes"].items()},
                            "episodes": run["episodes"]})
    controllers.append({"name": "best-plan", "spec": config.reference, "kind": "best-plan", "score": 1.0,
                        "details": {"winner": ref["test"]["plan"]["winner"]},
                        "summary": {m: _summary(v) for m, v in ref["test"]["plan"]["episodes"].items()},
                        "episodes": ref["test"]["plan"]["episodes"]})
    baseline_returns = {spec: _mean_return(run) for spec, run in baselines["test"].items()}  # BASELINES first

    per_algo = {}
    for algo, settings in algorithms.items():
        runs = []
        for seed in range(config.seeds):
            r = done[Cell("train", algo=algo, seed=seed).key]
            curve_scores = [_score(m, sel_low, sel_high) for m in r["curve"]["mean_return"]]
            run = {"seed": seed, "run_dir": r["run_dir"], "host": r["host"], "command": r["command"],
                   "train_seconds": r["train_seconds"], "num_timesteps": r["num_timesteps"],
                   "curve": {**r["curve"], "score": curve_scores},
                   "time_to": {str(t): time_to_threshold(curve_scores, r["curve"]["seconds"], r["curve"]["timesteps"],
                                                         t, r["curve"].get("cpu_seconds"),
                                                         r["curve"].get("training_seconds")) for t in THRESHOLDS}}
            for kind in ("final", "best"):
                m = r[kind]
                run[kind] = {"model": m["model"], "num_timesteps": m["num_timesteps"],
                             "score": _score(_mean_return(m), low, high),
                             "metrics": {k: float(np.mean(v)) for k, v in m["episodes"].items()},
                             "episodes": m["episodes"]}
            run["best"]["selection"] = r["best_selection"]
            runs.append(run)
        per_algo[algo] = {"settings": settings, "runs": runs}
        entry = per_algo[algo]
        for kind in ("final", "best"):
            scores = [run[kind]["score"] for run in runs]
            metric_means = {k: [run[kind]["metrics"][k] for run in runs] for k in runs[0][kind]["metrics"]}
            entry[kind] = {"score": score_summary(scores, reps, seed=1),
                           "metrics": {k: _summary(v) for k, v in metric_means.items()},
                           "num_timesteps": _summary([run[kind]["num_timesteps"] for run in runs])}
            mean_returns = metric_means["return"]
            entry[kind]["improvement"] = {
                spec: probability_of_improvement(mean_returns, [baseline_returns[spec]], reps, seed=2)
                for spec in baseline_returns}
        entry["final_minus_best"] = mean_difference(
            [run["final"]["score"] - run["best"]["score"] for run in runs], reps, seed=3)
        timesteps = _common_timesteps([run["curve"]["timesteps"] for run in runs])
        curves = np.array([np.interp(timesteps, run["curve"]["timesteps"], run["curve"]["score"]) for run in runs])
        entry["sample_efficiency"] = {"timesteps": timesteps, **sample_efficiency(curves, CURVE_REPS, seed=4)}
        entry["time_to_threshold"] = {}
        for t in THRESHOLDS:
            reached = [run["time_to"][str(t)] for run in runs if run["time_to"][str(t)] is not None]
            entry["time_to_threshold"][str(t)] = {
                "reached": len(reached), "of": len(runs),
                "median_seconds": float(np.median([x["seconds"] for x in reached])) if reached else None,
                "median_timesteps": float(np.median([x["timesteps"] for x in reached])) if reached else None,
                **{f"median_{key}": float(np.median([x[key] for x in reached]))
                   if reached and all(x.get(key) is not None for x in reached) else None
                   for key in ("cpu_seconds", "training_seconds")}}
    for algo, entry in per_algo.items():  # the algorithms against each other, final models
        for other, theirs in per_algo.items():
            if other != algo:
                entry["final"]["improvement"][other] = probability_of_improvement(
                    [run["final"]["metrics"]["return"] for run in entry["runs"]],
                    [run["final"]["metrics"]["return"] for run in theirs["runs"]], reps, seed=5)
    taus = np.linspace(-0.25, 1.1, 55)
    profile_scores = {algo: [run["final"]["score"] for run in e["runs"]] for algo, e in per_algo.items()}
    profile_scores.update({c["name"]: [c["score"]] for c in controllers if c["name"] in BASELINES})
    profiles = performance_profiles(profile_scores, taus, CURVE_REPS, seed=6)
    return {
        "schema": SCHEMA, "command": benchmark_command(config), "env_id": config.env,
        "env_kwargs": config.env_kwargs, "task": baselines.get("task"),
        "protocol": {"test_seeds": config.test_seeds(), "selection_seeds": config.selection_seeds(),
                     "training_seeds": "run seed s, sub-env i: 1,000,000 + 10,000 s + i", "seeds": config.seeds,
                     "confidence": CONFIDENCE, "bootstrap_reps": reps, "curve_reps": CURVE_REPS,
                     "interval": "percentile bootstrap over training seeds (scipy.stats.bootstrap)",
                     "thresholds": list(THRESHOLDS)},
        "metrics": baselines["metrics"], "references": references, "controllers": controllers,
        "algorithms": per_algo, "profiles": {"taus": taus.tolist(), "curves": profiles},
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": library_versions(),
    }


def _common_timesteps(grids: list[list[int]]) -> list[int]:
    """The evaluation steps every run has, else (runs evaluated at different steps) those of the first run."""
    common = sorted(set(grids[0]).intersection(*map(set, grids[1:])))
    return common if len(common) == len(grids[0]) else list(grids[0])
