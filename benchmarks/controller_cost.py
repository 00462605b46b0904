"""What each prototype controller costs per control step on this machine: prints a Markdown table.

    python benchmarks/controller_cost.py [--episodes 3] [--controllers pd pd-raw agents/pretrained/...zip]

For each controller spec, on ``FluidRollPrototype-v0`` episodes 100, 101, ... (tuning episodes,
never test ones): the wall-clock of ``reset`` (per episode; the particle filter draws its prior
there) and of ``act`` (per step), the mean over the episodes after a first one that warms the
compiled kernels up, and the env's own step beside them. The particle filter's cost is the
difference between ``pd`` (on its estimate) and ``pd-raw``. The control step is 20 ms: a controller
whose act takes a good part of it would not run on the robot's microcontroller as it is.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401
from fluidroll_env.control import make_controller


def measure(env, spec: str, episodes: int) -> dict:
    controller = make_controller(spec)
    resets, acts, steps = [], [], []
    for j in range(episodes + 1):  # episode 0 compiles and warms up; it is not counted
        obs, info = env.reset(seed=100 + j)
        t0 = time.perf_counter()
        controller.reset(env)
        reset = time.perf_counter() - t0
        act = step = 0.0
        n = 0
        done = False
        while not done:
            t0 = time.perf_counter()
            action = controller.act(obs, info)
            t1 = time.perf_counter()
            obs, _, terminated, truncated, info = env.step(action)
            step += time.perf_counter() - t1
            act += t1 - t0
            n += 1
            done = terminated or truncated
        if j:
            resets.append(reset)
            acts.append(act / n)
            steps.append(step / n)
    return {"reset_ms": 1e3 * float(np.mean(resets)), "act_ms": 1e3 * float(np.mean(acts)),
            "env_step_ms": 1e3 * float(np.mean(steps))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="FluidRollPrototype-v0", help="registered FluidRoll env id")
    p.add_argument("--episodes", type=int, default=3, help="episodes measured per controller (after a warm-up one)")
    p.add_argument("--controllers", nargs="+", default=["pd", "pd-raw"], metavar="SPEC", help="controller specs")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be at least 1")
    env = gym.make(args.env)
    print("| controller | reset (ms per episode) | act (ms per step) | env step (ms per step) |")
    print("| --- | ---: | ---: | ---: |")
    for spec in args.controllers:
        r = measure(env, spec, args.episodes)
        print(f"| `{spec}` | {r['reset_ms']:.2f} | {r['act_ms']:.3f} | {r['env_step_ms']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
