"""Reproduce Section V of the paper: its two simulation cases, Figs. 4–7, the critical torque and its claims.

Run ``python -m fluidroll_env.paper --out paper-figures/`` (or the ``fluidroll-paper`` console
script). Every run goes through ``gym.make("FluidRoll-v0")`` with no start noise and a zero-order
hold of the motor torque at the environment's control step:

* case 1: constant motor torques T_m (mN·m) from the rest state, 4 s (the paper's Figs. 4 and 5);
* case 2: T_m = 0.3 e^(−t/4) mN·m, t the time at the start of each control step, from the rest
  state but with an initial carrier rate θ̇(0) (rad/s) (Figs. 6 and 7);
* a scan of the distance rolled in 4 s against constant torque, and the critical torque (the
  largest constant torque whose run from rest never takes the core over the top of the pipe
  within 4 s) found by bisection.

It writes ``fig4.png``, ``fig5.png``, ``fig6.png``, ``fig7.png``, ``critical.png``,
``results.json`` (every run's figures, the critical torque and each of the paper's claims,
measured from the runs, with whether this model reproduces it) and ``claims.md`` (the claims
as a Markdown table). Every file is written atomically.

The same study is a design tool: ``--params core_mass=0.3`` (any `FluidRollParams` field) shows
how the critical torque and the distance move with the design; the Python API is
`run_study`, `find_critical_torque`, `run_constant_torque` and `run_exponential_torque`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from .atomic import atomic_save, check_output_folder, write_json, write_text
from .controllers import ConstantTorque, PaperExponential
from .params import FluidRollParams
from .progress import progress_bar
from .rollout import Trajectory, run_episode
from .simulator import MAX_START_RATE, as_params

__all__ = [
    "PAPER_TORQUES_MNM",
    "PAPER_INITIAL_RATES",
    "CriticalTorque",
    "Run",
    "StudyRuns",
    "run_study",
    "simulate_study",
    "study_results",
    "write_outputs",
    "find_critical_torque",
    "run_constant_torque",
    "run_exponential_torque",
    "first_top_pass_time",
    "summarize",
    "claims_markdown",
    "parse_params",
    "main",
]

PAPER_TORQUES_MNM = (0.20, 0.24, 0.25, 0.27, 0.30, 0.35, 0.40)
"""Case 1: the constant motor torques of the paper's Fig. 4 (mN·m)."""

PAPER_INITIAL_RATES = (-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi)
"""Case 2: the initial carrier rates θ̇(0) of the paper's Fig. 6 (rad/s)."""

PAPER_DURATION = 4.0
"""Length of every run (s)."""

PAPER_EXP_INITIAL_MNM = 0.3
"""Case 2: initial motor torque T0 of T_m = T0 e^(−t/τ) (mN·m)."""

PAPER_EXP_TAU = 4.0
"""Case 2: time constant τ of T_m = T0 e^(−t/τ) (s)."""

PAPER_CRITICAL_TORQUE_MNM = 0.24
"""The critical torque the paper reports (mN·m)."""

PAPER_NEXT_TORQUE_MNM = 0.25
"""The paper's next torque above its critical one, at which its core circulates (mN·m)."""

PAPER_POLE_TORQUE_MNM = 0.40
"""The torque of the paper's north-pole statement (mN·m)."""

PAPER_POLE_TIME = 0.6
"""When the paper's core first passes the north pole at 0.4 mN·m, read from its Fig. 5 (s)."""

POLE_TIME_TOLERANCE = 0.1
"""How far (s) our first pass may be from the paper's "approx. 0.6 sec" to count as the same figure."""

EARLY_TIME = 1.0
"""A first pass over the top before this time (s) counts as "early" in a 4 s run."""

DEFAULT_SCAN_RANGE = (0.1, 0.5)
"""Torque range of the distance scan and the critical-torque bracket (mN·m)."""

DEFAULT_SCAN_POINTS = 201
"""Number of torques in the scan (a 0.002 mN·m grid over the default range)."""

DEFAULT_TOLERANCE = 1e-4
"""Width (mN·m) to which the bisection narrows the critical torque."""

DEFAULT_MAX_TORQUE = 0.5e-3
"""Smallest env ``max_torque`` the study uses (N·m); raised when a case asks for more."""

STATUSES = ("reproduced", "partly reproduced", "not reproduced", "not tested")
"""The values of a claim's ``status``."""

FIGURE_FILES = ("fig4.png", "fig5.png", "fig6.png", "fig7.png", "critical.png")
"""The figures the study writes."""

_TOP_SAMPLES = 256  # Hermite samples per control step when locating the first pass over the top


# -- running the cases ---------------------------------------------------------------------------


def _steps(duration: float, dt: float) -> int:
    """Number of control steps in ``duration`` (s) at ``dt`` (s); ``dt`` must divide ``duration``."""
    n = int(round(duration / dt))
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"the control step dt={dt!r} s must divide the run length {duration!r} s")
    return n


