"""The benchmark from start to end, and its command line: ``python -m fluidroll_env.benchmark``."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from ...util.atomic import check_output_folder
from .config import BenchmarkConfig, cells, validate

__all__ = ["run_benchmark", "write_benchmark_report", "main", "parse_args"]


def _log(*args, **kwargs):
    print(*args, **kwargs, file=sys.stderr, flush=True)


def _progress(config: BenchmarkConfig, total: int, start: int):
    """A callback for `run_workers` that moves a bar over the grid's cells and names each finished one."""
    from ...util.progress import progress_bar

    bar = progress_bar(total, f"grid {config.name}", config.progress, unit="cell", leave=True)
    bar.update(start)
    seen = set()

    def update(state):
        new = [k for k in state["done"] if k not in seen]
        for key in new:
            seen.add(key)
            result = state["done"][key]
            if "final" in result:
                final, best = result["final"], result["best"]
                text = (f"{key}: final {sum(final['episodes']['return']) / len(final['episodes']['return']):.4f}, "
                        f"best checkpoint {sum(best['episodes']['return']) / len(best['episodes']['return']):.4f} "
                        f"(step {best['num_timesteps']:,}), {result['train_seconds']:.0f} s")
                if config.progress and hasattr(bar, "write"):
                    bar.write(text)
        bar.n = len(state["done"])
        bar.set_postfix_str(f"{len(state['running'])} running")

    return bar, update


def write_benchmark_report(config: BenchmarkConfig, algorithms: dict | None = None, study=None, log=_log) -> dict:
    """Run the baselines, compute the statistics and write the reports of a complete grid; returns the results."""
    from .analysis import analyse, run_baselines
    from .grid import grid_state, open_grid
    from .report import write_report

    algorithms = validate(config) if algorithms is None else algorithms
    study = open_grid(config, algorithms) if study is None else study
    state = grid_state(study, cells(config))
    missing = [c.key for c in cells(config) if c.key not in state["done"]]
    if missing:
        raise ValueError(f"the grid is not complete: {len(missing)} cells to do ({', '.join(missing[:4])}"
                         f"{' ...' if len(missing) > 4 else ''}); run the command without --report-only")
    log(f"Running {', '.join(dict.fromkeys(['pd', 'const:best', *config.controllers]))} on the test episodes "
        "and computing the statistics ...")
    results = analyse(config, algorithms, state["done"], run_baselines(config))
    paths = write_report(results, config.folder)
    log(f"Report written to {os.path.join(config.folder, 'benchmark.md')} (and {', '.join(sorted(paths))})")
    return results


