"""Are the identification's standard errors honest on robots and data it was not tuned on? Coverage of the
true values over random robots, excitations, channel sets and noise levels.

    python benchmarks/identify_coverage.py --fits 200 --out identify-coverage.jsonl   # docs/identify.md
    python benchmarks/identify_coverage.py --fits 10                                  # a quick look

Each fit i (seed 20000 + i: never the benchmark's test seeds 0-99) draws

* a robot: 1 to 4 of the fittable parameters `POOL` (never two that the equations see only through a
  combination), each moved 10-20 % up or down from Table I (the injection port 5-15 mm up or down), the
  others at Table I;
* 2 or 3 runs of 3 or 4 s at 50, 100 or 200 Hz, each under a random torque profile within the motor's
  limit: steps, sign switches, chirps (0.2 to 3 Hz) or ramps through zero;
* 1 to 3 measured channels (at least one of the carrier or the core) with white noise of a random level,
  given to the fit (three fits in four) or estimated by it;

then fits the moved parameters from Table I with `identify`. A fit counts when it describes the data and
every standard error is reliable; the true value's distance z = (estimate − truth) / SE is recorded per
parameter. Printed: per parameter and overall, the fraction of |z| ≤ 1 and ≤ 2 (68.3 % and 95.4 % if the
errors are honest, with a Wilson 95 % interval), the fits flagged (data-unidentifiable or not describing
the data), and whether any fit ended with χ²/dof > 1.5 unflagged. ``--out`` appends one JSON line per fit
as it ends, and a rerun with the same file continues where it stopped.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from fluidroll_env import FluidRollParams
from fluidroll_env.physics.settings import EnvSettings
from fluidroll_env.studies.identify import Run, identify, simulate
from fluidroll_env.studies.identify.structure import structural_groups

POOL = ("drag_coefficient", "bend_loss_coefficient", "screw_efficiency", "rod_mass", "rod_friction",
        "injection_line_height", "body_inertia", "body_mass", "core_mass", "expansion_loss_coefficient")
"""The parameters a random robot moves and its fit estimates."""
NOISE_RANGE = {"theta": (0.002, 0.02), "theta_dot": (0.01, 0.1), "gamma": (0.002, 0.02), "phi": (0.002, 0.02),
               "rod_position": (2e-5, 2e-4)}
"""Log-uniform ranges of the noise levels (rad, rad/s, m)."""
BODY_CHANNELS = ("theta", "theta_dot", "gamma", "phi")
SEED = 20_000
LIMIT = EnvSettings().max_torque


def torque_profile(kind: str, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A torque profile (N·m) of the kind ``kind`` at the time stamps ``t`` (s), within the motor's limit."""
    high = rng.uniform(0.5, 1.0) * LIMIT
    if kind == "steps":
        levels = rng.uniform(0.2, 1.0, 8) * high
        return levels[np.minimum((t / rng.uniform(0.4, 1.0)).astype(int), 7)]
    if kind == "switches":
        period = rng.uniform(0.3, 1.2)
        return np.where(np.floor(t / period) % 2 == 0, high, -rng.uniform(0.5, 1.0) * high)
    if kind == "chirp":
        f0, f1 = rng.uniform(0.2, 0.8), rng.uniform(1.0, 3.0)
        phase = 2 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t * t / t[-1])
        return high * np.sin(phase + rng.uniform(0, 2 * math.pi))
    return high * (2.0 * t / t[-1] - 1.0) * rng.choice([-1.0, 1.0])  # a ramp through zero


def draw_case(i: int) -> dict:
    """The robot, runs and fit of case ``i`` (seeded by `SEED` + i)."""
    rng = np.random.default_rng(SEED + i)
    while True:
        names = sorted(rng.choice(POOL, size=int(rng.integers(1, 5)), replace=False).tolist())
        if not structural_groups(FluidRollParams(), names):
            break
    table = FluidRollParams()
    truth = {}
    for n in names:
        sign = rng.choice([-1.0, 1.0])
        if n == "injection_line_height":
            truth[n] = sign * rng.uniform(0.005, 0.015)
        else:
            value = getattr(table, n) * (1.0 + sign * rng.uniform(0.10, 0.20))
            truth[n] = min(value, 0.99) if n == "screw_efficiency" else value
    robot = table.replace(**truth)
    rate = float(rng.choice([50.0, 100.0, 200.0]))
    duration = float(rng.choice([3.0, 4.0]))
    t = np.round(np.arange(int(duration * rate) + 1) / rate, 9)
    body = [str(c) for c in rng.choice(BODY_CHANNELS, size=int(rng.integers(1, 3)), replace=False)]
    channels = body + (["rod_position"] if rng.random() < 0.6 else [])
    levels = {c: float(math.exp(rng.uniform(*np.log(NOISE_RANGE[c])))) for c in channels}
    given = bool(rng.random() < 0.75)
    runs = []
    for k in range(int(rng.integers(2, 4))):
        kind = str(rng.choice(["steps", "switches", "chirp", "ramp"]))
        torque = torque_profile(kind, t, rng)
        states = simulate(robot, t, torque)
        clean = {"theta": states[:, 0], "theta_dot": states[:, 1], "gamma": states[:, 2],
                 "phi": states[:, 0] + states[:, 2], "rod_position": states[:, 4]}
        measured = {c: clean[c] + rng.normal(0.0, levels[c], t.size) for c in channels}
        sigma = {c: np.full(t.size, levels[c]) for c in channels} if given else {}
        runs.append(Run(f"{k}-{kind}", t, torque, measured, sigma))
    return {"names": names, "truth": truth, "runs": runs, "levels": levels, "given": given, "rate": rate,
            "duration": duration}