class _Envs:
    """FluidRoll-v0 environments for the study, one per torque scale, built on demand."""

    def __init__(self, params: FluidRollParams, dt: float, duration: float):
        self.params = params
        self.dt = float(dt)
        self.duration = float(duration)
        self.steps = _steps(self.duration, self.dt)
        self._envs: dict[float, gym.Env] = {}

    def get(self, torque_mNm: float) -> gym.Env:
        """An env whose ``max_torque`` (N·m) is large enough that ``torque_mNm`` is never clipped."""
        max_torque = DEFAULT_MAX_TORQUE
        while abs(torque_mNm) * 1e-3 > max_torque:
            max_torque *= 2.0
        if max_torque not in self._envs:
            self._envs[max_torque] = gym.make(
                "FluidRoll-v0", params=self.params, dt=self.dt, max_torque=max_torque,
                reset_noise_scale=0.0, max_episode_steps=self.steps,
            )
        return self._envs[max_torque]

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


def _whole(traj: Trajectory, what: str) -> Trajectory:
    """``traj``, unless the env cut it short on a numerical error: then a ``ValueError`` saying so."""
    failed = traj.traces.get("numerical_error")
    if failed is not None and failed.any():
        t = traj["time"][-1]
        raise ValueError(f"the run {what} hit a numerical error in the step after t = {t:g} s (the env truncated "
                         "it): these parameters are too extreme to integrate, and the study needs whole runs")
    return traj


def run_constant_torque(torque_mNm: float, params=None, *, dt: float = 0.02, duration: float = PAPER_DURATION,
                        _envs: _Envs | None = None) -> Trajectory:
    """Case 1: the trajectory under a constant motor torque ``torque_mNm`` (mN·m) from rest.

    ``params``: a `FluidRollParams` or a mapping of field overrides; ``dt``: control step (s);
    ``duration``: run length (s). Raises ``ValueError`` if the integration fails (the env's
    numerical error, possible only with extreme parameters) rather than return a cut-short run.
    """
    envs = _envs or _Envs(as_params(params), dt, duration)
    try:
        return _whole(run_episode(envs.get(torque_mNm), ConstantTorque(torque_mNm)), f"at {torque_mNm:g} mN·m")
    finally:
        if _envs is None:
            envs.close()


def run_exponential_torque(initial_rate: float, params=None, *, dt: float = 0.02, duration: float = PAPER_DURATION,
                           initial_mNm: float = PAPER_EXP_INITIAL_MNM, tau: float = PAPER_EXP_TAU,
                           _envs: _Envs | None = None) -> Trajectory:
    """Case 2: the trajectory under T_m = ``initial_mNm`` e^(−t/``tau``) mN·m from θ̇(0) = ``initial_rate`` rad/s.

    t is the time (s) at the start of each control step; the other states start at rest.
    Raises ``ValueError`` on a numerical error, as `run_constant_torque` does.
    """
    envs = _envs or _Envs(as_params(params), dt, duration)
    try:
        options = {"state": {"theta_dot": float(initial_rate)}}
        traj = run_episode(envs.get(initial_mNm), PaperExponential(initial_mNm, tau), options=options)
        return _whole(traj, f"from θ̇(0) = {initial_rate:g} rad/s")
    finally:
        if _envs is None:
            envs.close()


# -- what a run shows ----------------------------------------------------------------------------


def _sector(phi):
    """Index of the pipe revolution the core is in (changes when φ passes an odd multiple of π)."""
    return np.floor((np.asarray(phi) + math.pi) / (2.0 * math.pi))


def first_top_pass_time(traj: Trajectory) -> float | None:
    """Time (s) at which the core first passes over the top of the pipe, or None if it never does.

    The pass lies in the control step where ``circulations`` first becomes non-zero; within it
    φ = θ + γ is interpolated by the cubic Hermite polynomial through φ and φ̇ = θ̇ + γ̇ at the two
    ends of the step, and the first instant where it crosses an odd multiple of π is located.
    """
    circ = traj["circulations"]
    hits = np.nonzero(circ > 0)[0]
    if hits.size == 0:
        return None
    j = int(hits[0])
    t0, t1 = float(traj["time"][j - 1]), float(traj["time"][j])
    h = t1 - t0
    phi = traj.phi
    rate = traj["theta_dot"] + traj["gamma_dot"]
    p0, p1, m0, m1 = float(phi[j - 1]), float(phi[j]), float(rate[j - 1]), float(rate[j])

    def hermite(s):
        s2, s3 = s * s, s * s * s
        return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * m0
                + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * m1)

    start = _sector(p0)
    s = np.linspace(0.0, 1.0, _TOP_SAMPLES + 1)
    changed = np.nonzero(_sector(hermite(s)) != start)[0]
    if changed.size == 0:
        # The cubic misses an excursion the integrator's substeps saw: take its closest approach.
        values = hermite(s)
        gap = np.abs(np.mod(values + math.pi, 2.0 * math.pi) - math.pi)
        return t0 + h * float(s[int(np.argmin(np.pi - gap))])
    lo, hi = float(s[changed[0] - 1]), float(s[changed[0]])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _sector(hermite(mid)) != start:
            hi = mid
        else:
            lo = mid
    return t0 + h * 0.5 * (lo + hi)


