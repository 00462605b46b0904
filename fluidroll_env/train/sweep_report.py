"""What a sweep's study holds, and its results files: the trial count, the table, the plots, the best entry.

`count_trials` counts the trials that end towards a sweep's budget; `write_results` writes
``best_hyperparams.yml``, ``trials.md``, ``trials.csv``, ``history.png`` and ``importance.png``.
"""

from __future__ import annotations

import csv
import io
import os
import warnings
from collections import OrderedDict

import yaml

from ..util.atomic import atomic_save, write_text

__all__ = ["count_trials", "file_entry", "write_results", "objective_name", "ZOO_ORDER"]
ZOO_ORDER = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs")
"""The zoo's own keys, first in a hyper-parameter entry."""


def objective_name(env_id: str) -> tuple[str, str]:
    """How a sweep's objective on ``env_id`` reads: ``(name, unit)``, with the unit its task gives the
    return (`Task.return_unit`: metres rolled on the distance task, its randomised variant and the
    prototype; none on the others)."""
    from ..envs.registry import ENV_IDS, TASKS

    task = TASKS.get(ENV_IDS.get(env_id, {}).get("task"))
    unit = task.return_unit if task else ""
    if unit == "m":
        return "mean return (m, the distance rolled)", unit
    return (f"mean return ({unit})" if unit else "mean return (the task's reward)"), unit


# -- the budget ---------------------------------------------------------------------------------------
def count_trials(trials) -> tuple[int, int]:
    """``(ended, running)`` of a study's trials.

    ``ended`` counts towards ``--n-trials``: COMPLETE, PRUNED, and FAIL unless the trial was
    interrupted or queued again (``user_attrs['interrupted']``, or another trial's
    ``user_attrs['retry_of']`` names it). ``running`` counts RUNNING trials.
    """
    from optuna.trial import TrialState

    retried = {t.user_attrs.get("retry_of") for t in trials}
    ended = running = 0
    for t in trials:
        if t.state in (TrialState.COMPLETE, TrialState.PRUNED):
            ended += 1
        elif t.state == TrialState.FAIL:
            ended += not (t.user_attrs.get("interrupted") or t.number in retried)
        elif t.state == TrialState.RUNNING:
            running += 1
    return ended, running


def file_entry(entry: dict) -> OrderedDict:
    """A hyper-parameter entry in the files' order: the zoo's keys, the rest sorted, policy_kwargs last."""
    out = OrderedDict((k, entry[k]) for k in ZOO_ORDER if k in entry)
    for key in sorted(k for k in entry if k not in out and k != "policy_kwargs"):
        out[key] = entry[key]
    if "policy_kwargs" in entry:
        out["policy_kwargs"] = entry["policy_kwargs"]
    return out


# -- the results --------------------------------------------------------------------------------------------
class _Dumper(yaml.SafeDumper):
    """YAML in the style of agents/hyperparams: strings quoted, ``policy_kwargs`` in double quotes."""


def _represent_str(dumper, value):
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style='"' if "(" in value else "'")


class _Key(str):
    """A mapping key, written plain."""


_Dumper.add_representer(str, _represent_str)
_Dumper.add_representer(_Key, lambda dumper, value: dumper.represent_scalar("tag:yaml.org,2002:str", str(value)))


def _duration(trial) -> float | None:
    if trial.datetime_start is None or trial.datetime_complete is None:
        return None
    return (trial.datetime_complete - trial.datetime_start).total_seconds()


def _budget(attrs: dict) -> str:
    """The per-trial budget a study's settings name: env steps, or CPU seconds capped by env steps."""
    if attrs.get("trial_seconds"):
        steps = _steps(attrs.get("n_timesteps"))
        return f"{attrs['trial_seconds']:g} CPU seconds of training (at most {steps} env steps)"
    return f"{_steps(attrs.get('n_timesteps'))} env steps"


def _note(trial, retried_by: dict) -> str:
    parts = []
    if "enqueued" in trial.user_attrs:  # parameters queued by hand (optuna's Study.enqueue_trial)
        parts.append(f"enqueued: {trial.user_attrs['enqueued']}")
    if "retry_of" in trial.user_attrs:
        parts.append(f"retry of #{trial.user_attrs['retry_of']}")
    if trial.user_attrs.get("interrupted"):
        parts.append("interrupted")
    if trial.number in retried_by:
        parts.append(f"queued again as #{retried_by[trial.number]}")
    if trial.state.name == "PRUNED" and trial.intermediate_values:
        parts.append(f"pruned after evaluation {max(trial.intermediate_values)}")
    if "num_timesteps" in trial.user_attrs and "cpu_seconds" in trial.user_attrs:
        parts.append(f"{trial.user_attrs['num_timesteps']:,} steps in {trial.user_attrs['cpu_seconds']:.0f} CPU s")
    if "error" in trial.user_attrs:
        parts.append(trial.user_attrs["error"])
    return "; ".join(parts)


def _placeholder(ax_text: str):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 2.4))
    ax.axis("off")
    ax.text(0.5, 0.5, ax_text, ha="center", va="center", wrap=True)
    return fig


def _save_figure(fig, path: str) -> None:
    import matplotlib.pyplot as plt

    try:
        fig.tight_layout()
        atomic_save(lambda p: fig.savefig(p, format="png", dpi=110), path)
    finally:
        plt.close(fig)


