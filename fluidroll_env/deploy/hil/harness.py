"""Hardware in the loop, simulated: the env in real time against a policy on the other end of a line link.

The protocol, one ASCII line each way per exchange (`fluidroll_policy_main.c` implements it):

    harness → policy: "reset"                 policy → harness: "ok"
    harness → policy: "<k> o_1 ... o_N"       policy → harness: "<k> <action>"

with k the step's number in the episode and the values as ``%.9g`` (a float32 reads back
exactly). `run_hil` starts step k at t₀ + k·dt (real time at the env's control period),
sends the observation, waits for the answer at most ``deadline`` seconds, measures the round
trip, and steps the env with the action. A fault (`LinkFault`: the process died, stalled
past the deadline, or answered garbage: an unparsable line, the wrong step number, a
non-finite action) ends the run: the motor command drops to zero for one last step (the
safe state), the run is marked failed, the link is closed (the process killed) and the log
kept. Nothing blocks past the deadline.

The log (``hil_log.csv``, one row per step, flushed as it goes) and the summary
(``hil.json``, written atomically at the end, also after a fault) go into ``out``.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ...util.atomic import write_json
from .links import LinkFault

__all__ = ["HILResult", "run_hil", "latency_summary", "latency_histogram", "parse_answer", "HIL_SCHEMA"]

HIL_SCHEMA = "fluidroll-hil/1"


@dataclass
class HILResult:
    """One run: the round-trip latency of every step (s), the episodes' distances and returns, and any fault."""

    latencies: list[float] = field(default_factory=list)
    overruns: int = 0
    episodes: list[dict] = field(default_factory=list)
    failed: bool = False
    fault: str | None = None
    fault_kind: str | None = None
    fault_step: int | None = None
    wall_seconds: float = 0.0

    @property
    def steps(self) -> int:
        return len(self.latencies)


def latency_summary(latencies) -> dict:
    """Mean, min, percentiles 50/90/99 and max of round-trip latencies, in milliseconds."""
    a = np.asarray(latencies, dtype=float) * 1e3
    if a.size == 0:
        return {"count": 0}
    p50, p90, p99 = np.percentile(a, [50, 90, 99])
    return {"count": int(a.size), "mean_ms": float(a.mean()), "min_ms": float(a.min()), "p50_ms": float(p50),
            "p90_ms": float(p90), "p99_ms": float(p99), "max_ms": float(a.max())}


def latency_histogram(latencies, bins: int = 12, width: int = 40) -> str:
    """A text histogram of the latencies (ms, log-spaced bins)."""
    a = np.asarray(latencies, dtype=float) * 1e3
    if a.size == 0:
        return "(no steps)\n"
    lo, hi = max(a.min(), 1e-3), max(a.max(), 1e-3) * 1.0001
    edges = np.geomspace(lo, hi, bins + 1) if hi > lo * 1.01 else np.array([lo, hi + 1e-3])
    counts, edges = np.histogram(np.clip(a, edges[0], edges[-1]), bins=edges)
    top = max(counts.max(), 1)
    bars = ["#" * int(round(width * c / top)) for c in counts]
    return "".join(f"{edges[i]:9.3f}–{edges[i + 1]:<9.3f} ms {counts[i]:6d} {bars[i]}\n" for i in range(len(counts)))


def parse_answer(line: str, k: int) -> float:
    """The action in the answer ``line`` to step ``k`` ("<k> <action>"); `LinkFault` ("garbage") otherwise."""
    parts = line.split()
    if len(parts) != 2 or parts[0] != str(k):
        raise LinkFault("garbage", f"answered {line[:80]!r} at step {k}, expected '{k} <action>'")
    try:
        action = float(parts[1])
    except ValueError:
        raise LinkFault("garbage", f"answered {line[:80]!r} at step {k}: the action is not a number") from None
    if not math.isfinite(action):
        raise LinkFault("garbage", f"answered a non-finite action {parts[1]!r} at step {k}")
    return action