def summarize(traj: Trajectory) -> dict:
    """The figures of one run, JSON-ready.

    ``distance_m`` x = R θ at the end (m), ``theta_rad``/``gamma_rad`` at the end (rad),
    ``theta_dot_rad_s`` at the end (rad/s), ``max_abs_phi_rad`` the largest |θ + γ| (rad),
    ``circulations`` passes over the top, ``pattern`` "swing" (never over the top) or
    "circulation", ``first_top_pass_s`` (s) or None, ``farthest_theta_rad`` the largest θ (rad)
    and, at the instant it is reached, ``farthest_time_s`` (s), ``passes_before_farthest`` and
    ``upper_hemisphere_at_farthest`` (cos φ < 0).
    """
    circ = int(traj["circulations"][-1])
    k = int(np.argmax(traj["theta"]))
    return {
        "distance_m": float(traj["x"][-1]),
        "theta_rad": float(traj["theta"][-1]),
        "gamma_rad": float(traj["gamma"][-1]),
        "theta_dot_rad_s": float(traj["theta_dot"][-1]),
        "max_abs_phi_rad": float(np.max(np.abs(traj.phi))),
        "circulations": circ,
        "pattern": "swing" if circ == 0 else "circulation",
        "first_top_pass_s": first_top_pass_time(traj),
        "farthest_theta_rad": float(traj["theta"][k]),
        "farthest_time_s": float(traj["time"][k]),
        "passes_before_farthest": int(traj["circulations"][k]),
        "upper_hemisphere_at_farthest": bool(math.cos(float(traj.phi[k])) < 0.0),
    }


# -- the critical torque -------------------------------------------------------------------------


@dataclass(frozen=True)
class CriticalTorque:
    """The critical torque found by bisection (mN·m).

    ``value_mNm``: the largest torque tried whose run from rest never passes the top (the
    critical torque, to within ``tolerance_mNm``); ``circulating_mNm``: the smallest torque tried
    that does pass it (None if none within the bracket); ``evaluations``: runs made.
    """

    value_mNm: float | None
    circulating_mNm: float | None
    tolerance_mNm: float
    evaluations: int

    def __float__(self) -> float:
        return math.nan if self.value_mNm is None else float(self.value_mNm)


def find_critical_torque(params=None, *, low: float = DEFAULT_SCAN_RANGE[0], high: float = DEFAULT_SCAN_RANGE[1],
                         tolerance: float = DEFAULT_TOLERANCE, dt: float = 0.02, duration: float = PAPER_DURATION,
                         progress: Callable[[], None] | None = None, _envs: _Envs | None = None) -> CriticalTorque:
    """The largest constant torque (mN·m) whose run from rest never takes the core over the top.

    Bisection between ``low`` and ``high`` (mN·m) to ``tolerance`` (mN·m), on runs of ``duration``
    (s) at control step ``dt`` (s). If ``high`` still swings it is doubled (up to 64 times the
    given value); if ``low`` already circulates it is halved (down to ``tolerance``). ``progress``
    is called after every run. Assumes one swing/circulation boundary in the bracket.
    """
    if not (0 < low < high and tolerance > 0):
        raise ValueError(f"need 0 < low < high and tolerance > 0, got low={low!r}, high={high!r}, "
                         f"tolerance={tolerance!r} (mN·m)")
    envs = _envs or _Envs(as_params(params), dt, duration)
    count = 0

    def swings(torque: float) -> bool:
        nonlocal count
        count += 1
        traj = run_episode(envs.get(torque), ConstantTorque(torque))
        if progress is not None:
            progress()
        return int(traj["circulations"][-1]) == 0

    try:
        top = 64.0 * high
        while not swings(low):
            high, low = low, low / 2.0
            if low < tolerance:
                return CriticalTorque(None, high, tolerance, count)
        while swings(high):
            low, high = high, 2.0 * high
            if high > top:
                return CriticalTorque(low, None, tolerance, count)
        while high - low > tolerance:
            mid = 0.5 * (low + high)
            if swings(mid):
                low = mid
            else:
                high = mid
        return CriticalTorque(low, high, tolerance, count)
    finally:
        if _envs is None:
            envs.close()


# -- the study -----------------------------------------------------------------------------------


@dataclass
class Run:
    """One run of the study: its case (1 or 2), its input and its trajectory.

    ``torque_mNm``: the constant torque (case 1) or T0 of the exponential (case 2), mN·m;
    ``initial_rate``: θ̇(0) (rad/s), 0 in case 1.
    """

    case: int
    torque_mNm: float
    initial_rate: float
    trajectory: Trajectory
    summary: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.summary:
            self.summary = summarize(self.trajectory)

    @property
    def label(self) -> str:
        """A legend label for the run."""
        if self.case == 1:
            return f"T_m = {self.torque_mNm:.2f} mN·m"
        return f"θ̇(0) = {_rate_label(self.initial_rate)} rad/s"


@dataclass
class StudyRuns:
    """Everything the study simulated, before it is reduced to results."""

    params: FluidRollParams
    dt: float
    duration: float
    case1: list[Run]
    case2: list[Run]
    pole_run: Run
    scan_torques: np.ndarray
    scan_runs: list[dict]
    critical: CriticalTorque
    max_torque: float
    seconds: float = 0.0


def _rate_label(rate: float) -> str:
    """θ̇(0) as a multiple of π where it is one (e.g. −π/2), else a decimal."""
    for num, den in ((-1, 1), (-1, 2), (0, 1), (1, 2), (1, 1), (-1, 4), (1, 4), (-3, 4), (3, 4), (-2, 1), (2, 1)):
        if abs(rate - num * math.pi / den) < 1e-9:
            if num == 0:
                return "0"
            sign = "−" if num < 0 else ""
            n = "" if abs(num) == 1 else str(abs(num))
            return f"{sign}{n}π" + ("" if den == 1 else f"/{den}")
    return f"{rate:.3g}".replace("-", "−")


