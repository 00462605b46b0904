"""Train a Stable-Baselines3 agent on FluidRoll, then benchmark it against constant torque.

    python train.py                                  # PPO on FluidRoll-v0, the defaults
    python train.py --algo sac -n 200000 --seed 1
    python train.py --algo tqc                       # or crossq: sb3-contrib's off-policy methods
    python train.py --preset fast                    # PPO's quickest start: a score of 0.9 in ~10 s
    python train.py --preset fast95                  # PPO's quickest to a score of 0.95, ~30 s
    python train.py --algo ppo -i logs/ppo/FluidRoll-v0_1   # continue a run
    python train.py --params-file fit/params.json           # train on a robot fitted by fluidroll_env.identify
    python train.py --optimize --n-trials 50 -n 100000      # hyper-parameter sweep (docs/sweeps.md)

Defaults for every algorithm and env id come from agents/hyperparams/<algo>.yml
(rl-baselines3-zoo's format); command-line values override them. Runs are
written in the zoo's layout under --log-folder. Ctrl-C (or SIGTERM) saves the
model and exits (status 130) with the command that continues the run; a killed
run continues from its last checkpoint (--save-freq) with -i <run folder>. Bad
options exit with status 2 and a one-line message, before any run folder is made.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "agents", "hyperparams")


def parse_args(argv=None) -> argparse.Namespace:
    from fluidroll_env.train.training import ALGOS, TrainConfig

    d = TrainConfig()
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--algo", default=d.algo, help=f"algorithm, one of {', '.join(ALGOS)}")
    p.add_argument("--env", default=d.env, help="registered FluidRoll env id")
    p.add_argument("-n", "--n-timesteps", type=int, default=d.n_timesteps, help="env steps (-1: from the yml)")
    p.add_argument("--seed", type=int, default=d.seed,
                   help="the agent's seed (>= 0); its training envs are seeded 1,000,000 + 10,000 x seed + i, the "
                        "evaluations that pick best_model.zip use episodes 10,000 + j (docs/benchmark.md)")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="parallel training envs (-1: from the yml)")
    p.add_argument(
        "--env-kwargs", nargs="*", default=[], metavar="K:V", help="env keyword arguments, e.g. max_torque:3e-4"
    )
    p.add_argument("--params-file", default=d.params_file, metavar="PATH",
                   help="the robot's parameters, a JSON or YAML file (e.g. fitted by python -m fluidroll_env.identify)")
    p.add_argument(
        "--hyperparams", nargs="*", default=[], metavar="K:V", help="override hyper-parameters, e.g. learning_rate:1e-3"
    )
    p.add_argument("-f", "--log-folder", default=d.log_folder, help="root folder of the runs")
    p.add_argument("--eval-freq", type=int, default=d.eval_freq, help="evaluate every this many env steps (<=0: never)")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes, help="episodes per evaluation")
    p.add_argument(
        "--save-freq", type=int, default=d.save_freq, help="checkpoint every this many env steps (<=0: never)"
    )
    p.add_argument("-i", "--trained-agent", default=d.trained_agent,
                   help="model .zip or run folder to continue (its own frame stack unless --hyperparams sets one)")
    p.add_argument("--device", default=d.device, help="torch device")
    p.add_argument("-tb", "--tensorboard-log", default=d.tensorboard_log, help="TensorBoard log folder")
    p.add_argument(
        "-conf",
        "--conf-file",
        default=d.conf_file,
        help="hyper-parameter file (default: agents/hyperparams/<algo>.yml)",
    )
    p.add_argument("--preset", default=d.preset,
                   help="a named preset of the env: the hyper-parameter file's entry <env>@<preset> (e.g. fast: the "
                        "quickest to a normalised score of 0.9 in wall-clock time, fast95: the quickest to 0.95; "
                        "default: the plain <env> entry, the best final score)")
    p.add_argument("--benchmark-episodes", type=int, default=20, help="episodes of the final benchmark (0: skip it)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("-v", "--verbose", type=int, default=d.verbose, help="0: quiet, 1: progress and summary")
    s = p.add_argument_group(
        "hyper-parameter sweep",
        "--optimize searches agents/hyperparams' keys with Optuna (fluidroll_env/train/search_spaces.py); -n, "
        "--n-envs, --seed, --env-kwargs, --eval-episodes and -f apply to every trial, --hyperparams values are fixed. "
        "See docs/sweeps.md.",
    )
    s.add_argument("-optimize", "--optimize", "--optimize-hyperparameters", dest="optimize", action="store_true",
                   help="run a hyper-parameter sweep instead of one training run")
    s.add_argument("--n-trials", type=int, default=20, help="trials of the study in all, over every worker")
    s.add_argument("--n-jobs", type=int, default=1, help="trials this worker runs at once (threads)")
    s.add_argument("--sampler", choices=("tpe", "random"), default="tpe", help="Optuna sampler")
    s.add_argument("--pruner", choices=("median", "halving", "none"), default="median", help="Optuna pruner")
    s.add_argument("--n-startup-trials", type=int, default=5, help="random trials before TPE, and before pruning")
    s.add_argument("--n-evaluations", type=int, default=2,
                   help="evaluations per trial reported to the pruner, the last one after training")
    s.add_argument("--trial-seconds", type=float, default=0.0,
                   help="budget of each trial in CPU seconds of training (evaluations spaced in it; -n still caps "
                        "the steps) instead of -n env steps (0)")
    s.add_argument("--storage", default=argparse.SUPPRESS,
                   help="study storage URL, e.g. postgresql://user:pw@host/db (default: SQLite file "
                        "<log-folder>/<algo>/optuna/<study>.db)")
    s.add_argument("--study-name", default=argparse.SUPPRESS, help="study name (default: <algo>-<env>)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    # A background job of a non-interactive shell starts with SIGINT ignored; Ctrl-C and
    # `kill -INT` must still stop the run (and save it, once training has started).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("train.py: interrupted before training started; nothing to save", file=sys.stderr)
        return 130


def _main(argv=None) -> int:
    import fluidroll_env  # noqa: F401  (registers the envs)
    from fluidroll_env.train.hyperparams import HyperparamError, parse_key_values
    from fluidroll_env.train.training import TrainConfig, train

    args = parse_args(argv)
    if args.optimize:
        from fluidroll_env.train.sweeps import main as optimize_main

        return optimize_main(args, HYPERPARAMS_DIR)
    try:
        config = TrainConfig(
            algo=args.algo,
            env=args.env,
            n_timesteps=args.n_timesteps,
            seed=args.seed,
            n_envs=args.n_envs,
            env_kwargs=parse_key_values(args.env_kwargs, "--env-kwargs"),
            params_file=args.params_file,
            hyperparams=parse_key_values(args.hyperparams, "--hyperparams"),
            log_folder=args.log_folder,
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            save_freq=args.save_freq,
            trained_agent=args.trained_agent,
            device=args.device,
            tensorboard_log=args.tensorboard_log,
            conf_file=args.conf_file,
            preset=args.preset,
            progress=not args.no_progress,
            verbose=args.verbose,
        )
        result = train(config, HYPERPARAMS_DIR, argv=sys.argv if argv is None else ["train.py", *argv])
    except (HyperparamError, ValueError, FileNotFoundError) as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    if result["interrupted"]:
        return 130
    if args.benchmark_episodes <= 0:
        return 0
    from fluidroll_env.studies.evaluation import benchmark_run

    try:
        benchmark_run(result["run_dir"], episodes=args.benchmark_episodes, seed=0)
    except KeyboardInterrupt:
        print(f"train.py: benchmark interrupted; the trained run is complete in {result['run_dir']}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