def run_benchmark(config: BenchmarkConfig, log=_log) -> tuple[int, dict | None]:
    """Do this machine's part of the grid, then (grid complete, ``config.report``) the report.

    Returns ``(status, results)``: 0 and the results (None without ``report``) when the grid is
    complete, 130 when interrupted (run the same command again to continue), 1 when a cell failed
    repeatedly. Bad options raise ``ValueError`` before anything is written.
    """
    from ...train.storage import masked_url
    from .grid import grid_state, grid_url, open_grid, run_workers

    algorithms = validate(config)
    check_output_folder(config.folder)
    study = open_grid(config, algorithms)
    wanted = cells(config)
    state = grid_state(study, wanted)
    n = config.worker_count()
    log(f"Grid {config.name!r} in {masked_url(grid_url(config))}: {len(state['done'])} of {len(wanted)} cells done, "
        f"{len(state['running'])} running elsewhere; {n or 'no'} worker process{'es' if n != 1 else ''} here "
        f"(runs in {os.path.join(config.folder, 'runs')})")
    bar, update = _progress(config, len(wanted), len(state["done"]))
    try:
        status = run_workers(config, algorithms, on_progress=update)
        update(grid_state(study, wanted))
    finally:
        bar.close()
    state = grid_state(study, wanted)
    if status == 130:
        log(f"Interrupted with {len(state['done'])} of {len(wanted)} cells done; the running cells start again "
            "when the same command is run again.")
        return 130, None
    if state["todo"] or state["running"]:
        errors = {k: v[-1] for k, v in state["errors"].items() if k not in state["done"]}
        log(f"The grid stopped with {len(state['done'])} of {len(wanted)} cells done"
            + (f"; failed: {'; '.join(f'{k}: {v}' for k, v in errors.items())}" if errors else ""))
        return 1, None
    if not config.report:
        return 0, None
    return 0, write_benchmark_report(config, algorithms, study, log)


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows a flag's default unless it is empty or its help already names it."""

    def _get_help_string(self, action):
        if action.default in ("", None, False) or "default:" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def parse_args(argv=None) -> argparse.Namespace:
    d = BenchmarkConfig()
    p = argparse.ArgumentParser(
        prog="python -m fluidroll_env.benchmark",
        description="Train K seeds of each algorithm, test their final and best models on held-out episodes "
                    "against the classical controllers and the best plan found, and report the statistics "
                    "(docs/benchmark.md).", formatter_class=_Formatter)
    p.add_argument("--env", default=d.env, help="registered FluidRoll env id")
    p.add_argument("--algos", nargs="+", default=list(d.algos), help="algorithms (ppo, sac, td3, a2c, ppo_lstm)")
    p.add_argument("--seeds", type=int, default=d.seeds, help="training seeds per algorithm: 0 … seeds − 1")
    p.add_argument("--episodes", type=int, default=d.episodes, help="test episodes: seeds 0 … episodes − 1 (≤ 100)")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes,
                   help="model-selection episodes per evaluation during training (seeds 10,000 + j)")
    p.add_argument("--eval-points", type=int, default=d.eval_points, help="evaluations during each training run")
    p.add_argument("-n", "--n-timesteps", type=int, default=d.n_timesteps, help="env steps per run (-1: the yml's)")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="training envs per run (-1: the yml's)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="K:V", help="env keyword arguments")
    p.add_argument("--hyperparams-dir", default=d.hyperparams_dir,
                   help="folder of <algo>.yml hyper-parameter files (default: the shipped agents/hyperparams)")
    p.add_argument("--controllers", nargs="+", default=list(d.controllers), metavar="SPEC",
                   help="controllers run on the test episodes (evaluate.py's specs, <file>.py:<name> included)")
    p.add_argument("--reference", default=d.reference,
                   help="best-plan spec of the reference (its options set the budget, warm_starts the restarts)")
    p.add_argument("--out", default=d.out, help="output folder (default: benchmark/<env>)")
    p.add_argument("--storage", default=d.storage,
                   help="Optuna storage URL shared by the workers, e.g. postgresql://user:pw@host/db "
                        "(default: SQLite <out>/grid.db)")
    p.add_argument("--study-name", default=d.study_name, help="name of the grid (default: benchmark-<env>)")
    p.add_argument("--workers", type=int, default=d.workers,
                   help="worker processes here (-1: one per core; 0: work in this process)")
    p.add_argument("--bootstrap-reps", type=int, default=d.bootstrap_reps, help="bootstrap resamples per interval")
    p.add_argument("--device", default=d.device, help="torch device")
    p.add_argument("--report-only", action="store_true", help="write the report of a complete grid; train nothing")
    p.add_argument("--no-report", action="store_true", help="do the cells only (another machine writes the report)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> BenchmarkConfig:
    from ...train.hyperparams import parse_key_values

    names = {f.name for f in dataclasses.fields(BenchmarkConfig)}
    values = {k: v for k, v in vars(args).items() if k in names}
    values.update(algos=tuple(args.algos), controllers=tuple(args.controllers), progress=not args.no_progress,
                  report=not args.no_report, env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"))
    return BenchmarkConfig(**values)


def main(argv=None) -> int:
    """The command line; returns the exit status (0, 1: a cell failed, 2: bad input, 130: interrupted)."""
    import signal

    os.environ.setdefault("MPLBACKEND", "Agg")
    signal.signal(signal.SIGINT, signal.default_int_handler)
    args = parse_args(argv)
    try:
        config = config_from_args(args)
        if args.report_only:
            results = write_benchmark_report(config)
        else:
            status, results = run_benchmark(config)
            if status != 0:
                return status
    except ValueError as exc:
        print(f"benchmark: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("benchmark: interrupted", file=sys.stderr)
        return 130
    if results is not None:
        from .report import markdown_report

        text = markdown_report(results)
        print(text.split("## Final model against best checkpoint")[0].rstrip())
    return 0
