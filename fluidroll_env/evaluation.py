"""Benchmarking controllers on FluidRoll: the same seeded episodes for every controller.

`evaluate` runs each controller (a spec of `fluidroll_env.controllers.make_controller`) on
the episodes ``env.reset(seed=seed + j)``, j = 0 … episodes − 1, computes named per-episode
metrics, and writes into ``out``:

* ``results.json``: everything below (schema `SCHEMA`);
* ``results.csv``: one row per controller (the table's figures, mean and std of every metric);
* ``episodes.csv``: one row per controller and episode (every metric);
* ``table.md``: the Markdown table that `markdown_table` prints;
* ``trajectories.png``: for one representative episode (default the first, seed ``seed``)
  x(t), θ̇(t), the core's absolute angle φ = θ + γ wrapped to [−π, π], and T_m(t), one line
  per controller (the paper's Fig. 4 panels);
* ``returns.png``: mean return ± std per controller.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).

``results.json`` (``"schema": "fluidroll-evaluation/1"``)::

    {
      "schema": "fluidroll-evaluation/1",
      "env_id": "FluidRoll-v0", "env_kwargs": {...}, "task": "distance",
      "episodes": 20, "seed": 0, "seeds": [0, 1, ...],          # episode j: env.reset(seed=seeds[j])
      "plot_episode": 0,                                       # index of the plotted episode
      "metrics": {"return": {"label": ..., "unit": ..., "description": ...}, ...},
      "references": {                                          # what the ratios divide by
        "const:best": {"mean_return": ..., "torque_mNm": ..., "source": "evaluated" | "scan"} | null,
        "optimal": {"mean_return": ..., "source": "evaluated", "controller": name} | null
      },
      "controllers": [
        {"name": ..., "spec": ..., "kind": "zero" | "const" | "const:best" | "paper-exp" | "pd" | "optimal" | "sb3",
         "details": {...},                                     # settings and findings (e.g. torque_mNm)
         "summary": {<metric>: {"mean", "std", "min", "max"}},  # std over episodes (ddof = 0)
         "ratio_to_const_best": float | null,                   # mean return / reference mean return (> 0)
         "ratio_to_optimal": float | null,
         "seconds": {"prepare": ..., "episodes": ..., "per_episode": ...},
         "episodes": {<metric>: [one value per episode]}}
      ],
      "created": ISO time (UTC), "versions": {...}
    }

Metrics are named functions of an episode's `Trajectory`: `COMMON_METRICS` for every task
plus `TASK_METRICS[task name]`. The distance task adds the distance rolled, the passes of the
core over the top and the largest |φ|; another task registers its own tuple there.
"""

from __future__ import annotations

import csv
import datetime
import inspect
import io
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .atomic import atomic_write, write_json, write_text
from .controllers import (
    BestConstantTorque,
    ConstantTorque,
    Controller,
    PaperExponential,
    PDController,
    SB3Agent,
    TrajectoryOptimizer,
    ZeroTorque,
    best_constant_torque,
    make_controller,
    resolve_agent,
)
from .progress import progress_bar
from .rollout import Trajectory, run_episode

__all__ = [
    "SCHEMA", "Metric", "COMMON_METRICS", "TASK_METRICS", "metrics_for", "evaluate", "evaluate_controller",
    "markdown_table", "write_outputs", "benchmark_run", "parse_env_kwargs", "ControllerRun",
]

SCHEMA = "fluidroll-evaluation/1"


@dataclass(frozen=True)
class Metric:
    """A named per-episode figure of merit: ``compute(trajectory)`` → float, in ``unit``."""

    key: str
    label: str
    unit: str
    description: str
    compute: Callable[[Trajectory], float]

    def info(self) -> dict:
        return {"label": self.label, "unit": self.unit, "description": self.description}


