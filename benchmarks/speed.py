"""Speed and accuracy of FluidRoll on this machine: prints a Markdown table.

    python benchmarks/speed.py [--steps 20000] [--repeats 3]
    python benchmarks/speed.py --compare REV [--repeats 5]     # this tree against a git revision


Rates are env-steps per second, the best of ``--repeats`` runs, all measured in
this one process so that their ratios are comparable:

* the single env ``gym.make("FluidRoll-v0")`` (with its default wrappers) beside
  ``gym.make("Pendulum-v1")`` on the same action sequence, chosen so that the core
  circulates part of the time;
* the native vector env at N = 1, 64, 1024, 4096, beside Gymnasium's
  ``SyncVectorEnv`` over the single env at N = 64;
* the SB3 adapter (``FluidRollVecEnv``) at N = 64 and 1024;
* terrain: the vector env at N = 4096 on the flat plane, on a terrain profile (the pit
  task's 65-knot well under ``FluidRoll-v0``, every robot on the same profile) and on the
  hill task (every robot on its own hill), measured interleaved in the same run, with the
  profile's share of the flat rate (bar: 0.7);
* the accuracy of θ and γ at 4 s against the scipy reference (DOP853, rtol 1e-12,
  exact reversal events) for every model variant;
* the prototype's options side by side (``--options-only`` runs just this part): the vector
  env at N = 4096 and the single env with every option off (``FluidRoll-v0``), with every
  option on (the DC motor, the sensors with their noise, a latency of 25 ms, which splits
  each step), with those plus a 5 ms motor lag, and ``FluidRollPrototype-v0`` (every option
  on, and its physics and hardware drawn per episode). The configurations are measured in
  turn, ``--repeats`` rounds, and the best of each is kept, so that they share the machine's
  load; the ratios to "off" are the figures of docs/prototype.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401  (registers FluidRoll-v0)
from fluidroll_env import EnvSettings, FluidRollParams
from fluidroll_env.envs.sb3 import FluidRollVecEnv
from fluidroll_env.envs.tasks import PitTask

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
import reference  # noqa: E402
from speed_worker import action_sequence  # noqa: E402  (the same actions as the side-by-side comparison)


def single_env_rate(env, actions: np.ndarray, scale: float = 1.0) -> tuple[float, float]:
    """Steps/s of one env on ``actions``; also the fraction of steps with the core in the upper half."""
    env.reset(seed=0)
    upper = 0
    start = time.perf_counter()
    for a in actions * scale:
        _, _, terminated, truncated, info = env.step(a)
        upper += bool(info.get("upper_hemisphere", False))
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start), upper / len(actions)


def vector_rate(envs, n: int, steps: int, seed: int = 0) -> float:
    """Env-steps/s of a Gymnasium vector env of ``n`` sub-envs over ``steps`` batched steps."""
    rng = np.random.default_rng(seed)
    batches = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(min(steps, 50))]
    envs.reset(seed=0)
    start = time.perf_counter()
    for k in range(steps):
        envs.step(batches[k % len(batches)])
    return n * steps / (time.perf_counter() - start)


def sb3_rate(n: int, steps: int, seed: int = 0) -> float:
    """Env-steps/s of the SB3 adapter."""
    rng = np.random.default_rng(seed)
    batches = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(min(steps, 50))]
    venv = FluidRollVecEnv(n, seed=0)
    venv.reset()
    start = time.perf_counter()
    for k in range(steps):
        venv.step(batches[k % len(batches)])
    return n * steps / (time.perf_counter() - start)


def best(fn, repeats: int):
    results = [fn() for _ in range(repeats)]
    return max(results, key=lambda r: r if np.isscalar(r) else r[0])


TERRAIN_N = 4096


def terrain_rates(steps: int, repeats: int) -> dict[str, float]:
    """Env-steps/s of the vector env at N = `TERRAIN_N`: flat, on the pit's profile, and the hill task.

    The three are measured in turn within each repeat (so that all see the same machine load)
    on the same random actions; the best repeat of each is kept.
    """
    well = PitTask().terrain
    envs = {
        "flat": gym.make_vec("FluidRoll-v0", num_envs=TERRAIN_N, vectorization_mode="vector_entry_point"),
        "profile": gym.make_vec("FluidRoll-v0", num_envs=TERRAIN_N, vectorization_mode="vector_entry_point",
                                terrain=well),
        "hill": gym.make_vec("FluidRollHill-v0", num_envs=TERRAIN_N, vectorization_mode="vector_entry_point"),
    }
    for envs_k in envs.values():
        vector_rate(envs_k, TERRAIN_N, 5)  # compile and warm up
    best_rates = dict.fromkeys(envs, 0.0)
    for _ in range(repeats):
        for name, envs_k in envs.items():
            best_rates[name] = max(best_rates[name], vector_rate(envs_k, TERRAIN_N, steps))
    return best_rates


def accuracy_rows() -> list[tuple[str, str, float, float]]:
    """Largest |θ − θ_ref| and |γ − γ_ref| at 4 s per model variant, over three inputs."""
    rng = np.random.default_rng(1)
    max_torque = EnvSettings().max_torque
    inputs = {
        "const 0.25": np.full(200, 0.25e-3),
        "const 0.35": np.full(200, 0.35e-3),
        "random": rng.uniform(-1, 1, 200) * max_torque,
    }
    rows = []
    for speed in ("core", "pump"):
        for head in ("paper", "force"):
            params = FluidRollParams(pipe_reynolds_speed=speed, head_loss=head)
            env = gym.make("FluidRoll-v0", params=params, reset_noise_scale=0.0)
            err_theta = err_gamma = 0.0
            for torques in inputs.values():
                ref, _, _ = reference.simulate(torques, pipe_reynolds_speed=speed, head_loss=head)
                env.reset(seed=0)
                for t in torques:
                    _, _, _, _, info = env.step(np.array([t / max_torque], dtype=np.float32))
                err_theta = max(err_theta, abs(info["theta"] - ref[-1, 0]))
                err_gamma = max(err_gamma, abs(info["gamma"] - ref[-1, 2]))
            rows.append((speed, head, err_theta, err_gamma))
    return rows


OPTION_CONFIGS = {
    "every option off (FluidRoll-v0)": ("FluidRoll-v0", {}),
    "every option on (DC motor, sensors, 25 ms latency)": (
        "FluidRoll-v0", {"motor": "dc", "observation": "sensors", "action_delay": 0.025}),
    "every option on, and a 5 ms motor lag": (
        "FluidRoll-v0", {"motor": "dc", "observation": "sensors", "action_delay": 0.025, "motor_time_constant": 0.005}),
    "FluidRollPrototype-v0 (every option on, drawn per episode)": ("FluidRollPrototype-v0", {}),
}
"""The configurations of the options' comparison: env id and keyword arguments."""


