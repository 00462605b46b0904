"""``python -m fluidroll_env.export SPEC [SPEC ...] --format onnx|torchscript|c --out DIR``.

One spec: its files go into ``DIR``. Several: each into ``DIR/<name>`` (the model file's name, or
the pd law's with its env id). ``--check N`` compares every export with the original controller on
N observations recorded from test episodes (seeds 0, 1, …) and fails above ``--tolerance``;
``--footprint`` times the C step and prints the footprint table (also written to
``DIR/footprint.md``). Exit status 0, or 2 with one line naming what is wrong.
"""

from __future__ import annotations

import argparse
import os
import re
import sys

__all__ = ["main", "parse_args"]


def parse_args(argv=None) -> argparse.Namespace:
    from .exporter import FORMATS

    p = argparse.ArgumentParser(prog="python -m fluidroll_env.export", description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("specs", nargs="+", metavar="SPEC",
                   help="a trained agent (<model>.zip, <algo>:<model>.zip, a train.py run folder) or pd / pd-raw")
    p.add_argument("--format", nargs="+", default=["onnx", "c"], choices=FORMATS, dest="formats",
                   help="what to write: policy.onnx, policy.pt, or the C pair fluidroll_policy.h/.c")
    p.add_argument("--out", required=True, help="folder of the export (several specs: one sub-folder each)")
    p.add_argument("--env", default=None,
                   help="env id of a pd law (default FluidRoll-v0) or of an agent with no record of its env")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="K:V", help="env keyword arguments (Python literals)")
    p.add_argument("--params-file", default=None, help="the robot's parameters (JSON/YAML, e.g. from identify)")
    p.add_argument("--check", type=int, default=0, metavar="N",
                   help="compare each export with the original on N observations of test episodes")
    p.add_argument("--tolerance", type=float, default=1e-5, help="largest |Δ action| --check accepts")
    p.add_argument("--footprint", action="store_true", help="time the C step and print the footprint table")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    return p.parse_args(argv)


def _name(loaded) -> str:
    if loaded.source["kind"] == "pd":
        base = f"{loaded.spec}-{loaded.env_id}"
    else:
        model = loaded.source["model"]
        base = os.path.basename(os.path.normpath(model))[:-4]
        parent = os.path.basename(os.path.dirname(os.path.abspath(model)))
        base = base if base not in ("best_model", loaded.env_id) else f"{parent}-{base}"
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", base)


def run(args) -> list[tuple[str, dict]]:
    """Export every spec of ``args``; returns ``(name, manifest)`` pairs."""
    import torch

    from ...control import CPolicy, OnnxPolicy
    from ...studies.evaluation import parse_env_kwargs
    from ...train.hyperparams import with_params_file
    from ...util.atomic import write_json, write_text
    from .check import max_deviation, record
    from .exporter import export_policy, load_policy
    from .footprint import footprint, footprint_table
    from .program import ExportError

    torch.set_num_threads(1)  # small networks: threads cost more than they give
    if args.check < 0 or not args.tolerance > 0:
        raise ExportError("--check must be ≥ 0 and --tolerance > 0")
    env_kwargs = with_params_file(parse_env_kwargs(args.env_kwargs), args.params_file)
    done, rows = [], []
    for spec in args.specs:
        loaded = load_policy(spec, args.env, env_kwargs)
        name = _name(loaded)
        out = args.out if len(args.specs) == 1 else os.path.join(args.out, name)
        data = export_policy(loaded, out, args.formats)
        if args.check:
            episodes = record(loaded.env, loaded.controller, args.check, progress=not args.no_progress)
            n = sum(len(e.actions) for e in episodes)
            checks = {}
            if "onnx" in args.formats:
                checks["onnx"] = max_deviation(OnnxPolicy(os.path.join(out, "policy.onnx")), episodes, loaded.env)
            if "c" in args.formats:
                checks["c"] = max_deviation(CPolicy(out), episodes, loaded.env)
            data["check"] = {"observations": n, "episodes": len(episodes), "seeds": [e.seed for e in episodes],
                             "max_abs_action_difference": checks, "tolerance": args.tolerance}
            print(f"{name}: on {n} observations of test episodes {episodes[0].seed}–{episodes[-1].seed}, largest "
                  f"|Δ action| " + ", ".join(f"{k} {v:.2e}" for k, v in checks.items()), file=sys.stderr)
            bad = {k: v for k, v in checks.items() if not v <= args.tolerance}
            if bad:
                write_json(os.path.join(out, "manifest.json"), data)
                raise ExportError(f"{name}: the export differs from the original by {bad} > {args.tolerance}")
        if args.footprint:
            if "c" not in args.formats:
                raise ExportError("--footprint times the C export: add c to --format")
            data["footprint"] = footprint(loaded.program, out, data["control_period_s"])
            rows.append((name, data["footprint"]))
        write_json(os.path.join(out, "manifest.json"), data)
        print(f"{name}: {', '.join(args.formats)} written to {out}", file=sys.stderr)
        done.append((name, data))
    if rows:
        table = footprint_table(rows)
        command = "python -m fluidroll_env.export " + " ".join(sys.argv[1:]) if sys.argv[1:] else ""
        write_text(os.path.join(args.out, "footprint.md"), (f"`{command}`\n\n" if command else "") + table)
        print(table, end="")
    return done


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        run(args)
    except ValueError as exc:
        print(f"python -m fluidroll_env.export: error: {exc}", file=sys.stderr)
        return 2
    return 0