def _wrap(angle):
    """Angles wrapped to [−π, π) (rad)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


COMMON_METRICS = (
    Metric("return", "return", "", "sum of the episode's rewards", lambda tr: tr.episode_return),
    Metric("mean_abs_torque_mNm", "mean |T_m|", "mN·m", "mean over the steps of the absolute motor torque",
           lambda tr: float(np.mean(np.abs(tr["motor_torque"][1:]))) * 1e3 if len(tr.rewards) else 0.0),
)
"""Metrics of every task."""

TASK_METRICS: dict[str, tuple[Metric, ...]] = {
    "distance": (
        Metric("distance_m", "distance", "m", "forward displacement x(T) − x(0) = R (θ(T) − θ(0))",
               lambda tr: float(tr["x"][-1] - tr["x"][0])),
        Metric("circulations", "circulations", "passes", "passes of the core over the top of the pipe",
               lambda tr: float(tr["circulations"][-1] - tr["circulations"][0])),
        Metric("max_abs_phi_rad", "max |φ|", "rad", "largest |φ| of the core's absolute angle wrapped to [−π, π]",
               lambda tr: float(np.max(np.abs(_wrap(tr.phi))))),
    ),
    "speed": (
        Metric("rms_speed_error", "RMS speed error", "m/s", "root mean square of v − v* over the episode's steps",
               lambda tr: float(np.sqrt(np.mean(tr["speed_error"][1:] ** 2)))),
        Metric("mean_abs_speed_error", "mean |v − v*|", "m/s", "mean absolute speed error over the steps",
               lambda tr: float(np.mean(np.abs(tr["speed_error"][1:])))),
    ),
    "goal": (
        Metric("success", "success rate", "", "1 if the carrier settled at the goal for the hold time, else 0",
               lambda tr: float(tr["success"][-1])),
        Metric("final_distance_to_goal", "final |x* − x|", "m", "distance to the goal at the episode's end",
               lambda tr: float(abs(tr["distance_to_goal"][-1]))),
        Metric("time_to_settle", "time to settle", "s",
               "time at which the hold was complete (the episode's length if it never was)",
               lambda tr: float(tr["time"][-1])),
    ),
}
"""Metrics added by each task, by task name."""


def metrics_for(env) -> tuple[Metric, ...]:
    """The metrics of ``env``'s task (the common ones for an env without a known task)."""
    task = getattr(env.unwrapped, "task", None)
    return COMMON_METRICS + TASK_METRICS.get(getattr(task, "name", None), ())


def parse_env_kwargs(pairs: Sequence[str] | None) -> dict:
    """``["k:v", ...]`` → dict, values as Python literals (bare words as strings), as ``train.py`` reads them."""
    from .hyperparams import parse_key_values

    return parse_key_values(list(pairs or []), "--env-kwargs")


