"""The study from start to end, and its command line: ``python -m fluidroll_env.studies.paper``."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Sequence

from ...envs.core import MAX_START_RATE
from ...physics.params import FluidRollParams
from ...physics.settings import EnvSettings
from ...util.atomic import check_output_folder
from .cases import (
    DEFAULT_SCAN_POINTS,
    DEFAULT_SCAN_RANGE,
    DEFAULT_TOLERANCE,
    FIGURE_FILES,
    PAPER_CRITICAL_TORQUE_MNM,
    PAPER_DURATION,
    PAPER_INITIAL_RATES,
    PAPER_TORQUES_MNM,
    check_steps,
    simulate_study,
)
from .claims import study_results
from .figures import write_outputs

__all__ = ["run_study", "parse_params", "main"]


def run_study(params=None, *, out: str | None = None, figures: bool = True,
              torques: Sequence[float] = PAPER_TORQUES_MNM, initial_rates: Sequence[float] = PAPER_INITIAL_RATES,
              scan_points: int = DEFAULT_SCAN_POINTS, scan_range: tuple[float, float] = DEFAULT_SCAN_RANGE,
              tolerance: float = DEFAULT_TOLERANCE, dt: float = EnvSettings.dt, duration: float = PAPER_DURATION,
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


def parse_params(items: Sequence[str] | None, base: FluidRollParams | None = None) -> FluidRollParams:
    """``base`` (default: Table I) with the ``NAME=VALUE`` strings applied; numbers are parsed, anything else
    stays a string.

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
    return dataclasses.replace(base if base is not None else FluidRollParams(), **changes)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fluidroll-paper",
        description="Reproduce Section V of the paper (Figs. 4-7, the critical torque and the paper's claims) "
                    "with FluidRoll-v0, or rerun the study for another design or a fitted robot with --params "
                    "or --params-file.",
    )
    p.add_argument("--out", default="paper-figures", metavar="DIR",
                   help="folder for the figures, results.json and claims.md (default: paper-figures)")
    p.add_argument("--params-file", default=None, metavar="PATH",
                   help="the robot's parameters, a JSON or YAML parameter file (e.g. fitted by python -m "
                        "fluidroll_env.identify; default: Table I)")
    p.add_argument("--params", nargs="+", default=[], metavar="NAME=VALUE",
                   help="FluidRollParams overrides (on top of --params-file), e.g. core_mass=0.3 "
                        "pipe_reynolds_speed=pump")
    p.add_argument("--dt", type=float, default=EnvSettings.dt,
                   help=f"control step in s (default {EnvSettings.dt:g}); must divide --duration")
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
        base = FluidRollParams.from_file(args.params_file) if args.params_file else None
        params = parse_params(args.params, base)
    except ValueError as exc:
        parser.error(str(exc))
    if not (math.isfinite(args.dt) and args.dt > 0 and math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--dt and --duration must be finite and > 0, got {args.dt!r} and {args.duration!r}")
    try:
        check_steps(args.duration, args.dt)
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