def simulate_study(params=None, *, torques: Sequence[float] = PAPER_TORQUES_MNM,
                   initial_rates: Sequence[float] = PAPER_INITIAL_RATES, scan_points: int = DEFAULT_SCAN_POINTS,
                   scan_range: tuple[float, float] = DEFAULT_SCAN_RANGE, tolerance: float = DEFAULT_TOLERANCE,
                   dt: float = 0.02, duration: float = PAPER_DURATION, progress: bool = False) -> StudyRuns:
    """Run every case of the study and keep the trajectories (see `run_study` for the arguments)."""
    params = as_params(params)
    torques = sorted(float(t) for t in torques)
    initial_rates = sorted(float(v) for v in initial_rates)
    if not torques or not initial_rates:
        raise ValueError("the study needs at least one case-1 torque and one case-2 initial rate")
    if any(not (math.isfinite(t) and t > 0) for t in torques):
        raise ValueError(f"case-1 torques must be finite and > 0 (mN·m), got {torques}")
    if any(not (math.isfinite(v) and abs(v) <= MAX_START_RATE) for v in initial_rates):
        raise ValueError(f"initial rates must be finite with |θ̇(0)| <= {MAX_START_RATE} rad/s, got {initial_rates}")
    lo, hi = (float(scan_range[0]), float(scan_range[1]))
    if not (0 < lo < hi) or int(scan_points) < 2:
        raise ValueError(f"the scan needs 0 < low < high (mN·m) and at least 2 points, got {scan_range}, "
                         f"{scan_points}")
    start = time.perf_counter()
    envs = _Envs(params, dt, duration)
    scan_torques = np.linspace(lo, hi, int(scan_points))
    bisection_guess = int(math.ceil(math.log2(max((hi - lo) / tolerance, 2.0)))) + 2
    need_pole = not any(abs(t - PAPER_POLE_TORQUE_MNM) < 1e-12 for t in torques)
    total = len(torques) + len(initial_rates) + len(scan_torques) + bisection_guess + int(need_pole)
    bar = progress_bar(total, "paper study", progress, unit="run", leave=False)
    try:
        case1 = []
        for t in torques:
            bar.set_postfix_str(f"case 1, {t:g} mN·m")
            case1.append(Run(1, t, 0.0, run_constant_torque(t, dt=dt, duration=duration, _envs=envs)))
            bar.update()
        case2 = []
        for v in initial_rates:
            bar.set_postfix_str(f"case 2, θ̇(0) = {v:.3g} rad/s")
            traj = run_exponential_torque(v, dt=dt, duration=duration, _envs=envs)
            case2.append(Run(2, PAPER_EXP_INITIAL_MNM, v, traj))
            bar.update()
        if need_pole:
            pole_run = Run(1, PAPER_POLE_TORQUE_MNM, 0.0,
                           run_constant_torque(PAPER_POLE_TORQUE_MNM, dt=dt, duration=duration, _envs=envs))
            bar.update()
        else:
            pole_run = next(r for r in case1 if abs(r.torque_mNm - PAPER_POLE_TORQUE_MNM) < 1e-12)
        bar.set_postfix_str("distance scan")
        scan_runs = []
        for t in scan_torques:
            traj = run_constant_torque(float(t), dt=dt, duration=duration, _envs=envs)
            circ = int(traj["circulations"][-1])
            scan_runs.append({"distance_m": float(traj["x"][-1]), "circulations": circ,
                              "pattern": "swing" if circ == 0 else "circulation"})
            bar.update()
        bar.set_postfix_str("critical torque")
        critical = find_critical_torque(low=lo, high=hi, tolerance=tolerance, progress=bar.update, _envs=envs)
        max_torque = max(envs._envs) if envs._envs else DEFAULT_MAX_TORQUE
    finally:
        bar.close()
        envs.close()
    return StudyRuns(params, float(dt), float(duration), case1, case2, pole_run, scan_torques, scan_runs, critical,
                     max_torque, time.perf_counter() - start)


# -- the paper's claims, measured ----------------------------------------------------------------


def _claim(cid: str, case: int, paper: str, ours: str, status: str, measured: dict, note: str = "") -> dict:
    assert status in STATUSES
    return {"id": cid, "case": case, "paper": paper, "ours": ours, "status": status,
            "reproduced": status == "reproduced", "measured": measured, "note": note}


def _fmt(values: Iterable[float], digits: int = 3) -> str:
    return ", ".join(f"{v:.{digits}g}" for v in values)


def _ripple_start(distances: Sequence[float], torques: Sequence[float]) -> float:
    """The first torque (mN·m) after which the distance rises again (the start of the ripples)."""
    for i in range(1, len(distances)):
        if distances[i] > distances[i - 1]:
            return float(torques[i - 1])
    return float(torques[-1])


