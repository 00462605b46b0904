"""System identification: fit `FluidRollParams` fields (and unknown initial states) to measured runs.

`identify` minimises the weighted sum of squares ½ Σ ((simulated − measured) / σ)² over every
measured sample of every run with ``scipy.optimize.least_squares`` (trust-region reflective,
bounds from `fluidroll_env.physics.params.field_limits`). The simulator is the package's
batched integrator, so a fit sees exactly the robot that the environments step; the problem
(time grid, scaled unknowns, residuals, the Jacobian as one batch of perturbed robots) is
`fluidroll_env.studies.identify.problem.FitProblem`.

Before anything is simulated, parameters that the equations see only through a combination
are refused (`StructurallyUnidentifiable`, `structure`) and the runs' units are checked
(`sanity`). The solves (`solve`) grow the horizons by the fit's own residuals, check that the
solver did not stop short, and try further starts where the result does not describe the data;
`convergence.assess` gives the final verdict. Standard errors come from the converged Jacobian
at the solution, Cov = (JᵀJ)⁻¹ with J the Jacobian of the weighted residuals: honest when the
noise levels σ are right and the model fits. A
channel whose σ is not given gets it estimated from the fit's residuals (and the fit is
repeated with it until it settles). Directions of the columns-normalised Jacobian with a
relative singular value below `SINGULAR_TOLERANCE` are combinations of parameters that the
data cannot tell apart: the parameters in them are reported as unidentifiable, their
standard errors as unreliable (None), and a warning names them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ...physics.params import MODEL_SWITCHES, FluidRollParams
from ...physics.settings import IntegratorSettings
from ...util.progress import progress_bar
from .convergence import assess
from .measurements import CHANNELS, Run, load_runs
from .problem import FITTABLE_INITIAL, FitProblem, IdentificationError, Observation
from .sanity import check_magnitudes, check_scales
from .solve import AUTO_FIRST_HORIZON, Attempt, fit_attempt, score, starting_points
from .structure import StructuralGroup, structural_groups

__all__ = ["identify", "IdentificationResult", "StructurallyUnidentifiable", "SINGULAR_TOLERANCE",
           "CORRELATION_WARNING", "DEFAULT_HORIZONS", "DEFAULT_STARTS"]

SINGULAR_TOLERANCE = 1e-4
"""A direction whose singular value, relative to the largest, of the column-normalised weighted Jacobian is
below this cannot be told apart by the data."""

DEFAULT_HORIZONS = "auto"
"""The growing horizons of a fit: "auto" starts with the first eighth of the longest run and then reaches
as far as the current solution still follows every run (at most twice as far; `convergence.next_horizon`);
a trajectory's opening depends on the parameters almost linearly, so each short fit starts the next one in
the basin of the true minimum (a whole 4 s run fitted at once from a poor start can settle in a false
valley). Increasing fractions of the longest run instead fix the stages; ``()`` fits the whole runs at once."""

DEFAULT_STARTS = 3
"""Further starting points tried when the first start's result does not describe the data."""


class StructurallyUnidentifiable(IdentificationError):
    """Fitted parameters that the equations see only through a combination: refused before any fit."""

    def __init__(self, groups: list[StructuralGroup]):
        self.groups = groups
        parts = [f"{' and '.join(g.names)} enter the model only through {g.description}"
                 if len(g.names) > 1 else g.description for g in groups]
        super().__init__("cannot fit these together, no data can tell them apart: " + "; ".join(parts)
                         + ". Fit one parameter of each combination and fix the others at values you trust "
                         "(docs/identify.md, Identifiability)")

CORRELATION_WARNING = 0.99
"""Identifiable parameters correlated beyond this (in absolute value) get a warning."""


