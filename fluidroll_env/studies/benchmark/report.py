"""The benchmark's files: ``benchmark.json``, ``benchmark.md``, three CSV files and the figures.

Every file is written atomically. ``benchmark.md`` holds the tables the README quotes, each under
the command that produced it.
"""

from __future__ import annotations

import os

from ...util.atomic import write_json, write_text
from ..report import jsonable
from .statistics import THRESHOLDS

__all__ = ["write_report", "markdown_report", "FILES"]

FILES = ("benchmark.json", "benchmark.md", "summary.csv", "runs.csv", "episodes.csv", "iqm.png", "profiles.png",
         "sample_efficiency.png", "time_to_threshold.png")
"""What `write_report` writes into the output folder."""


def _f(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _ci(values, digits: int = 3) -> str:
    return f"[{_f(values[0], digits)}, {_f(values[1], digits)}]"


def _p(entry: dict) -> str:
    return f"{_f(entry['probability'], 2)} {_ci(entry['ci'], 2)}"


def _verdict(name: str, other: str, entry: dict) -> str:
    if entry["verdict"] == "better":
        return f"{name} beats {other}"
    if entry["verdict"] == "worse":
        return f"{other} beats {name}"
    return f"{name} and {other} tie (the interval of P(improvement) holds 0.5)"


def _task_metrics(results: dict) -> list[str]:
    return [k for k in results["metrics"] if k not in ("return", "mean_abs_torque_mNm")]


def _label(results: dict, key: str) -> str:
    info = results["metrics"][key]
    label = info["label"].replace("|", "\\|")
    return f"{label} ({info['unit']})" if info["unit"] else label


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|",
            *("| " + " | ".join(r) + " |" for r in rows), ""]


