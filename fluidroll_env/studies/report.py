"""The benchmark's reports: the Markdown table, the CSV files, ``results.json`` and the figures.

Every file is written atomically (temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence

import numpy as np

from ..envs.registry import TASKS
from ..envs.tasks.distance import wrap_angle
from ..util.atomic import atomic_write, write_json, write_text

__all__ = ["markdown_table", "write_outputs", "jsonable", "finite", "figure", "save_figure", "line_colors",
           "wrap_for_plot"]


def finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def jsonable(obj):
    """``obj`` with numpy scalars and arrays as Python values, non-finite floats as None, the rest as repr."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return finite(obj)
    if obj is None or isinstance(obj, str):
        return obj
    return repr(obj)


# -- reports -----------------------------------------------------------------------------------------


def _fmt(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def markdown_table(results: dict) -> str:
    """The results as a Markdown table: one row per controller.

    Columns: mean ± std return, then for the distance task the mean distance (m), the ratios
    of the mean return to ``const:best`` and to ``best-plan`` (– where that reference is
    absent), the normalised score (0 = ``const:best``, 1 = ``best-plan``), the mean passes
    over the top per episode, the mean |T_m| (mN·m), and for other
    tasks the mean of each of the task's own metrics.
    """
    metrics = results["metrics"]
    shown = {"return", "distance_m", "circulations", "mean_abs_torque_mNm", "max_abs_phi_rad"}
    extra = [k for k in metrics if k not in shown]
    head = ["controller", "return (mean ± std)"]
    if "distance_m" in metrics:
        head.append("distance (m)")
    head += ["× const:best", "× best plan", "score"]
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
        row += [_fmt(c["ratio_to_const_best"]), _fmt(c["ratio_to_best_plan"]), _fmt(c["normalized_score"])]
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
    if refs.get("best-plan"):
        notes.append("best plan: the best torque sequence found per episode, a lower bound on the optimum")
    return "\n".join(lines) + "\n\n" + "; ".join(notes) + ".\n"


def _csv_text(header: list[str], rows: list[list]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in row] for row in rows])
    return buf.getvalue()


def write_outputs(results: dict, runs: Sequence | None, out: str, *, plots: bool = True) -> dict:
    """Write ``results.json``, ``results.csv``, ``episodes.csv``, ``table.md`` and (with ``plots``
    and ``runs``, the `evaluation.ControllerRun`s) ``trajectories.png`` and ``returns.png`` into
    ``out``, each atomically; returns the paths."""
    os.makedirs(out, exist_ok=True)
    paths = {name: os.path.join(out, name) for name in ("results.json", "results.csv", "episodes.csv", "table.md")}
    write_json(paths["results.json"], results, allow_nan=False)
    keys = list(results["metrics"])
    header = ["controller", "spec", "kind", "episodes"]
    for k in keys:
        header += [f"{k}_mean", f"{k}_std"]
    header += ["ratio_to_const_best", "ratio_to_best_plan", "normalized_score", "seconds_per_episode"]
    rows = []
    for c in results["controllers"]:
        row = [c["name"], c["spec"], c["kind"], results["episodes"]]
        for k in keys:
            row += [c["summary"][k]["mean"], c["summary"][k]["std"]]
        row += [c["ratio_to_const_best"], c["ratio_to_best_plan"], c["normalized_score"], c["seconds"]["per_episode"]]
        rows.append(row)
    write_text(paths["results.csv"], _csv_text(header, rows))
    rows = [[c["name"], j, s, *(c["episodes"][k][j] for k in keys)]
            for c in results["controllers"] for j, s in enumerate(results["seeds"])]
    write_text(paths["episodes.csv"], _csv_text(["controller", "episode", "seed", *keys], rows))
    write_text(paths["table.md"], markdown_table(results))
    if plots:
        paths["returns.png"] = os.path.join(out, "returns.png")
        save_figure(_returns_figure(results), paths["returns.png"])
        if runs and all(r.trajectory is not None for r in runs):
            paths["trajectories.png"] = os.path.join(out, "trajectories.png")
            save_figure(_trajectory_figure(results, runs), paths["trajectories.png"])
    return paths


# -- figures -------------------------------------------------------------------------------------------


def figure(**kwargs):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    with atomic_write(path, "wb") as f:
        f.write(buf.getvalue())


def line_colors(n: int):
    """``n`` line colours of the tab10 cycle."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def wrap_for_plot(t: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """φ wrapped to [−π, π) with a break (NaN) wherever it jumps across ±π."""
    w = wrap_angle(phi)
    jumps = np.flatnonzero(np.abs(np.diff(w)) > math.pi)
    return np.insert(t.astype(float), jumps + 1, np.nan), np.insert(w, jumps + 1, np.nan)


def _trajectory_figure(results: dict, runs: Sequence):
    fig = figure(figsize=(10, 9.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for run, color in zip(runs, line_colors(len(runs))):
        tr = run.trajectory
        t = tr["time"]
        label = run.controller.name
        axes[0].plot(t, tr["x"], color=color, lw=1.4, label=label)
        axes[1].plot(t, tr["theta_dot"], color=color, lw=1.4)
        axes[2].plot(*wrap_for_plot(t, tr.phi), color=color, lw=1.2)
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
    fig = figure(figsize=(max(6.0, 1.1 * len(cs) + 2.5), 4.8), layout="constrained")
    ax = fig.subplots()
    means = [c["summary"]["return"]["mean"] or 0.0 for c in cs]
    stds = [c["summary"]["return"]["std"] or 0.0 for c in cs]
    x = np.arange(len(cs))
    ax.bar(x, means, yerr=stds, capsize=4, color=line_colors(len(cs)), edgecolor="0.2", lw=0.6)
    for xi, m in zip(x, means):
        ax.annotate(f"{m:.3f}", (xi, m), textcoords="offset points", xytext=(0, 4), ha="center", fontsize=8)
    for key, style in (("const:best", "--"), ("best-plan", ":")):
        ref = results["references"].get(key)
        if ref:
            ax.axhline(ref["mean_return"], color="0.3", lw=0.9, ls=style, label=f"{key}: {ref['mean_return']:.3f}")
    if any(results["references"].values()):
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xticks(x, [c["name"] for c in cs], rotation=20, ha="right", fontsize=8)
    task = TASKS.get(results.get("task"))
    unit = results["metrics"]["return"]["unit"] or (task.return_unit if task else "")
    ax.set_ylabel(f"return{f' ({unit})' if unit else ''}: mean ± std")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(f"{results['env_id']}: {results['episodes']} episodes, seeds from {results['seeds'][0]}", fontsize=10)
    return fig