def _claims(runs: StudyRuns) -> list[dict]:
    """Each claim of the paper's Section V, with our measured figures and whether they agree."""
    c1 = [r.summary for r in runs.case1]
    t1 = [r.torque_mNm for r in runs.case1]
    crit = runs.critical.value_mNm
    dur = f"{runs.duration:g} s"
    claims = []

    # Case 1, claim 1: the carrier rolls forward while the core turns the other way.
    thetas = [s["theta_rad"] for s in c1]
    gammas = [s["gamma_rad"] for s in c1]
    ok = all(th > 0 for th in thetas) and all(g < 0 for g in gammas)
    claims.append(_claim(
        "case1_main_direction", 1,
        "The sphere rolls in the main direction (clockwise) by the core's counter-clockwise rotation.",
        f"θ({dur}) = {_fmt(thetas)} rad (> 0) and γ({dur}) = {_fmt(gammas)} rad (< 0) "
        f"for T_m = {_fmt(t1)} mN·m" if ok else
        f"θ({dur}) = {_fmt(thetas)} rad, γ({dur}) = {_fmt(gammas)} rad for T_m = {_fmt(t1)} mN·m: "
        "not every run rolls forward with the core turning backwards",
        "reproduced" if ok else "not reproduced",
        {"torque_mNm": t1, "theta_rad": thetas, "gamma_rad": gammas},
    ))

    # Case 1, claim 2: swing below the critical torque, circulation above; the paper's 0.24 mN·m.
    patterns = [s["pattern"] for s in c1]
    if crit is None:
        consistent, in_paper_gap = False, False
    else:
        consistent = all((p == "swing") == (t <= crit) for t, p in zip(t1, patterns))
        in_paper_gap = PAPER_CRITICAL_TORQUE_MNM <= crit < PAPER_NEXT_TORQUE_MNM
    scan_consistent = crit is not None and all(
        (s["pattern"] == "swing") == (t <= crit) for t, s in zip(runs.scan_torques, runs.scan_runs))
    status = "reproduced" if consistent and in_paper_gap else (
        "partly reproduced" if consistent and crit is not None else "not reproduced")
    crit_text = "none found in the bracket" if crit is None else f"{crit:.5f} mN·m"
    claims.append(_claim(
        "case1_critical_torque", 1,
        f"The core swings in the lower hemisphere up to a critical torque of {PAPER_CRITICAL_TORQUE_MNM} mN·m and "
        "circulates round the whole pipe above it.",
        f"critical torque {crit_text} (bisection); "
        + "; ".join(f"{t:g}: {p}" for t, p in zip(t1, patterns)),
        status,
        {"critical_torque_mNm": crit, "torque_mNm": t1, "pattern": patterns,
         "runs_consistent_with_critical": consistent, "scan_consistent_with_critical": scan_consistent,
         "between_paper_0_24_and_0_25": in_paper_gap},
        (f"The paper's torques step from {PAPER_CRITICAL_TORQUE_MNM} to {PAPER_NEXT_TORQUE_MNM} mN·m; its core "
         f"swings at the first and circulates at the second, and so does ours, with the boundary at {crit:.5f} "
         "mN·m in between (errata E4, E5 of the model)." if status == "reproduced" else
         "Both patterns appear, but the boundary is not between the paper's 0.24 and 0.25 mN·m."
         if status == "partly reproduced" else ""),
    ))

    # Case 1, claim 3: past the critical torque the distance falls as the torque rises.
    above = [(t, s["distance_m"]) for t, s in zip(t1, c1) if crit is not None and t > crit]
    runs_falling = all(b[1] < a[1] for a, b in zip(above, above[1:]))
    scan = list(zip(runs.scan_torques.tolist(), [s["distance_m"] for s in runs.scan_runs]))
    below_scan = [d for t, d in scan if crit is not None and t <= crit]
    above_scan = [d for t, d in scan if crit is not None and t > crit]
    climb = 0.0  # the most the scan's distance past the critical torque climbs back after a dip (m)
    lowest = math.inf
    for d in above_scan:
        lowest = min(lowest, d)
        climb = max(climb, d - lowest)
    measured = {
        "torque_mNm": [a[0] for a in above], "distance_m": [a[1] for a in above],
        "runs_strictly_falling": runs_falling,
        "scan_distance_just_below_critical_m": below_scan[-1] if below_scan else None,
        "scan_distance_just_above_critical_m": above_scan[0] if above_scan else None,
        "scan_max_distance_above_critical_m": max(above_scan) if above_scan else None,
        "scan_max_distance_below_critical_m": max(below_scan) if below_scan else None,
        "scan_largest_climb_above_critical_m": climb,
    }
    tested = len(above) >= 2 or (below_scan and above_scan)
    jump = bool(below_scan and above_scan and max(above_scan) < below_scan[-1])
    ok = runs_falling and jump
    ours = (f"distance at {dur}: " + ("; ".join(f"{t:g} mN·m: {d:.3f} m" for t, d in above)
                                    or "no case-1 torque above the critical torque")
            + (f"; the scan drops from {below_scan[-1]:.3f} m to {above_scan[0]:.3f} m across the critical "
               f"torque and never climbs back above {max(above_scan):.3f} m" if below_scan and above_scan else ""))
    claims.append(_claim(
        "case1_distance_falls", 1,
        "The displacement converges to lower values as the torque rises past the critical torque: more torque "
        "does not roll the carrier farther.",
        ours,
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        measured,
        (f"Past about {_ripple_start(above_scan, runs.scan_torques[-len(above_scan):]):.2f} mN·m the fine scan "
         f"levels off and ripples, climbing back by up to {climb:.3f} m as the number of passes steps up; "
         "at the paper's torques the fall is steady." if ok and climb > 0 else ""),
    ))

    # Case 1, claim 4: at 0.4 mN·m the core passes the north pole early (about 0.6 s).
    pole = runs.pole_run.summary
    tp = pole["first_top_pass_s"]
    if tp is None:
        status, ours = "not reproduced", f"at {PAPER_POLE_TORQUE_MNM} mN·m the core never passes the top"
    else:
        status = ("reproduced" if abs(tp - PAPER_POLE_TIME) <= POLE_TIME_TOLERANCE else
                  "partly reproduced" if tp < EARLY_TIME else "not reproduced")
        ours = f"first pass over the top at {tp:.2f} s ({pole['circulations']} passes in {dur})"
    claims.append(_claim(
        "case1_north_pole_early", 1,
        f"With T_m = {PAPER_POLE_TORQUE_MNM} mN·m the core passes the north pole at approx. {PAPER_POLE_TIME} s.",
        ours, status,
        {"torque_mNm": PAPER_POLE_TORQUE_MNM, "first_top_pass_s": tp, "paper_s": PAPER_POLE_TIME,
         "circulations": pole["circulations"]},
        (f"Early, as the paper says, but {abs(tp - PAPER_POLE_TIME):.2f} s "
         f"{'earlier' if tp < PAPER_POLE_TIME else 'later'} than its {PAPER_POLE_TIME} s, which is read off its "
         "Fig. 5." if status == "partly reproduced" else ""),
    ))

    # Case 2.
    c2 = [r.summary for r in runs.case2]
    rates = [r.initial_rate for r in runs.case2]
    rl = [_rate_label(v) for v in rates]

    # Case 2, claim 1: the carrier always ends up moving in the main direction.
    thd = [s["theta_dot_rad_s"] for s in c2]
    th = [s["theta_rad"] for s in c2]
    ok = all(v > 0 for v in thd) and all(v > 0 for v in th)
    claims.append(_claim(
        "case2_main_direction", 2,
        "Whatever its initial velocity, the core carries the sphere in the main direction.",
        f"at {dur}: θ̇ = {_fmt(thd)} rad/s and θ = {_fmt(th)} rad for θ̇(0) = {', '.join(rl)} rad/s",
        "reproduced" if ok else "not reproduced",
        {"initial_rate_rad_s": rates, "theta_dot_rad_s": thd, "theta_rad": th},
    ))

    # Case 2, claim 2: less distance as θ̇(0) goes from π to −π.
    dist = [s["distance_m"] for s in c2]
    ok = all(b > a for a, b in zip(dist, dist[1:]))
    claims.append(_claim(
        "case2_distance_with_initial_rate", 2,
        "The carrier reaches shorter distances as the initial velocity θ̇(0) changes from π to −π.",
        f"distance at {dur}: " + "; ".join(f"{r}: {d:.3f} m" for r, d in zip(rl, dist)),
        ("reproduced" if ok else "not reproduced") if len(dist) >= 2 else "not tested",
        {"initial_rate_rad_s": rates, "distance_m": dist, "strictly_increasing_with_rate": ok},
    ))

    # Case 2, claim 3: negative θ̇(0) boosts the core over the north pole.
    circ = [s["circulations"] for s in c2]
    neg = [c for v, c in zip(rates, circ) if v < 0]
    pos = [c for v, c in zip(rates, circ) if v > 0]
    tested = bool(neg and pos)
    ok = tested and min(neg) > max(pos)
    claims.append(_claim(
        "case2_negative_rate_boosts_core", 2,
        "Negative initial velocities boost the core over the north pole.",
        "passes over the top: " + "; ".join(f"{r}: {c}" for r, c in zip(rl, circ)),
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        {"initial_rate_rad_s": rates, "circulations": circ,
         "fewest_passes_negative_rate": min(neg) if neg else None,
         "most_passes_positive_rate": max(pos) if pos else None},
    ))

    # Case 2, claim 4: positive θ̇(0) keeps the core in the lower hemisphere up to the farthest point.
    before = [s["passes_before_farthest"] for s in c2]
    upper = [s["upper_hemisphere_at_farthest"] for s in c2]
    pos_before = [b for v, b in zip(rates, before) if v > 0]
    trend = len(circ) >= 2 and all(b <= a for a, b in zip(circ, circ[1:])) and circ[0] > circ[-1]
    tested = bool(pos_before)
    ok = tested and all(b == 0 for b in pos_before)
    claims.append(_claim(
        "case2_positive_rate_keeps_core_low", 2,
        "Positive initial velocities keep the core in the lower hemisphere when the sphere reaches its maximal "
        "distance.",
        "passes over the top before the farthest point: "
        + "; ".join(f"{r}: {b}" for r, b in zip(rl, before))
        + (" — the trend holds (fewer passes as θ̇(0) grows) but the core still passes the top"
           if trend and not ok else ""),
        ("reproduced" if ok else "not reproduced") if tested else "not tested",
        {"initial_rate_rad_s": rates, "passes_before_farthest": before, "circulations": circ,
         "upper_hemisphere_at_farthest": upper, "farthest_time_s": [s["farthest_time_s"] for s in c2],
         "trend_reproduced": trend},
        "Not reproduced: with positive θ̇(0) our core still goes over the top a few times; only the trend, fewer "
        "passes as θ̇(0) grows, is. The carrier is still speeding up at the end of the run, so its farthest point "
        "is the last instant, where the core happens to be in the lower hemisphere for "
        + ("every θ̇(0)" if not any(upper) else
           "θ̇(0) = " + ", ".join(r for r, u in zip(rl, upper) if not u))
        + ": that instant does not tell positive from negative θ̇(0)." if tested and not ok else "",
    ))
    return claims