def markdown_report(results: dict) -> str:
    """The tables of ``benchmark.md``."""
    refs = results["references"]
    proto = results["protocol"]
    algos = results["algorithms"]
    tests, sel = proto["test_seeds"], proto["selection_seeds"]
    task_metrics = _task_metrics(results)
    lines = [f"# Multi-seed benchmark: {results['env_id']}", "", "Produced by:", "", "```bash", results["command"],
             "```", "",
             f"{proto['seeds']} training seeds per algorithm (run seeds 0–{proto['seeds'] - 1}; training envs "
             f"{proto['training_seeds']}); test episodes: seeds {tests[0]}–{tests[-1]}; model selection: "
             f"{len(sel)} episodes, seeds {sel[0]:,}–{sel[-1]:,}. Intervals: {int(proto['confidence'] * 100)} % "
             f"{proto['interval']}, {proto['bootstrap_reps']:,} resamples.", "",
             f"Normalised score: 0 = `const:best` (mean return {refs['const:best']['test_mean_return']:.4f} on the "
             f"test episodes, {_f(refs['const:best']['torque_mNm'], 6)} mN·m), 1 = the best plan found by trajectory "
             f"optimisation ({refs['best-plan']['test_mean_return']:.4f}; a lower bound on the optimum, so a score "
             "above 1 is possible).", "", "## Final models on the test episodes", ""]
    head = ["controller", "seeds", "IQM score [95 % CI]", "mean score ± std", "median score",
            "return (mean ± std over seeds)", *(_label(results, k) for k in task_metrics),
            "P(> pd) [95 % CI]", "P(> const:best) [95 % CI]"]
    rows = []
    for algo, e in algos.items():
        s = e["final"]["score"]
        m = e["final"]["metrics"]
        rows.append([f"{algo} (final)", str(s["n"]), f"{_f(s['iqm'])} {_ci(s['iqm_ci'])}",
                     f"{_f(s['mean'])} ± {_f(s['std'])}", _f(s["median"]),
                     f"{_f(m['return']['mean'], 4)} ± {_f(m['return']['std'], 4)}",
                     *(f"{_f(m[k]['mean'], 4)} ± {_f(m[k]['std'], 4)}" for k in task_metrics),
                     _p(e["final"]["improvement"]["pd"]), _p(e["final"]["improvement"]["const:best"])])
    for c in results["controllers"]:
        m = c["summary"]
        rows.append([f"`{c['name']}`", "–", _f(c["score"]), "–", "–", f"{_f(m['return']['mean'], 4)} (episodes)",
                     *(_f(m[k]["mean"], 4) for k in task_metrics), "–", "–"])
    lines += _table(head, rows)
    lines.append("Rows in backticks have no training seeds: their return is the mean over the test episodes.")
    lines.append("")
    for algo, e in algos.items():
        for spec in [c["name"] for c in results["controllers"] if c["name"] in e["final"]["improvement"]]:
            lines.append(f"* {_verdict(algo, spec, e['final']['improvement'][spec])}: "
                         f"P({algo} > {spec}) = {_p(e['final']['improvement'][spec])}.")
    lines += ["", "## Final model against best checkpoint", "",
              "The best checkpoint is the model of the evaluation during training that scored highest on the "
              "model-selection episodes; both are tested on the same test episodes.", ""]
    head = ["algorithm", "final: IQM score [CI]", "best checkpoint: IQM score [CI]", "final − best: mean [CI]",
            "verdict", "best checkpoint's step (median)", "final step (median)", "best: P(> pd) [CI]"]
    rows = []
    for algo, e in algos.items():
        d = e["final_minus_best"]
        verdict = {"higher": "final higher", "lower": "best checkpoint higher", "tie": "tie"}[d["verdict"]]
        rows.append([algo, f"{_f(e['final']['score']['iqm'])} {_ci(e['final']['score']['iqm_ci'])}",
                     f"{_f(e['best']['score']['iqm'])} {_ci(e['best']['score']['iqm_ci'])}",
                     f"{_f(d['mean'], 4)} {_ci(d['ci'], 4)}", verdict,
                     f"{e['best']['num_timesteps']['median']:,.0f}", f"{e['final']['num_timesteps']['median']:,.0f}",
                     _p(e["best"]["improvement"]["pd"])])
    lines += _table(head, rows)
    if len(algos) > 1:
        names = list(algos)
        lines += ["## Algorithms against each other (final models)", "", "P(row > column) [95 % CI]:", ""]
        rows = [[a, *("–" if a == b else _p(algos[a]["final"]["improvement"][b]) for b in names)] for a in names]
        lines += _table(["", *names], rows)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                lines.append(f"* {_verdict(a, b, algos[a]['final']['improvement'][b])}.")
        lines.append("")
    plan = refs["best-plan"]
    lines += ["## The reference: the best plan found", "",
              "One search per warm start on each episode; per episode the best of them is the reference. The "
              f"spread (best − worst restart) is {plan['spread']['test_mean']:.4f} on average and at most "
              f"{plan['spread']['test_max']:.4f} per test episode.", ""]
    rows = [[f"`{name}`", _f(r["test_warm_start_mean_return"], 4), _f(r["test_mean_return"], 4),
             _f(r["selection_mean_return"], 4), f"{r['test_wins']} of {len(tests)}", f"{r['seconds']:.0f}"]
            for name, r in plan["restarts"].items()]
    lines += _table(["warm start", "warm start's return", "best plan found (test)", "best plan found (selection)",
                     "test episodes where best", "seconds"], rows)
    lines += ["## Time to reach a normalised score during training", "",
              "On the model-selection episodes, at the evaluations during training; wall-clock seconds since the "
              "run started, on the machine that trained it, with the other workers sharing its cores, and (CPU s) "
              "the CPU seconds of the training process over the same span, which other jobs do not inflate, and "
              "(training s) the wall-clock seconds of training alone, the evaluations' own time left out.", ""]
    head = ["algorithm"]
    for t in THRESHOLDS:
        head += [f"{t}: seeds reaching", f"{t}: median s (CPU s, training s)", f"{t}: median env steps"]
    rows = []
    for algo, e in algos.items():
        row = [algo]
        for t in THRESHOLDS:
            x = e["time_to_threshold"][str(t)]
            row += [f"{x['reached']} of {x['of']}", _seconds(x["median_seconds"], x.get("median_cpu_seconds"),
                                                                 x.get("median_training_seconds")),
                    "–" if x["median_timesteps"] is None else f"{x['median_timesteps']:,.0f}"]
        rows.append(row)
    lines += _table(head, rows)
    lines += ["## Every training seed", ""]
    head = ["algorithm", "seed", "final score", "best score", "best at step", "final return", "training s",
            *(f"{t} at s (CPU s, training s)" for t in THRESHOLDS)]
    rows = []
    for algo, e in algos.items():
        for run in e["runs"]:
            rows.append([algo, str(run["seed"]), _f(run["final"]["score"]), _f(run["best"]["score"]),
                         f"{run['best']['num_timesteps']:,}", _f(run["final"]["metrics"]["return"], 4),
                         f"{run['train_seconds']:.0f}",
                         *("–" if run["time_to"][str(t)] is None else _seconds(
                             run["time_to"][str(t)]["seconds"], run["time_to"][str(t)].get("cpu_seconds"),
                             run["time_to"][str(t)].get("training_seconds"))
                           for t in THRESHOLDS)])
    lines += _table(head, rows)
    lines += ["Figures: `iqm.png` (IQM with intervals), `profiles.png` (performance profiles), "
              "`sample_efficiency.png` (IQM score against env steps, and each seed against wall-clock seconds), "
              "`time_to_threshold.png`.", ""]
    return "\n".join(lines)


