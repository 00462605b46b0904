"""The statistics of a multi-seed benchmark, as Agarwal et al. (2021) recommend, computed with SciPy.

Each figure is a statistic over training seeds with a 95 % percentile bootstrap interval
(``scipy.stats.bootstrap``, resampling the seeds; two groups, as in a probability of
improvement, are resampled independently). The estimators are those of the paper and of its
library rliable: the interquartile mean is ``scipy.stats.trim_mean`` cutting 25 % at each end;
the probability of improvement P(X > Y) is the Mann-Whitney U statistic over all pairs of runs
divided by their number (ties count one half); with one task, rliable's stratified bootstrap is
this bootstrap over runs. A controller without training seeds (``pd``, ``const:best``) is a
single run. Every bootstrap draws from its own fixed generator, so a report is reproducible.

Reading the verdicts: "A beats B" only when the interval of P(A > B) lies above 0.5 (and "B beats
A" when it lies below); otherwise they tie, whatever the point estimate says. Likewise a mean
difference is "higher" or "lower" only when its interval excludes 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CONFIDENCE", "THRESHOLDS", "CURVE_REPS", "iqm", "score_summary", "probability_of_improvement",
           "mean_difference", "sample_efficiency", "performance_profiles", "time_to_threshold",
           "probability_verdict"]

CONFIDENCE = 0.95
"""Coverage of every interval."""
THRESHOLDS = (0.9, 0.95, 0.99)
"""Normalised scores whose first crossing during training is timed."""
CURVE_REPS = 2_000
"""Bootstrap resamples of each point of the sample-efficiency curves and the performance profiles."""


def iqm(x, axis=-1):
    """The interquartile mean: the mean of the middle 50 % (``scipy.stats.trim_mean``, 25 % cut at each end)."""
    from scipy.stats import trim_mean

    return trim_mean(x, 0.25, axis=axis)


def _interval(samples, statistic, reps: int, seed: int) -> list[float]:
    """The percentile bootstrap interval of ``statistic`` (vectorised, keyword ``axis``) over ``samples``.

    A sample of one run, or of equal values, has nothing to resample and is held fixed.
    """
    from scipy.stats import bootstrap

    samples = tuple(np.asarray(s, dtype=float) for s in samples)
    point = float(statistic(*samples, axis=-1))
    free = [i for i, s in enumerate(samples) if s.size > 1 and np.ptp(s) > 0]
    if not free:
        return [point, point]

    def resampled(*drawn, axis=-1):
        full = list(samples)
        for i, d in zip(free, drawn):
            full[i] = d
        shape = np.broadcast_shapes(*(d.shape[:-1] for d in drawn))
        full = [np.broadcast_to(f, (*shape, f.shape[-1])) for f in full]
        return statistic(*full, axis=-1)

    result = bootstrap([samples[i] for i in free], resampled, n_resamples=reps, confidence_level=CONFIDENCE,
                       method="percentile", vectorized=True, paired=False, rng=np.random.default_rng(seed))
    low, high = result.confidence_interval
    return [float(min(low, point)), float(max(high, point))]


def score_summary(values, reps: int, seed: int = 0) -> dict:
    """IQM, mean and median over runs (``values``: one score per training seed), each with its interval;
    the std (ddof = 1) and the number of runs."""
    x = np.asarray(values, dtype=float)
    out = {"n": int(x.size), "std": float(np.std(x, ddof=1)) if x.size > 1 else None}
    for i, (name, statistic) in enumerate((("iqm", iqm), ("mean", np.mean), ("median", np.median))):
        out[name] = float(statistic(x, axis=-1))
        out[f"{name}_ci"] = _interval((x,), statistic, reps, seed + i)
    return out


def _improvement(x, y, axis=-1):
    """P(X > Y) + ½ P(X = Y) over all pairs of runs (vectorised over leading axes)."""
    x = np.moveaxis(np.asarray(x), axis, -1)[..., :, None]
    y = np.moveaxis(np.asarray(y), axis, -1)[..., None, :]
    return (x > y).mean(axis=(-2, -1)) + 0.5 * (x == y).mean(axis=(-2, -1))


def probability_verdict(low: float, high: float) -> str:
    """"better" if the interval of P(X > Y) lies above 0.5, "worse" if below, else "tie"."""
    return "better" if low > 0.5 else "worse" if high < 0.5 else "tie"


def probability_of_improvement(x, y, reps: int, seed: int = 0) -> dict:
    """P(X > Y), the chance that a run of X scores above a run of Y, with its interval and verdict.

    ``x`` and ``y``: one score per run (a controller without training seeds: one value).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    low, high = _interval((x, y), _improvement, reps, seed)
    return {"probability": float(_improvement(x, y)), "ci": [low, high], "verdict": probability_verdict(low, high)}


def mean_difference(differences, reps: int, seed: int = 0) -> dict:
    """The mean of paired differences (one per training seed) with its interval; "higher", "lower" or "tie"."""
    d = np.asarray(differences, dtype=float)
    low, high = _interval((d,), np.mean, reps, seed)
    verdict = "higher" if low > 0 else "lower" if high < 0 else "tie"
    return {"mean": float(d.mean()), "ci": [low, high], "verdict": verdict}


def sample_efficiency(scores, reps: int = CURVE_REPS, seed: int = 0) -> dict:
    """IQM over runs at each evaluation, with its interval; ``scores`` is (runs, evaluations)."""
    s = np.asarray(scores, dtype=float)
    points = [float(iqm(s[:, f])) for f in range(s.shape[1])]
    intervals = [_interval((s[:, f],), iqm, reps, seed + f) for f in range(s.shape[1])]
    return {"iqm": points, "ci_low": [i[0] for i in intervals], "ci_high": [i[1] for i in intervals]}


def performance_profiles(scores: dict, taus, reps: int = CURVE_REPS, seed: int = 0) -> dict:
    """For each name of ``scores``: the fraction of its runs scoring above each τ of ``taus``, with intervals
    (the score distribution of Agarwal et al.)."""
    taus = np.asarray(taus, dtype=float)
    out = {}
    for name, values in scores.items():
        x = np.asarray(values, dtype=float)
        fraction, low, high = [], [], []
        for k, tau in enumerate(taus):
            def above(v, axis=-1, tau=tau):
                return np.mean(v > tau, axis=axis)

            fraction.append(float(above(x)))
            interval = _interval((x,), above, reps, seed + k)
            low.append(interval[0])
            high.append(interval[1])
        out[name] = {"fraction": fraction, "ci_low": low, "ci_high": high}
    return out


def time_to_threshold(scores, seconds, timesteps, threshold: float, cpu_seconds=None,
                      training_seconds=None) -> dict | None:
    """The first evaluation whose normalised score reaches ``threshold``, or None:
    ``{"seconds", "timesteps", "cpu_seconds", "training_seconds"}`` (wall-clock and CPU seconds of the
    training process since it started, and the wall-clock seconds of training alone, the evaluations
    left out; the last two None where not recorded)."""
    none = [None] * len(scores)
    cpu = none if cpu_seconds is None else cpu_seconds
    training = none if training_seconds is None else training_seconds
    for score, s, t, c, w in zip(scores, seconds, timesteps, cpu, training):
        if score is not None and score >= threshold:
            return {"seconds": float(s), "timesteps": int(t), "cpu_seconds": None if c is None else float(c),
                    "training_seconds": None if w is None else float(w)}
    return None