def study_results(runs: StudyRuns) -> dict:
    """The JSON-ready results of a study (what ``results.json`` holds)."""

    def run_entry(run: Run) -> dict:
        key = {"torque_mNm": run.torque_mNm} if run.case == 1 else {"initial_rate_rad_s": run.initial_rate}
        return {**key, **run.summary}

    crit = runs.critical
    defaults = FluidRollParams()
    return {
        "description": "Section V of the paper 'A Fluid-Actuated Driving Mechanism for Rolling Robots', "
                       "reproduced with FluidRoll-v0. Distances are x = R θ (m) at the end of each run; angles "
                       "in rad, rates in rad/s, torques in mN·m, times in s.",
        "model": {
            "params": runs.params.to_dict(),
            "params_changed": {k: v for k, v in runs.params.to_dict().items() if getattr(defaults, k) != v},
            "dt_s": runs.dt,
            "duration_s": runs.duration,
            "env_max_torque_Nm": runs.max_torque,
        },
        "critical_torque_mNm": crit.value_mNm,
        "critical_torque": {
            "value_mNm": crit.value_mNm,
            "circulating_mNm": crit.circulating_mNm,
            "tolerance_mNm": crit.tolerance_mNm,
            "evaluations": crit.evaluations,
            "paper_mNm": PAPER_CRITICAL_TORQUE_MNM,
            "definition": "largest constant torque whose run from rest never takes the core over the top "
                          f"within {runs.duration:g} s (bisection)",
        },
        "case1": {
            "input": f"constant T_m from rest, {runs.duration:g} s",
            "runs": [run_entry(r) for r in runs.case1],
        },
        "case2": {
            "input": f"T_m = {PAPER_EXP_INITIAL_MNM} exp(-t/{PAPER_EXP_TAU:g}) mN·m from rest with θ̇(0), "
                     f"{runs.duration:g} s",
            "runs": [run_entry(r) for r in runs.case2],
        },
        "north_pole_run": run_entry(runs.pole_run),
        "scan": {
            "torque_mNm": runs.scan_torques.tolist(),
            "distance_m": [s["distance_m"] for s in runs.scan_runs],
            "circulations": [s["circulations"] for s in runs.scan_runs],
            "pattern": [s["pattern"] for s in runs.scan_runs],
        },
        "claims": _claims(runs),
        "simulation_seconds": runs.seconds,
    }