def run_case(i: int) -> dict:
    """Fit case ``i`` and return its record (a JSON-able dict)."""
    case = draw_case(i)
    t0 = time.perf_counter()
    result = identify(case["runs"], case["names"])
    seconds = time.perf_counter() - t0
    z = {}
    for n, est, se in zip(result.names, result.estimate, result.standard_error):
        z[n] = None if se is None else (float(est) - case["truth"][n]) / se
    chi2 = 2.0 * result.cost / max(result.dof, 1)
    return {"case": i, "names": case["names"], "truth": case["truth"], "channels": list(case["levels"]),
            "noise": case["levels"], "noise_given": case["given"], "runs": [r.name for r in case["runs"]],
            "rate_hz": case["rate"], "duration_s": case["duration"], "z": z,
            "estimate": dict(zip(result.names, map(float, result.estimate))),
            "standard_error": dict(zip(result.names, result.standard_error)), "reduced_chi2": chi2,
            "describes_data": result.verdict is None, "verdict": result.verdict,
            "unidentifiable": result.unidentifiable, "starts": result.quality.get("starts"), "seconds": seconds,
            "evaluations": result.nfev}


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def summarize(records: list[dict]) -> dict:
    """Coverage per parameter and overall, the flagged fits and the unflagged bad ones."""
    counted = [r for r in records if r["describes_data"] and not r["unidentifiable"]
               and all(v is not None for v in r["z"].values())]
    per: dict[str, list[float]] = {}
    for r in counted:
        for n, v in r["z"].items():
            per.setdefault(n, []).append(v)
    allz = np.array([v for vs in per.values() for v in vs])
    out = {"fits": len(records), "counted": len(counted), "pairs": int(allz.size),
           "not_describing": sum(not r["describes_data"] for r in records),
           "data_unidentifiable": sum(bool(r["unidentifiable"]) for r in records),
           "unflagged_chi2_above_1.5": sum(r["describes_data"] and r["reduced_chi2"] > 1.5 for r in records),
           "per_parameter": {}}
    for n in POOL:
        if n in per:
            z = np.abs(per[n])
            out["per_parameter"][n] = {"pairs": int(z.size), "within_1": float(np.mean(z <= 1)),
                                       "within_2": float(np.mean(z <= 2))}
    if allz.size:
        k2 = int(np.sum(np.abs(allz) <= 2))
        out["within_1"] = float(np.mean(np.abs(allz) <= 1))
        out["within_2"] = k2 / allz.size
        out["within_2_interval"] = wilson_interval(k2, allz.size)
    return out


def print_summary(s: dict) -> None:
    print(f"{s['fits']} fits: {s['counted']} counted ({s['pairs']} (fit, parameter) pairs), "
          f"{s['not_describing']} flagged as not describing the data, {s['data_unidentifiable']} flagged as "
          f"data-unidentifiable; unflagged fits with chi2/dof > 1.5: {s['unflagged_chi2_above_1.5']}")
    print(f"{'parameter':<28} {'pairs':>6} {'within 1 SE':>12} {'within 2 SE':>12}")
    for n, e in s["per_parameter"].items():
        print(f"{n:<28} {e['pairs']:>6} {e['within_1']:>12.1%} {e['within_2']:>12.1%}")
    if "within_2" in s:
        low, high = s["within_2_interval"]
        print(f"all parameters: within ±2 SE {s['within_2']:.1%} (95 % interval {low:.1%} – {high:.1%}; honest "
              f"errors give 95.4 %), within ±1 SE {s['within_1']:.1%} (honest: 68.3 %)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fits", type=int, default=10, help="random cases to fit (default 10)")
    p.add_argument("--first", type=int, default=0, help="index of the first case (seed 20000 + index)")
    p.add_argument("--out", default=None, help="JSON-lines file of the fits (appended; a rerun resumes)")
    args = p.parse_args(argv)
    if args.fits < 1:
        p.error("--fits must be at least 1")
    records = []
    if args.out and os.path.exists(args.out):
        with open(args.out, encoding="utf-8") as f:
            records = [json.loads(line) for line in f if line.strip()]
    done = {r["case"] for r in records}
    todo = [i for i in range(args.first, args.first + args.fits) if i not in done]
    records = [r for r in records if args.first <= r["case"] < args.first + args.fits]
    if done and args.out:
        print(f"{args.out}: {len(records)} fits done, {len(todo)} to go", flush=True)
    for n, i in enumerate(todo, start=1):
        r = run_case(i)
        records.append(r)
        if args.out:
            with open(args.out, "a", encoding="utf-8") as f:  # one line per fit: a crash loses at most this one
                f.write(json.dumps(r) + "\n")
        zs = " ".join(f"{k}={'–' if v is None else f'{v:+.2f}'}" for k, v in r["z"].items())
        flag = "" if r["describes_data"] else "  BAD FIT"
        print(f"[{n}/{len(todo)}] case {i}: {r['seconds']:.1f} s, chi2/dof {r['reduced_chi2']:.3f}, {zs}{flag}",
              flush=True)
    print()
    print_summary(summarize(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