@dataclass
class IdentificationResult:
    """What `identify` found. Arrays are indexed like ``names``, the fitted unknowns.

    Attributes:
        names: the fitted unknowns: `FluidRollParams` fields, then ``initial_<key>[<run>]`` entries.
        start, estimate: their starting and fitted values (the field's unit).
        standard_error: 1-σ standard errors (None where unreliable: unidentifiable unknowns).
        correlation: correlation matrix of the estimates (None entries where unreliable).
        covariance: (n, n) covariance matrix of the estimates (NaN in the rows and columns of unreliable ones).
        reliable: whether each standard error can be trusted (identifiable, not at a bound).
        at_bound: whether the estimate lies on a bound of its validity interval.
        unidentifiable: groups of unknowns that the data cannot tell apart.
        singular_values: singular values of the column-normalised weighted Jacobian, relative to the largest.
        params, start_params: the fitted and the starting `FluidRollParams`.
        initial_states: per run, the (7,) initial state used at the solution.
        runs: the measured runs; observations: their channels as fitted (with the noise levels).
        start_traces, fitted_traces: per observation, the simulated channel at its samples.
        cost_start, cost: ½ Σ r² at the start and at the solution (weighted residuals r).
        chi2: per channel, Σ r² over its samples at the solution, with the number of samples.
        nfev, njev: residual and Jacobian evaluations; seconds: the fit's wall-clock time.
        stages: the solves in order: ``{"horizon_s", "cost", "evaluations"}`` (growing horizons, then the
            whole runs, once per round of noise-level estimates).
        message, success: least_squares' verdict; warnings: what the caller should know.
        verdict: None when the fitted model describes the data, else why not (`convergence.assess`: χ²/dof
            far above 1 or residuals that are not white, with the run and time where the model stops
            following the data); quality: the figures behind it (and the number of starts tried).
    """

    names: list[str]
    start: np.ndarray
    estimate: np.ndarray
    standard_error: list
    correlation: list
    covariance: np.ndarray
    reliable: np.ndarray
    at_bound: np.ndarray
    unidentifiable: list[list[str]]
    singular_values: np.ndarray
    params: FluidRollParams
    start_params: FluidRollParams
    initial_states: list[np.ndarray]
    runs: list[Run]
    observations: list[Observation]
    start_traces: list[np.ndarray]
    fitted_traces: list[np.ndarray]
    cost_start: float
    cost: float
    chi2: dict
    nfev: int
    njev: int
    seconds: float
    message: str
    success: bool
    warnings: list[str] = field(default_factory=list)
    stages: list[dict] = field(default_factory=list)
    verdict: str | None = None
    quality: dict = field(default_factory=dict)

    @property
    def fitted_params(self) -> list[str]:
        """The `FluidRollParams` fields that were fitted."""
        return [n for n in self.names if not n.startswith("initial_")]

    @property
    def samples(self) -> int:
        """Number of measured samples fitted (all channels, all runs)."""
        return int(sum(o.samples.size for o in self.observations))

    @property
    def dof(self) -> int:
        """Degrees of freedom of the residuals: samples less fitted unknowns."""
        return self.samples - len(self.names)


def _check_request(params: FluidRollParams, fit: Sequence[str], fit_initial: Sequence[str],
                   sigma: Mapping[str, float]) -> None:
    numeric = [n for n in FluidRollParams.field_names() if n not in MODEL_SWITCHES]
    for name in fit:
        if name not in numeric:
            raise IdentificationError(f"cannot fit {name!r}: not a numeric FluidRollParams field; fields: "
                                      f"{', '.join(numeric)}")
    duplicates = sorted({n for n in fit if list(fit).count(n) > 1})
    if duplicates:
        raise IdentificationError(f"parameters named twice in fit: {duplicates}")
    for key in fit_initial:
        if key not in FITTABLE_INITIAL:
            raise IdentificationError(f"cannot fit initial {key!r}; initial state entries that can be fitted: "
                                      f"{', '.join(FITTABLE_INITIAL)}")
    if not fit and not fit_initial:
        raise IdentificationError("nothing to fit: name at least one parameter (or initial state entry)")
    for c, s in sigma.items():
        if c not in CHANNELS:
            raise IdentificationError(f"sigma for unknown channel {c!r}; channels: {', '.join(CHANNELS)}")
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (math.isfinite(s) and s > 0):
            raise IdentificationError(f"sigma of {c} must be a finite number > 0, got {s!r}")


