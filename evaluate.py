"""Benchmark controllers on FluidRoll: every controller on the same seeded episodes.

    python evaluate.py --env FluidRoll-v0 --controllers const:0.27 const:best paper-exp pd best-plan \\
        agents/pretrained/ppo-FluidRoll-v0.zip logs/sac/FluidRoll-v0_1 --episodes 20 --seed 0 --out results/
    python evaluate.py --controllers pd const:0.2 --env-kwargs max_torque:0.3e-3
    python evaluate.py --controllers const:0.27 const:best pd --video --html --out results/
    python evaluate.py --controllers pd const:best --params-file fit/params.json   # a robot fitted by identify
    python evaluate.py --controllers pd examples/custom_controller.py:LeanAndHold my_package.mpc:MPC

Episode j starts from env.reset(seed=seed + j); the test episodes are seeds 0-99. Prints a
Markdown table (mean ± std return, distance, ratios to const:best and best-plan, the normalised
score, passes over the top, mean |T_m|) and writes
results.json, results.csv, episodes.csv, table.md and the figures into --out; --video adds
videos/<controller>.mp4, videos/race.mp4 and videos/race.gif of the plotted episode, --html the
offline replay page replay.html. The work is
done by fluidroll_env.studies.evaluation; the controller specs are those of
fluidroll_env.control.make_controller.
"""

from __future__ import annotations

import argparse
import sys
import warnings


def parse_args(argv=None) -> argparse.Namespace:
    from fluidroll_env.control import CONTROLLER_KINDS

    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--env", default="FluidRoll-v0", help="registered env id")
    p.add_argument(
        "--controllers", nargs="+", default=["const:0.27", "const:best", "paper-exp", "pd"], metavar="SPEC",
        help="controllers to compare, each one of: " + "; ".join(CONTROLLER_KINDS)
        + " (torques in mN·m; best-plan's options set its search budget and restarts, e.g. "
        "best-plan:population=64,iterations=5,warm_starts=pd; <module>:<name> and <file>.py:<name> name a "
        "Controller subclass, a factory or a callable obs -> action written anywhere)",
    )
    p.add_argument("--episodes", type=int, default=20, help="episodes per controller")
    p.add_argument("--seed", type=int, default=0,
                   help="episode j starts from env.reset(seed=seed + j); test episodes use seeds 0-99 "
                        "(docs/benchmark.md, seed protocol)")
    p.add_argument(
        "--env-kwargs", nargs="*", default=[], metavar="K:V",
        help="env keyword arguments, values as Python literals, e.g. max_torque:0.3e-3",
    )
    p.add_argument("--params-file", default=None, metavar="PATH",
                   help="the robot's parameters, a JSON or YAML file (e.g. fitted by python -m fluidroll_env.identify)")
    p.add_argument("--out", default="results", help="folder for results.json, the CSV files and the figures")
    p.add_argument("--plot-episode", type=int, default=0, help="index of the episode whose trajectories are plotted")
    p.add_argument("--no-plots", action="store_true", help="write no figures")
    p.add_argument("--video", action="store_true",
                   help="write the plotted episode as videos/<controller>.mp4, videos/race.mp4 and videos/race.gif")
    p.add_argument("--html", action="store_true",
                   help="write the plotted episode as replay.html, a self-contained replay page for any browser")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    p.add_argument("--device", default="cpu", help="torch device of SB3 agents")
    return p.parse_args(argv)


def main(argv=None) -> int:
    from fluidroll_env.studies.evaluation import evaluate, markdown_table, parse_env_kwargs
    from fluidroll_env.train.hyperparams import with_params_file
    from fluidroll_env.util.atomic import check_output_folder

    args = parse_args(argv)
    # Warnings (an episode cut short, seeds outside the test range) as one line each, not a source listing.
    previous, warnings.formatwarning = warnings.formatwarning, (
        lambda message, category, *rest, **kw: f"evaluate.py: warning: {message}\n")
    try:
        env_kwargs = with_params_file(parse_env_kwargs(args.env_kwargs), args.params_file)
        check_output_folder(args.out)  # before the episodes, not after them
        results = evaluate(
            args.env,
            args.controllers,
            episodes=args.episodes,
            seed=args.seed,
            env_kwargs=env_kwargs,
            out=args.out,
            progress=not args.no_progress,
            plots=not args.no_plots,
            plot_episode=args.plot_episode,
            device=args.device,
            videos=args.video,
            replay=args.html,
        )
    except ValueError as exc:
        print(f"evaluate.py: error: {exc}", file=sys.stderr)
        return 2
    finally:
        warnings.formatwarning = previous
    print(markdown_table(results), end="")
    print(f"Results written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