def option_rates(steps: int, repeats: int, num_envs: int = 4096) -> dict:
    """Env-steps/s of the vector env (``num_envs``) and of the single env for each of `OPTION_CONFIGS`.

    Every round measures every configuration once, in turn; the best round of each is kept.
    Episodes end and autoreset as in training (every 200 steps).
    """
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 1)).astype(np.float32)
    vector_steps = 250  # one autoreset of every sub-env
    made = {}
    for name, (env_id, kwargs) in OPTION_CONFIGS.items():
        envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
        envs.reset(seed=0)
        vector_rate(envs, num_envs, 3)  # compile and warm up
        single = gym.make(env_id, **kwargs)
        single_env_rate(single, actions[:500])
        made[name] = (envs, single)
    best = {name: [0.0, 0.0] for name in OPTION_CONFIGS}
    for _ in range(repeats):
        for name, (envs, single) in made.items():
            best[name][0] = max(best[name][0], vector_rate(envs, num_envs, vector_steps))
            best[name][1] = max(best[name][1], single_env_rate(single, actions)[0])
    for envs, single in made.values():
        envs.close()
        single.close()
    return best


def print_option_rates(rates: dict, num_envs: int = 4096) -> None:
    off_vector, off_single = next(iter(rates.values()))
    print(f"| configuration | vector env N = {num_envs} (env-steps/s) | × off | single env (env-steps/s) | × off |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, (vector, single) in rates.items():
        print(f"| {name} | {vector:,.0f} | {vector / off_vector:.2f} | {single:,.0f} | {single / off_single:.2f} |")
    print()
    print("bars: every option on keeps >= 0.70x (vector env) and >= 0.80x (single env) of every option off")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="single-env steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per figure (the best is kept)")
    parser.add_argument("--no-accuracy", action="store_true", help="skip the comparison with the scipy reference")
    parser.add_argument("--options-only", action="store_true", help="only the prototype options' comparison")
    parser.add_argument("--terrain-only", action="store_true", help="measure only the terrain rows")
    parser.add_argument("--compare", metavar="REV", help="measure this tree and git revision REV side by side, "
                        "interleaved, and print their ratios (benchmarks/speed_compare.py)")
    parser.add_argument("--scale", type=float, default=1.0, help="with --compare: scale every case's step count")
    args = parser.parse_args(argv)
    if args.compare:
        from speed_compare import compare, print_comparison

        print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"Python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}")
        print()
        print_comparison(args.compare, compare(args.compare, args.repeats, scale=args.scale))
        return
    terrain_steps = max(20, args.steps // TERRAIN_N * 4)
    if args.terrain_only:
        print_terrain(terrain_rates(terrain_steps, args.repeats))
        return

    if args.options_only:
        print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
        print()
        print_option_rates(option_rates(args.steps, args.repeats))
        return

    actions = action_sequence(args.steps)
    fluid = gym.make("FluidRoll-v0")
    pendulum = gym.make("Pendulum-v1")
    single_env_rate(fluid, actions[:500])  # compile and warm up
    single_env_rate(pendulum, actions[:500], 2.0)
    pairs = []
    for _ in range(args.repeats):  # interleave so that both see the same machine load
        pairs.append((single_env_rate(fluid, actions), single_env_rate(pendulum, actions, 2.0)))
    (fluid_rate, upper), _ = max(pairs, key=lambda p: p[0][0])
    pendulum_rate = max(p[1][0] for p in pairs)

    vec_rates = {}
    for n in (1, 64, 1024, 4096):
        envs = gym.make_vec("FluidRoll-v0", num_envs=n, vectorization_mode="vector_entry_point")
        steps = max(20, args.steps // max(n, 1) * 4) if n > 1 else args.steps
        vector_rate(envs, n, 5)
        vec_rates[n] = best(lambda envs=envs, n=n, steps=steps: vector_rate(envs, n, steps), args.repeats)
    sync = gym.make_vec("FluidRoll-v0", num_envs=64, vectorization_mode="sync")
    sync_rate = best(lambda: vector_rate(sync, 64, max(20, args.steps // 64)), args.repeats)
    sb3_rates = {n: best(lambda n=n: sb3_rate(n, max(20, args.steps // n * 4)), args.repeats) for n in (64, 1024)}

    print(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}")
    print()
    print("| what | env-steps/s |")
    print("| --- | ---: |")
    print(f"| FluidRoll-v0 single env (gym.make, core in the upper half {upper:.0%} of steps) | {fluid_rate:,.0f} |")
    print(f"| Pendulum-v1 single env (gym.make, same actions) | {pendulum_rate:,.0f} |")
    for n, rate in vec_rates.items():
        print(f"| FluidRollVectorEnv, N = {n} | {rate:,.0f} |")
    print(f"| SyncVectorEnv over FluidRoll-v0, N = 64 | {sync_rate:,.0f} |")
    for n, rate in sb3_rates.items():
        print(f"| SB3 adapter FluidRollVecEnv, N = {n} | {rate:,.0f} |")
    print()
    print(f"single env / Pendulum-v1: {fluid_rate / pendulum_rate:.2f}x (bar: 0.5x)")
    print(f"vector env N=1024 / SyncVectorEnv N=64: {vec_rates[1024] / sync_rate:.1f}x (bar: 20x)")
    print()
    print_terrain(terrain_rates(terrain_steps, args.repeats))
    print()
    print("The prototype's options (docs/prototype.md):")
    print()
    print_option_rates(option_rates(args.steps, args.repeats))
    if not args.no_accuracy:
        print()
        print("Accuracy at 4 s against the scipy reference (max over const 0.25, const 0.35 mN·m and random actions):")
        print()
        print("| pipe_reynolds_speed | head_loss | max abs error θ (rad) | max abs error γ (rad) |")
        print("| --- | --- | ---: | ---: |")
        for speed, head, et, eg in accuracy_rows():
            print(f"| {speed} | {head} | {et:.1e} | {eg:.1e} |")


def print_terrain(rates: dict[str, float]) -> None:
    """The terrain rows and the profile's share of the flat rate."""
    print(f"Terrain, vector env at N = {TERRAIN_N} (interleaved, best of the repeats):")
    print()
    print("| what | env-steps/s |")
    print("| --- | ---: |")
    print(f"| FluidRoll-v0, flat | {rates['flat']:,.0f} |")
    print(f"| FluidRoll-v0 on a terrain profile (the pit's 65-knot well, shared) | {rates['profile']:,.0f} |")
    print(f"| FluidRollHill-v0 (a hill of its own per robot) | {rates['hill']:,.0f} |")
    print()
    print(f"terrain profile / flat at N={TERRAIN_N}: {rates['profile'] / rates['flat']:.2f} (bar: 0.70); "
          f"hill task / flat: {rates['hill'] / rates['flat']:.2f}")


if __name__ == "__main__":
    main()