def identify(runs: Sequence, fit: Sequence[str], *, params=None, fit_initial: Sequence[str] = (),
             sigma: Mapping[str, float] | None = None, integrator=None, max_step: float | None = None,
             horizons: str | Sequence[float] = DEFAULT_HORIZONS, max_nfev: int = 200, sigma_rounds: int = 4,
             starts: int = DEFAULT_STARTS, progress: bool = False) -> IdentificationResult:
    """Fit the `FluidRollParams` fields ``fit`` (and initial states) to measured runs by weighted least squares.

    Args:
        runs: measurement file paths (see `fluidroll_env.studies.identify.measurements`) and/or `Run` values.
        fit: the fields to estimate, e.g. ``["drag_coefficient", "screw_efficiency"]``; the others stay
            at ``params``' values.
        params: the starting and fixed parameters: a `FluidRollParams`, a mapping of field overrides or
            a parameter file's path (default: Table I).
        fit_initial: initial state entries (`FITTABLE_INITIAL`) to estimate for every run; the others
            are the run's ``initial_*`` values or the rest state.
        sigma: noise standard deviation by channel (its unit) for channels whose files give none;
            channels with neither get it estimated from the residuals.
        integrator: `IntegratorSettings` (or a method name, or a dict of its fields) of the simulation.
        max_step: longest time step (s) accepted between two samples (default: 3 × the median step).
        horizons: "auto" (grown by the fit's residuals, `DEFAULT_HORIZONS`), or fit first these opening
            fractions of the runs (of the longest run's duration), each solution starting the next, then
            the whole runs; ``()`` fits the whole runs at once.
        max_nfev: most residual evaluations of one least-squares solve.
        sigma_rounds: most solves while estimated noise levels are still changing (by more than 5 %).
        starts: further starting points tried (`solve.starting_points`) while the result does not describe
            the data (`convergence.assess`); the best of them is kept.
        progress: show a progress bar of the evaluations (with the cost) on stderr.

    Returns:
        An `IdentificationResult`: estimates, standard errors, correlations, identifiability, and
        ``verdict``: None, or why the fitted model does not describe the data.

    Raises:
        StructurallyUnidentifiable: fitted parameters that the equations see only through a
            combination (named in the message), before any simulation.
        ValueError: a bad request or measurement file (one line naming it), a certain unit mistake,
            or a simulation that fails at the starting point.
    """
    t0 = time.perf_counter()
    try:
        import scipy.optimize  # noqa: F401
    except ImportError:
        raise IdentificationError("system identification needs scipy: pip install 'fluidroll_env[identify]'") from None
    base = FluidRollParams.coerce(params)
    sigma = dict(sigma or {})
    for what, names in (("fit", fit), ("fit_initial", fit_initial)):
        if isinstance(names, str):
            raise IdentificationError(f"{what} must be a list of names, got the string {names!r}")
    fit, fit_initial = list(fit), list(fit_initial)
    _check_request(base, fit, fit_initial, sigma)
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, int) or max_nfev < 1:
        raise IdentificationError(f"max_nfev must be a positive integer, got {max_nfev!r}")
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 0:
        raise IdentificationError(f"starts must be a non-negative integer, got {starts!r}")
    groups = structural_groups(base, fit)
    if groups:
        raise StructurallyUnidentifiable(groups)
    horizons = _check_horizons(horizons)
    run_list = load_runs(runs, max_step)
    warnings_out = check_scales(run_list, base)
    integrator = IntegratorSettings.coerce(integrator or "auto")
    problem = FitProblem(run_list, base, fit, fit_initial, sigma, integrator)
    if problem.size <= len(problem.names):
        raise IdentificationError(f"{problem.size} measured samples cannot determine {len(problem.names)} unknowns")
    u0 = problem.start / problem.scale
    failed = problem.failed_runs(u0)
    if failed:
        raise IdentificationError(f"the simulation fails at the starting parameters on run(s) {failed}")
    start_traces = problem.channel_traces(u0)
    warnings_out += check_magnitudes(problem.observations, start_traces)
    counts = {"nfev": 0, "njev": 0}
    longest = max(r.duration for r in run_list)

    def heads(seconds: float, levels: Mapping[str, float]) -> FitProblem:
        return FitProblem([r.head(seconds) for r in run_list], base, fit, fit_initial, {**levels, **sigma}, integrator)

    def attempt(start: np.ndarray, first: float = AUTO_FIRST_HORIZON) -> tuple[Attempt, str | None, dict]:
        a = fit_attempt(problem, heads, start, horizons, longest, max_nfev, sigma_rounds, bar, counts,
                        lambda prob, x: _update_sigma(prob, x, [o for o in prob.observations
                                                                if o.sigma_source == "estimated"]), first)
        verdict, figures = assess(problem, problem.residuals(a.u))
        return a, verdict, figures

    bar = progress_bar(None, "identify", progress, unit="eval")
    try:
        best, verdict, quality = attempt(u0)
        tried = 1
        if verdict is not None and starts:
            best_score = score(problem, problem.residuals(best.u))
            for start, first in starting_points(problem, u0, starts):
                bar.set_description(f"identify, start {tried + 1}")
                candidate, cand_verdict, cand_quality = attempt(start, first)
                tried += 1
                cand_score = score(problem, problem.residuals(candidate.u))
                if cand_score < best_score:
                    best, verdict, quality, best_score = candidate, cand_verdict, cand_quality, cand_score
                if verdict is None:
                    break
            for o, level in zip(problem.observations, best.sigma):
                o.sigma = level
            verdict, quality = assess(problem, problem.residuals(best.u))
    finally:
        bar.close()
    u = best.u
    r = problem.residuals(u)
    start_residuals = problem.residuals(u0)  # with the final noise levels, comparable with r
    jac = problem.jacobian(u)  # steps set by the polish's Jacobian at this point: the converged one
    result = _result(problem, u, r, start_residuals, jac, start_traces, best.solution, counts)
    result.warnings[:0] = warnings_out + best.warnings
    quality["starts"] = tried
    if verdict is not None:
        result.warnings.append(verdict)
    result.verdict, result.quality = verdict, quality
    result.stages = best.stages
    result.seconds = time.perf_counter() - t0
    return result


