"""The command line of system identification: ``python -m fluidroll_env.identify``.

    python -m fluidroll_env.identify run1.csv run2.csv run3.csv \\
        --fit drag_coefficient screw_efficiency injection_line_height rod_mass --out fit/

reads the measured runs, fits the named `FluidRollParams` fields (starting from Table I, or
from ``--params-file`` with ``--params`` overrides), prints the estimates with their standard
errors, the warnings and the fit time, and writes ``report.json``, the fitted parameter file
(``params.json``, which ``train.py``, ``evaluate.py`` and the paper study take with
``--params-file``), ``fit.png`` and ``residuals.png`` into ``--out``. Exit status: 0 when done,
2 for bad input (a one-line message naming the file, line and column, or the option), 3 when
the unknowns asked for cannot be determined: refused up front, with the combination named, where
the equations see them only through a combination; done and flagged where the data cannot
separate them; 4 when done but the fitted model does not describe the data (χ²/dof far above 1
or residuals with structure; the message names the run and time where it stops following them).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence

from ...physics.params import PARAMS_FILE_SUFFIXES, FluidRollParams
from ...physics.settings import INTEGRATOR_METHODS
from ...util.atomic import check_output_folder
from .fit import DEFAULT_STARTS, StructurallyUnidentifiable, identify
from .measurements import CHANNELS
from .problem import DEFAULT_SIGMA, FITTABLE_INITIAL
from .report import summary_table, write_outputs

__all__ = ["main", "parse_sigma", "parse_horizons", "BAD_INPUT_STATUS", "UNIDENTIFIABLE_STATUS", "BAD_FIT_STATUS"]

BAD_INPUT_STATUS = 2
"""Exit status for bad input (nothing is written)."""

UNIDENTIFIABLE_STATUS = 3
"""Exit status when some unknowns cannot be determined: structurally (refused before the fit, nothing is
written) or by these data (the fit is done and written, and flagged)."""

BAD_FIT_STATUS = 4
"""Exit status when the fit is done (and written) but the fitted model does not describe the data."""


def parse_horizons(items: Sequence[str]) -> str | list[float]:
    """``--horizons``: ``auto`` or increasing fractions of the longest run (none: the whole runs at once)."""
    if list(items) == ["auto"]:
        return "auto"
    out = []
    for item in items:
        try:
            out.append(float(item))
        except ValueError:
            raise ValueError(f"--horizons {item!r}: give 'auto' or fractions in (0, 1)") from None
    return out


def parse_sigma(items: Sequence[str] | None) -> dict[str, float]:
    """Noise levels from ``CHANNEL=VALUE`` strings (the channel's unit); ``ValueError`` naming a bad item."""
    out = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in CHANNELS:
            raise ValueError(f"--sigma {item!r} must be CHANNEL=VALUE with CHANNEL one of {', '.join(CHANNELS)}")
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"--sigma {item!r}: {text!r} is not a number") from None
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"--sigma {item!r}: a noise level must be a finite number > 0")
        out[name] = value
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m fluidroll_env.identify",
        description="Fit FluidRoll's parameters to measured runs of a robot (system identification); "
                    "the file format is in docs/identify.md.",
    )
    p.add_argument("measurements", nargs="+", metavar="CSV",
                   help="measurement files: one run each, or several runs told apart by a 'run' column")
    p.add_argument("--fit", nargs="+", required=True, metavar="NAME",
                   help="FluidRollParams fields to estimate, e.g. drag_coefficient screw_efficiency")
    p.add_argument("--fit-initial", nargs="+", default=[], metavar="KEY", choices=FITTABLE_INITIAL,
                   help=f"initial state entries to estimate for every run: {', '.join(FITTABLE_INITIAL)}")
    p.add_argument("--params-file", default=None, metavar="PATH",
                   help="starting and fixed parameters, a JSON or YAML parameter file (default: Table I)")
    p.add_argument("--params", nargs="+", default=[], metavar="NAME=VALUE",
                   help="parameter overrides on top of --params-file, e.g. pipe_port_height=0.02")
    p.add_argument("--sigma", nargs="+", default=[], metavar="CHANNEL=VALUE",
                   help="noise standard deviation of channels whose files give none, e.g. theta=0.005 "
                        "(default: estimated from the residuals, starting from "
                        + ", ".join(f"{c}={v:g}" for c, v in DEFAULT_SIGMA.items()) + ")")
    p.add_argument("--out", default="identify-results", metavar="DIR",
                   help="folder for report.json, the fitted parameter file and the figures (default: "
                        "identify-results)")
    p.add_argument("--params-out", default=None, metavar="PATH",
                   help="the fitted parameter file, .json, .yml or .yaml (default: <out>/params.json)")
    p.add_argument("--max-step", type=float, default=None, metavar="S",
                   help="longest time step accepted between two samples in s (default: 3 times the run's "
                        "median step); a longer one is a gap and is refused")
    p.add_argument("--horizons", nargs="*", default=["auto"], metavar="FRACTION",
                   help="fit the runs' openings first, each fit starting the next: 'auto' (default) grows them "
                        "to where the fit still follows the data; or these fractions of the longest run; give "
                        "none to fit the whole runs at once")
    p.add_argument("--starts", type=int, default=DEFAULT_STARTS, metavar="N",
                   help=f"further starting points tried when a fit does not describe the data (default "
                        f"{DEFAULT_STARTS})")
    p.add_argument("--max-nfev", type=int, default=200, metavar="N",
                   help="most residual evaluations per least-squares solve (default 200)")
    p.add_argument("--integrator", default="auto", choices=sorted(INTEGRATOR_METHODS),
                   help="integrator of the simulation (default auto: as the environments)")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (0 done, 2 bad input, 3 unidentifiable unknowns,
    4 a fit that does not describe the data)."""
    from ..paper.cli import parse_params

    parser = _parser()
    args = parser.parse_args(argv)
    prog = parser.prog
    try:
        base = FluidRollParams.from_file(args.params_file) if args.params_file else None
        params = parse_params(args.params, base)
        sigma = parse_sigma(args.sigma)
        if args.max_step is not None and not (math.isfinite(args.max_step) and args.max_step > 0):
            raise ValueError(f"--max-step must be a finite number of seconds > 0, got {args.max_step!r}")
        if args.max_nfev < 1:
            raise ValueError(f"--max-nfev must be at least 1, got {args.max_nfev}")
        if args.starts < 0:
            raise ValueError(f"--starts must be at least 0, got {args.starts}")
        horizons = parse_horizons(args.horizons)
        check_output_folder(args.out)  # before the fit, not after it
        if args.params_out:
            _check_params_out(args.params_out)
        start = time.perf_counter()
        result = identify(args.measurements, args.fit, params=params, fit_initial=args.fit_initial, sigma=sigma,
                          integrator=args.integrator, max_step=args.max_step, horizons=horizons,
                          max_nfev=args.max_nfev, starts=args.starts, progress=not args.no_progress)
        seconds = time.perf_counter() - start
    except StructurallyUnidentifiable as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return UNIDENTIFIABLE_STATUS
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return BAD_INPUT_STATUS
    print(summary_table(result), end="")
    print(f"fit time: {seconds:.2f} s ({len(result.runs)} runs, {len(result.names)} unknowns, "
          f"{result.nfev} evaluations, {result.njev} Jacobians)")
    paths = write_outputs(result, args.out, params_file=args.params_out, plots=not args.no_plots)
    print(f"fitted parameters: {paths['params']} (use it with --params-file)")
    print(f"report: {paths['report']}" + (f"; figures: {paths['fit']}, {paths['residuals']}" if "fit" in paths
                                          else ""))
    if result.verdict is not None:
        print(f"{prog}: bad fit: {result.verdict}", file=sys.stderr)
        return BAD_FIT_STATUS
    if result.unidentifiable:
        print(f"{prog}: the data cannot determine " + "; ".join(" + ".join(g) for g in result.unidentifiable)
              + " (see the warnings)", file=sys.stderr)
        return UNIDENTIFIABLE_STATUS
    return 0


def _check_params_out(path: str) -> None:
    if os.path.splitext(path)[1].lower() not in PARAMS_FILE_SUFFIXES:
        raise ValueError(f"--params-out {path}: the name must end in {', '.join(PARAMS_FILE_SUFFIXES)}")
    check_output_folder(os.path.dirname(os.path.abspath(path)))


if __name__ == "__main__":
    sys.exit(main())
