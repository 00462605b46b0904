"""The solves of a fit: growing horizons set by the fit's own residuals, noise-level rounds, a Gauss–Newton
check that the solver did not stop short, and more starts where the result is poor.

`fit_attempt` runs one start to the end: the runs' openings first (each solution starting the next, the
next horizon reaching to where the current solution still follows every run, `convergence.next_horizon`),
then the whole runs (repeated while estimated noise levels move), then `polish`. `starting_points` are the
further starts that `identify` tries when `convergence.assess` finds the first result poor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .convergence import divergence, next_horizon
from .problem import DEFAULT_SIGMA, FitProblem

__all__ = ["AUTO_FIRST_HORIZON", "POLISH_DECREASE", "START_SPREAD", "STAGE_RANGE", "Attempt", "fit_attempt", "solve",
           "polish", "starting_points", "score"]

AUTO_FIRST_HORIZON = 0.125
"""The first horizon of the automatic schedule, as a fraction of the longest run."""

POLISH_DECREASE = 0.05
"""A Gauss–Newton step from a solver's result that would lower the cost by more than this (cost units,
½ Σ r²) means the solver stopped short: it is restarted from there."""

START_SPREAD = 0.25
"""Relative spread (one standard deviation) of the further starting points around the first."""

STAGE_RANGE = 2.0
"""How far a growing-horizon stage may move a parameter from the start, in units of max(1, |start|) of the
fitted coordinates (between −1 and 3 times its starting value; initial states are free): a short opening
determines some directions poorly, and a fit of it must not wander along them to where the whole runs cannot
come back from (a rod friction of 10⁴). The whole-run solves have only the validity limits."""


@dataclass
class Attempt:
    """The result of one start: the solution, the solver's last verdict, the stages and the noise levels."""

    u: np.ndarray
    solution: object
    stages: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    sigma: list[np.ndarray] = field(default_factory=list)


def solve(problem: FitProblem, u: np.ndarray, max_nfev: int, bar, counts: dict, box=None):
    """One trust-region least-squares solve of ``problem`` from ``u``, counting evaluations on ``bar``, within
    the validity limits (and the ``(lower, upper)`` of ``box`` where given)."""
    from scipy.optimize import least_squares

    lower, upper = problem.lower, problem.upper
    if box is not None:
        lower, upper = np.maximum(lower, box[0]), np.minimum(upper, box[1])

    def fun(x):
        r = problem.residuals(x)
        counts["nfev"] += 1
        bar.update(1)
        bar.set_postfix_str(f"cost {0.5 * float(r @ r):.6g}")
        return r

    def jac(x):
        counts["njev"] += 1
        return problem.jacobian(x)

    return least_squares(fun, np.clip(u, lower, upper), jac=jac, bounds=(lower, upper),
                         method="trf", x_scale=1.0, max_nfev=max_nfev, ftol=1e-10, xtol=1e-10, gtol=1e-10)


def polish(problem: FitProblem, u: np.ndarray, solution, max_nfev: int, bar, counts: dict, rounds: int = 3):
    """Restart the solver while a Gauss–Newton step from its result, taken with the accurate Jacobian, would
    still lower the cost by more than `POLISH_DECREASE`; returns the final (u, solution)."""
    for _ in range(rounds):
        r = problem.residuals(u)
        jac = problem.jacobian(u)
        counts["njev"] += 1
        step = np.linalg.lstsq(jac, -r, rcond=1e-10)[0]
        inside = np.clip(u + step, problem.lower, problem.upper) - u
        predicted = 0.5 * float(r @ r) - 0.5 * float(np.sum((r + jac @ inside) ** 2))
        if predicted <= POLISH_DECREASE:
            break
        again = solve(problem, u, max_nfev, bar, counts)
        if again.cost >= 0.5 * float(r @ r):
            break
        u, solution = again.x, again
    return u, solution


def _rms_levels(problem: FitProblem, u: np.ndarray, channels: set[str]) -> dict[str, float]:
    """Each channel's RMS residual at ``u`` (charging each sample its share of the unknowns)."""
    traces = problem.channel_traces(u)
    share = len(problem.names) / problem.size
    sums: dict[str, list[float]] = {}
    for o, t in zip(problem.observations, traces):
        if o.channel in channels:
            d = t - o.values
            entry = sums.setdefault(o.channel, [0.0, 0.0])
            entry[0] += float(d @ d)
            entry[1] += o.samples.size
    return {c: max(math.sqrt(s / max(n * (1.0 - share), 1.0)), 1e-300) for c, (s, n) in sums.items()}


def _set_levels(problem: FitProblem, levels: Mapping[str, float]) -> None:
    for o in problem.observations:
        if o.sigma_source == "estimated" and o.channel in levels:
            o.sigma = np.full(o.samples.size, levels[o.channel])