def _check_horizons(horizons) -> str | tuple[float, ...]:
    if isinstance(horizons, str) and horizons == "auto":
        return horizons
    if isinstance(horizons, str):
        raise IdentificationError(f"horizons must be 'auto' or fractions in (0, 1), got {horizons!r}")
    try:
        values = tuple(float(h) for h in (horizons or ()))
    except (TypeError, ValueError):
        raise IdentificationError(f"horizons must be fractions in (0, 1), got {horizons!r}") from None
    if not all(0 < h < 1 for h in values) or list(values) != sorted(values):
        raise IdentificationError(f"horizons must be increasing fractions in (0, 1), got {list(values)}")
    return values


def _update_sigma(problem: FitProblem, u: np.ndarray, estimated: list[Observation]) -> bool:
    """Set the estimated noise levels (one per channel) from the residuals at ``u``; True if one moved by > 5 %."""
    traces = problem.channel_traces(u)
    by_channel: dict[str, list[tuple[Observation, np.ndarray]]] = {}
    for o, t in zip(problem.observations, traces):
        if o.sigma_source == "estimated":
            by_channel.setdefault(o.channel, []).append((o, t - o.values))
    share = len(problem.names) / problem.size  # unknowns charged to each sample
    moved = False
    for pairs in by_channel.values():
        count = sum(o.samples.size for o, _ in pairs)
        sum_sq = sum(float(d @ d) for _, d in pairs)
        new = math.sqrt(sum_sq / max(count * (1.0 - share), 1.0))
        new = max(new, 1e-12 * max(float(np.max(np.abs(o.values))) for o, _ in pairs) + 1e-300)
        old = float(pairs[0][0].sigma[0])
        moved |= abs(new - old) > 0.05 * old
        for o, _ in pairs:
            o.sigma = np.full(o.samples.size, new)
    return moved