def _seconds(wall: float | None, cpu: float | None, training: float | None = None) -> str:
    """Wall-clock seconds, with the CPU and training-only seconds in brackets where recorded: ``"31.0 (24.0, 18.0)"``,
    ``"31.0 (24.0)"``; "–" for None."""
    if wall is None:
        return "–"
    extra = [f"{v:.1f}" for v in (cpu, training) if v is not None]
    return f"{wall:.1f}" + (f" ({', '.join(extra)})" if extra else "")


def _csv(header: list[str], rows: list[list]) -> str:
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in row] for row in rows])
    return buf.getvalue()


def _csv_files(results: dict) -> dict[str, str]:
    metrics = list(results["metrics"])
    summary_head = ["name", "model", "seeds", "iqm", "iqm_low", "iqm_high", "mean", "mean_low", "mean_high", "median",
                    "std", "p_over_pd", "p_over_pd_low", "p_over_pd_high", "p_over_const_best",
                    "p_over_const_best_low", "p_over_const_best_high"]
    summary = []
    for algo, e in results["algorithms"].items():
        for kind in ("final", "best"):
            s, imp = e[kind]["score"], e[kind]["improvement"]
            summary.append([algo, kind, s["n"], s["iqm"], *s["iqm_ci"], s["mean"], *s["mean_ci"], s["median"], s["std"],
                            imp["pd"]["probability"], *imp["pd"]["ci"], imp["const:best"]["probability"],
                            *imp["const:best"]["ci"]])
    for c in results["controllers"]:
        summary.append([c["name"], "", 0, c["score"], None, None, c["score"], None, None, c["score"], None,
                        *([None] * 6)])
    runs_head = ["algorithm", "seed", "model", "num_timesteps", "score", *(f"{m}_mean" for m in metrics),
                 "train_seconds", *(f"seconds_to_{t}" for t in THRESHOLDS),
                 *(f"cpu_seconds_to_{t}" for t in THRESHOLDS), *(f"training_seconds_to_{t}" for t in THRESHOLDS),
                 "run_dir"]
    runs, episodes = [], []
    seeds = results["protocol"]["test_seeds"]
    for algo, e in results["algorithms"].items():
        for run in e["runs"]:
            for kind in ("final", "best"):
                m = run[kind]
                runs.append([algo, run["seed"], kind, m["num_timesteps"], m["score"],
                             *(m["metrics"][k] for k in metrics), run["train_seconds"],
                             *((run["time_to"][str(t)] or {}).get("seconds") for t in THRESHOLDS),
                             *((run["time_to"][str(t)] or {}).get("cpu_seconds") for t in THRESHOLDS),
                             *((run["time_to"][str(t)] or {}).get("training_seconds") for t in THRESHOLDS),
                             run["run_dir"]])
                episodes += [[algo, run["seed"], kind, j, s, *(m["episodes"][k][j] for k in metrics)]
                             for j, s in enumerate(seeds)]
    for c in results["controllers"]:
        episodes += [[c["name"], "", "", j, s, *(c["episodes"][k][j] for k in metrics)] for j, s in enumerate(seeds)]
    return {"summary.csv": _csv(summary_head, summary), "runs.csv": _csv(runs_head, runs),
            "episodes.csv": _csv(["controller", "seed", "model", "episode", "test_seed", *metrics], episodes)}


def write_report(results: dict, out: str, *, plots: bool = True) -> dict:
    """Write every file of `FILES` (the figures only with ``plots``) into ``out``; returns their paths."""
    os.makedirs(out, exist_ok=True)
    paths = {}
    path = os.path.join(out, "benchmark.json")
    write_json(path, jsonable(results), allow_nan=False)
    paths["benchmark.json"] = path
    path = os.path.join(out, "benchmark.md")
    write_text(path, markdown_report(results))
    paths["benchmark.md"] = path
    for name, text in _csv_files(results).items():
        paths[name] = os.path.join(out, name)
        write_text(paths[name], text)
    if plots:
        from .figures import write_figures

        paths.update(write_figures(results, out))
    return paths
