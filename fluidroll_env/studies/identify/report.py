"""The identification's outputs: the printed table, ``report.json``, the fitted parameter file and the figures.

`write_outputs` writes into a folder (every file atomically):

* ``report.json`` (schema `SCHEMA`): the estimates with standard errors, the correlation
  matrix, the identifiability analysis, the warnings, the fit's figures, the runs and the
  fitted parameters;
* the fitted parameter file (default ``params.json``): every `FluidRollParams` field, which
  ``train.py``, ``evaluate.py`` and the paper study take with ``--params-file``;
* ``fit.png``: each measured channel of each run, with the simulation from the starting
  parameters and from the fitted ones;
* ``residuals.png``: measured − fitted for each channel and run, with the ±2σ band of its noise level.
"""

from __future__ import annotations

import datetime
import os
import platform

import numpy as np

from ...physics.params import FIELD_UNITS
from ...util.atomic import write_json
from ..report import figure, jsonable, save_figure
from .fit import SINGULAR_TOLERANCE, IdentificationResult
from .measurements import CHANNELS

__all__ = ["SCHEMA", "report_dict", "summary_table", "write_outputs", "unit_of"]

SCHEMA = "fluidroll-identification/1"

_INITIAL_UNITS = {"theta": "rad", "theta_dot": "rad/s", "gamma": "rad", "gamma_dot": "rad/s", "rod_position": "m",
                  "rod_velocity": "m/s"}


def unit_of(name: str) -> str:
    """The unit of a fitted unknown: a `FluidRollParams` field or an ``initial_<key>[<run>]`` entry."""
    if name.startswith("initial_"):
        return _INITIAL_UNITS[name[len("initial_"):].split("[", 1)[0]]
    return FIELD_UNITS[name]


def _rms(values) -> float | None:
    a = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else None


def report_dict(result: IdentificationResult, params_file: str | None = None) -> dict:
    """The content of ``report.json`` (schema `SCHEMA`), strict JSON (non-finite numbers as null)."""
    fitted = []
    for j, name in enumerate(result.names):
        se = result.standard_error[j]
        est = float(result.estimate[j])
        fitted.append({
            "name": name, "kind": "initial" if name.startswith("initial_") else "parameter", "unit": unit_of(name),
            "start": float(result.start[j]), "estimate": est, "standard_error": se,
            "relative_standard_error": None if se is None or est == 0 else abs(se / est),
            "reliable": bool(result.reliable[j]), "at_bound": bool(result.at_bound[j]),
        })
    channels: dict = {}
    for o, before, after in zip(result.observations, result.start_traces, result.fitted_traces):
        entry = channels.setdefault(o.channel, {"unit": CHANNELS[o.channel].unit, "raw_start": [], "raw_fitted": []})
        entry["raw_start"].append(before - o.values)
        entry["raw_fitted"].append(after - o.values)
    for c, entry in channels.items():
        start, fitted_res = (np.concatenate(entry.pop(k)) for k in ("raw_start", "raw_fitted"))
        entry.update(result.chi2[c])
        entry["rms_residual_start"] = _rms(start)
        entry["rms_residual_fitted"] = _rms(fitted_res)
        levels = np.concatenate([o.sigma for o in result.observations if o.channel == c])
        entry["sigma"] = float(levels[0]) if np.all(levels == levels[0]) else "per sample"
    runs = []
    for run, state in zip(result.runs, result.initial_states):
        runs.append({
            "name": run.name, "source": run.source, "samples": int(run.time.size), "duration_s": run.duration,
            "channels": list(run.channels),
            "initial_state": {"theta": state[0], "theta_dot": state[1], "gamma": state[2], "gamma_dot": state[3],
                              "rod_position": state[4], "rod_velocity": state[5], "stroke": state[6]},
        })
    import importlib.metadata

    import scipy

    try:
        version = importlib.metadata.version("fluidroll_env")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree that was never installed
        version = None
    return jsonable({
        "schema": SCHEMA,
        "fitted": fitted,
        "correlation": {"names": result.names, "matrix": result.correlation},
        "identifiability": {
            "identifiable": not result.unidentifiable,
            "unidentifiable": result.unidentifiable,
            "relative_singular_values": result.singular_values,
            "singular_tolerance": SINGULAR_TOLERANCE,
        },
        "warnings": result.warnings,
        "fit": {
            "cost_start": result.cost_start, "cost": result.cost, "samples": result.samples,
            "unknowns": len(result.names), "dof": result.dof, "reduced_chi2": 2 * result.cost / max(result.dof, 1),
            "evaluations": result.nfev, "jacobians": result.njev, "seconds": result.seconds,
            "success": result.success, "message": result.message, "stages": result.stages,
            "describes_data": result.verdict is None, "verdict": result.verdict, "quality": result.quality,
        },
        "channels": channels,
        "runs": runs,
        "params_file": params_file,
        "params": result.params.to_dict(),
        "start_params": result.start_params.to_dict(),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
                     "fluidroll_env": version},
    })


def _number(x: float | None) -> str:
    return "–" if x is None else f"{x:.4g}"