def _kind(controller: Controller) -> str:
    for cls, kind in ((BestConstantTorque, "const:best"), (ConstantTorque, "const"), (ZeroTorque, "zero"),
                      (PaperExponential, "paper-exp"), (PDController, "pd"), (TrajectoryOptimizer, "optimal"),
                      (SB3Agent, "sb3")):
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


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _jsonable(obj):
    """``obj`` with numpy scalars and arrays as Python values, non-finite floats as None, the rest as repr."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite(obj)
    if obj is None or isinstance(obj, str):
        return obj
    return repr(obj)


def _summary(values: Sequence[float]) -> dict:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None}
    return {"mean": _finite(a.mean()), "std": _finite(a.std()), "min": _finite(a.min()), "max": _finite(a.max())}


def _unique_names(controllers: list[Controller]) -> None:
    seen: dict[str, int] = {}
    for c in controllers:
        n = seen.get(c.name, 0) + 1
        seen[c.name] = n
        if n > 1:
            c.name = f"{c.name} #{n}"


def evaluate(env_id: str = "FluidRoll-v0", controllers: Sequence[str] = ("const:0.27", "const:best", "pd"), *,
             episodes: int = 20, seed: int = 0, env_kwargs: dict | None = None, out: str | None = None,
             progress: bool = True, plots: bool = True, plot_episode: int = 0, device: str = "cpu",
             reference_scan: bool = True) -> dict:
    """Evaluate every controller spec on the same seeded episodes; returns the results (schema `SCHEMA`).

    Args:
        env_id: a registered env id (``gym.make(env_id, **env_kwargs)``).
        controllers: controller specs (`make_controller`); all are parsed before anything runs.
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

    Raises:
        ValueError: a bad spec, episode count or env keyword (before any episode runs).
    """
    import gymnasium as gym

    import fluidroll_env  # noqa: F401  (registers the envs)

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if not 0 <= plot_episode < episodes:
        raise ValueError(f"plot_episode must lie in [0, {episodes - 1}], got {plot_episode}")
    if not controllers:
        raise ValueError("no controllers to evaluate")
    env_kwargs = dict(env_kwargs or {})
    specs = list(controllers)
    built = [make_controller(spec, seed=seed, progress=progress, device=device) for spec in specs]
    _unique_names(built)
    try:
        env = gym.make(env_id, **env_kwargs)
    except gym.error.Error as exc:
        raise ValueError(f"cannot make env {env_id!r}: {exc} "
                         f"Registered FluidRoll ids: {', '.join(fluidroll_env.fluidroll_ids())}") from None
    except TypeError as exc:
        valid = [name for name in inspect.signature(fluidroll_env.FluidRollEnv).parameters]
        raise ValueError(f"env {env_id!r} rejects the keyword arguments {env_kwargs}: {exc}; "
                         f"FluidRoll envs take {', '.join(valid)}") from None
    seeds = [int(seed) + j for j in range(episodes)]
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
    finally:
        env.close()
    results = _results(env_id, env_kwargs, env, seeds, seed, plot_episode, metrics, runs, references)
    if out is not None:
        write_outputs(results, runs, out, plots=plots)
    return results


def _references(env, runs: list[ControllerRun], seeds, scan: bool) -> dict:
    refs: dict = {"const:best": None, "optimal": None}
    for run in runs:
        mean = float(np.mean(run.episodes["return"]))
        if refs["const:best"] is None and isinstance(run.controller, BestConstantTorque):
            refs["const:best"] = {"mean_return": mean, "torque_mNm": run.controller.torque * 1e3,
                                  "source": "evaluated", "controller": run.controller.name}
        if refs["optimal"] is None and isinstance(run.controller, TrajectoryOptimizer):
            refs["optimal"] = {"mean_return": mean, "source": "evaluated", "controller": run.controller.name}
    if refs["const:best"] is None and scan and hasattr(env.unwrapped, "sim"):
        result = best_constant_torque(env, seeds)
        refs["const:best"] = {"mean_return": result.mean_return, "torque_mNm": result.torque * 1e3, "source": "scan"}
    return refs


def _ratio(mean: float, ref: dict | None):
    """``mean`` over the reference's mean return; None without a reference or if that is not positive."""
    if ref is None or not ref["mean_return"] > 0:
        return None
    return _finite(mean / ref["mean_return"])


def _versions() -> dict:
    import gymnasium

    import fluidroll_env

    out = {"python": platform.python_version(), "numpy": np.__version__, "gymnasium": gymnasium.__version__,
           "fluidroll_env": getattr(fluidroll_env, "__version__", None)}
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
            "ratio_to_optimal": _ratio(mean_return, references["optimal"]),
            "seconds": {"prepare": run.prepare_seconds, "episodes": float(np.sum(run.episode_seconds)),
                        "per_episode": total / max(len(run.episode_seconds), 1)},
            "episodes": run.episodes,
        })
    return _jsonable({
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
        "versions": _versions(),
    })


# -- reports -----------------------------------------------------------------------------------------