_STATUS_CELL = {"reproduced": "yes", "partly reproduced": "partly", "not reproduced": "**no**",
                "not tested": "not tested"}


def claims_markdown(results: dict) -> str:
    """The claims of ``results`` as a Markdown table (paper, ours, reproduced)."""
    lines = ["| case | the paper says | our model (measured) | reproduced |", "| --- | --- | --- | --- |"]
    for c in results["claims"]:
        ours = c["ours"] + (f" *{c['note']}*" if c["note"] else "")
        cells = [str(c["case"]), c["paper"], ours, _STATUS_CELL[c["status"]]]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines) + "\n"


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
    value = f"{run.torque_mNm:.2f} mN·m" if run.case == 1 else f"{_rate_label(run.initial_rate)} rad/s"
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


# -- writing -------------------------------------------------------------------------------------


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


def run_study(params=None, *, out: str | None = None, figures: bool = True,
              torques: Sequence[float] = PAPER_TORQUES_MNM, initial_rates: Sequence[float] = PAPER_INITIAL_RATES,
              scan_points: int = DEFAULT_SCAN_POINTS, scan_range: tuple[float, float] = DEFAULT_SCAN_RANGE,
              tolerance: float = DEFAULT_TOLERANCE, dt: float = 0.02, duration: float = PAPER_DURATION,
              progress: bool = False) -> dict:
    """Run the paper's Section V study and return its results (the content of ``results.json``).

    Args:
        params: `FluidRollParams` or a mapping of field overrides (default: Table I).
        out: folder to write the figures, ``results.json`` and ``claims.md`` into (None: write nothing).
        figures: write the PNGs (when ``out`` is given).
        torques: case-1 constant torques (mN·m).
        initial_rates: case-2 initial carrier rates θ̇(0) (rad/s).
        scan_points, scan_range: the distance-against-torque scan (number of torques, (low, high) in mN·m);
            the range also brackets the critical-torque bisection.
        tolerance: bisection width of the critical torque (mN·m).
        dt: control step (s); must divide ``duration``.
        duration: length of every run (s).
        progress: show a progress bar on stderr.
    """
    runs = simulate_study(params, torques=torques, initial_rates=initial_rates, scan_points=scan_points,
                          scan_range=scan_range, tolerance=tolerance, dt=dt, duration=duration, progress=progress)
    results = study_results(runs)
    if out is not None:
        if progress and figures:
            from tqdm.auto import tqdm

            with tqdm(total=len(FIGURE_FILES), desc="figures", unit="fig", leave=False) as bar:
                def step(name):
                    bar.set_postfix_str(name)
                    bar.update()
                write_outputs(runs, results, out, figures=figures, progress=step)
        else:
            write_outputs(runs, results, out, figures=figures)
    return results


# -- command line --------------------------------------------------------------------------------


