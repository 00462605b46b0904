"""Identify a robot from synthetic measurements: the worked example of docs/identify.md.

    python examples/identify_synthetic.py --out identify-example

1. A "prototype" whose parameters differ from Table I: 20 % more drag (C_D 0.96), 10 % less
   screw efficiency (η 0.864), the injection port 1 cm up (Z_il 0.01 m) and a rod 10 %
   heavier (m_L 0.22 kg).
2. Three 4 s runs of it from rest under different motor-torque profiles, sampled at 100 Hz,
   with white measurement noise on the carrier angle θ (σ 5 mrad, as from an integrated IMU
   rate) and on the pump rod position (σ 50 µm, as from an encoder), written as CSV files in
   the measurement format (``<out>/run_*.csv``).
3. The four parameters fitted from θ and the rod position only, starting from Table I, with
   the same function that ``python -m fluidroll_env.identify`` runs; the table is printed with
   the true values beside the estimates, and the report, the fitted parameter file and the
   figures are written into ``<out>/fit``.

The noise is drawn from ``numpy.random.default_rng(--seed)`` (default 10000).
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

import numpy as np

from fluidroll_env import FluidRollParams
from fluidroll_env.studies.identify import Run, identify, simulate, summary_table, write_outputs, write_runs

TRUTH = FluidRollParams(drag_coefficient=0.96, screw_efficiency=0.864, injection_line_height=0.01, rod_mass=0.22)
"""The prototype's parameters (the others are Table I's)."""
FITTED = ("drag_coefficient", "screw_efficiency", "injection_line_height", "rod_mass")
NOISE = {"theta": 0.005, "rod_position": 5e-5}
"""Measurement noise standard deviations: rad and m."""
RATE_HZ = 100.0
DURATION = 4.0


def torque_profiles(time: np.ndarray) -> dict[str, np.ndarray]:
    """The three runs' motor torques (N·m) at the time stamps ``time`` (s)."""
    return {
        "constant": np.full(time.shape, 0.30e-3),
        "ramp": 0.15e-3 + 0.20e-3 * time / DURATION,
        "square": np.where(np.floor(time / 0.5) % 2 == 0, 0.35e-3, 0.20e-3),
    }


def synthetic_runs(truth: FluidRollParams, rng: np.random.Generator) -> list[Run]:
    """Three noisy runs of ``truth``: θ and the rod position measured, with the noise levels in the files."""
    time = np.round(np.arange(int(DURATION * RATE_HZ) + 1) / RATE_HZ, 9)
    runs = []
    for name, torque in torque_profiles(time).items():
        states = simulate(truth, time, torque)
        measured = {"theta": states[:, 0] + rng.normal(0.0, NOISE["theta"], time.size),
                    "rod_position": states[:, 4] + rng.normal(0.0, NOISE["rod_position"], time.size)}
        sigma = {c: np.full(time.size, s) for c, s in NOISE.items()}
        runs.append(Run(name, time, torque, measured, sigma))
    return runs


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="identify-example", help="folder for the CSV files and the fit's outputs")
    p.add_argument("--seed", type=int, default=10_000, help="seed of the measurement noise")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    args = p.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    paths = []
    for run in synthetic_runs(TRUTH, rng):
        path = os.path.join(args.out, f"run_{run.name}.csv")
        write_runs(path, run, comments=[f"synthetic run {run.name!r} of the prototype of "
                                        "examples/identify_synthetic.py; torque in N·m, theta in rad, "
                                        "rod_position in m"])
        paths.append(path)
    print(f"wrote {', '.join(paths)}")

    result = identify(paths, FITTED, progress=False)
    print(summary_table(result), end="")
    print(f"fit time: {result.seconds:.2f} s")
    print()
    print(f"{'parameter':<24} {'truth':>10} {'estimate':>12} {'std. error':>11} {'(est - truth)/SE':>17}")
    for name, estimate, se in zip(result.names, result.estimate, result.standard_error):
        truth = getattr(TRUTH, name)
        z = "–" if se is None else f"{(estimate - truth) / se:+.2f}"
        print(f"{name:<24} {truth:>10.6g} {estimate:>12.6g} {se if se is None else f'{se:.3g}':>11} {z:>17}")
    written = write_outputs(result, os.path.join(args.out, "fit"), plots=not args.no_plots)
    print(f"\nfitted parameter file: {written['params']}")
    command = ["python", "-m", "fluidroll_env.identify", *paths, "--fit", *FITTED, "--out", os.path.join(args.out,
                                                                                                        "fit")]
    print(f"the same fit from the command line: {shlex.join(command)}")
    print(f"then, e.g.: python evaluate.py --controllers pd const:best --params-file {written['params']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
