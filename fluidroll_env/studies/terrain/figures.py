"""The terrain figures: one episode per controller on a terrain task, and the pit's phase portrait."""

from __future__ import annotations

import math

import numpy as np

from ..report import figure, line_colors, save_figure, wrap_for_plot

__all__ = ["episode_figure", "phase_portrait", "write_figures", "horizontal_speed"]


def horizontal_speed(trajectory, radius: float) -> np.ndarray:
    """Ẋ = R θ̇ cos α (m/s) at every instant of a `Trajectory` (docs/model.md §11)."""
    return radius * trajectory["theta_dot"] * np.cos(trajectory["slope_angle"])


def episode_figure(title: str, runs: dict, goal: float | None = None):
    """X(t), height h(t), φ(t) (upper hemisphere shaded) and T_m(t) of one episode, one line per controller.

    ``runs`` maps controller names to their `Trajectory`; ``goal`` (m), if given, is drawn on X(t).
    """
    fig = figure(figsize=(10, 10), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for (name, tr), color in zip(runs.items(), line_colors(len(runs))):
        t = tr["time"]
        outcome = "succeeds" if tr["success"][-1] else ("leaves the ground" if tr["lost_contact"][-1] else "fails")
        axes[0].plot(t, tr["horizontal_position"], color=color, lw=1.4, label=f"{name} ({outcome}, {t[-1]:.2f} s)")
        axes[1].plot(t, tr["height"], color=color, lw=1.4)
        axes[2].plot(*wrap_for_plot(t, tr.phi), color=color, lw=1.1)
        axes[3].step(t, tr["motor_torque"] * 1e3, where="pre", color=color, lw=1.0)
    if goal is not None:
        axes[0].axhline(goal, color="0.3", ls="--", lw=0.9)
        axes[0].annotate("goal", (0.0, goal), textcoords="offset points", xytext=(4, 3), fontsize=8)
    axes[2].axhspan(math.pi / 2, math.pi, color="0.9", lw=0)
    axes[2].axhspan(-math.pi, -math.pi / 2, color="0.9", lw=0)
    axes[2].set_ylim(-math.pi, math.pi)
    axes[2].set_yticks([-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi], ["−π", "−π/2", "0", "π/2", "π"])
    for ax, heading, unit in zip(axes, (
        "horizontal position X of the carrier's centre",
        "height h(X) of the carrier's centre",
        "core's absolute angle φ = θ + γ, wrapped (grey: upper hemisphere, the core past level with the centre)",
        "motor torque T_m",
    ), ("X (m)", "h (m)", "φ (rad)", "T_m (mN·m)")):
        ax.set_title(heading, fontsize=10, loc="left")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    axes[3].axhline(0.0, color="0.4", lw=0.6)
    axes[3].set_xlabel("time t (s)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=9)
    fig.suptitle(title)
    return fig


def phase_portrait(title: str, runs: dict, radius: float, rim: float | None = None):
    """X against Ẋ for each controller: pumping shows as a spiral that widens until it leaves the well."""
    fig = figure(figsize=(8, 6), layout="constrained")
    ax = fig.subplots()
    for (name, tr), color in zip(runs.items(), line_colors(len(runs))):
        x, v = tr["horizontal_position"], horizontal_speed(tr, radius)
        ax.plot(x, v, color=color, lw=1.1, label=name)
        ax.plot(x[0], v[0], "o", color=color, ms=4)
        ax.plot(x[-1], v[-1], "s", color=color, ms=4)
    if rim is not None:
        for side in (-1, 1):
            ax.axvline(side * rim, color="0.3", ls="--", lw=0.9)
        ax.annotate("rim", (rim, ax.get_ylim()[1]), textcoords="offset points", xytext=(3, -12), fontsize=8)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.set_xlabel("horizontal position X (m)")
    ax.set_ylabel("horizontal speed Ẋ = R θ̇ cos α (m/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, title="controller (o start, □ end)", loc="upper left")
    ax.set_title(title, fontsize=10)
    return fig


def write_figures(results: dict, runs: dict, out: str) -> list[str]:
    """Write the figures of `run_terrain_study`'s results into ``out``; returns the paths written."""
    import os

    written = []
    for task, task_runs in runs.items():
        info = results["tasks"][task]
        title = f"{info['env_id']}: episode of seed {info['seed']}"
        path = os.path.join(out, f"{task}-episode.png")
        save_figure(episode_figure(title, task_runs, goal=info.get("goal")), path)
        written.append(path)
        if task == "pit":
            path = os.path.join(out, "pit-phase.png")
            save_figure(phase_portrait(f"{title}: phase portrait", task_runs, info["radius"], info.get("rim")), path)
            written.append(path)
    return written
