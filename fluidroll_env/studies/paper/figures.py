"""The study's figures (the paper's Figs. 4–7 and the critical-torque scan) and its files."""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable

import numpy as np

from ...control.rollout import Trajectory
from ...util.atomic import atomic_save, write_json, write_text
from .cases import PAPER_CRITICAL_TORQUE_MNM, PAPER_EXP_INITIAL_MNM, PAPER_EXP_TAU, Run, StudyRuns, rate_label
from .claims import claims_markdown

__all__ = ["write_outputs"]

# -- figures -------------------------------------------------------------------------------------


def _core_location(traj: Trajectory) -> np.ndarray:
    """|γ| − |θ| (rad), unwrapped: the paper's measure of where the core is in the base frame."""
    return np.abs(traj["gamma"]) - np.abs(traj["theta"])


def _wrapped_line(t: np.ndarray, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``raw`` wrapped to [−π, π] for plotting: at each wrap the line runs to ±π and restarts at ∓π.

    The crossing instant is interpolated linearly within the step; NaN separates the pieces.
    """
    sector = np.floor((raw + math.pi) / (2.0 * math.pi))
    wrapped = raw - 2.0 * math.pi * sector
    ts, ys = [float(t[0])], [float(wrapped[0])]
    for i in range(len(t) - 1):
        if not (np.isfinite(raw[i]) and np.isfinite(raw[i + 1])):
            ts += [math.nan, float(t[i + 1])]
            ys += [math.nan, float(wrapped[i + 1])]
            continue
        step = int(sector[i + 1] - sector[i])
        if step in (1, -1):
            edge = (2.0 * max(sector[i], sector[i + 1]) - 1.0) * math.pi
            f = (edge - raw[i]) / (raw[i + 1] - raw[i])
            tc = float(t[i] + f * (t[i + 1] - t[i]))
            ts += [tc, math.nan, tc]
            ys += [step * math.pi, math.nan, -step * math.pi]
        elif step != 0:
            ts.append(math.nan)
            ys.append(math.nan)
        ts.append(float(t[i + 1]))
        ys.append(float(wrapped[i + 1]))
    return np.array(ts), np.array(ys)


def _colors(n: int):
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _state_figure(runs: list[Run], title: str, legend_title: str):
    """The four panels θ, θ̇, γ, γ̇ against time, one line per run."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True, layout="constrained")
    panels = (("theta", "carrier angle θ", "θ (rad)"), ("theta_dot", "carrier rate θ̇", "θ̇ (rad/s)"),
              ("gamma", "core angle in the pipe γ", "γ (rad)"), ("gamma_dot", "core rate in the pipe γ̇", "γ̇ (rad/s)"))
    for ax, (key, name, unit) in zip(axes.flat, panels):
        for run, color in zip(runs, _colors(len(runs))):
            tr = run.trajectory
            ax.plot(tr["time"], tr[key], color=color, lw=1.4, label=_legend_label(run))
        ax.set_title(name)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.4", lw=0.6)
    for ax in axes[1]:
        ax.set_xlabel("time t (s)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", title=legend_title, fontsize=9, title_fontsize=9)
    fig.suptitle(title)
    return fig


def _legend_label(run: Run) -> str:
    s = run.summary
    pattern = "swing" if s["pattern"] == "swing" else f"circulation ({s['circulations']} passes)"
    value = f"{run.torque_mNm:.2f} mN·m" if run.case == 1 else f"{rate_label(run.initial_rate)} rad/s"
    return f"{value}: {pattern}"


def _location_figure(runs: list[Run], title: str):
    """|γ| − |θ| wrapped to [−π, π], one panel per run; swing solid, circulation dashed."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    n = len(runs)
    differs = False
    fig, axes = plt.subplots(n, 1, figsize=(10, 1.35 * n + 1.6), sharex=True, squeeze=False, layout="constrained")
    axes = axes[:, 0]
    for ax, run, color in zip(axes, runs, _colors(n)):
        tr = run.trajectory
        t, y = _wrapped_line(tr["time"], _core_location(tr))
        swing = run.summary["pattern"] == "swing"
        ax.axhspan(math.pi / 2, math.pi, color="0.88", lw=0)
        ax.axhspan(-math.pi, -math.pi / 2, color="0.88", lw=0)
        ax.plot(t, y, color=color, lw=1.3, ls="-" if swing else "--", zorder=2)
        # |γ| − |θ| equals −φ only while θ ≥ 0 ≥ γ; show the core's true angle where they differ visibly.
        apart = np.abs(_core_location(tr) - (-tr.phi)) > 0.01
        apart = apart | np.roll(apart, 1) | np.roll(apart, -1)  # join the grey piece to the coloured line
        if apart.any():
            differs = True
            ax.plot(*_wrapped_line(tr["time"], np.where(apart, -tr.phi, np.nan)), color="0.3", lw=0.9, zorder=1)
        tp = run.summary["first_top_pass_s"]
        if tp is not None:
            ax.axvline(tp, color="k", lw=0.9, ls=":")
        ax.set_ylim(-math.pi, math.pi)
        ax.set_yticks([-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi], ["−π", "−π/2", "0", "π/2", "π"])
        ax.set_xlim(0.0, float(tr["time"][-1]))
        ax.grid(alpha=0.25, axis="x")
        detail = ("swing: never over the top" if swing else
                  f"circulation: {run.summary['circulations']} passes over the top, the first at {tp:.2f} s")
        ax.set_title(f"{run.label} — {detail}", fontsize=9, loc="left")
    axes[-1].set_xlabel("time t (s)")
    fig.supylabel("|γ| − |θ| wrapped to [−π, π] (rad)", fontsize=10)
    handles = [Line2D([], [], color="0.2", ls="-", label="swing pattern (solid)"),
               Line2D([], [], color="0.2", ls="--", label="circulation pattern (dashed)"),
               Line2D([], [], color="k", ls=":", label="first pass over the top (φ = θ + γ = ±π)"),
               Patch(color="0.88", label="upper hemisphere (|·| > π/2)")]
    if differs:
        handles.insert(2, Line2D([], [], color="0.35", lw=0.8, label="−φ wrapped, where it differs from |γ| − |θ|"))
    fig.legend(handles=handles, loc="outside lower center", ncol=3 if differs else 4, fontsize=9)
    fig.suptitle(title)
    return fig


def _critical_figure(runs: StudyRuns):
    """Distance rolled and passes over the top against constant torque, with the critical torque marked."""
    import matplotlib.pyplot as plt

    t = runs.scan_torques
    d = np.array([s["distance_m"] for s in runs.scan_runs])
    c = np.array([s["circulations"] for s in runs.scan_runs])
    swing = np.array([s["pattern"] == "swing" for s in runs.scan_runs])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True, height_ratios=(2.2, 1), layout="constrained")
    ax.plot(t, d, color="0.6", lw=0.9, zorder=1)
    ax.scatter(t[swing], d[swing], s=12, color="tab:blue", label="swing (never over the top)", zorder=2)
    ax.scatter(t[~swing], d[~swing], s=12, color="tab:orange", marker="s", label="circulation", zorder=2)
    ax2.step(t, c, where="mid", color="tab:orange")
    crit = runs.critical.value_mNm
    for a in (ax, ax2):
        if crit is not None:
            a.axvline(crit, color="tab:red", lw=1.4,
                      label=f"critical torque (this model): {crit:.5f} mN·m" if a is ax else None)
        a.axvline(PAPER_CRITICAL_TORQUE_MNM, color="k", lw=1.0, ls=":",
                  label=f"critical torque (paper): {PAPER_CRITICAL_TORQUE_MNM} mN·m" if a is ax else None)
        a.grid(alpha=0.3)
    ax.set_ylabel(f"distance x = Rθ at {runs.duration:g} s (m)")
    ax.set_title(f"Distance rolled in {runs.duration:g} s against constant motor torque, from rest")
    ax.legend(loc="upper right", fontsize=9)
    ax2.set_ylabel("passes over the top")
    ax2.set_xlabel("constant motor torque T_m (mN·m)")
    ax2.set_xlim(t[0], t[-1])
    return fig


def _figures(runs: StudyRuns) -> dict[str, Callable]:
    def fig4():
        return _state_figure(runs.case1, f"Case 1: constant motor torque T_m from rest, {runs.duration:g} s "
                                         "(paper's Fig. 4)", "T_m: pattern")

    def fig5():
        return _location_figure(runs.case1, "Case 1: the core's location in the base frame (paper's Fig. 5)")

    def fig6():
        return _state_figure(runs.case2, f"Case 2: T_m = {PAPER_EXP_INITIAL_MNM} e^(−t/{PAPER_EXP_TAU:g}) mN·m "
                                         "with initial carrier rate θ̇(0) (paper's Fig. 6)", "θ̇(0): pattern")

    def fig7():
        return _location_figure(runs.case2, "Case 2: the core's location in the base frame (paper's Fig. 7)")

    def critical():
        return _critical_figure(runs)

    return {"fig4.png": fig4, "fig5.png": fig5, "fig6.png": fig6, "fig7.png": fig7, "critical.png": critical}


# -- writing ------------------------------------------------------------------------------------


def write_outputs(runs: StudyRuns, results: dict, out: str, *, figures: bool = True,
                  progress: Callable[[str], None] | None = None) -> list[str]:
    """Write results.json, claims.md and (if ``figures``) the five PNGs into folder ``out``; returns the paths."""
    os.makedirs(out, exist_ok=True)
    written = []
    if figures:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        for name, build in _figures(runs).items():
            if progress is not None:
                progress(name)
            fig = build()
            path = os.path.join(out, name)
            try:
                atomic_save(functools.partial(fig.savefig, format="png", dpi=110), path)
            finally:
                plt.close(fig)
            written.append(path)
    path = os.path.join(out, "claims.md")
    write_text(path, claims_markdown(results))
    written.append(path)
    path = os.path.join(out, "results.json")
    payload = {**results, "files": [os.path.basename(p) for p in written] + ["results.json"]}
    write_json(path, payload, ensure_ascii=False, allow_nan=False)
    written.append(path)
    return written
