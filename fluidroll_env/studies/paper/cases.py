"""The paper's two simulation cases, what a run shows, and the critical torque.

Every run goes through ``gym.make("FluidRoll-v0")`` with no start noise and a zero-order hold
of the motor torque at the env's control step: case 1 holds a constant torque from rest, case
2 applies T_m = 0.3 e^(−t/4) mN·m from an initial carrier rate θ̇(0); `find_critical_torque`
bisects for the largest constant torque at which the core never passes the top.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from ...control.base import ConstantTorque, PaperExponential
from ...control.rollout import Trajectory, run_episode
from ...envs.core import MAX_START_RATE
from ...physics.params import FluidRollParams
from ...physics.settings import EnvSettings
from ...util.progress import progress_bar

__all__ = [
    "PAPER_TORQUES_MNM", "PAPER_INITIAL_RATES", "CriticalTorque", "Run", "StudyRuns", "simulate_study",
    "find_critical_torque", "run_constant_torque", "run_exponential_torque", "first_top_pass_time", "summarize",
    "check_steps", "rate_label",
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


def check_steps(duration: float, dt: float) -> int:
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
        self.steps = check_steps(self.duration, self.dt)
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


def run_constant_torque(torque_mNm: float, params=None, *, dt: float = EnvSettings.dt, duration: float = PAPER_DURATION,
                        _envs: _Envs | None = None) -> Trajectory:
    """Case 1: the trajectory under a constant motor torque ``torque_mNm`` (mN·m) from rest.

    ``params``: a `FluidRollParams` or a mapping of field overrides; ``dt``: control step (s);
    ``duration``: run length (s). Raises ``ValueError`` if the integration fails (the env's
    numerical error, possible only with extreme parameters) rather than return a cut-short run.
    """
    envs = _envs or _Envs(FluidRollParams.coerce(params), dt, duration)
    try:
        return _whole(run_episode(envs.get(torque_mNm), ConstantTorque(torque_mNm)), f"at {torque_mNm:g} mN·m")
    finally:
        if _envs is None:
            envs.close()


def run_exponential_torque(initial_rate: float, params=None, *, dt: float = EnvSettings.dt,
                           duration: float = PAPER_DURATION,
                           initial_mNm: float = PAPER_EXP_INITIAL_MNM, tau: float = PAPER_EXP_TAU,
                           _envs: _Envs | None = None) -> Trajectory:
    """Case 2: the trajectory under T_m = ``initial_mNm`` e^(−t/``tau``) mN·m from θ̇(0) = ``initial_rate`` rad/s.

    t is the time (s) at the start of each control step; the other states start at rest.
    Raises ``ValueError`` on a numerical error, as `run_constant_torque` does.
    """
    envs = _envs or _Envs(FluidRollParams.coerce(params), dt, duration)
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
                         tolerance: float = DEFAULT_TOLERANCE, dt: float = EnvSettings.dt,
                         duration: float = PAPER_DURATION,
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
    envs = _envs or _Envs(FluidRollParams.coerce(params), dt, duration)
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
        return f"θ̇(0) = {rate_label(self.initial_rate)} rad/s"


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


def rate_label(rate: float) -> str:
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
                   dt: float = EnvSettings.dt, duration: float = PAPER_DURATION, progress: bool = False) -> StudyRuns:
    """Run every case of the study and keep the trajectories (see `run_study` for the arguments)."""
    params = FluidRollParams.coerce(params)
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
