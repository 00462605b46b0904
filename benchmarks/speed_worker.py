"""One side of ``benchmarks/speed.py --compare``: measures env-steps per second on request.

Run with the tree to measure first on ``PYTHONPATH``; it reads one JSON request per line on
stdin, ``{"case": NAME, "steps": K}``, and answers one JSON line: ``{"rate": env-steps/s}``, or
``{"unsupported": reason}`` when that tree has no such feature (an older release without
terrain or hardware options). Each case's env is made and warmed up (its kernels compiled) on
its first request and kept, so later requests time only stepping.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time

import gymnasium as gym
import numpy as np

import fluidroll_env  # noqa: F401  (registers the ids)

CASES = {
    "single": ("single", 1, {}),
    "pendulum": ("pendulum", 1, {}),
    "vector-64": ("vector", 64, {}),
    "vector-1024": ("vector", 1024, {}),
    "vector-4096": ("vector", 4096, {}),
    "sb3-1024": ("sb3", 1024, {}),
    "vector-4096-options": ("vector", 4096, {"motor": "dc", "observation": "sensors", "action_delay": 0.03}),
    "single-options": ("single", 1, {"motor": "dc", "observation": "sensors", "action_delay": 0.03}),
    "vector-4096-terrain": ("vector", 4096, {"terrain": "pit"}),
}
"""Case name → (kind, batch size, env keyword arguments); ``"terrain": "pit"`` stands for the pit task's profile."""


def action_sequence(steps: int, seed: int = 0) -> np.ndarray:
    """Episodes of 200 steps alternating a circulating drive (0.7 ± 0.2) and random actions."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, (steps, 1))
    episode = np.arange(steps) // 200
    drive = episode % 2 == 0
    actions[drive] = 0.7 + 0.2 * rng.uniform(-1.0, 1.0, (int(drive.sum()), 1))
    return actions.astype(np.float32)


PACKAGE_DIR = os.path.dirname(os.path.abspath(fluidroll_env.__file__))


def tree_module(name: str):
    """Module ``fluidroll_env.<name>`` of the measured tree; ``ImportError`` if that tree has no such file
    (an installed package's finder must not lend one from another tree)."""
    if not os.path.exists(os.path.join(PACKAGE_DIR, *name.split(".")) + ".py") and not os.path.isdir(
            os.path.join(PACKAGE_DIR, *name.split("."))):
        raise ImportError(f"this tree has no fluidroll_env.{name}")
    return importlib.import_module(f"fluidroll_env.{name}")


def _kwargs(kwargs: dict) -> dict:
    if kwargs.get("terrain") == "pit":  # absent before terrain existed: unsupported
        kwargs = {**kwargs, "terrain": tree_module("envs.tasks").PitTask().terrain}
    return kwargs


class Case:
    """A made env and the function that times ``steps`` of it."""

    def __init__(self, name: str):
        kind, n, kwargs = CASES[name]
        self.kind, self.n = kind, n
        kwargs = _kwargs(kwargs)
        rng = np.random.default_rng(0)
        if kind in ("single", "pendulum"):
            self.env = gym.make("Pendulum-v1") if kind == "pendulum" else gym.make("FluidRoll-v0", **kwargs)
            self.scale = 2.0 if kind == "pendulum" else 1.0
            self.actions = action_sequence(20000) * self.scale
            self.env.reset(seed=0)
        elif kind == "vector":
            self.env = gym.make_vec("FluidRoll-v0", num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
            self.batches = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(50)]
            self.env.reset(seed=0)
        else:
            try:
                module = tree_module("envs.sb3")
            except ImportError:  # the first release's layout
                module = tree_module("sb3")
            self.env = module.FluidRollVecEnv(n, seed=0)
            self.batches = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(50)]
            self.env.reset()
        self.k = 0
        self.run(3 if kind in ("vector", "sb3") else 500)  # compile and warm up

    def run(self, steps: int) -> float:
        """Env-steps per second over ``steps`` steps (batched steps for a vector env)."""
        env, k0 = self.env, self.k
        if self.kind in ("single", "pendulum"):
            actions = self.actions
            count = len(actions)
            start = time.perf_counter()
            for j in range(k0, k0 + steps):
                _, _, terminated, truncated, _ = env.step(actions[j % count])
                if terminated or truncated:
                    env.reset()
            elapsed = time.perf_counter() - start
        else:
            batches = self.batches
            start = time.perf_counter()
            for j in range(k0, k0 + steps):
                env.step(batches[j % 50])
            elapsed = time.perf_counter() - start
        self.k = k0 + steps
        return self.n * steps / elapsed


def main() -> None:
    print(json.dumps({"package": PACKAGE_DIR}), flush=True)
    cases: dict[str, Case | str] = {}
    for line in sys.stdin:
        request = json.loads(line)
        name = request["case"]
        if name not in cases:
            try:
                cases[name] = Case(name)
            except Exception as exc:  # a feature this tree does not have
                cases[name] = f"{type(exc).__name__}: {exc}"
        case = cases[name]
        answer = {"unsupported": case} if isinstance(case, str) else {"rate": case.run(int(request["steps"]))}
        print(json.dumps(answer), flush=True)


if __name__ == "__main__":
    main()