def _number_or_string(text: str):
    try:
        value = float(text)
    except ValueError:
        return text
    return int(value) if value.is_integer() and text.strip().lstrip("+-").isdigit() else value


def parse_params(items: Sequence[str] | None) -> FluidRollParams:
    """`FluidRollParams` from ``NAME=VALUE`` strings; numbers are parsed, anything else stays a string.

    Raises ``ValueError`` for a malformed item, an unknown name (listing the valid fields) or an
    invalid value.
    """
    changes = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            raise ValueError(f"parameter {item!r} must be NAME=VALUE, e.g. core_mass=0.3")
        changes[name] = _number_or_string(value.strip())
    unknown = sorted(set(changes) - set(FluidRollParams.field_names()))
    if unknown:
        raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; valid fields: "
                         f"{', '.join(FluidRollParams.field_names())}")
    return dataclasses.replace(FluidRollParams(), **changes)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fluidroll-paper",
        description="Reproduce Section V of the paper (Figs. 4-7, the critical torque and the paper's claims) "
                    "with FluidRoll-v0, or rerun the study for another design with --params.",
    )
    p.add_argument("--out", default="paper-figures", metavar="DIR",
                   help="folder for the figures, results.json and claims.md (default: paper-figures)")
    p.add_argument("--params", nargs="+", default=[], metavar="NAME=VALUE",
                   help="FluidRollParams overrides, e.g. core_mass=0.3 pipe_reynolds_speed=pump")
    p.add_argument("--dt", type=float, default=0.02, help="control step in s (default 0.02); must divide --duration")
    p.add_argument("--duration", type=float, default=PAPER_DURATION, help="run length in s (default 4)")
    p.add_argument("--torques", nargs="+", type=float, default=list(PAPER_TORQUES_MNM), metavar="MNM",
                   help="case-1 constant torques in mN·m (default: the paper's 0.20 ... 0.40)")
    p.add_argument("--initial-rates", nargs="+", type=float, default=list(PAPER_INITIAL_RATES), metavar="RAD_S",
                   help="case-2 initial carrier rates θ̇(0) in rad/s (default: -π, -π/2, 0, π/2, π)")
    p.add_argument("--scan-points", type=int, default=DEFAULT_SCAN_POINTS, metavar="N",
                   help=f"torques in the distance scan (default {DEFAULT_SCAN_POINTS})")
    p.add_argument("--scan-range", nargs=2, type=float, default=list(DEFAULT_SCAN_RANGE), metavar=("LOW", "HIGH"),
                   help="torque range of the scan and the critical-torque bracket in mN·m (default 0.1 0.5)")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="MNM",
                   help=f"bisection width of the critical torque in mN·m (default {DEFAULT_TOLERANCE:g})")
    p.add_argument("--no-figures", action="store_true", help="write only results.json and claims.md")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (2 for bad arguments)."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        params = parse_params(args.params)
    except ValueError as exc:
        parser.error(str(exc))
    if not (math.isfinite(args.dt) and args.dt > 0 and math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--dt and --duration must be finite and > 0, got {args.dt!r} and {args.duration!r}")
    try:
        _steps(args.duration, args.dt)
    except ValueError as exc:
        parser.error(str(exc))
    if any(not (math.isfinite(t) and t > 0) for t in args.torques):
        parser.error(f"--torques must be finite and > 0 (mN·m), got {args.torques}")
    if any(not (math.isfinite(v) and abs(v) <= MAX_START_RATE) for v in args.initial_rates):
        parser.error(f"--initial-rates must be finite with |value| <= {MAX_START_RATE} rad/s, got {args.initial_rates}")
    if args.scan_points < 2:
        parser.error(f"--scan-points must be at least 2, got {args.scan_points}")
    low, high = args.scan_range
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        parser.error(f"--scan-range needs 0 < LOW < HIGH (mN·m), got {low} {high}")
    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        parser.error(f"--tolerance must be finite and > 0 (mN·m), got {args.tolerance}")
    try:
        check_output_folder(args.out)  # before the study, not after it
    except ValueError as exc:
        parser.error(f"--out {args.out}: {exc}")

    start = time.perf_counter()
    try:
        results = run_study(params, out=args.out, figures=not args.no_figures, torques=args.torques,
                            initial_rates=args.initial_rates, scan_points=args.scan_points, scan_range=(low, high),
                            tolerance=args.tolerance, dt=args.dt, duration=args.duration,
                            progress=not args.no_progress)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    crit = results["critical_torque"]
    changed = results["model"]["params_changed"]
    print(f"model: {'Table I defaults' if not changed else ', '.join(f'{k}={v}' for k, v in changed.items())}, "
          f"dt = {args.dt:g} s, {args.duration:g} s runs")
    if crit["value_mNm"] is None:
        print("critical torque: none found (the core circulates even at the smallest torque tried)")
    elif crit["circulating_mNm"] is None:
        print(f"critical torque: above {crit['value_mNm']:.4g} mN·m (the core still swings there)")
    else:
        print(f"critical torque: {crit['value_mNm']:.5f} mN·m (circulates at {crit['circulating_mNm']:.5f}; "
              f"paper: {PAPER_CRITICAL_TORQUE_MNM})")
    for c in results["claims"]:
        print(f"  [{c['status']}] case {c['case']}: {c['ours']}")
    print(f"wrote {args.out} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