def write_results(study, folder: str, env_id: str, algo: str, eval_episodes: int | None = None) -> dict:
    """Write the sweep's results into ``folder`` (atomically); returns their paths.

    ``best_hyperparams.yml`` only once a trial has completed; the plots say so when they cannot be drawn.
    """
    import optuna
    from optuna.trial import TrialState

    os.makedirs(folder, exist_ok=True)
    trials = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    retried_by = {t.user_attrs["retry_of"]: t.number for t in trials if "retry_of" in t.user_attrs}
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    names = sorted({name for t in trials for name in t.params})
    paths = {}

    # The table of trials.
    header = ["number", "state", "value", "duration_s", "worker", *(f"params_{n}" for n in names), "note"]
    rows = []
    for t in trials:
        duration = _duration(t)
        rows.append([t.number, t.state.name, "" if t.value is None else repr(float(t.value)),
                     "" if duration is None else f"{duration:.1f}", t.user_attrs.get("worker", ""),
                     *(_cell(t.params[n]) if n in t.params else "" for n in names), _note(t, retried_by)])
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    paths["csv"] = os.path.join(folder, "trials.csv")
    write_text(paths["csv"], buffer.getvalue())

    ended, running = count_trials(trials)
    counts = {s.name: sum(t.state == s for t in trials) for s in TrialState if any(t.state == s for t in trials)}
    best = max(complete, key=lambda t: t.value) if complete else None
    attrs = study.user_attrs
    name, unit = objective_name(env_id)
    plot_label = name[0].upper() + name[1:]
    lines = [
        f"# Sweep `{study.study_name}`",
        "",
        f"{algo.upper()} on `{env_id}`: objective = {name} of the deterministic "
        f"policy over {attrs.get('eval_episodes', eval_episodes)} evaluation episodes after "
        f"{_budget(attrs)} ({attrs.get('n_envs', '?')} envs"
        f"{', or as the trial samples' if 'n_envs' in names else ''}); maximised.",
        "",
        f"Trials: {len(trials)} ({', '.join(f'{v} {k.lower()}' for k, v in counts.items()) or 'none'}); "
        f"{ended} count towards the budget, {running} running.",
        "",
    ]
    if best is not None:
        lines += [f"Best: trial {best.number}, mean return {best.value:.4f}{' ' + unit if unit else ''} "
                  f"([best_hyperparams.yml](best_hyperparams.yml)).", ""]
    else:
        lines += ["No trial has completed yet.", ""]
    lines += ["![optimisation history](history.png) ![parameter importances](importance.png)", "",
              f"| # | state | value{f' ({unit})' if unit else ''} | duration (s) | parameters | note |",
              "| --- | --- | --- | --- | --- | --- |"]
    for t in trials:
        duration = _duration(t)
        params = ", ".join(f"{k}={_short(v)}" for k, v in sorted(t.params.items()))
        value = "" if t.value is None else f"{t.value:.4f}"
        note = _note(t, retried_by).replace("|", "\\|")
        lines.append(f"| {t.number} | {t.state.name} | {value} | {'' if duration is None else f'{duration:.1f}'} "
                     f"| {params} | {note} |")
    paths["md"] = os.path.join(folder, "trials.md")
    write_text(paths["md"], "\n".join(lines) + "\n")

    # The plots.
    from optuna.visualization import matplotlib as ovm

    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(max(verbosity, optuna.logging.ERROR))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if complete:
                fig = ovm.plot_optimization_history(study, target_name=plot_label).figure
            else:
                fig = _placeholder("Optimisation history: no trial has completed yet.")
        except Exception as exc:  # noqa: BLE001 - a plot must not lose the rest of the results
            fig = _placeholder(f"Optimisation history could not be drawn: {exc}")
        paths["history"] = os.path.join(folder, "history.png")
        _save_figure(fig, paths["history"])

        varying = {n for n in names if len({repr(t.params.get(n)) for t in complete}) > 1}
        if len(complete) < 2 or not varying:
            fig = _placeholder(f"Parameter importances need at least 2 completed trials with different "
                               f"parameters; the study has {len(complete)} completed.")
        else:
            try:
                fig = ovm.plot_param_importances(study, target_name=plot_label).figure
            except Exception as exc:  # noqa: BLE001
                fig = _placeholder(f"Parameter importances could not be computed: {exc}")
        paths["importance"] = os.path.join(folder, "importance.png")
        _save_figure(fig, paths["importance"])
    optuna.logging.set_verbosity(verbosity)

    if best is not None:
        entry = best.user_attrs.get("hyperparams")
        if entry:
            steps = entry.get("n_timesteps", attrs.get("n_timesteps"))
            after = f"{int(steps):,} steps"
            if attrs.get("trial_seconds") and "num_timesteps" in best.user_attrs:
                after = (f"{attrs['trial_seconds']:g} CPU seconds of training, "
                         f"{best.user_attrs['num_timesteps']:,} steps")
            key = env_id + (f"@{attrs['preset']}" if attrs.get("preset") else "")
            comment = (
                f"# Best trial of the sweep {study.study_name}: trial {best.number}, mean return {best.value:.4f} m\n"
                f"# ({attrs.get('eval_episodes', eval_episodes)} deterministic episodes after {after}; "
                f"{len(complete)} of {len(trials)} trials complete).\n"
                f"# Paste into agents/hyperparams/{algo}.yml in place of its {key} entry.\n"
            )
            body = {_Key(key): {_Key(k): v for k, v in file_entry(entry).items()}}
            text = comment + yaml.dump(body, Dumper=_Dumper, sort_keys=False,
                                       default_flow_style=None, width=1000)
            paths["yml"] = os.path.join(folder, "best_hyperparams.yml")
            write_text(paths["yml"], text)
    return paths


def _cell(value) -> str:
    return value if isinstance(value, str) else repr(value)


def _steps(value) -> str:
    return f"{int(value):,}" if isinstance(value, (int, float)) else "?"


def _short(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