def _result(problem, u, r, r0, jac, start_traces, solution, counts) -> IdentificationResult:
    names = problem.names
    n = len(names)
    scale = problem.scale
    params, states = problem.point(u)
    warnings_out: list[str] = []
    # Identifiability: SVD of the weighted Jacobian with unit-norm columns.
    norms = np.linalg.norm(jac, axis=0)
    dead = norms <= 1e-12 * max(float(norms.max()), 1e-300)
    safe = np.where(dead, 1.0, norms)
    _, s, vt = np.linalg.svd(jac / safe, full_matrices=False)
    relative = s / s[0] if s.size and s[0] > 0 else np.zeros_like(s)
    flat = [k for k in range(s.size) if relative[k] < SINGULAR_TOLERANCE]
    unreliable = dead.copy()
    groups: list[list[str]] = []
    for k in flat:
        members = [j for j in range(n) if abs(vt[k, j]) > 0.1 and not dead[j]]
        for j in members:
            unreliable[j] = True
        if members:
            groups.append([names[j] for j in members])
    for j in np.flatnonzero(dead):
        groups.append([names[j]])
    groups = _merge_groups(groups)
    # Covariance of the normalised coordinates from the identifiable directions (a pseudo-inverse).
    keep = relative >= SINGULAR_TOLERANCE
    cov_n = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    cov_u = cov_n / np.outer(safe, safe)
    cov = cov_u * np.outer(scale, scale)
    variance = np.diag(cov).copy()
    at_bound = (np.isclose(u, problem.lower, rtol=0, atol=1e-7 * np.maximum(1, np.abs(u)))
                | np.isclose(u, problem.upper, rtol=0, atol=1e-7 * np.maximum(1, np.abs(u))))
    reliable = ~unreliable & ~at_bound & (variance > 0)
    se = [float(math.sqrt(v)) if ok else None for v, ok in zip(variance, reliable)]
    corr: list[list] = []
    for a in range(n):
        row = []
        for b in range(n):
            ok = reliable[a] and reliable[b]
            row.append(float(cov[a, b] / math.sqrt(variance[a] * variance[b])) if ok else None)
        corr.append(row)
    estimate = u * scale
    for group in groups:
        if len(group) == 1:
            warnings_out.append(f"{group[0]} does not change the measured channels: the data cannot determine it; "
                                "its standard error is unreliable")
        else:
            warnings_out.append(f"the data cannot tell apart {', '.join(group)}: they change the measured "
                                "channels only in a combination; fix all but one of them (their estimates are one "
                                "point of a valley and their standard errors are unreliable)")
    for j in np.flatnonzero(at_bound):
        warnings_out.append(f"{names[j]} = {estimate[j]:.6g} lies on its validity limit; its standard error is "
                            "unreliable")
    for a in range(n):
        for b in range(a + 1, n):
            if corr[a][b] is not None and abs(corr[a][b]) > CORRELATION_WARNING:
                warnings_out.append(f"{names[a]} and {names[b]} are strongly correlated (ρ = {corr[a][b]:+.4f}): "
                                    "the data determine mainly a combination of them")
    chi2 = {}
    offset = 0
    for o in problem.observations:
        part = r[offset:offset + o.samples.size]
        offset += o.samples.size
        entry = chi2.setdefault(o.channel, {"chi2": 0.0, "samples": 0, "sigma_source": o.sigma_source})
        entry["chi2"] += float(part @ part)
        entry["samples"] += int(o.samples.size)
    for c, entry in chi2.items():
        ratio = entry["chi2"] / max(entry["samples"], 1)
        entry["reduced"] = ratio
        if entry["sigma_source"] != "estimated" and entry["samples"] > 20 and not 0.5 < ratio < 2.0:
            warnings_out.append(f"the residuals of {c} are {math.sqrt(ratio):.3g} times its given noise level: "
                                + ("the model misses these data or the noise level is too small; the standard "
                                   "errors are too small" if ratio > 1 else "the noise level given is too large; "
                                   "the standard errors are too large"))
    if not solution.success:
        warnings_out.append(f"the least-squares solver stopped without converging: {solution.message}")
    return IdentificationResult(
        names=names, start=problem.start.copy(), estimate=estimate, standard_error=se, correlation=corr,
        covariance=np.where(np.outer(reliable, reliable), cov, np.nan),
        reliable=reliable, at_bound=at_bound, unidentifiable=groups, singular_values=relative, params=params,
        start_params=problem.base, initial_states=states, runs=problem.runs, observations=problem.observations,
        start_traces=start_traces, fitted_traces=problem.channel_traces(u), cost_start=0.5 * float(r0 @ r0),
        cost=0.5 * float(r @ r), chi2=chi2, nfev=counts["nfev"], njev=counts["njev"], seconds=0.0,
        message=str(solution.message), success=bool(solution.success), warnings=warnings_out,
    )


def _merge_groups(groups: list[list[str]]) -> list[list[str]]:
    """Groups that share a member, merged (order of first appearance kept)."""
    merged: list[list[str]] = []
    for g in groups:
        overlapping = [m for m in merged if set(m) & set(g)]
        combined = [*(x for m in overlapping for x in m), *g]
        merged = [m for m in merged if m not in overlapping]
        merged.append(list(dict.fromkeys(combined)))
    return merged
