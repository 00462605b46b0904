"""Are the identification's standard errors honest? Coverage of the true values over noisy repetitions.

    python benchmarks/identify_coverage.py                      # 20 repetitions, noise levels given
    python benchmarks/identify_coverage.py --repetitions 100 --estimate-sigma

The robot of docs/identify.md's example (Table I with 20 % more drag, 10 % less screw
efficiency, the injection port 1 cm up, a rod 10 % heavier) runs three 4 s runs from rest
under three torque profiles (constant 0.30 mN·m, a ramp 0.15 → 0.35 mN·m, a square wave
between 0.35 and 0.20 mN·m), sampled at 100 Hz. Each repetition adds fresh white noise to θ
(σ 5 mrad) and the rod position (σ 50 µm), seeded 10000 + i, and fits the four parameters from
Table I. Printed: for each parameter, the fraction of fits whose true value lies within ±1 and
±2 standard errors (68 % and 95 % if the errors are honest), the mean and spread of
z = (estimate − truth) / SE, the mean standard error against the estimates' own spread; then the
fit times. ``--estimate-sigma`` leaves the noise levels out of the fit, which then estimates them
from its residuals.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

import numpy as np

from fluidroll_env import FluidRollParams
from fluidroll_env.studies.identify import Run, identify, simulate

TRUTH = FluidRollParams(drag_coefficient=0.96, screw_efficiency=0.864, injection_line_height=0.01, rod_mass=0.22)
FITTED = ("drag_coefficient", "screw_efficiency", "injection_line_height", "rod_mass")
NOISE = {"theta": 0.005, "rod_position": 5e-5}
SEED = 10_000  # noise seeds 10000 + i: never the benchmark's test seeds 0-99


def clean_runs(rate_hz: float = 100.0, duration: float = 4.0) -> tuple[np.ndarray, dict, dict]:
    """The time stamps, the torque profiles and the noise-free θ and rod position of the three runs."""
    t = np.round(np.arange(int(duration * rate_hz) + 1) / rate_hz, 9)
    profiles = {"constant": np.full(t.shape, 0.30e-3), "ramp": 0.15e-3 + 0.20e-3 * t / duration,
                "square": np.where(np.floor(t / 0.5) % 2 == 0, 0.35e-3, 0.20e-3)}
    clean = {}
    for name, torque in profiles.items():
        states = simulate(TRUTH, t, torque)
        clean[name] = {"theta": states[:, 0], "rod_position": states[:, 4]}
    return t, profiles, clean


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repetitions", type=int, default=20, help="noisy repetitions (fits)")
    p.add_argument("--estimate-sigma", action="store_true", help="do not give the noise levels to the fit")
    args = p.parse_args(argv)

    t, profiles, clean = clean_runs()
    truth = np.array([getattr(TRUTH, n) for n in FITTED])
    estimates, errors, seconds, failures = [], [], [], 0
    identify([Run(k, t, profiles[k], clean[k]) for k in profiles], FITTED[:1])  # compile and warm up
    for i in range(args.repetitions):
        rng = np.random.default_rng(SEED + i)
        runs = []
        for name, torque in profiles.items():
            measured = {c: v + rng.normal(0.0, NOISE[c], v.size) for c, v in clean[name].items()}
            sigma = {} if args.estimate_sigma else {c: np.full(t.size, NOISE[c]) for c in measured}
            runs.append(Run(name, t, torque, measured, sigma))
        t0 = time.perf_counter()
        result = identify(runs, FITTED)
        seconds.append(time.perf_counter() - t0)
        if any(se is None for se in result.standard_error) or not result.success:
            failures += 1
            continue
        estimates.append(result.estimate)
        errors.append(np.array(result.standard_error, dtype=float))
        z = (result.estimate - truth) / errors[-1]
        print(f"fit {i + 1:3d}: {seconds[-1]:5.2f} s, {result.nfev:3d} evaluations, z = "
              + " ".join(f"{v:+5.2f}" for v in z), flush=True)
    est, se = np.array(estimates), np.array(errors)
    z = (est - truth) / se
    n = len(est)
    print()
    levels = "estimated by the fit" if args.estimate_sigma else "given"
    print(f"{n} fits of {args.repetitions} with standard errors ({failures} without); noise levels {levels}; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    print(f"{'parameter':<24} {'truth':>8} {'within 1 SE':>12} {'within 2 SE':>12} {'mean z':>8} {'std z':>7} "
          f"{'mean SE':>10} {'std est.':>10}")
    for j, name in enumerate(FITTED):
        within = [np.mean(np.abs(z[:, j]) <= k) for k in (1, 2)]
        print(f"{name:<24} {truth[j]:>8.4g} {within[0]:>12.0%} {within[1]:>12.0%} "
              f"{z[:, j].mean():>+8.2f} {z[:, j].std(ddof=1):>7.2f} {se[:, j].mean():>10.3g} "
              f"{est[:, j].std(ddof=1):>10.3g}")
    inside = np.abs(z) <= 2
    low, high = wilson_interval(int(inside.sum()), inside.size)
    print(f"all parameters: true value within ±2 SE in {inside.mean():.1%} of {inside.size} (fit, parameter) pairs "
          f"(95 % interval {low:.1%} – {high:.1%}; honest errors give 95.4 %); within ±1 SE in "
          f"{np.mean(np.abs(z) <= 1):.1%} (honest: 68.3 %)")
    print(f"fit time: mean {np.mean(seconds):.2f} s, max {np.max(seconds):.2f} s (3 runs of 4 s, 4 parameters)")
    return 0


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


if __name__ == "__main__":
    sys.exit(main())