def _fmt(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def markdown_table(results: dict) -> str:
    """The results as a Markdown table: one row per controller.

    Columns: mean ± std return, then for the distance task the mean distance (m), the ratios
    of the mean return to ``const:best`` and to ``optimal`` (– where that reference is
    absent), the mean passes over the top per episode, the mean |T_m| (mN·m), and for other
    tasks the mean of each of the task's own metrics.
    """
    metrics = results["metrics"]
    shown = {"return", "distance_m", "circulations", "mean_abs_torque_mNm", "max_abs_phi_rad"}
    extra = [k for k in metrics if k not in shown]
    head = ["controller", "return (mean ± std)"]
    if "distance_m" in metrics:
        head.append("distance (m)")
    head += ["× const:best", "× optimal"]
    if "circulations" in metrics:
        head.append("circulations / episode")
    head.append("mean \\|T_m\\| (mN·m)")
    for key in extra:
        unit = metrics[key]["unit"]
        head.append(metrics[key]["label"].replace("|", "\\|") + (f" ({unit})" if unit else ""))
    rows = []
    for c in results["controllers"]:
        s = c["summary"]
        row = [c["name"].replace("|", "\\|"), f"{_fmt(s['return']['mean'], 4)} ± {_fmt(s['return']['std'], 4)}"]
        if "distance_m" in metrics:
            row.append(_fmt(s["distance_m"]["mean"], 4))
        row += [_fmt(c["ratio_to_const_best"]), _fmt(c["ratio_to_optimal"])]
        if "circulations" in metrics:
            row.append(_fmt(s["circulations"]["mean"], 2))
        row.append(_fmt(s["mean_abs_torque_mNm"]["mean"], 4))
        row += [_fmt(s[key]["mean"], 4) for key in extra]
        rows.append(row)
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    refs = results["references"]
    notes = [f"{results['env_id']}, {results['episodes']} episodes, seeds {results['seeds'][0]}–{results['seeds'][-1]}"]
    if refs.get("const:best"):
        notes.append(f"const:best = {refs['const:best']['torque_mNm']:.6f} mN·m ({refs['const:best']['source']})")
    return "\n".join(lines) + "\n\n" + "; ".join(notes) + ".\n"


def _csv_text(header: list[str], rows: list[list]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in row] for row in rows])
    return buf.getvalue()


def write_outputs(results: dict, runs: Sequence[ControllerRun] | None, out: str, *, plots: bool = True) -> dict:
    """Write ``results.json``, ``results.csv``, ``episodes.csv``, ``table.md`` and (with ``plots``
    and ``runs``) ``trajectories.png`` and ``returns.png`` into ``out``, each atomically; returns the paths."""
    os.makedirs(out, exist_ok=True)
    paths = {name: os.path.join(out, name) for name in ("results.json", "results.csv", "episodes.csv", "table.md")}
    write_json(paths["results.json"], results, allow_nan=False)
    keys = list(results["metrics"])
    header = ["controller", "spec", "kind", "episodes"]
    for k in keys:
        header += [f"{k}_mean", f"{k}_std"]
    header += ["ratio_to_const_best", "ratio_to_optimal", "seconds_per_episode"]
    rows = []
    for c in results["controllers"]:
        row = [c["name"], c["spec"], c["kind"], results["episodes"]]
        for k in keys:
            row += [c["summary"][k]["mean"], c["summary"][k]["std"]]
        row += [c["ratio_to_const_best"], c["ratio_to_optimal"], c["seconds"]["per_episode"]]
        rows.append(row)
    write_text(paths["results.csv"], _csv_text(header, rows))
    rows = [[c["name"], j, s, *(c["episodes"][k][j] for k in keys)]
            for c in results["controllers"] for j, s in enumerate(results["seeds"])]
    write_text(paths["episodes.csv"], _csv_text(["controller", "episode", "seed", *keys], rows))
    write_text(paths["table.md"], markdown_table(results))
    if plots:
        paths["returns.png"] = os.path.join(out, "returns.png")
        _save_figure(_returns_figure(results), paths["returns.png"])
        if runs and all(r.trajectory is not None for r in runs):
            paths["trajectories.png"] = os.path.join(out, "trajectories.png")
            _save_figure(_trajectory_figure(results, runs), paths["trajectories.png"])
    return paths


# -- figures -------------------------------------------------------------------------------------------