def fit_attempt(problem: FitProblem, heads, u0: np.ndarray, horizons, longest: float, max_nfev: int,
                sigma_rounds: int, bar, counts: dict, update_sigma, first: float = AUTO_FIRST_HORIZON) -> Attempt:
    """One start to the end: growing horizons, the whole runs (with noise-level rounds), then `polish`.

    ``heads(seconds, levels)`` builds the problem of the runs' first ``seconds`` with the estimated noise
    levels ``levels``; ``horizons`` is "auto" (grown by the residuals) or increasing fractions of ``longest``;
    ``update_sigma(problem, u)`` re-estimates the levels of ``problem`` and says whether one moved; ``first``
    is the first horizon of the "auto" schedule (a fraction of ``longest``).
    """
    estimated = {o.channel for o in problem.observations if o.sigma_source == "estimated"}
    levels = {c: DEFAULT_SIGMA[c] for c in estimated}
    _set_levels(problem, levels)
    attempt = Attempt(u=u0, solution=None)
    u = u0
    reach = STAGE_RANGE * np.maximum(1.0, np.abs(u0))
    reach[len(problem.param_names):] = np.inf  # initial states: the data's opening sets them well
    box = (u0 - reach, u0 + reach)

    def stage(seconds: float) -> None:
        nonlocal u
        head = heads(seconds, levels)
        if head.size <= len(head.names):
            return
        bar.set_description(f"identify, first {seconds:.3g} s")
        solution = solve(head, u, max_nfev, bar, counts, box)
        u = solution.x
        attempt.stages.append({"horizon_s": seconds, "cost": float(solution.cost), "evaluations": int(solution.nfev)})
        if estimated:
            levels.update(_rms_levels(head, u, estimated))
            _set_levels(problem, levels)

    if horizons == "auto":
        seconds = first * longest
        while seconds is not None:
            stage(seconds)
            tracked = divergence(problem, problem.residuals(u))
            if attempt.stages:
                attempt.stages[-1]["tracked_s"] = _reach(tracked)
            seconds = next_horizon(seconds, tracked, longest)
    else:
        for fraction in horizons:
            stage(fraction * longest)
    bar.set_description("identify, whole runs")
    for _ in range(max(1, sigma_rounds if estimated else 1)):
        solution = solve(problem, u, max_nfev, bar, counts)
        u = solution.x
        attempt.stages.append({"horizon_s": longest, "cost": float(solution.cost), "evaluations": int(solution.nfev)})
        if not estimated or not update_sigma(problem, u):
            break
    else:
        attempt.warnings.append("the estimated noise levels were still changing after the last round of fits")
    u, solution = polish(problem, u, solution, max_nfev, bar, counts)
    attempt.u, attempt.solution = u, solution
    attempt.sigma = [o.sigma.copy() for o in problem.observations]
    return attempt


def _reach(tracked: Sequence[float | None]) -> float | None:
    times = [t for t in tracked if t is not None]
    return min(times) if times else None


def score(problem: FitProblem, r: np.ndarray) -> float:
    """−2 log-likelihood up to a constant, comparable between starts whose estimated noise levels differ:
    Σ r² over the samples with known noise, plus n log σ² for each channel whose level was estimated."""
    total = 0.0
    offset = 0
    for o in problem.observations:
        part = r[offset:offset + o.samples.size]
        offset += o.samples.size
        if o.sigma_source == "estimated":
            total += o.samples.size * 2.0 * math.log(float(o.sigma[0]))
        else:
            total += float(part @ part)
    return total


def starting_points(problem: FitProblem, u0: np.ndarray, count: int, seed: int = 0) -> list[tuple[np.ndarray, float]]:
    """``count`` further starts, each a point and the first horizon of its "auto" schedule (a fraction of the
    longest run). They alternate: the first start with the first horizon halved again and again (an opening
    that ends before the first stroke reversal or circulation pins the parameters down better), and the first
    start's coordinates spread by `START_SPREAD` (relative; absolute for coordinates at 0), drawn from a fixed
    seed and kept inside the bounds, with the usual first horizon. Spread points where a run fails are skipped."""
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, float]] = []
    shorter = AUTO_FIRST_HORIZON
    for _ in range(4 * count):
        if len(out) == count:
            break
        if len(out) % 2 == 0:
            shorter /= 2.0
            out.append((u0.copy(), shorter))
            continue
        z = np.clip(rng.standard_normal(u0.size), -2.0, 2.0)
        u = u0 + START_SPREAD * z * np.maximum(np.abs(u0), 1.0)
        span = problem.upper - problem.lower
        margin = np.where(np.isfinite(span), 1e-3 * span, 0.0)
        u = np.clip(u, problem.lower + margin, problem.upper - margin)
        if not problem.failed_runs(u):
            out.append((u, AUTO_FIRST_HORIZON))
    return out