def run_hil(env, link, *, episodes: int = 1, seed: int = 0, deadline: float | None = None,
            start_timeout: float = 10.0, realtime: bool = True, out: str | None = None, meta: dict | None = None,
            on_step=None, progress: bool = False) -> HILResult:
    """Run ``episodes`` episodes (seeds ``seed``, ``seed + 1``, …) of ``env`` against the policy on ``link``.

    ``deadline`` (s; default 5 control periods) is how long an answer may take before the policy
    counts as stalled; an answer later than one period is counted in ``overruns``. ``start_timeout``
    bounds the first ``reset`` exchange (the process starting). ``on_step(k, link)`` is called after
    every step (for tests, and to watch a run). Writes ``hil_log.csv`` and ``hil.json`` into ``out``.
    Returns the `HILResult`; a fault does not raise, it marks the result failed.
    """
    from ...util.progress import progress_bar

    dt = float(env.unwrapped.dt)
    deadline = 5.0 * dt if deadline is None else float(deadline)
    if not deadline > 0:
        link.close()
        raise ValueError(f"the deadline must be > 0 s, got {deadline!r}")
    result = HILResult()
    log_file = None
    writer = None
    if out is not None:
        os.makedirs(out, exist_ok=True)
        log_file = open(os.path.join(out, "hil_log.csv"), "w", newline="", encoding="utf-8", buffering=1)
        writer = csv.writer(log_file)
        writer.writerow(["episode", "seed", "step", "time_s", "latency_ms", "action", "x_m", "reward", "event"])
    started = time.perf_counter()
    step_total = getattr(env.spec, "max_episode_steps", None) or 0
    bar = progress_bar(episodes * step_total if step_total else None, "hil", progress, unit="step")
    try:
        for j in range(episodes):
            obs, info = env.reset(seed=seed + j)
            episode = {"seed": seed + j, "steps": 0, "return": 0.0, "distance": 0.0, "completed": False}
            result.episodes.append(episode)
            x0 = float(info.get("x", 0.0))
            k = -1
            try:
                link.send("reset")
                answer = link.receive(start_timeout if j == 0 else deadline)
                if answer != "ok":
                    raise LinkFault("garbage", f"answered {answer[:80]!r} to reset, expected 'ok'")
                tick = first_tick = time.perf_counter()
                for k in range(10 ** 9):
                    if realtime:
                        wait = tick - time.perf_counter()
                        if wait > 0:
                            time.sleep(wait)
                    t0 = time.perf_counter()
                    link.send(f"{k} " + " ".join(f"{float(v):.9g}" for v in np.asarray(obs, np.float32)))
                    line = link.receive(deadline)
                    latency = time.perf_counter() - t0
                    action = parse_answer(line, k)
                    result.latencies.append(latency)
                    result.overruns += latency > dt
                    obs, reward, terminated, truncated, info = env.step(np.array([action], dtype=np.float32))
                    episode["steps"] += 1
                    episode["return"] += float(reward)
                    episode["distance"] = float(info.get("x", 0.0)) - x0
                    if writer:
                        writer.writerow([j, seed + j, k, f"{info.get('time', (k + 1) * dt):.4f}",
                                         f"{latency * 1e3:.4f}", f"{action:.9g}", f"{info.get('x', 0.0):.6f}",
                                         f"{float(reward):.6g}", ""])
                    bar.update(1)
                    if on_step is not None:
                        on_step(k, link)
                    tick += dt
                    episode["wall_seconds"] = time.perf_counter() - first_tick
                    if terminated or truncated:
                        episode["completed"] = True
                        break
            except LinkFault as fault:
                step = max(k, 0)
                result.failed, result.fault, result.fault_kind, result.fault_step = True, str(fault), fault.kind, step
                if "at step" not in result.fault:
                    result.fault = f"{fault} (episode {j}, step {step})"
                env.step(np.zeros(1, dtype=np.float32))  # the safe state: no motor command
                if writer:
                    writer.writerow([j, seed + j, step, "", "", "0", "", "", f"fault ({fault.kind}): {fault}; "
                                     "motor command set to 0"])
                break
    finally:
        bar.close()
        result.wall_seconds = time.perf_counter() - started
        link.close()
        if log_file is not None:
            log_file.close()
        if out is not None:
            write_json(os.path.join(out, "hil.json"), {
                "schema": HIL_SCHEMA, **(meta or {}), "control_period_s": dt, "deadline_s": deadline,
                "realtime": realtime, "link": getattr(link, "description", str(link)),
                "failed": result.failed, "fault": result.fault, "fault_kind": result.fault_kind,
                "fault_step": result.fault_step, "steps": result.steps, "overruns": int(result.overruns),
                "wall_seconds": result.wall_seconds, "latency": latency_summary(result.latencies),
                "episodes": result.episodes})
    return result