def _figure(**kwargs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def _save_figure(fig, path: str) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    with atomic_write(path, "wb") as f:
        f.write(buf.getvalue())


def _colors(n: int):
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _wrapped_for_plot(t: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """φ wrapped to [−π, π) with a break (NaN) wherever it jumps across ±π."""
    w = _wrap(phi)
    jumps = np.flatnonzero(np.abs(np.diff(w)) > math.pi)
    return np.insert(t.astype(float), jumps + 1, np.nan), np.insert(w, jumps + 1, np.nan)


def _trajectory_figure(results: dict, runs: Sequence[ControllerRun]):
    fig = _figure(figsize=(10, 9.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for run, color in zip(runs, _colors(len(runs))):
        tr = run.trajectory
        t = tr["time"]
        label = run.controller.name
        axes[0].plot(t, tr["x"], color=color, lw=1.4, label=label)
        axes[1].plot(t, tr["theta_dot"], color=color, lw=1.4)
        axes[2].plot(*_wrapped_for_plot(t, tr.phi), color=color, lw=1.2)
        axes[3].step(t, tr["motor_torque"] * 1e3, where="pre", color=color, lw=1.2)
    axes[2].axhspan(math.pi / 2, math.pi, color="0.9", lw=0)
    axes[2].axhspan(-math.pi, -math.pi / 2, color="0.9", lw=0)
    axes[2].set_ylim(-math.pi, math.pi)
    axes[2].set_yticks([-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi], ["−π", "−π/2", "0", "π/2", "π"])
    for ax, title, unit in zip(axes, ("carrier displacement x = Rθ", "carrier rate θ̇",
                                      "core's absolute angle φ = θ + γ, wrapped (grey: upper hemisphere)",
                                      "motor torque T_m"), ("x (m)", "θ̇ (rad/s)", "φ (rad)", "T_m (mN·m)")):
        ax.set_title(title, fontsize=10, loc="left")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[3].axhline(0.0, color="0.4", lw=0.6)
    axes[3].set_xlabel("time t (s)")
    axes[3].set_xlim(0.0, max(float(r.trajectory["time"][-1]) for r in runs))
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center", fontsize=9, title="controller")
    j = results["plot_episode"]
    fig.suptitle(f"{results['env_id']}: episode {j} (seed {results['seeds'][j]})")
    return fig


def _returns_figure(results: dict):
    cs = results["controllers"]
    fig = _figure(figsize=(max(6.0, 1.1 * len(cs) + 2.5), 4.8), layout="constrained")
    ax = fig.subplots()
    means = [c["summary"]["return"]["mean"] or 0.0 for c in cs]
    stds = [c["summary"]["return"]["std"] or 0.0 for c in cs]
    x = np.arange(len(cs))
    ax.bar(x, means, yerr=stds, capsize=4, color=_colors(len(cs)), edgecolor="0.2", lw=0.6)
    for xi, m in zip(x, means):
        ax.annotate(f"{m:.3f}", (xi, m), textcoords="offset points", xytext=(0, 4), ha="center", fontsize=8)
    for key, style in (("const:best", "--"), ("optimal", ":")):
        ref = results["references"].get(key)
        if ref:
            ax.axhline(ref["mean_return"], color="0.3", lw=0.9, ls=style, label=f"{key}: {ref['mean_return']:.3f}")
    if any(results["references"].values()):
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xticks(x, [c["name"] for c in cs], rotation=20, ha="right", fontsize=8)
    unit = results["metrics"]["return"]["unit"] or ("m" if results.get("task") == "distance" else "")
    ax.set_ylabel(f"return{f' ({unit})' if unit else ''}: mean ± std")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(f"{results['env_id']}: {results['episodes']} episodes, seeds from {results['seeds'][0]}", fontsize=10)
    return fig


# -- after training ---------------------------------------------------------------------------------


def benchmark_run(run_dir: str, episodes: int = 20, seed: int = 0,
                  controllers: Sequence[str] = ("const:0.27", "const:best", "pd"), out: str | None = None,
                  progress: bool = True, plots: bool = True) -> dict:
    """Benchmark a ``train.py`` run folder's agent against the paper's constant torque, const:best and pd.

    The env id and env kwargs are the run's (``<env>/args.yml``); results go to
    ``<run_dir>/benchmark/`` unless ``out`` is given, and the table is printed.
    """
    source = resolve_agent(run_dir)
    env_id = source["env_id"] or "FluidRoll-v0"
    results = evaluate(env_id, [run_dir, *controllers], episodes=episodes, seed=seed,
                       env_kwargs=source["env_kwargs"] or {}, out=out or os.path.join(run_dir, "benchmark"),
                       progress=progress, plots=plots)
    print(markdown_table(results), flush=True)
    return results