def summary_table(result: IdentificationResult) -> str:
    """The estimates as a text table, then the fit's figures and its warnings."""
    width = max(12, *(len(n) for n in result.names))
    lines = [f"{'unknown':<{width}}  {'unit':<9} {'start':>12} {'estimate':>12} {'std. error':>12} {'rel.':>8}",
             "-" * (width + 59)]
    for j, name in enumerate(result.names):
        se = result.standard_error[j]
        est = float(result.estimate[j])
        rel = "–" if se is None or est == 0 else f"{100 * abs(se / est):.2g} %"
        flag = "" if result.reliable[j] else "  (unreliable)"
        lines.append(f"{name:<{width}}  {unit_of(name):<9} {float(result.start[j]):>12.6g} {est:>12.6g} "
                     f"{_number(se):>12} {rel:>8}{flag}")
    chi2 = 2 * result.cost / max(result.dof, 1)
    lines.append("")
    lines.append(f"{len(result.runs)} runs, {result.samples} samples, {len(result.names)} unknowns; cost "
                 f"{result.cost_start:.6g} -> {result.cost:.6g} (chi2/dof {chi2:.3g}); {result.nfev} evaluations, "
                 f"{result.njev} Jacobians")
    for c, entry in result.chi2.items():
        levels = np.concatenate([o.sigma for o in result.observations if o.channel == c])
        lines.append(f"  {c}: {entry['samples']} samples, noise level {levels[0]:.3g} {CHANNELS[c].unit} "
                     f"({entry['sigma_source']}), chi2/sample {entry['reduced']:.3g}")
    if result.unidentifiable:
        lines.append("UNIDENTIFIABLE: " + "; ".join(" + ".join(g) for g in result.unidentifiable))
    for w in result.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines) + "\n"


def write_outputs(result: IdentificationResult, out: str, *, params_file: str | None = None,
                  plots: bool = True) -> dict[str, str]:
    """Write ``report.json``, the fitted parameter file and (with ``plots``) the figures into ``out``.

    ``params_file`` is the fitted parameter file's path (default ``<out>/params.json``; a ``.yml``
    name writes YAML). Returns the paths written, by kind.
    """
    os.makedirs(out, exist_ok=True)
    params_path = params_file or os.path.join(out, "params.json")
    paths = {"params": params_path, "report": os.path.join(out, "report.json")}
    metadata = {
        "identified": {
            "fitted": [{"name": n, "estimate": float(e), "standard_error": se}
                       for n, e, se in zip(result.names, result.estimate, result.standard_error)],
            "unidentifiable": result.unidentifiable,
            "measurements": sorted({r.source for r in result.runs if r.source}),
            "report": os.path.abspath(paths["report"]),
        }
    }
    result.params.to_file(params_path, metadata=jsonable(metadata))
    write_json(paths["report"], report_dict(result, os.path.abspath(params_path)), allow_nan=False)
    if plots:
        paths["fit"] = os.path.join(out, "fit.png")
        save_figure(_fit_figure(result), paths["fit"])
        paths["residuals"] = os.path.join(out, "residuals.png")
        save_figure(_residual_figure(result), paths["residuals"])
    return paths


def _grid(result: IdentificationResult, title: str):
    """A figure of panels: one row per measured channel, one column per run (unmeasured panels hidden)."""
    channels = [c for c in CHANNELS if any(o.channel == c for o in result.observations)]
    n_runs = len(result.runs)
    fig = figure(figsize=(3.6 * n_runs + 1.0, 2.3 * len(channels) + 0.8), layout="constrained")
    axes = fig.subplots(len(channels), n_runs, squeeze=False, sharex="col")
    fig.suptitle(title)
    for col, run in enumerate(result.runs):
        axes[0][col].set_title(run.name, fontsize=9)
        axes[-1][col].set_xlabel("time (s)")
    for row, c in enumerate(channels):
        axes[row][0].set_ylabel(f"{c} ({CHANNELS[c].unit})")
    for row, c in enumerate(channels):
        for col in range(n_runs):
            if not any(o.channel == c and o.run == col for o in result.observations):
                axes[row][col].set_axis_off()
    return fig, axes, channels


def _fit_figure(result: IdentificationResult):
    fig, axes, channels = _grid(result, "measured and simulated channels, before and after the fit")
    for o, before, after in zip(result.observations, result.start_traces, result.fitted_traces):
        ax = axes[channels.index(o.channel)][o.run]
        t = result.runs[o.run].time[o.samples]
        ax.plot(t, o.values, ".", ms=2, color="0.55", label="measured")
        ax.plot(t, before, "--", lw=1.0, color="tab:orange", label="start")
        ax.plot(t, after, "-", lw=1.0, color="tab:blue", label="fitted")
    axes[0][0].legend(fontsize=7, loc="best")
    return fig


def _residual_figure(result: IdentificationResult):
    fig, axes, channels = _grid(result, "residuals after the fit (measured − fitted), with ±2σ of the noise level")
    for o, after in zip(result.observations, result.fitted_traces):
        ax = axes[channels.index(o.channel)][o.run]
        t = result.runs[o.run].time[o.samples]
        ax.fill_between(t, -2 * o.sigma, 2 * o.sigma, color="tab:blue", alpha=0.15, lw=0)
        ax.plot(t, o.values - after, ".", ms=2, color="tab:blue")
        ax.axhline(0.0, color="0.3", lw=0.6)
    return fig
