"""Where a fit's simulation stops following the data, how far the growing horizons may reach, and whether a
finished fit is good enough to trust.

A simulation tracks a run while its weighted residuals (simulated − measured) / σ look like noise: the
mean of their squares over a sliding window of `WINDOW` samples stays below `TRACKING_LIMIT` (noise of the
assumed level gives 1; a window of 12 unit-variance samples exceeds 4 with probability below 1e-5). The
growing horizons of a fit extend to where the current solution still tracks every run (`next_horizon`), so
they never jump to a stretch where the trajectory has already diverged, the false valley of a whole-run fit.

A finished fit is judged by `assess`: with known noise levels the reduced χ² must stay below
`chi2_limit(dof)` (1.5 for more than 200 degrees of freedom: honest noise levels give 1 ± 0.1 there), and
every channel's residuals must be white, their lag-one autocorrelation below `WHITENESS_LIMIT` (white noise
gives 0 ± 1/√n): where the levels were estimated, so that χ² is 1 by construction, this is the only check.
"""

from __future__ import annotations

import math

import numpy as np

from .problem import FitProblem

__all__ = ["WINDOW", "TRACKING_LIMIT", "WHITENESS_LIMIT", "GROWTH", "chi2_limit", "divergence", "next_horizon",
           "assess"]

WINDOW = 12
"""Samples in the sliding window of the tracking test."""

TRACKING_LIMIT = 4.0
"""Mean squared weighted residual over a window above which the simulation no longer follows the run."""

WHITENESS_LIMIT = 0.5
"""Largest lag-one autocorrelation of a channel's residuals in a fit that is trusted (averaged over its runs)."""

GROWTH = 2.0
"""A growing horizon at most doubles from one stage to the next."""


def chi2_limit(dof: int) -> float:
    """The largest reduced χ² of a trusted fit with known noise levels: 1.5, or 1 + 5 standard deviations of
    χ²/dof (√(2/dof)) where that is wider (fewer than 200 degrees of freedom)."""
    return 1.0 + max(0.5, 5.0 * math.sqrt(2.0 / max(dof, 1)))


def _per_sample(problem: FitProblem, r: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per run: the time stamps (s from its start) that have a measured sample and the mean squared weighted
    residual over the channels measured there."""
    sums = [np.zeros(run.time.size) for run in problem.runs]
    counts = [np.zeros(run.time.size) for run in problem.runs]
    offset = 0
    for run_index in range(len(problem.runs)):  # the residual vector is ordered run by run
        for o in (o for o in problem.observations if o.run == run_index):
            part = r[offset:offset + o.samples.size]
            offset += o.samples.size
            np.add.at(sums[o.run], o.samples, part * part)
            np.add.at(counts[o.run], o.samples, 1.0)
    out = []
    for run, s, c in zip(problem.runs, sums, counts):
        seen = c > 0
        out.append(((run.time - run.time[0])[seen], s[seen] / c[seen]))
    return out


def divergence(problem: FitProblem, r: np.ndarray) -> list[float | None]:
    """Per run, the time (s from its start) where the simulation stops following the data: the start of the
    first window whose mean squared weighted residual exceeds `TRACKING_LIMIT`; None where it tracks to the end."""
    out: list[float | None] = []
    for t, sq in _per_sample(problem, r):
        if sq.size < WINDOW:
            out.append(None if sq.mean() <= TRACKING_LIMIT else float(t[0]))
            continue
        window = np.convolve(sq, np.ones(WINDOW) / WINDOW, mode="valid")
        over = np.flatnonzero(window > TRACKING_LIMIT)
        out.append(None if over.size == 0 else float(t[over[0]]))
    return out


def next_horizon(horizon: float, tracked: list[float | None], longest: float) -> float | None:
    """The next stage's horizon (s) after a stage fitted ``horizon`` s and its solution tracks each run up to
    ``tracked`` (None: to its end); None when the next stage is the whole runs.

    The horizon reaches to where every run is still followed, at least a quarter further than this one (so
    the fit makes progress where it does not track yet) and at most `GROWTH` times as far.
    """
    reach = min((t for t in tracked if t is not None), default=math.inf)
    nxt = min(GROWTH * horizon, max(reach, 1.25 * horizon))
    return None if nxt >= longest else nxt


def assess(problem: FitProblem, r: np.ndarray) -> tuple[str | None, dict]:
    """Whether a finished fit can be trusted: None, or a message saying why not (the run and time where the
    model stops following the data); and the figures behind the verdict (for the report)."""
    known = np.concatenate([np.full(o.samples.size, o.sigma_source != "estimated") for o in problem.observations])
    dof_known = int(known.sum()) - len(problem.names) * (known.sum() / max(known.size, 1))
    figures: dict = {"reduced_chi2_known": None, "chi2_limit": None, "lag1_autocorrelation": {}}
    reasons = []
    if known.any():
        dof = max(int(round(dof_known)), 1)
        ratio = float(r[known] @ r[known]) / dof
        limit = chi2_limit(dof)
        figures.update(reduced_chi2_known=ratio, chi2_limit=limit)
        if ratio > limit:
            reasons.append(f"chi2/dof {ratio:.3g} of the channels with known noise levels is above {limit:.3g}")
    offset = 0
    lag: dict[str, list[float]] = {}
    for o in problem.observations:
        part = r[offset:offset + o.samples.size]
        offset += o.samples.size
        if part.size >= 3 * WINDOW:
            d = part - part.mean()
            denom = float(d @ d)
            lag.setdefault(o.channel, []).append(float(d[1:] @ d[:-1]) / denom if denom > 0 else 0.0)
    sources = {o.channel: o.sigma_source for o in problem.observations}
    for c, values in lag.items():
        rho = float(np.mean(values))
        figures["lag1_autocorrelation"][c] = rho
        if rho > WHITENESS_LIMIT:
            how = "estimated" if sources[c] == "estimated" else "known"
            reasons.append(f"the residuals of {c} (noise level {how}) are not white (lag-one autocorrelation "
                           f"{rho:.2f} > {WHITENESS_LIMIT:g})")
    where = divergence(problem, r)
    figures["divergence"] = {run.name: t for run, t in zip(problem.runs, where)}
    if not reasons:
        return None, figures
    first = [(t, run.name) for run, t in zip(problem.runs, where) if t is not None]
    if first:
        t, name = min(first)
        place = f"; the model stops following the data on run {name!r} at t = {t:.3g} s"
    else:
        place = "; the residuals are too large everywhere rather than from some time on"
    return ("the fitted model does not describe the data: " + "; ".join(reasons) + place
            + " (a false valley, a model that misses this robot, or noise levels that are too small)"), figures
