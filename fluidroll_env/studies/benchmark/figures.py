"""The benchmark's figures: IQM with intervals, performance profiles, sample efficiency, time to a score."""

from __future__ import annotations

import os

import numpy as np

from ..report import figure, save_figure
from .analysis import BASELINES
from .statistics import THRESHOLDS

__all__ = ["write_figures"]

SCORE_LABEL = "normalised score (0 = const:best, 1 = best plan found)"


def _colors(n: int):
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def _reference_lines(ax, results: dict, vertical: bool) -> None:
    line = ax.axvline if vertical else ax.axhline
    for c in results["controllers"]:
        if c["name"] in (*BASELINES, "best-plan"):
            style = {"pd": ":", "const:best": "--", "best-plan": "-."}[c["name"]]
            line(c["score"], color="0.35", lw=0.9, ls=style, label=f"{c['name']} ({c['score']:.3f})")


def _iqm_figure(results: dict):
    algos = results["algorithms"]
    rows = [(f"{a} ({kind})", e[kind]["score"]) for a, e in algos.items() for kind in ("final", "best")]
    fig = figure(figsize=(7.5, 1.0 + 0.55 * len(rows)), layout="constrained")
    ax = fig.subplots()
    colors = _colors(len(algos))
    for i, (_, s) in enumerate(rows):
        y = len(rows) - 1 - i
        color = colors[i // 2]
        ax.errorbar(s["iqm"], y, xerr=[[s["iqm"] - s["iqm_ci"][0]], [s["iqm_ci"][1] - s["iqm"]]], fmt="o",
                    color=color, mfc=color if i % 2 == 0 else "white", capsize=4, lw=1.6)
        ax.annotate(f"{s['iqm']:.3f} [{s['iqm_ci'][0]:.3f}, {s['iqm_ci'][1]:.3f}]", (s["iqm_ci"][1], y),
                    textcoords="offset points", xytext=(6, -3), fontsize=8)
    _reference_lines(ax, results, vertical=True)
    ax.set_yticks(range(len(rows)), [label for label, _ in reversed(rows)])
    ax.set_xlabel(f"IQM {SCORE_LABEL}")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, loc="lower left")
    n = results["protocol"]["seeds"]
    ax.set_title(f"{results['env_id']}: interquartile mean over {n} training seeds, 95 % bootstrap intervals",
                 fontsize=10)
    return fig


def _profiles_figure(results: dict):
    taus = np.asarray(results["profiles"]["taus"])
    curves = results["profiles"]["curves"]
    fig = figure(figsize=(7.5, 4.6), layout="constrained")
    ax = fig.subplots()
    for (name, c), color in zip(curves.items(), _colors(len(curves))):
        style = "--" if name in BASELINES else "-"
        ax.plot(taus, c["fraction"], color=color, ls=style, lw=1.6, label=name)
        if name not in BASELINES:
            ax.fill_between(taus, c["ci_low"], c["ci_high"], color=color, alpha=0.2, lw=0)
    ax.set_xlabel(f"τ, {SCORE_LABEL}")
    ax.set_ylabel("fraction of runs with score > τ")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{results['env_id']}: performance profiles of the final models (bands: 95 % intervals)", fontsize=10)
    return fig


def _sample_efficiency_figure(results: dict):
    fig = figure(figsize=(13, 4.6), layout="constrained")
    ax, ax_time = fig.subplots(1, 2)
    algos = results["algorithms"]
    _seconds_panel(ax_time, results)
    lowest, ends = [], []
    for (algo, e), color in zip(algos.items(), _colors(len(algos))):
        curve = e["sample_efficiency"]
        steps = np.asarray(curve["timesteps"], dtype=float)
        ax.plot(steps, curve["iqm"], color=color, lw=1.6, marker=".", label=algo)
        ax.fill_between(steps, curve["ci_low"], curve["ci_high"], color=color, alpha=0.2, lw=0)
        lowest.append(min(curve["ci_low"]))
        ends.append(steps.max())
    for t in THRESHOLDS:
        ax.axhline(t, color="0.6", lw=0.7, ls=":")
    if max(ends) > 3 * min(ends):  # algorithms trained for very different step counts
        ax.set_xscale("log")
    floor = max(min(lowest), -1.0) - 0.05
    ax.set_ylim(floor, 1.08)
    if min(lowest) < floor:
        ax.annotate("scores below −1 are off the axis", (0.99, 0.02), xycoords="axes fraction", ha="right",
                    fontsize=8, color="0.4")
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"IQM {SCORE_LABEL}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    sel = results["protocol"]["selection_seeds"]
    ax.set_title(f"{results['env_id']}: IQM score during training, model-selection episodes {sel[0]:,}–{sel[-1]:,}"
                 "\n(bands: 95 % intervals over training seeds)", fontsize=10)
    return fig


def _seconds_panel(ax, results: dict) -> None:
    """Each training seed's score on the model-selection episodes against its wall-clock seconds of training."""
    algos = results["algorithms"]
    for (algo, e), color in zip(algos.items(), _colors(len(algos))):
        for k, run in enumerate(e["runs"]):
            ax.plot(run["curve"]["seconds"], run["curve"]["score"], color=color, lw=1.0, alpha=0.7,
                    label=algo if k == 0 else None)
    for t in THRESHOLDS:
        ax.axhline(t, color="0.6", lw=0.7, ls=":")
    lowest = min(min(run["curve"]["score"]) for e in algos.values() for run in e["runs"])
    ax.set_ylim(max(lowest, -1.0) - 0.05, 1.08)
    ax.set_xscale("log")
    ax.set_xlabel("wall-clock seconds of training (evaluations included)")
    ax.set_ylabel("normalised score, one line per training seed")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("the same evaluations against wall-clock time", fontsize=10)


def _time_figure(results: dict):
    algos = results["algorithms"]
    fig = figure(figsize=(7.5, 1.2 + 0.5 * len(algos) * len(THRESHOLDS)), layout="constrained")
    ax = fig.subplots()
    labels = []
    for i, (algo, e) in enumerate(algos.items()):
        for k, t in enumerate(THRESHOLDS):
            y = i * len(THRESHOLDS) + k
            labels.append(f"{algo}: score ≥ {t}")
            times = [run["time_to"][str(t)]["seconds"] for run in e["runs"] if run["time_to"][str(t)] is not None]
            missing = len(e["runs"]) - len(times)
            ax.plot(times, np.full(len(times), y), "o", color=_colors(len(algos))[i], alpha=0.7)
            if times:
                ax.plot([np.median(times)], [y], "|", color="k", ms=14, mew=2)
            if missing:
                ax.annotate(f"{missing} not reached", (1, y), xycoords=("axes fraction", "data"),
                            xytext=(-4, 0), textcoords="offset points", ha="right", va="center", fontsize=8)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_ylim(len(labels) - 0.5, -0.5)
    ax.set_xlim(left=0)
    ax.set_xlabel("wall-clock seconds of training until the score is first reached (bar: median)")
    ax.grid(alpha=0.3, axis="x")
    ax.set_title(f"{results['env_id']}: time to a normalised score, one dot per training seed", fontsize=10)
    return fig


def write_figures(results: dict, out: str) -> dict:
    """Write ``iqm.png``, ``profiles.png``, ``sample_efficiency.png`` and ``time_to_threshold.png``."""
    paths = {}
    for name, make in (("iqm.png", _iqm_figure), ("profiles.png", _profiles_figure),
                       ("sample_efficiency.png", _sample_efficiency_figure), ("time_to_threshold.png", _time_figure)):
        paths[name] = os.path.join(out, name)
        save_figure(make(results), paths[name])
    return paths
